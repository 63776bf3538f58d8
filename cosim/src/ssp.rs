//! SSP 1.0 packages: the SSD's components, connectors, connections and
//! parameter bindings, and SSV parameter sets (Real, Integer, Boolean,
//! Enumeration and String values), read with serde + quick-xml from the zip.
//!
//! Only a flat system is supported (components of type
//! `application/x-fmu-sharedlibrary`, no nested systems); anything else is an
//! error naming the element, never silently skipped.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::Error;
use crate::model_description::VarType;

/// A parameter value as given by a parameter set or the user, before it is
/// checked against the FMU variable's type.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    /// An enumeration item name, or a String value.
    Text(String),
}

impl Value {
    /// A number's value as a float (None for a Boolean or a text).
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Real(x) => Some(x),
            Value::Integer(i) => Some(i as f64),
            _ => None,
        }
    }

    /// A value typed as written on a command line (`50`, `1e-3`, `true`, `dlqr`):
    /// the FMU variable's type decides its meaning when it is set. A number
    /// beyond a double's range is refused rather than set as inf or 0.
    pub fn parse(text: &str) -> Result<Value, String> {
        Ok(if let Ok(i) = text.parse::<i64>() {
            Value::Integer(i)
        } else if let Ok(x) = text.parse::<f64>() {
            if let Some(why) = out_of_range(text, x) {
                return Err(why);
            }
            Value::Real(x)
        } else if text == "true" || text == "false" {
            Value::Boolean(text == "true")
        } else {
            Value::Text(text.to_owned())
        })
    }
}

/// Why the number `text`, read as `x`, is not the number written: it overflows
/// to inf (inf itself is written `inf`) or underflows to 0.
fn out_of_range(text: &str, x: f64) -> Option<String> {
    let written_inf = text
        .trim_start_matches(['+', '-'])
        .get(..3)
        .is_some_and(|s| s.eq_ignore_ascii_case("inf"));
    let mantissa = text.split(['e', 'E']).next().unwrap_or(text);
    let nonzero = mantissa.chars().any(|c| ('1'..='9').contains(&c));
    if x.is_infinite() && !written_inf {
        Some(format!(
            "{text} is beyond the range of a double (at most {:e} in magnitude; inf is written inf)",
            f64::MAX
        ))
    } else if x == 0.0 && nonzero {
        Some(format!(
            "{text} is below the smallest double ({:e}) and would be 0",
            f64::from_bits(1)
        ))
    } else {
        None
    }
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Real(x) => write!(f, "{x:?}"),
            Value::Integer(i) => write!(f, "{i}"),
            Value::Boolean(b) => write!(f, "{b}"),
            Value::Text(s) => write!(f, "{s:?}"),
        }
    }
}

/// One connector of a component as the SSD declares it.
#[derive(Clone, Debug)]
pub struct Connector {
    pub name: String,
    pub kind: String,
    /// The connector's type element (ssc:Real, ...), when the SSD gives one.
    pub var_type: Option<VarType>,
}

#[derive(Clone, Debug)]
pub struct Component {
    pub name: String,
    /// The FMU's path inside the package (`resources/X.fmu`).
    pub source: String,
    pub connectors: Vec<Connector>,
}

/// `start.connector -> end.connector`.
#[derive(Clone, Debug, PartialEq)]
pub struct Connection {
    pub start_element: String,
    pub start_connector: String,
    pub end_element: String,
    pub end_connector: String,
}

/// A parameter assignment: `component.variable = value`, in file order.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    pub component: String,
    pub variable: String,
    pub value: Value,
}

/// The DefaultExperiment of the SSD.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Experiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
}

/// An SSP package opened and read; its FMUs are extracted on demand.
#[derive(Debug)]
pub struct Package {
    pub path: PathBuf,
    pub name: String,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    /// Every bound parameter set, system-level bindings first, then each
    /// component's, each in file order.
    pub parameters: Vec<Parameter>,
    pub experiment: Experiment,
}

impl Package {
    pub fn open(path: &Path) -> Result<Package, Error> {
        let file = std::fs::File::open(path).map_err(|e| Error::Ssp {
            file: path.display().to_string(),
            reason: e.to_string(),
        })?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| Error::Ssp {
            file: path.display().to_string(),
            reason: format!("not a zip archive: {e}"),
        })?;
        let ssd_text = read_entry(&mut zip, path, "SystemStructure.ssd")?;
        let invalid = |reason: String| Error::Ssp {
            file: format!("{}!SystemStructure.ssd", path.display()),
            reason,
        };
        let ssd: raw::Ssd =
            quick_xml::de::from_str(&ssd_text).map_err(|e| invalid(e.to_string()))?;
        if ssd.version != "1.0" {
            return Err(invalid(format!(
                "version {:?}: only SSP 1.0 is supported",
                ssd.version
            )));
        }
        let system = ssd.system;
        let mut components = Vec::new();
        let mut parameters = Vec::new();
        for binding in &system.parameter_bindings.bindings {
            parameters.extend(read_binding(&mut zip, path, binding, None)?);
        }
        if !system.elements.systems.is_empty() {
            return Err(invalid("nested systems are not supported".into()));
        }
        for element in system.elements.components {
            if element.source.is_none() {
                return Err(invalid(format!(
                    "component {:?} has no source",
                    element.name
                )));
            }
            let kind = element
                .kind
                .as_deref()
                .unwrap_or("application/x-fmu-sharedlibrary");
            if kind != "application/x-fmu-sharedlibrary" {
                return Err(invalid(format!(
                    "component {:?} has type {kind:?}: only FMUs (application/x-fmu-sharedlibrary) are supported",
                    element.name
                )));
            }
            for binding in &element.parameter_bindings.bindings {
                parameters.extend(read_binding(&mut zip, path, binding, Some(&element.name))?);
            }
            let mut connectors = Vec::new();
            for c in element.connectors.connectors {
                connectors.push(Connector {
                    var_type: c.var_type(),
                    name: c.name,
                    kind: c.kind,
                });
            }
            components.push(Component {
                name: element.name,
                source: element.source.unwrap_or_default(),
                connectors,
            });
        }
        let connections = system
            .connections
            .connections
            .into_iter()
            .map(|c| Connection {
                start_element: c.start_element,
                start_connector: c.start_connector,
                end_element: c.end_element,
                end_connector: c.end_connector,
            })
            .collect();
        let experiment = match ssd.default_experiment {
            Some(e) => Experiment {
                start_time: experiment_time("startTime", e.start_time.as_deref())
                    .map_err(invalid)?,
                stop_time: experiment_time("stopTime", e.stop_time.as_deref()).map_err(invalid)?,
            },
            None => Experiment::default(),
        };
        Ok(Package {
            path: path.to_owned(),
            name: ssd.name,
            components,
            connections,
            parameters,
            experiment,
        })
    }

    /// The bytes of one FMU of the package.
    pub fn fmu_bytes(&self, component: &Component) -> Result<Vec<u8>, Error> {
        let file = std::fs::File::open(&self.path).map_err(|e| Error::Ssp {
            file: self.path.display().to_string(),
            reason: e.to_string(),
        })?;
        let mut zip = zip::ZipArchive::new(file).map_err(|e| Error::Ssp {
            file: self.path.display().to_string(),
            reason: e.to_string(),
        })?;
        read_limited(&mut zip, &self.path, &component.source, MAX_FMU_BYTES)
            .map_err(|e| match e {
                Error::Ssp { file, reason } => Error::Load {
                    component: component.name.clone(),
                    file,
                    reason,
                },
                other => other,
            })?
            .ok_or_else(|| Error::MissingFmu {
                component: component.name.clone(),
                fmu: format!("{}!{}", self.path.display(), component.source),
            })
    }
}

/// The largest SystemStructure.ssd or parameter set read (the project's are a few kB).
const MAX_XML_BYTES: u64 = 64 << 20;
/// The largest FMU read from a package (the project's are under 1 MB).
pub const MAX_FMU_BYTES: u64 = 1 << 30;

/// A DefaultExperiment time: absent, or a finite number.
fn experiment_time(attribute: &str, text: Option<&str>) -> Result<Option<f64>, String> {
    let Some(text) = text else {
        return Ok(None);
    };
    match text.trim().parse::<f64>() {
        Ok(t) if t.is_finite() => Ok(Some(t)),
        Ok(_) => Err(format!(
            "DefaultExperiment {attribute} = {text:?} is not a finite number"
        )),
        Err(_) => Err(format!(
            "DefaultExperiment {attribute} = {text:?} is not a number"
        )),
    }
}

/// The whole of one entry, refused (before it is read) if it expands to more than `limit`
/// bytes, and read through a limit too, as the declared size may lie.
fn read_limited(
    zip: &mut zip::ZipArchive<std::fs::File>,
    path: &Path,
    name: &str,
    limit: u64,
) -> Result<Option<Vec<u8>>, Error> {
    let Ok(entry) = zip.by_name(name) else {
        return Ok(None);
    };
    let too_large = |size: u64| Error::Ssp {
        file: format!("{}!{name}", path.display()),
        reason: format!(
            "the entry expands to {}, larger than the {} this master reads",
            crate::format_size(size),
            crate::format_size(limit)
        ),
    };
    if entry.size() > limit {
        return Err(too_large(entry.size()));
    }
    let mut bytes = Vec::new();
    entry
        .take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::Ssp {
            file: format!("{}!{name}", path.display()),
            reason: e.to_string(),
        })?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(Some(bytes))
}

fn read_entry(
    zip: &mut zip::ZipArchive<std::fs::File>,
    path: &Path,
    name: &str,
) -> Result<String, Error> {
    let bytes = read_limited(zip, path, name, MAX_XML_BYTES)?.ok_or_else(|| Error::Ssp {
        file: path.display().to_string(),
        reason: format!("no {name} in the package"),
    })?;
    String::from_utf8(bytes).map_err(|e| Error::Ssp {
        file: format!("{}!{name}", path.display()),
        reason: format!("not UTF-8 text: {e}"),
    })
}

/// A ParameterBinding's parameters, from its `source` file or inline values.
/// At the system level names are `component.variable`; in a component's
/// binding they are the component's variables. `prefix` is stripped.
fn read_binding(
    zip: &mut zip::ZipArchive<std::fs::File>,
    path: &Path,
    binding: &raw::ParameterBinding,
    component: Option<&str>,
) -> Result<Vec<Parameter>, Error> {
    let kind = binding
        .kind
        .as_deref()
        .unwrap_or("application/x-ssp-parameter-set");
    if kind != "application/x-ssp-parameter-set" {
        return Err(Error::Ssp {
            file: path.display().to_string(),
            reason: format!(
                "parameter binding of type {kind:?}: only SSV parameter sets are supported"
            ),
        });
    }
    let (set, file) = match (&binding.source, &binding.values) {
        (Some(source), _) => {
            let text = read_entry(zip, path, source)?;
            let set: raw::ParameterSet =
                quick_xml::de::from_str(&text).map_err(|e| Error::Ssp {
                    file: format!("{}!{source}", path.display()),
                    reason: e.to_string(),
                })?;
            (set, format!("{}!{source}", path.display()))
        }
        (None, Some(values)) => (
            values.parameter_set.clone(),
            format!("{}!SystemStructure.ssd", path.display()),
        ),
        (None, None) => return Ok(Vec::new()),
    };
    let prefix = binding.prefix.as_deref().unwrap_or("");
    set.parameters
        .parameters
        .into_iter()
        .map(|p| {
            let invalid = |reason: String| Error::Ssp {
                file: file.clone(),
                reason: format!("parameter {:?}: {reason}", p.name),
            };
            let name = p.name.strip_prefix(prefix).unwrap_or(&p.name);
            let (component, variable) = match component {
                Some(c) => (c.to_owned(), name.to_owned()),
                None => {
                    let (c, v) = name.split_once('.').ok_or_else(|| {
                        invalid("a system-level name must be component.variable".into())
                    })?;
                    (c.to_owned(), v.to_owned())
                }
            };
            let value = p.value().map_err(invalid)?;
            Ok(Parameter {
                component,
                variable,
                value,
            })
        })
        .collect()
}

/// A parameter set given as an SSV document (the text of a `.ssv` file),
/// with system-level names (`component.variable`).
pub fn parse_parameter_set(text: &str, file: &str) -> Result<Vec<Parameter>, Error> {
    let set: raw::ParameterSet = quick_xml::de::from_str(text).map_err(|e| Error::Ssp {
        file: file.to_owned(),
        reason: e.to_string(),
    })?;
    set.parameters
        .parameters
        .into_iter()
        .map(|p| {
            let invalid = |reason: String| Error::Ssp {
                file: file.to_owned(),
                reason: format!("parameter {:?}: {reason}", p.name),
            };
            let (c, v) = p
                .name
                .split_once('.')
                .ok_or_else(|| invalid("the name must be component.variable".into()))?;
            Ok(Parameter {
                component: c.to_owned(),
                variable: v.to_owned(),
                value: p.value().map_err(invalid)?,
            })
        })
        .collect()
}

mod raw {
    use serde::Deserialize;

    use crate::model_description::VarType;

    #[derive(Deserialize)]
    pub struct Ssd {
        #[serde(rename = "@version")]
        pub version: String,
        #[serde(rename = "@name")]
        pub name: String,
        #[serde(rename = "System")]
        pub system: System,
        #[serde(rename = "DefaultExperiment")]
        pub default_experiment: Option<DefaultExperiment>,
    }

    /// The times as text: a value that is not a number is refused naming its attribute.
    #[derive(Deserialize)]
    pub struct DefaultExperiment {
        #[serde(rename = "@startTime")]
        pub start_time: Option<String>,
        #[serde(rename = "@stopTime")]
        pub stop_time: Option<String>,
    }

    #[derive(Deserialize)]
    pub struct System {
        #[serde(rename = "ParameterBindings", default)]
        pub parameter_bindings: ParameterBindings,
        #[serde(rename = "Elements", default)]
        pub elements: Elements,
        #[serde(rename = "Connections", default)]
        pub connections: Connections,
    }

    #[derive(Deserialize, Default)]
    pub struct ParameterBindings {
        #[serde(rename = "ParameterBinding", default)]
        pub bindings: Vec<ParameterBinding>,
    }

    #[derive(Deserialize)]
    pub struct ParameterBinding {
        #[serde(rename = "@type")]
        pub kind: Option<String>,
        #[serde(rename = "@source")]
        pub source: Option<String>,
        #[serde(rename = "@prefix")]
        pub prefix: Option<String>,
        #[serde(rename = "ParameterValues")]
        pub values: Option<ParameterValues>,
    }

    #[derive(Deserialize)]
    pub struct ParameterValues {
        #[serde(rename = "ParameterSet")]
        pub parameter_set: ParameterSet,
    }

    #[derive(Deserialize, Default)]
    pub struct Elements {
        #[serde(rename = "Component", default)]
        pub components: Vec<Element>,
        #[serde(rename = "System", default)]
        pub systems: Vec<super::super::model_description::Ignored>,
    }

    #[derive(Deserialize)]
    pub struct Element {
        #[serde(rename = "@name")]
        pub name: String,
        #[serde(rename = "@type")]
        pub kind: Option<String>,
        #[serde(rename = "@source")]
        pub source: Option<String>,
        #[serde(rename = "Connectors", default)]
        pub connectors: Connectors,
        #[serde(rename = "ParameterBindings", default)]
        pub parameter_bindings: ParameterBindings,
    }

    #[derive(Deserialize, Default)]
    pub struct Connectors {
        #[serde(rename = "Connector", default)]
        pub connectors: Vec<Connector>,
    }

    #[derive(Deserialize)]
    pub struct Connector {
        #[serde(rename = "@name")]
        pub name: String,
        #[serde(rename = "@kind")]
        pub kind: String,
        #[serde(rename = "Real")]
        real: Option<super::super::model_description::Ignored>,
        #[serde(rename = "Integer")]
        integer: Option<super::super::model_description::Ignored>,
        #[serde(rename = "Boolean")]
        boolean: Option<super::super::model_description::Ignored>,
        #[serde(rename = "String")]
        string: Option<super::super::model_description::Ignored>,
        #[serde(rename = "Enumeration")]
        enumeration: Option<super::super::model_description::Ignored>,
    }

    impl Connector {
        pub fn var_type(&self) -> Option<VarType> {
            if self.real.is_some() {
                Some(VarType::Real)
            } else if self.integer.is_some() {
                Some(VarType::Integer)
            } else if self.boolean.is_some() {
                Some(VarType::Boolean)
            } else if self.string.is_some() {
                Some(VarType::String)
            } else if self.enumeration.is_some() {
                Some(VarType::Enumeration)
            } else {
                None
            }
        }
    }

    #[derive(Deserialize, Default)]
    pub struct Connections {
        #[serde(rename = "Connection", default)]
        pub connections: Vec<Connection>,
    }

    #[derive(Deserialize)]
    pub struct Connection {
        #[serde(rename = "@startElement")]
        pub start_element: String,
        #[serde(rename = "@startConnector")]
        pub start_connector: String,
        #[serde(rename = "@endElement")]
        pub end_element: String,
        #[serde(rename = "@endConnector")]
        pub end_connector: String,
    }

    #[derive(Deserialize, Clone)]
    pub struct ParameterSet {
        #[serde(rename = "Parameters", default)]
        pub parameters: Parameters,
    }

    #[derive(Deserialize, Clone, Default)]
    pub struct Parameters {
        #[serde(rename = "Parameter", default)]
        pub parameters: Vec<Parameter>,
    }

    #[derive(Deserialize, Clone)]
    pub struct Parameter {
        #[serde(rename = "@name")]
        pub name: String,
        /// Its child elements: one value, and what else it may hold (annotations).
        #[serde(rename = "$value", default)]
        elements: Vec<ParameterChild>,
    }

    /// A child of a Parameter, by its element name.
    #[derive(Deserialize, Clone)]
    enum ParameterChild {
        Real(Typed),
        Integer(Typed),
        Boolean(Typed),
        Enumeration(Typed),
        String(Typed),
        #[serde(other)]
        Other,
    }

    #[derive(Deserialize, Clone)]
    struct Typed {
        #[serde(rename = "@value")]
        value: String,
    }

    impl ParameterChild {
        /// A value element's kind and its value; None for anything else.
        fn typed(&self) -> Option<(&'static str, &Typed)> {
            match self {
                ParameterChild::Real(t) => Some(("Real", t)),
                ParameterChild::Integer(t) => Some(("Integer", t)),
                ParameterChild::Boolean(t) => Some(("Boolean", t)),
                ParameterChild::Enumeration(t) => Some(("Enumeration", t)),
                ParameterChild::String(t) => Some(("String", t)),
                ParameterChild::Other => None,
            }
        }
    }

    impl Parameter {
        pub fn value(&self) -> Result<super::Value, String> {
            use super::Value;
            let values: Vec<(&str, &Typed)> = self
                .elements
                .iter()
                .filter_map(ParameterChild::typed)
                .collect();
            let (kind, t) = match values.as_slice() {
                [one] => *one,
                [] => {
                    return Err(
                        "no value element (Real, Integer, Boolean, Enumeration or String)".into(),
                    );
                }
                more => {
                    let kinds: Vec<&str> = more.iter().map(|(kind, _)| *kind).collect();
                    return Err(format!(
                        "{} value elements ({}): a parameter has one",
                        more.len(),
                        kinds.join(", ")
                    ));
                }
            };
            match kind {
                "Real" => t
                    .value
                    .trim()
                    .parse::<f64>()
                    .map(Value::Real)
                    .map_err(|_| format!("Real value {:?} is not a number", t.value)),
                "Integer" => t
                    .value
                    .trim()
                    .parse::<i64>()
                    .map(Value::Integer)
                    .map_err(|_| format!("Integer value {:?} is not an integer", t.value)),
                "Boolean" => match t.value.trim() {
                    "true" | "1" => Ok(Value::Boolean(true)),
                    "false" | "0" => Ok(Value::Boolean(false)),
                    other => Err(format!("Boolean value {other:?} is not true or false")),
                },
                // Enumeration (an item name) and String are passed on as text.
                _ => Ok(Value::Text(t.value.clone())),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SSV: &str = r#"<?xml version="1.0"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="P">
  <ssv:Parameters>
    <ssv:Parameter name="plant.m1"><ssv:Real value="0.056" unit="kg"/></ssv:Parameter>
    <ssv:Parameter name="controller.n"><ssv:Integer value="-3"/></ssv:Parameter>
    <ssv:Parameter name="controller.on"><ssv:Boolean value="true"/></ssv:Parameter>
    <ssv:Parameter name="controller.design"><ssv:Enumeration value="dlqr" name="DesignMethod"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>"#;

    #[test]
    fn reads_every_ssv_value_type_in_order() {
        let p = parse_parameter_set(SSV, "P.ssv").unwrap();
        let got: Vec<_> = p
            .iter()
            .map(|p| (p.component.as_str(), p.variable.as_str(), p.value.clone()))
            .collect();
        assert_eq!(
            got,
            [
                ("plant", "m1", Value::Real(0.056)),
                ("controller", "n", Value::Integer(-3)),
                ("controller", "on", Value::Boolean(true)),
                ("controller", "design", Value::Text("dlqr".into())),
            ]
        );
    }

    #[test]
    fn a_bad_ssv_value_names_the_parameter() {
        let bad = SSV.replace("0.056", "heavy");
        let e = parse_parameter_set(&bad, "P.ssv").unwrap_err().to_string();
        assert!(e.contains("plant.m1") && e.contains("heavy"), "{e}");
        let bad = SSV.replace("plant.m1", "m1");
        let e = parse_parameter_set(&bad, "P.ssv").unwrap_err().to_string();
        assert!(e.contains("component.variable"), "{e}");
    }

    #[test]
    fn a_parameter_has_one_value_element() {
        let m1 = r#"<ssv:Real value="0.056" unit="kg"/>"#;
        let two = SSV.replace(m1, &format!("{m1}<ssv:Integer value=\"1\"/>"));
        let e = parse_parameter_set(&two, "P.ssv").unwrap_err().to_string();
        assert!(
            e.contains("plant.m1") && e.contains("2 value elements (Real, Integer)"),
            "{e}"
        );
        let none = SSV.replace(m1, "");
        let e = parse_parameter_set(&none, "P.ssv").unwrap_err().to_string();
        assert!(
            e.contains("plant.m1") && e.contains("no value element"),
            "{e}"
        );
        // Annotations and comments beside the value are read past.
        let annotated = SSV.replace(
            m1,
            &format!(
                "<!-- measured --><ssc:Annotations><ssc:Annotation type=\"x\"/></ssc:Annotations>{m1}"
            ),
        );
        assert_eq!(
            parse_parameter_set(&annotated, "P.ssv").unwrap(),
            parse_parameter_set(SSV, "P.ssv").unwrap()
        );
    }

    #[test]
    fn command_line_values() {
        assert_eq!(Value::parse("50"), Ok(Value::Integer(50)));
        assert_eq!(Value::parse("1e-3"), Ok(Value::Real(1e-3)));
        assert_eq!(Value::parse("true"), Ok(Value::Boolean(true)));
        assert_eq!(Value::parse("dlqr"), Ok(Value::Text("dlqr".into())));
        assert_eq!(Value::parse("-inf"), Ok(Value::Real(f64::NEG_INFINITY)));
        assert_eq!(Value::parse("INF"), Ok(Value::Real(f64::INFINITY)));
        assert_eq!(Value::parse("0e-400"), Ok(Value::Real(0.0)));
        assert_eq!(Value::parse("5e-324"), Ok(Value::Real(f64::from_bits(1))));
        let too_large = Value::parse("-1e400").unwrap_err();
        assert!(
            too_large.contains("-1e400 is beyond the range"),
            "{too_large}"
        );
        let too_small = Value::parse("1e-400").unwrap_err();
        assert!(
            too_small.contains("1e-400 is below the smallest double"),
            "{too_small}"
        );
    }
}
