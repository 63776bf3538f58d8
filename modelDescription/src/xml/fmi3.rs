//! What the FMI 3.0 `modelDescription.xml` writes its own way:
//! `instantiationToken` instead of `guid`; capability flags with FMI 3.0 names;
//! `Float64Type`/`EnumerationType` type definitions; one element per type
//! (`Float64`, `Int32`, `Boolean`, `Enumeration`) instead of `ScalarVariable`,
//! with no `Dimension` (every variable is a scalar) and a Float64's unit given
//! by its declared type only; ModelStructure elements (`Output`,
//! `ContinuousStateDerivative`, `InitialUnknown`) that refer to value
//! references instead of 1-based indices; and the independent variable `time`,
//! which FMI 3.0 requires exactly once and the tables do not declare: it gets
//! the value reference after the last variable
//! ([`ModelInfo::time_value_reference`]).

use serde::Serialize;

use super::{Attributes, ItemXml, Standard, Token, Unknown, enum_items, variability_name};
use crate::{Causality, EnumType, Kind, ModelInfo, RealType, Variability, format_real, units};

pub struct Fmi3;

impl ModelInfo {
    /// FMI 3.0: the value reference of the independent variable `time`, the one
    /// after the table's last variable (the tables declare no time variable).
    pub fn time_value_reference(&self) -> usize {
        self.variables.len()
    }
}

/// The attributes every FMI 3.0 interface element has (fmi3InterfaceType).
#[derive(Serialize)]
struct InterfaceXml {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'static str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUState")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives")]
    provides_directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives")]
    provides_adjoint_derivatives: bool,
}

#[derive(Serialize)]
pub struct ModelExchangeXml {
    #[serde(flatten)]
    interface: InterfaceXml,
    #[serde(rename = "@needsCompletedIntegratorStep")]
    needs_completed_integrator_step: bool,
}

#[derive(Serialize)]
pub struct CoSimulationXml {
    #[serde(flatten)]
    interface: InterfaceXml,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    #[serde(rename = "@providesIntermediateUpdate")]
    provides_intermediate_update: bool,
    #[serde(rename = "@mightReturnEarlyFromDoStep")]
    might_return_early_from_do_step: bool,
    #[serde(rename = "@hasEventMode")]
    has_event_mode: bool,
}

#[derive(Serialize)]
pub struct TypeDefinitions {
    #[serde(rename = "$value")]
    types: Vec<TypeDefinition>,
}

#[derive(Serialize)]
enum TypeDefinition {
    Float64Type {
        #[serde(rename = "@name")]
        name: &'static str,
        #[serde(rename = "@quantity", skip_serializing_if = "str::is_empty")]
        quantity: &'static str,
        #[serde(rename = "@unit")]
        unit: &'static str,
        #[serde(rename = "@displayUnit", skip_serializing_if = "Option::is_none")]
        display_unit: Option<&'static str>,
    },
    EnumerationType {
        #[serde(rename = "@name")]
        name: &'static str,
        #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
        description: &'static str,
        #[serde(rename = "Item")]
        items: Vec<ItemXml>,
    },
}

#[derive(Serialize)]
pub struct ModelVariables {
    #[serde(rename = "$value")]
    variables: Vec<VariableXml>,
}

#[derive(Serialize)]
pub enum VariableXml {
    Float64 {
        #[serde(flatten)]
        attributes: Attributes,
        /// Carries the quantity, unit and display unit (not repeated on the variable).
        #[serde(rename = "@declaredType")]
        declared_type: &'static str,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<String>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<String>,
        /// Value reference of the state this variable is the derivative of.
        #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
        derivative: Option<usize>,
    },
    Int32 {
        #[serde(flatten)]
        attributes: Attributes,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<i32>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<i32>,
    },
    Boolean {
        #[serde(flatten)]
        attributes: Attributes,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<bool>,
    },
    Enumeration {
        #[serde(flatten)]
        attributes: Attributes,
        #[serde(rename = "@declaredType")]
        declared_type: &'static str,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
    },
}

#[derive(Serialize)]
pub struct ModelStructure {
    #[serde(rename = "Output")]
    outputs: Vec<UnknownXml>,
    #[serde(rename = "ContinuousStateDerivative")]
    derivatives: Vec<UnknownXml>,
    #[serde(rename = "InitialUnknown")]
    initial_unknowns: Vec<UnknownXml>,
}

#[derive(Serialize)]
struct UnknownXml {
    #[serde(rename = "@valueReference")]
    value_reference: usize,
    /// Value references of the knowns it depends on; absent = may depend on all.
    #[serde(rename = "@dependencies", skip_serializing_if = "Option::is_none")]
    dependencies: Option<String>,
}

fn unknowns(list: Vec<Unknown>) -> Vec<UnknownXml> {
    list.into_iter()
        .map(|u| UnknownXml {
            value_reference: u.reference,
            dependencies: u.dependencies,
        })
        .collect()
}

impl Standard for Fmi3 {
    const VERSION: &'static str = "3.0";
    const NUMBER_OF_EVENT_INDICATORS: Option<u32> = None;
    type ModelExchange = ModelExchangeXml;
    type CoSimulation = CoSimulationXml;
    type TypeDefinitions = TypeDefinitions;
    type ModelVariables = ModelVariables;
    type Variable = VariableXml;
    type ModelStructure = ModelStructure;

    fn token(guid: String) -> Token {
        Token::InstantiationToken(guid)
    }

    fn interfaces(info: &ModelInfo) -> (Option<ModelExchangeXml>, CoSimulationXml) {
        let cs = info.capabilities;
        let interface = || InterfaceXml {
            model_identifier: info.model_identifier,
            needs_execution_tool: false,
            can_be_instantiated_only_once_per_process: false,
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
            can_serialize_fmu_state: cs.can_serialize_fmu_state,
            provides_directional_derivatives: cs.provides_directional_derivative,
            // The core forms both products from the model's partial derivatives.
            provides_adjoint_derivatives: cs.provides_directional_derivative,
        };
        let model_exchange = cs.model_exchange.then(|| ModelExchangeXml {
            interface: interface(),
            needs_completed_integrator_step: false,
        });
        let co_simulation = CoSimulationXml {
            interface: interface(),
            can_handle_variable_communication_step_size: cs
                .can_handle_variable_communication_step_size,
            max_output_derivative_order: 0,
            provides_intermediate_update: false,
            might_return_early_from_do_step: false,
            has_event_mode: false,
        };
        (model_exchange, co_simulation)
    }

    /// The table's, and time's, which the table may not use otherwise.
    fn real_types(info: &ModelInfo) -> Vec<&'static RealType> {
        let mut reals = super::real_types(info);
        if !reals.iter().any(|t| t.name == units::TIME.name) {
            reals.push(&units::TIME);
        }
        reals
    }

    fn type_definitions(
        reals: &[&'static RealType],
        enums: &[&'static EnumType],
    ) -> TypeDefinitions {
        let reals = reals.iter().map(|t| TypeDefinition::Float64Type {
            name: t.name,
            quantity: t.quantity,
            unit: t.unit.name,
            display_unit: t.display_unit,
        });
        let enums = enums.iter().map(|t| TypeDefinition::EnumerationType {
            name: t.name,
            description: t.description,
            items: enum_items(t),
        });
        TypeDefinitions {
            types: reals.chain(enums).collect(),
        }
    }

    fn variable(
        attributes: Attributes,
        kind: &Kind,
        reference: &dyn Fn(&str) -> usize,
    ) -> VariableXml {
        match *kind {
            Kind::Real {
                declared_type,
                start,
                min,
                max,
                derivative_of,
            } => VariableXml::Float64 {
                attributes,
                declared_type: declared_type.name,
                start: start.map(format_real),
                min: min.map(format_real),
                max: max.map(format_real),
                derivative: derivative_of.map(reference),
            },
            Kind::Integer { start, min, max } => VariableXml::Int32 {
                attributes,
                start,
                min,
                max,
            },
            Kind::Boolean { start } => VariableXml::Boolean { attributes, start },
            Kind::Enumeration {
                declared_type,
                start,
            } => VariableXml::Enumeration {
                attributes,
                declared_type: declared_type.name,
                start,
            },
        }
    }

    /// The independent variable, in seconds.
    fn added_variables(info: &ModelInfo) -> Vec<VariableXml> {
        vec![VariableXml::Float64 {
            attributes: Attributes {
                name: "time",
                value_reference: info.time_value_reference(),
                description: "simulation time",
                causality: Causality::Independent.name(),
                variability: variability_name(Variability::Continuous),
                initial: None,
            },
            declared_type: units::TIME.name,
            start: None,
            min: None,
            max: None,
            derivative: None,
        }]
    }

    fn model_variables(variables: Vec<VariableXml>) -> ModelVariables {
        ModelVariables { variables }
    }

    fn reference(vr: usize) -> usize {
        vr
    }

    fn model_structure(
        outputs: Vec<Unknown>,
        derivatives: Vec<Unknown>,
        initial_unknowns: Vec<Unknown>,
    ) -> ModelStructure {
        ModelStructure {
            outputs: unknowns(outputs),
            derivatives: unknowns(derivatives),
            initial_unknowns: unknowns(initial_unknowns),
        }
    }

    /// FMI 2.0 wording in the shared log category descriptions, in FMI 3.0 terms.
    fn wording(description: &str) -> String {
        description.replace("fmi2", "fmi3")
    }
}
