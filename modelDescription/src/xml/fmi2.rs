//! What the FMI 2.0 `modelDescription.xml` writes its own way: `guid`, the
//! interface elements' capability flags, `SimpleType` type definitions,
//! `ScalarVariable` elements with a child per type (a Real repeats its type's
//! unit), and a model structure that refers to variables by 1-based index.

use serde::Serialize;

use super::{Attributes, ItemXml, Standard, Token, Unknown, enum_items};
use crate::{EnumType, Kind, ModelInfo, RealType, format_real};

pub struct Fmi2;

#[derive(Serialize)]
pub struct ModelExchangeXml {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'static str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@completedIntegratorStepNotNeeded")]
    completed_integrator_step_not_needed: bool,
    #[serde(flatten)]
    common: CapabilitiesXml,
}

#[derive(Serialize)]
pub struct CoSimulationXml {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'static str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@canInterpolateInputs")]
    can_interpolate_inputs: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    #[serde(rename = "@canRunAsynchronuously")]
    can_run_asynchronuously: bool,
    #[serde(flatten)]
    common: CapabilitiesXml,
}

/// The capability flags both interface elements end with.
#[derive(Serialize)]
struct CapabilitiesXml {
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate")]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate")]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative")]
    provides_directional_derivative: bool,
}

#[derive(Serialize)]
pub struct TypeDefinitions {
    #[serde(rename = "SimpleType")]
    types: Vec<SimpleType>,
}

#[derive(Serialize)]
struct SimpleType {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
    description: &'static str,
    #[serde(rename = "Real", skip_serializing_if = "Option::is_none")]
    real: Option<RealTypeXml>,
    #[serde(rename = "Enumeration", skip_serializing_if = "Option::is_none")]
    enumeration: Option<EnumerationTypeXml>,
}

#[derive(Serialize)]
struct RealTypeXml {
    #[serde(rename = "@quantity", skip_serializing_if = "str::is_empty")]
    quantity: &'static str,
    #[serde(rename = "@unit")]
    unit: &'static str,
    #[serde(rename = "@displayUnit", skip_serializing_if = "Option::is_none")]
    display_unit: Option<&'static str>,
}

#[derive(Serialize)]
struct EnumerationTypeXml {
    #[serde(rename = "Item")]
    items: Vec<ItemXml>,
}

#[derive(Serialize)]
pub struct ModelVariables {
    #[serde(rename = "ScalarVariable")]
    variables: Vec<ScalarVariable>,
}

#[derive(Serialize)]
pub struct ScalarVariable {
    #[serde(flatten)]
    attributes: Attributes,
    #[serde(rename = "$value")]
    element: TypeXml,
}

/// The child of a ScalarVariable, named by its type.
#[derive(Serialize)]
enum TypeXml {
    Real {
        #[serde(rename = "@declaredType")]
        declared_type: &'static str,
        #[serde(rename = "@unit")]
        unit: &'static str,
        #[serde(rename = "@displayUnit", skip_serializing_if = "Option::is_none")]
        display_unit: Option<&'static str>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<String>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<String>,
        /// The 1-based index of the state this variable is the derivative of.
        #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
        derivative: Option<usize>,
    },
    Integer {
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<i32>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<i32>,
    },
    Boolean {
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<bool>,
    },
    Enumeration {
        #[serde(rename = "@declaredType")]
        declared_type: &'static str,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
    },
}

#[derive(Serialize)]
pub struct ModelStructure {
    #[serde(rename = "Outputs", skip_serializing_if = "Option::is_none")]
    outputs: Option<Unknowns>,
    #[serde(rename = "Derivatives", skip_serializing_if = "Option::is_none")]
    derivatives: Option<Unknowns>,
    #[serde(rename = "InitialUnknowns", skip_serializing_if = "Option::is_none")]
    initial_unknowns: Option<Unknowns>,
}

#[derive(Serialize)]
struct Unknowns {
    #[serde(rename = "Unknown")]
    unknowns: Vec<UnknownXml>,
}

#[derive(Serialize)]
struct UnknownXml {
    #[serde(rename = "@index")]
    index: usize,
    #[serde(rename = "@dependencies", skip_serializing_if = "Option::is_none")]
    dependencies: Option<String>,
}

/// An element of unknowns, absent when there are none (the schema wants at least one).
fn unknowns(list: Vec<Unknown>) -> Option<Unknowns> {
    (!list.is_empty()).then(|| Unknowns {
        unknowns: list
            .into_iter()
            .map(|u| UnknownXml {
                index: u.reference,
                dependencies: u.dependencies,
            })
            .collect(),
    })
}

impl Standard for Fmi2 {
    const VERSION: &'static str = "2.0";
    const NUMBER_OF_EVENT_INDICATORS: Option<u32> = Some(0);
    type ModelExchange = ModelExchangeXml;
    type CoSimulation = CoSimulationXml;
    type TypeDefinitions = TypeDefinitions;
    type ModelVariables = ModelVariables;
    type Variable = ScalarVariable;
    type ModelStructure = ModelStructure;

    fn token(guid: String) -> Token {
        Token::Guid(guid)
    }

    fn interfaces(info: &ModelInfo) -> (Option<ModelExchangeXml>, CoSimulationXml) {
        let cs = info.capabilities;
        let common = || CapabilitiesXml {
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
            can_serialize_fmu_state: cs.can_serialize_fmu_state,
            provides_directional_derivative: cs.provides_directional_derivative,
        };
        let model_exchange = cs.model_exchange.then(|| ModelExchangeXml {
            model_identifier: info.model_identifier,
            needs_execution_tool: false,
            completed_integrator_step_not_needed: true,
            common: common(),
        });
        let co_simulation = CoSimulationXml {
            model_identifier: info.model_identifier,
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: cs
                .can_handle_variable_communication_step_size,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            common: common(),
        };
        (model_exchange, co_simulation)
    }

    fn type_definitions(
        reals: &[&'static RealType],
        enums: &[&'static EnumType],
    ) -> TypeDefinitions {
        let reals = reals.iter().map(|t| SimpleType {
            name: t.name,
            description: "",
            real: Some(RealTypeXml {
                quantity: t.quantity,
                unit: t.unit.name,
                display_unit: t.display_unit,
            }),
            enumeration: None,
        });
        let enums = enums.iter().map(|t| SimpleType {
            name: t.name,
            description: t.description,
            real: None,
            enumeration: Some(EnumerationTypeXml {
                items: enum_items(t),
            }),
        });
        TypeDefinitions {
            types: reals.chain(enums).collect(),
        }
    }

    fn variable(
        attributes: Attributes,
        kind: &Kind,
        reference: &dyn Fn(&str) -> usize,
    ) -> ScalarVariable {
        let element = match *kind {
            Kind::Real {
                declared_type,
                start,
                min,
                max,
                derivative_of,
            } => TypeXml::Real {
                declared_type: declared_type.name,
                unit: declared_type.unit.name,
                display_unit: declared_type.display_unit,
                start: start.map(format_real),
                min: min.map(format_real),
                max: max.map(format_real),
                derivative: derivative_of.map(reference),
            },
            Kind::Integer { start, min, max } => TypeXml::Integer { start, min, max },
            Kind::Boolean { start } => TypeXml::Boolean { start },
            Kind::Enumeration {
                declared_type,
                start,
            } => TypeXml::Enumeration {
                declared_type: declared_type.name,
                start,
            },
        };
        ScalarVariable {
            attributes,
            element,
        }
    }

    fn added_variables(_: &ModelInfo) -> Vec<ScalarVariable> {
        Vec::new()
    }

    fn model_variables(variables: Vec<ScalarVariable>) -> ModelVariables {
        ModelVariables { variables }
    }

    fn reference(vr: usize) -> usize {
        vr + 1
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

    fn wording(description: &str) -> String {
        description.to_owned()
    }
}
