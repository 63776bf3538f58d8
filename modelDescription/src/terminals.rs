//! FMI 3.0 terminals and icon (`terminalsAndIcons/terminalsAndIcons.xml`):
//! named groups of a model's variables that a tool shows as one connector,
//! and the icon's place in the model's coordinate system.
//!
//! Members are named so that terminals meant to be joined match by name
//! (matching rule `plug`): the plant's `state` output terminal and the
//! controller's `state` input terminal have the members theta1..omega2.

use serde::Serialize;

use crate::{Causality, ModelInfo, TableError};

/// A terminal: `members` are (variable, member name) pairs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Terminal {
    pub name: &'static str,
    pub description: &'static str,
    pub members: &'static [(&'static str, &'static str)],
}

/// The table's terminals against its variables: plain unique names, known
/// variables of a causality a signal terminal may hold, one direction per
/// terminal, unique member names.
pub(crate) fn check(info: &ModelInfo) -> Result<(), TableError> {
    let err = |t: &Terminal, why: String| Err(TableError(format!("terminal {}: {why}", t.name)));
    let plain = |s: &str| {
        !s.is_empty()
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && !s.starts_with(|c: char| c.is_ascii_digit())
    };
    for (i, t) in info.terminals.iter().enumerate() {
        if !plain(t.name) {
            return err(t, "names must be plain identifiers".into());
        }
        if info.terminals[..i].iter().any(|u| u.name == t.name) {
            return err(t, "declared twice".into());
        }
        if t.members.is_empty() {
            return err(t, "has no members".into());
        }
        let mut direction = None;
        for (k, &(variable, member)) in t.members.iter().enumerate() {
            let Some(v) = info.index_of(variable).map(|i| &info.variables[i]) else {
                return err(t, format!("member {member}: no variable {variable}"));
            };
            // FMI 3.0: a signal member is an input, an output or a parameter.
            let input = match v.causality {
                Causality::Input | Causality::Parameter => true,
                Causality::Output | Causality::CalculatedParameter => false,
                _ => {
                    return err(
                        t,
                        format!(
                            "member {member}: {variable} is neither an input, an output nor a parameter"
                        ),
                    );
                }
            };
            if *direction.get_or_insert(input) != input {
                return err(t, "mixes inputs and outputs".into());
            }
            if !plain(member) || t.members[..k].iter().any(|&(_, m)| m == member) {
                return err(
                    t,
                    format!("member name {member} is not a plain unique name"),
                );
            }
        }
    }
    Ok(())
}

#[derive(Serialize)]
struct TerminalsAndIcons {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(
        rename = "GraphicalRepresentation",
        skip_serializing_if = "Option::is_none"
    )]
    graphical_representation: Option<GraphicalRepresentation>,
    #[serde(rename = "Terminals", skip_serializing_if = "Option::is_none")]
    terminals: Option<Terminals>,
}

#[derive(Serialize)]
struct GraphicalRepresentation {
    #[serde(rename = "CoordinateSystem")]
    coordinate_system: CoordinateSystem,
    #[serde(rename = "Icon")]
    icon: Extent,
}

#[derive(Serialize)]
struct CoordinateSystem {
    #[serde(flatten)]
    extent: Extent,
    #[serde(rename = "@suggestedScalingFactorTo_mm")]
    scaling_to_mm: f64,
}

#[derive(Clone, Copy, Serialize)]
struct Extent {
    #[serde(rename = "@x1")]
    x1: f64,
    #[serde(rename = "@y1")]
    y1: f64,
    #[serde(rename = "@x2")]
    x2: f64,
    #[serde(rename = "@y2")]
    y2: f64,
}

impl Extent {
    /// From (-100, -100) to (100, 100).
    const SQUARE: Extent = Extent {
        x1: -100.0,
        y1: -100.0,
        x2: 100.0,
        y2: 100.0,
    };
}

#[derive(Serialize)]
struct Terminals {
    #[serde(rename = "Terminal")]
    terminals: Vec<TerminalXml>,
}

#[derive(Serialize)]
struct TerminalXml {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@matchingRule")]
    matching_rule: &'static str,
    #[serde(rename = "@description")]
    description: &'static str,
    #[serde(rename = "TerminalMemberVariable")]
    members: Vec<MemberXml>,
}

#[derive(Serialize)]
struct MemberXml {
    #[serde(rename = "@variableName")]
    variable_name: &'static str,
    #[serde(rename = "@memberName")]
    member_name: &'static str,
    #[serde(rename = "@variableKind")]
    variable_kind: &'static str,
}

/// `terminalsAndIcons.xml` of `info`: the table's terminals and, `with_icon`,
/// the icon over the default coordinate system (-100..100, drawn 20 mm wide).
pub fn terminals_and_icons_xml(info: &ModelInfo, with_icon: bool) -> String {
    let terminals = info
        .terminals
        .iter()
        .map(|t| TerminalXml {
            name: t.name,
            matching_rule: "plug",
            description: t.description,
            members: t
                .members
                .iter()
                .map(|&(variable, member)| MemberXml {
                    variable_name: variable,
                    member_name: member,
                    variable_kind: "signal",
                })
                .collect(),
        })
        .collect::<Vec<_>>();
    let document = TerminalsAndIcons {
        fmi_version: "3.0",
        graphical_representation: with_icon.then_some(GraphicalRepresentation {
            // The icon fills the coordinate system, 20 mm on a side.
            coordinate_system: CoordinateSystem {
                extent: Extent::SQUARE,
                scaling_to_mm: 0.1,
            },
            icon: Extent::SQUARE,
        }),
        terminals: (!terminals.is_empty()).then_some(Terminals { terminals }),
    };
    let mut xml = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let mut serializer =
        quick_xml::se::Serializer::with_root(&mut xml, Some("fmiTerminalsAndIcons"))
            .expect("valid root element name");
    serializer.indent(' ', 2);
    document
        .serialize(serializer)
        .expect("the terminals serialize");
    xml.push('\n');
    xml
}
