//! `modelDescription.xml` generated from a [`ModelInfo`] with serde + quick-xml.
//!
//! The structs below mirror the FMI 2.0 schema (element order matters there);
//! `@` marks an attribute. Nothing is written by hand: every element comes from
//! the variable table.

use serde::Serialize;

use crate::{
    Causality, EnumType, Initial, Kind, LOG_CATEGORIES, ModelInfo, RealType, Unit, Variability,
    format_real,
};

#[derive(Serialize)]
struct FmiModelDescription {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'static str,
    #[serde(rename = "@guid")]
    guid: String,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "@version")]
    version: &'static str,
    #[serde(rename = "@generationTool")]
    generation_tool: &'static str,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: &'static str,
    #[serde(rename = "@numberOfEventIndicators")]
    number_of_event_indicators: u32,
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

#[derive(Serialize)]
struct ModelExchangeXml {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: &'static str,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@completedIntegratorStepNotNeeded")]
    completed_integrator_step_not_needed: bool,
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
struct CoSimulationXml {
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
pub(crate) struct UnitDefinitions {
    #[serde(rename = "Unit")]
    units: Vec<UnitXml>,
}

#[derive(Serialize)]
pub(crate) struct UnitXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "BaseUnit")]
    base_unit: BaseUnitXml,
    #[serde(rename = "DisplayUnit")]
    display_units: Vec<DisplayUnitXml>,
}

#[derive(Serialize)]
pub(crate) struct BaseUnitXml {
    #[serde(rename = "@kg", skip_serializing_if = "is_zero")]
    kg: i8,
    #[serde(rename = "@m", skip_serializing_if = "is_zero")]
    m: i8,
    #[serde(rename = "@s", skip_serializing_if = "is_zero")]
    s: i8,
    #[serde(rename = "@A", skip_serializing_if = "is_zero")]
    a: i8,
    #[serde(rename = "@rad", skip_serializing_if = "is_zero")]
    rad: i8,
}

fn is_zero(x: &i8) -> bool {
    *x == 0
}

#[derive(Serialize)]
pub(crate) struct DisplayUnitXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@factor")]
    factor: String,
}

#[derive(Serialize)]
struct TypeDefinitions {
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
pub(crate) struct ItemXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@value")]
    value: i32,
    #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
    description: &'static str,
}

#[derive(Serialize)]
pub(crate) struct LogCategories {
    #[serde(rename = "Category")]
    categories: Vec<CategoryXml>,
}

#[derive(Serialize)]
pub(crate) struct CategoryXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@description")]
    description: String,
}

#[derive(Serialize)]
pub(crate) struct DefaultExperimentXml {
    #[serde(rename = "@startTime")]
    start_time: String,
    #[serde(rename = "@stopTime")]
    stop_time: String,
    #[serde(rename = "@tolerance", skip_serializing_if = "Option::is_none")]
    tolerance: Option<String>,
    #[serde(rename = "@stepSize")]
    step_size: String,
}

#[derive(Serialize)]
struct ModelVariables {
    #[serde(rename = "ScalarVariable")]
    variables: Vec<ScalarVariable>,
}

#[derive(Serialize)]
struct ScalarVariable {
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
    #[serde(rename = "Real", skip_serializing_if = "Option::is_none")]
    real: Option<RealXml>,
    #[serde(rename = "Integer", skip_serializing_if = "Option::is_none")]
    integer: Option<IntegerXml>,
    #[serde(rename = "Boolean", skip_serializing_if = "Option::is_none")]
    boolean: Option<BooleanXml>,
    #[serde(rename = "Enumeration", skip_serializing_if = "Option::is_none")]
    enumeration: Option<EnumerationXml>,
}

#[derive(Serialize)]
struct RealXml {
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
    #[serde(rename = "@derivative", skip_serializing_if = "Option::is_none")]
    derivative: Option<usize>,
}

#[derive(Serialize)]
struct IntegerXml {
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<i32>,
    #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
    min: Option<i32>,
    #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
    max: Option<i32>,
}

#[derive(Serialize)]
struct BooleanXml {
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<bool>,
}

#[derive(Serialize)]
struct EnumerationXml {
    #[serde(rename = "@declaredType")]
    declared_type: &'static str,
    #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
    start: Option<i32>,
}

#[derive(Serialize)]
struct ModelStructure {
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

pub(crate) fn variability_name(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

pub(crate) fn initial_name(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Approx => "approx",
        Initial::Calculated => "calculated",
    }
}

/// The Real types used by the model's variables, in order of first use.
pub fn real_types(info: &ModelInfo) -> Vec<&'static RealType> {
    let mut types: Vec<&'static RealType> = Vec::new();
    for v in info.variables {
        if let Kind::Real { declared_type, .. } = v.kind
            && !types.iter().any(|t| t.name == declared_type.name)
        {
            types.push(declared_type);
        }
    }
    types
}

pub(crate) fn units(info: &ModelInfo) -> Vec<&'static Unit> {
    let mut units: Vec<&'static Unit> = Vec::new();
    for t in real_types(info) {
        if !units.iter().any(|u| u.name == t.unit.name) {
            units.push(t.unit);
        }
    }
    units
}

/// UnitDefinitions (the same elements in FMI 2.0 and 3.0).
pub(crate) fn unit_definitions(units: Vec<&'static Unit>) -> UnitDefinitions {
    UnitDefinitions {
        units: units
            .into_iter()
            .map(|u| UnitXml {
                name: u.name,
                base_unit: BaseUnitXml {
                    kg: u.base.kg,
                    m: u.base.m,
                    s: u.base.s,
                    a: u.base.a,
                    rad: u.base.rad,
                },
                display_units: u
                    .display_units
                    .iter()
                    .map(|d| DisplayUnitXml {
                        name: d.name,
                        factor: format_real(d.factor),
                    })
                    .collect(),
            })
            .collect(),
    }
}

/// LogCategories, with each description passed through `describe` (a standard's wording).
pub(crate) fn log_categories(describe: impl Fn(&str) -> String) -> LogCategories {
    LogCategories {
        categories: LOG_CATEGORIES
            .iter()
            .map(|c| CategoryXml {
                name: c.name,
                description: describe(c.description),
            })
            .collect(),
    }
}

pub(crate) fn default_experiment(info: &ModelInfo) -> DefaultExperimentXml {
    let experiment = info.default_experiment;
    DefaultExperimentXml {
        start_time: format_real(experiment.start_time),
        stop_time: format_real(experiment.stop_time),
        tolerance: experiment.tolerance.map(format_real),
        step_size: format_real(experiment.step_size),
    }
}

pub(crate) fn enum_items(t: &EnumType) -> Vec<ItemXml> {
    t.items
        .iter()
        .map(|i| ItemXml {
            name: i.name,
            value: i.value,
            description: i.description,
        })
        .collect()
}

/// The complete modelDescription.xml of a model.
pub fn model_description_xml(info: &ModelInfo) -> String {
    let index_of = |name: &str| {
        info.index_of(name).unwrap_or_else(|| {
            panic!(
                "unknown variable {name} in the table of {}",
                info.model_name
            )
        })
    };

    let mut types: Vec<SimpleType> = real_types(info)
        .into_iter()
        .map(|t| SimpleType {
            name: t.name,
            description: "",
            real: Some(RealTypeXml {
                quantity: t.quantity,
                unit: t.unit.name,
                display_unit: t.display_unit,
            }),
            enumeration: None,
        })
        .collect();
    for v in info.variables {
        if let Kind::Enumeration { declared_type, .. } = v.kind
            && !types.iter().any(|t| t.name == declared_type.name)
        {
            types.push(SimpleType {
                name: declared_type.name,
                description: declared_type.description,
                real: None,
                enumeration: Some(EnumerationTypeXml {
                    items: enum_items(declared_type),
                }),
            });
        }
    }

    let variables = info
        .variables
        .iter()
        .enumerate()
        .map(|(vr, v)| {
            let mut sv = ScalarVariable {
                name: v.name,
                value_reference: vr,
                description: v.description,
                causality: v.causality.name(),
                variability: variability_name(v.variability),
                initial: v.initial.map(initial_name),
                real: None,
                integer: None,
                boolean: None,
                enumeration: None,
            };
            match v.kind {
                Kind::Real {
                    declared_type,
                    start,
                    min,
                    max,
                    derivative_of,
                } => {
                    sv.real = Some(RealXml {
                        declared_type: declared_type.name,
                        unit: declared_type.unit.name,
                        display_unit: declared_type.display_unit,
                        start: start.map(format_real),
                        min: min.map(format_real),
                        max: max.map(format_real),
                        derivative: derivative_of.map(|state| index_of(state) + 1),
                    })
                }
                Kind::Integer { start, min, max } => {
                    sv.integer = Some(IntegerXml { start, min, max })
                }
                Kind::Boolean { start } => sv.boolean = Some(BooleanXml { start }),
                Kind::Enumeration {
                    declared_type,
                    start,
                } => {
                    sv.enumeration = Some(EnumerationXml {
                        declared_type: declared_type.name,
                        start,
                    })
                }
            }
            sv
        })
        .collect();

    // Outputs list their direct dependencies on inputs and states (1-based
    // indices); an empty list states "depends on no known".
    let outputs: Vec<UnknownXml> = info
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, v)| {
            let mut deps: Vec<usize> = v.depends_on.iter().map(|d| index_of(d) + 1).collect();
            deps.sort_unstable();
            UnknownXml {
                index: i + 1,
                dependencies: Some(
                    deps.iter()
                        .map(|d| d.to_string())
                        .collect::<Vec<_>>()
                        .join(" "),
                ),
            }
        })
        .collect();
    // Derivatives without a dependencies attribute: they may depend on every
    // state and input, which is the case for the pendulum.
    let derivatives: Vec<UnknownXml> = info
        .states()
        .map(|(_, derivative)| UnknownXml {
            index: derivative + 1,
            dependencies: None,
        })
        .collect();
    // Initial unknowns without a dependencies attribute: they may depend on
    // every known (FMI 2.0), which is the truthful conservative statement.
    let initial_unknowns: Vec<UnknownXml> = info
        .initial_unknowns()
        .into_iter()
        .map(|i| UnknownXml {
            index: i + 1,
            dependencies: None,
        })
        .collect();

    let cs = info.capabilities;
    let description = FmiModelDescription {
        fmi_version: "2.0",
        model_name: info.model_name,
        guid: info.guid(),
        description: info.description,
        version: info.version,
        generation_tool: "model-description (rotary inverted pendulum FMUs)",
        variable_naming_convention: "flat",
        number_of_event_indicators: 0,
        model_exchange: cs.model_exchange.then_some(ModelExchangeXml {
            model_identifier: info.model_identifier,
            needs_execution_tool: false,
            completed_integrator_step_not_needed: true,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
            can_serialize_fmu_state: cs.can_serialize_fmu_state,
            provides_directional_derivative: cs.provides_directional_derivative,
        }),
        co_simulation: CoSimulationXml {
            model_identifier: info.model_identifier,
            needs_execution_tool: false,
            can_handle_variable_communication_step_size: cs
                .can_handle_variable_communication_step_size,
            can_interpolate_inputs: false,
            max_output_derivative_order: 0,
            can_run_asynchronuously: false,
            can_be_instantiated_only_once_per_process: false,
            can_not_use_memory_management_functions: true,
            can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
            can_serialize_fmu_state: cs.can_serialize_fmu_state,
            provides_directional_derivative: cs.provides_directional_derivative,
        },
        unit_definitions: unit_definitions(units(info)),
        type_definitions: TypeDefinitions { types },
        log_categories: log_categories(|d| d.to_owned()),
        default_experiment: default_experiment(info),
        model_variables: ModelVariables { variables },
        model_structure: ModelStructure {
            outputs: (!outputs.is_empty()).then_some(Unknowns { unknowns: outputs }),
            derivatives: (!derivatives.is_empty()).then_some(Unknowns {
                unknowns: derivatives,
            }),
            initial_unknowns: (!initial_unknowns.is_empty()).then_some(Unknowns {
                unknowns: initial_unknowns,
            }),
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
