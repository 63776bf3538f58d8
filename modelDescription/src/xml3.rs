//! The FMI 3.0 `modelDescription.xml` of a [`ModelInfo`], from the same table as
//! the FMI 2.0 one ([`crate::xml`]).
//!
//! What differs from FMI 2.0: `instantiationToken` instead of `guid`; one
//! element per type (`Float64`, `Int32`, `Boolean`, `Enumeration`) instead of
//! `ScalarVariable`, with no `Dimension` (every variable is a scalar);
//! `Float64Type`/`EnumerationType` type definitions; ModelStructure elements
//! (`Output`, `ContinuousStateDerivative`, `InitialUnknown`) that refer to value
//! references instead of 1-based indices; capability flags with FMI 3.0 names;
//! a Float64's unit given by its declared type only (not repeated on it);
//! and the independent variable `time`, which FMI 3.0 requires exactly once and
//! the tables do not declare: it gets the value reference after the last
//! variable ([`ModelInfo::time_value_reference`]).

use serde::Serialize;

use crate::xml::{
    DefaultExperimentXml, ItemXml, LogCategories, UnitDefinitions, default_experiment, enum_items,
    initial_name, log_categories, real_types, unit_definitions, units as units_used,
    variability_name,
};
use crate::{Causality, Kind, ModelInfo, format_real, units};

#[derive(Serialize)]
struct FmiModelDescription {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'static str,
    #[serde(rename = "@instantiationToken")]
    instantiation_token: String,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "@version")]
    version: &'static str,
    #[serde(rename = "@generationTool")]
    generation_tool: &'static str,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: &'static str,
    #[serde(rename = "ModelExchange", skip_serializing_if = "Option::is_none")]
    model_exchange: Option<ModelExchangeXml>,
    #[serde(rename = "CoSimulation")]
    co_simulation: CoSimulationXml,
    #[serde(rename = "UnitDefinitions")]
    unit_definitions: UnitDefinitions,
    #[serde(rename = "TypeDefinitions")]
    type_definitions: TypeDefinitions,
    #[serde(rename = "LogCategories")]
    log_categories: LogCategories,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperimentXml,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    model_structure: ModelStructure,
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
struct ModelExchangeXml {
    #[serde(flatten)]
    interface: InterfaceXml,
    #[serde(rename = "@needsCompletedIntegratorStep")]
    needs_completed_integrator_step: bool,
}

#[derive(Serialize)]
struct CoSimulationXml {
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
struct TypeDefinitions {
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
struct ModelVariables {
    #[serde(rename = "$value")]
    variables: Vec<VariableXml>,
}

/// The attributes of every variable element.
#[derive(Serialize)]
struct Common {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@valueReference")]
    value_reference: usize,
    #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
    description: &'static str,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
}

#[derive(Serialize)]
enum VariableXml {
    Float64 {
        #[serde(flatten)]
        common: Common,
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
        common: Common,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<i32>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<i32>,
    },
    Boolean {
        #[serde(flatten)]
        common: Common,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<bool>,
    },
    Enumeration {
        #[serde(flatten)]
        common: Common,
        #[serde(rename = "@declaredType")]
        declared_type: &'static str,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<i32>,
    },
}

#[derive(Serialize)]
struct ModelStructure {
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

impl ModelInfo {
    /// FMI 3.0: the value reference of the independent variable `time`, the one
    /// after the table's last variable (the tables declare no time variable).
    pub fn time_value_reference(&self) -> usize {
        self.variables.len()
    }
}

/// FMI 2.0 wording in the shared log category descriptions, in FMI 3.0 terms.
fn fmi3_wording(description: &str) -> String {
    description.replace("fmi2", "fmi3")
}

/// The complete FMI 3.0 modelDescription.xml of a model.
pub fn model_description_xml(info: &ModelInfo) -> String {
    let vr_of = |name: &str| {
        info.index_of(name).unwrap_or_else(|| {
            panic!(
                "unknown variable {name} in the table of {}",
                info.model_name
            )
        })
    };

    // The types of the table's Reals and of time.
    let mut real = real_types(info);
    if !real.iter().any(|t| t.name == units::TIME.name) {
        real.push(&units::TIME);
    }
    let mut types: Vec<TypeDefinition> = real
        .iter()
        .map(|t| TypeDefinition::Float64Type {
            name: t.name,
            quantity: t.quantity,
            unit: t.unit.name,
            display_unit: t.display_unit,
        })
        .collect();
    let mut enums: Vec<&str> = Vec::new();
    for v in info.variables {
        if let Kind::Enumeration { declared_type, .. } = v.kind
            && !enums.contains(&declared_type.name)
        {
            enums.push(declared_type.name);
            types.push(TypeDefinition::EnumerationType {
                name: declared_type.name,
                description: declared_type.description,
                items: enum_items(declared_type),
            });
        }
    }

    let mut variables: Vec<VariableXml> = info
        .variables
        .iter()
        .enumerate()
        .map(|(vr, v)| {
            let common = Common {
                name: v.name,
                value_reference: vr,
                description: v.description,
                causality: v.causality.name(),
                variability: variability_name(v.variability),
                initial: v.initial.map(initial_name),
            };
            match v.kind {
                Kind::Real {
                    declared_type,
                    start,
                    min,
                    max,
                    derivative_of,
                } => VariableXml::Float64 {
                    common,
                    declared_type: declared_type.name,
                    start: start.map(format_real),
                    min: min.map(format_real),
                    max: max.map(format_real),
                    derivative: derivative_of.map(vr_of),
                },
                Kind::Integer { start, min, max } => VariableXml::Int32 {
                    common,
                    start,
                    min,
                    max,
                },
                Kind::Boolean { start } => VariableXml::Boolean { common, start },
                Kind::Enumeration {
                    declared_type,
                    start,
                } => VariableXml::Enumeration {
                    common,
                    declared_type: declared_type.name,
                    start,
                },
            }
        })
        .collect();
    variables.push(VariableXml::Float64 {
        common: Common {
            name: "time",
            value_reference: info.time_value_reference(),
            description: "simulation time",
            causality: Causality::Independent.name(),
            variability: "continuous",
            initial: None,
        },
        declared_type: units::TIME.name,
        start: None,
        min: None,
        max: None,
        derivative: None,
    });

    // Outputs list their direct dependencies on inputs and states; an empty
    // list states "depends on no known".
    let outputs = info
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(vr, v)| {
            let mut deps: Vec<usize> = v.depends_on.iter().map(|d| vr_of(d)).collect();
            deps.sort_unstable();
            UnknownXml {
                value_reference: vr,
                dependencies: Some(
                    deps.iter()
                        .map(|d| d.to_string())
                        .collect::<Vec<_>>()
                        .join(" "),
                ),
            }
        })
        .collect();
    // Derivatives and initial unknowns without dependencies: they may depend on
    // every known, the truthful conservative statement (as in the FMI 2.0 XML).
    let derivatives = info
        .states()
        .map(|(_, derivative)| UnknownXml {
            value_reference: derivative,
            dependencies: None,
        })
        .collect();
    let initial_unknowns = info
        .initial_unknowns()
        .into_iter()
        .map(|vr| UnknownXml {
            value_reference: vr,
            dependencies: None,
        })
        .collect();

    // The unit of time, which the table may not use otherwise.
    let mut all_units = units_used(info);
    if !all_units.iter().any(|u| u.name == units::TIME.unit.name) {
        all_units.push(units::TIME.unit);
    }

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
    let description = FmiModelDescription {
        fmi_version: "3.0",
        model_name: info.model_name,
        instantiation_token: info.guid(),
        description: info.description,
        version: info.version,
        generation_tool: "model-description (rotary inverted pendulum FMUs)",
        variable_naming_convention: "flat",
        model_exchange: cs.model_exchange.then(|| ModelExchangeXml {
            interface: interface(),
            needs_completed_integrator_step: false,
        }),
        co_simulation: CoSimulationXml {
            interface: interface(),
            can_handle_variable_communication_step_size: cs
                .can_handle_variable_communication_step_size,
            max_output_derivative_order: 0,
            provides_intermediate_update: false,
            might_return_early_from_do_step: false,
            has_event_mode: false,
        },
        unit_definitions: unit_definitions(all_units),
        type_definitions: TypeDefinitions { types },
        log_categories: log_categories(fmi3_wording),
        default_experiment: default_experiment(info),
        model_variables: ModelVariables { variables },
        model_structure: ModelStructure {
            outputs,
            derivatives,
            initial_unknowns,
        },
    };

    let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let mut serializer =
        quick_xml::se::Serializer::with_root(&mut xml, Some("fmiModelDescription"))
            .expect("valid root element name");
    serializer.indent(' ', 2);
    description
        .serialize(serializer)
        .expect("the model description serializes");
    xml.push('\n');
    xml
}
