//! `modelDescription.xml` generated from a [`ModelInfo`] with serde + quick-xml,
//! by one writer for both standards.
//!
//! [`write`] gathers from the variable table what every FMI version declares:
//! the head, the units, the types in order of first use, the log categories,
//! the default experiment, each variable's attributes, and the model
//! structure's unknowns with their dependencies. A [`Standard`] ([`fmi2`],
//! [`fmi3`]) supplies the elements it writes its own way: its interfaces, its
//! type and variable elements, how the model structure refers to a variable
//! (FMI 2.0 by 1-based index, FMI 3.0 by value reference), and the variables
//! it adds (FMI 3.0's `time`). In the structs, `@` marks an attribute; field
//! order is element order, which the schemas fix. Nothing is written by hand:
//! every element comes from the table.

pub mod fmi2;
pub mod fmi3;

use serde::Serialize;

use crate::pack::FmiVersion;
use crate::{Causality, format_real};
use crate::{EnumType, Initial, Kind, LOG_CATEGORIES, ModelInfo, RealType, Unit, Variability};

/// The modelDescription.xml of `info` for one standard.
pub fn model_description_xml(info: &ModelInfo, version: FmiVersion) -> String {
    match version {
        FmiVersion::V2 => write::<fmi2::Fmi2>(info),
        FmiVersion::V3 => write::<fmi3::Fmi3>(info),
    }
}

/// What one FMI standard writes its own way.
pub trait Standard {
    /// The `fmiVersion` attribute.
    const VERSION: &'static str;
    /// FMI 2.0 counts the event indicators in the head (there are none); FMI 3.0
    /// has no such attribute.
    const NUMBER_OF_EVENT_INDICATORS: Option<u32>;
    type ModelExchange: Serialize;
    type CoSimulation: Serialize;
    type TypeDefinitions: Serialize;
    type ModelVariables: Serialize;
    type Variable: Serialize;
    type ModelStructure: Serialize;

    /// The head attributes after `modelName`: the instantiation token's.
    fn token(guid: String) -> Token;
    /// The interface elements the model's capabilities declare.
    fn interfaces(info: &ModelInfo) -> (Option<Self::ModelExchange>, Self::CoSimulation);
    /// The Real types of the table, and those the standard adds (time's).
    fn real_types(info: &ModelInfo) -> Vec<&'static RealType> {
        real_types(info)
    }
    fn type_definitions(
        reals: &[&'static RealType],
        enums: &[&'static EnumType],
    ) -> Self::TypeDefinitions;
    /// A variable's element; `reference` turns a variable's name into what the
    /// standard's attributes refer to it by.
    fn variable(
        attributes: Attributes,
        kind: &Kind,
        reference: &dyn Fn(&str) -> usize,
    ) -> Self::Variable;
    /// The variables the standard adds after the table's.
    fn added_variables(info: &ModelInfo) -> Vec<Self::Variable>;
    fn model_variables(variables: Vec<Self::Variable>) -> Self::ModelVariables;
    /// How the standard refers to the variable of value reference `vr`.
    fn reference(vr: usize) -> usize;
    fn model_structure(
        outputs: Vec<Unknown>,
        derivatives: Vec<Unknown>,
        initial_unknowns: Vec<Unknown>,
    ) -> Self::ModelStructure;
    /// A log category's description in the standard's terms.
    fn wording(description: &str) -> String;
}

/// The document: the elements in the order both schemas give them.
#[derive(Serialize)]
#[serde(bound = "")]
struct Document<S: Standard> {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: &'static str,
    #[serde(flatten)]
    token: Token,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "@version")]
    version: &'static str,
    #[serde(rename = "@generationTool")]
    generation_tool: &'static str,
    #[serde(rename = "@variableNamingConvention")]
    variable_naming_convention: &'static str,
    #[serde(
        rename = "@numberOfEventIndicators",
        skip_serializing_if = "Option::is_none"
    )]
    number_of_event_indicators: Option<u32>,
    #[serde(rename = "ModelExchange", skip_serializing_if = "Option::is_none")]
    model_exchange: Option<S::ModelExchange>,
    #[serde(rename = "CoSimulation")]
    co_simulation: S::CoSimulation,
    #[serde(rename = "UnitDefinitions")]
    unit_definitions: UnitDefinitions,
    #[serde(rename = "TypeDefinitions")]
    type_definitions: S::TypeDefinitions,
    #[serde(rename = "LogCategories")]
    log_categories: LogCategories,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperimentXml,
    #[serde(rename = "ModelVariables")]
    model_variables: S::ModelVariables,
    #[serde(rename = "ModelStructure")]
    model_structure: S::ModelStructure,
}

/// The attribute that carries the instantiation token: FMI 2.0's `guid`, FMI
/// 3.0's `instantiationToken`.
#[derive(Serialize)]
pub enum Token {
    #[serde(rename = "@guid")]
    Guid(String),
    #[serde(rename = "@instantiationToken")]
    InstantiationToken(String),
}

#[derive(Serialize)]
struct UnitDefinitions {
    #[serde(rename = "Unit")]
    units: Vec<UnitXml>,
}

#[derive(Serialize)]
struct UnitXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "BaseUnit")]
    base_unit: BaseUnitXml,
    #[serde(rename = "DisplayUnit")]
    display_units: Vec<DisplayUnitXml>,
}

#[derive(Serialize)]
struct BaseUnitXml {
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
struct DisplayUnitXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@factor")]
    factor: String,
}

/// An item of an enumeration type (the same element in both standards).
#[derive(Serialize)]
pub struct ItemXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@value")]
    value: i32,
    #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
    description: &'static str,
}

#[derive(Serialize)]
struct LogCategories {
    #[serde(rename = "Category")]
    categories: Vec<CategoryXml>,
}

#[derive(Serialize)]
struct CategoryXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@description")]
    description: String,
}

#[derive(Serialize)]
struct DefaultExperimentXml {
    #[serde(rename = "@startTime")]
    start_time: String,
    #[serde(rename = "@stopTime")]
    stop_time: String,
    #[serde(rename = "@tolerance", skip_serializing_if = "Option::is_none")]
    tolerance: Option<String>,
    #[serde(rename = "@stepSize")]
    step_size: String,
}

/// The attributes of every variable, whatever its element.
#[derive(Serialize)]
pub struct Attributes {
    #[serde(rename = "@name")]
    pub name: &'static str,
    #[serde(rename = "@valueReference")]
    pub value_reference: usize,
    #[serde(rename = "@description", skip_serializing_if = "str::is_empty")]
    pub description: &'static str,
    #[serde(rename = "@causality")]
    pub causality: &'static str,
    #[serde(rename = "@variability")]
    pub variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    pub initial: Option<&'static str>,
}

/// An unknown of the model structure: how the standard refers to it, and to
/// the knowns it depends on (`None`: it may depend on every known; empty: on none).
pub struct Unknown {
    pub reference: usize,
    pub dependencies: Option<String>,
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

fn initial_name(i: Initial) -> &'static str {
    match i {
        Initial::Exact => "exact",
        Initial::Approx => "approx",
        Initial::Calculated => "calculated",
    }
}

/// The Real types used by the model's variables, in order of first use.
pub fn real_types(info: &ModelInfo) -> Vec<&'static RealType> {
    first_uses(info, |kind| match *kind {
        Kind::Real { declared_type, .. } => Some((declared_type, declared_type.name)),
        _ => None,
    })
}

/// The enumeration types used by the model's variables, in order of first use.
fn enumeration_types(info: &ModelInfo) -> Vec<&'static EnumType> {
    first_uses(info, |kind| match *kind {
        Kind::Enumeration { declared_type, .. } => Some((declared_type, declared_type.name)),
        _ => None,
    })
}

/// The types `declared` finds in the variables' kinds, with their names, each
/// once, in order of first use.
fn first_uses<T>(
    info: &ModelInfo,
    declared: impl Fn(&Kind) -> Option<(&'static T, &'static str)>,
) -> Vec<&'static T> {
    let mut names: Vec<&str> = Vec::new();
    let mut types = Vec::new();
    for (declared_type, name) in info.variables.iter().filter_map(|v| declared(&v.kind)) {
        if !names.contains(&name) {
            names.push(name);
            types.push(declared_type);
        }
    }
    types
}

/// The units of the Real types, in order of first use.
fn units(reals: &[&'static RealType]) -> Vec<&'static Unit> {
    let mut units: Vec<&'static Unit> = Vec::new();
    for t in reals {
        if !units.iter().any(|u| u.name == t.unit.name) {
            units.push(t.unit);
        }
    }
    units
}

fn unit_definitions(units: Vec<&'static Unit>) -> UnitDefinitions {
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

/// The items of an enumeration type.
pub fn enum_items(t: &EnumType) -> Vec<ItemXml> {
    t.items
        .iter()
        .map(|i| ItemXml {
            name: i.name,
            value: i.value,
            description: i.description,
        })
        .collect()
}

/// The complete modelDescription.xml of a model in standard `S`.
pub fn write<S: Standard>(info: &ModelInfo) -> String {
    let vr_of = |name: &str| {
        info.index_of(name).unwrap_or_else(|| {
            panic!(
                "unknown variable {name} in the table of {}",
                info.model_name
            )
        })
    };
    let reference = |name: &str| S::reference(vr_of(name));

    let reals = S::real_types(info);
    let mut variables: Vec<S::Variable> = info
        .variables
        .iter()
        .enumerate()
        .map(|(vr, v)| {
            let attributes = Attributes {
                name: v.name,
                value_reference: vr,
                description: v.description,
                causality: v.causality.name(),
                variability: variability_name(v.variability),
                initial: v.initial.map(initial_name),
            };
            S::variable(attributes, &v.kind, &reference)
        })
        .collect();
    variables.extend(S::added_variables(info));

    // Outputs list their direct dependencies on inputs and states; an empty
    // list states "depends on no known".
    let outputs = info
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(vr, v)| {
            let mut deps: Vec<usize> = v.depends_on.iter().map(|d| reference(d)).collect();
            deps.sort_unstable();
            let deps: Vec<String> = deps.iter().map(|d| d.to_string()).collect();
            Unknown {
                reference: S::reference(vr),
                dependencies: Some(deps.join(" ")),
            }
        })
        .collect();
    // Derivatives and initial unknowns without dependencies: they may depend on
    // every state and input, the truthful conservative statement.
    let unknowns = |vrs: Vec<usize>| -> Vec<Unknown> {
        vrs.into_iter()
            .map(|vr| Unknown {
                reference: S::reference(vr),
                dependencies: None,
            })
            .collect()
    };
    let derivatives = unknowns(info.states().map(|(_, derivative)| derivative).collect());
    let initial_unknowns = unknowns(info.initial_unknowns());

    let (model_exchange, co_simulation) = S::interfaces(info);
    let experiment = info.default_experiment;
    let document = Document::<S> {
        fmi_version: S::VERSION,
        model_name: info.model_name,
        token: S::token(info.guid()),
        description: info.description,
        version: info.version,
        generation_tool: "model-description (rotary inverted pendulum FMUs)",
        variable_naming_convention: "flat",
        number_of_event_indicators: S::NUMBER_OF_EVENT_INDICATORS,
        model_exchange,
        co_simulation,
        unit_definitions: unit_definitions(units(&reals)),
        type_definitions: S::type_definitions(&reals, &enumeration_types(info)),
        log_categories: LogCategories {
            categories: LOG_CATEGORIES
                .iter()
                .map(|c| CategoryXml {
                    name: c.name,
                    description: S::wording(c.description),
                })
                .collect(),
        },
        default_experiment: DefaultExperimentXml {
            start_time: format_real(experiment.start_time),
            stop_time: format_real(experiment.stop_time),
            tolerance: experiment.tolerance.map(format_real),
            step_size: format_real(experiment.step_size),
        },
        model_variables: S::model_variables(variables),
        model_structure: S::model_structure(outputs, derivatives, initial_unknowns),
    };

    let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let mut serializer =
        quick_xml::se::Serializer::with_root(&mut xml, Some("fmiModelDescription"))
            .expect("valid root element name");
    serializer.indent(' ', 2);
    document
        .serialize(serializer)
        .expect("the model description serializes");
    xml.push('\n');
    xml
}
