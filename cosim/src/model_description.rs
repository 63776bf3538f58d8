//! What the master needs of an FMI 2.0 `modelDescription.xml`: the variables
//! (name, value reference, causality, type), the enumeration items, the
//! log categories, the Co-Simulation model identifier and the direct
//! dependencies of the outputs on the inputs.
//!
//! Read with serde + quick-xml rather than through rust-fmi's schema, which
//! neither keeps the enumeration items nor tells an absent `dependencies`
//! attribute (the output may depend on every input) from an empty one (it
//! depends on none) — the distinction the Gauss-Seidel ordering rests on.

use std::collections::HashMap;

use serde::Deserialize;

/// A variable's causality, parsed once when the FMU is loaded (the enum of the FMUs' own tables).
pub use ::model_description::Causality;

use crate::Error;

/// The FMI 2.0 type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    Enumeration,
    String,
}

impl VarType {
    pub fn name(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::Enumeration => "Enumeration",
            VarType::String => "String",
        }
    }
}

impl std::fmt::Display for VarType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Clone, Debug)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub var_type: VarType,
    /// The TypeDefinitions entry of an Enumeration (its items).
    pub declared_type: Option<String>,
}

#[derive(Debug)]
pub struct ModelDescription {
    pub model_name: String,
    pub guid: String,
    pub model_identifier: String,
    pub variables: Vec<Variable>,
    by_name: HashMap<String, usize>,
    /// Enumeration type name -> (item name, value), in declaration order.
    pub enumerations: HashMap<String, Vec<(String, i32)>>,
    pub log_categories: Vec<String>,
    /// Output variable index -> indices of the inputs it depends on directly.
    feedthrough: HashMap<usize, Vec<usize>>,
}

impl ModelDescription {
    pub fn parse(xml: &str, file: &str) -> Result<ModelDescription, Error> {
        let raw: raw::Fmi = quick_xml::de::from_str(xml).map_err(|e| Error::ModelDescription {
            file: file.to_owned(),
            reason: e.to_string(),
        })?;
        let invalid = |reason: String| Error::ModelDescription {
            file: file.to_owned(),
            reason,
        };
        if raw.fmi_version != "2.0" {
            return Err(invalid(format!(
                "fmiVersion {:?}: only FMI 2.0 is supported",
                raw.fmi_version
            )));
        }
        let co_simulation = raw
            .co_simulation
            .ok_or_else(|| invalid("no CoSimulation element: not a Co-Simulation FMU".into()))?;
        let mut variables = Vec::new();
        for v in raw.model_variables.variables {
            let (var_type, declared_type) =
                match (v.real, v.integer, v.boolean, v.string, v.enumeration) {
                    (Some(_), ..) => (VarType::Real, None),
                    (_, Some(_), ..) => (VarType::Integer, None),
                    (_, _, Some(_), ..) => (VarType::Boolean, None),
                    (_, _, _, Some(_), _) => (VarType::String, None),
                    (.., Some(e)) => (VarType::Enumeration, Some(e.declared_type)),
                    _ => return Err(invalid(format!("variable {} has no type element", v.name))),
                };
            let causality = match v.causality.as_deref() {
                None => Causality::Local,
                Some(name) => Causality::parse(name).ok_or_else(|| {
                    invalid(format!(
                        "variable {}: causality {name:?} is not one of {}",
                        v.name,
                        Causality::ALL.map(Causality::name).join(", ")
                    ))
                })?,
            };
            variables.push(Variable {
                name: v.name,
                value_reference: v.value_reference,
                causality,
                var_type,
                declared_type,
            });
        }
        let by_name = variables
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        let enumerations = raw
            .type_definitions
            .map(|t| t.simple_types)
            .unwrap_or_default()
            .into_iter()
            .filter_map(|t| {
                let items = t.enumeration?.items;
                Some((
                    t.name,
                    items.into_iter().map(|i| (i.name, i.value)).collect(),
                ))
            })
            .collect();
        let inputs: Vec<usize> = (0..variables.len())
            .filter(|&i| variables[i].causality == Causality::Input)
            .collect();
        let mut feedthrough = HashMap::new();
        for unknown in raw
            .model_structure
            .and_then(|m| m.outputs)
            .map(|o| o.unknowns)
            .unwrap_or_default()
        {
            let output = unknown
                .index
                .checked_sub(1)
                .filter(|&i| i < variables.len())
                .ok_or_else(|| {
                    invalid(format!("Outputs: index {} is out of range", unknown.index))
                })?;
            let depends_on = match unknown.dependencies {
                // No attribute: the output may depend on every input (FMI 2.0, 2.2.8).
                None => inputs.clone(),
                Some(list) => {
                    let mut deps = Vec::new();
                    for word in list.split_whitespace() {
                        let i: usize = word.parse().map_err(|_| {
                            invalid(format!("Outputs: dependencies {list:?} are not indices"))
                        })?;
                        // States and other knowns do not couple FMUs: keep the inputs.
                        if inputs.contains(&(i.wrapping_sub(1))) {
                            deps.push(i - 1);
                        }
                    }
                    deps
                }
            };
            feedthrough.insert(output, depends_on);
        }
        Ok(ModelDescription {
            model_name: raw.model_name,
            guid: raw.guid,
            model_identifier: co_simulation.model_identifier,
            variables,
            by_name,
            enumerations,
            log_categories: raw
                .log_categories
                .map(|c| c.categories.into_iter().map(|c| c.name).collect())
                .unwrap_or_default(),
            feedthrough,
        })
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.index_of(name).map(|i| &self.variables[i])
    }

    /// Indices of the inputs that output `index` depends on directly; every
    /// input when the model structure does not list the output.
    pub fn direct_dependencies(&self, index: usize) -> Vec<usize> {
        match self.feedthrough.get(&index) {
            Some(deps) => deps.clone(),
            None => (0..self.variables.len())
                .filter(|&i| self.variables[i].causality == Causality::Input)
                .collect(),
        }
    }

    /// Names of the variables of one causality, in the order of ModelVariables.
    pub fn names(&self, causality: &str) -> Vec<&str> {
        self.variables
            .iter()
            .filter(|v| v.causality.name() == causality)
            .map(|v| v.name.as_str())
            .collect()
    }

    /// The value of an enumeration item of a variable's declared type.
    pub fn enumeration_value(&self, variable: &Variable, item: &str) -> Option<i32> {
        let items = self.enumerations.get(variable.declared_type.as_deref()?)?;
        items.iter().find(|(name, _)| name == item).map(|(_, v)| *v)
    }

    pub fn enumeration_items(&self, variable: &Variable) -> Vec<&str> {
        variable
            .declared_type
            .as_deref()
            .and_then(|t| self.enumerations.get(t))
            .map(|items| items.iter().map(|(n, _)| n.as_str()).collect())
            .unwrap_or_default()
    }
}

/// The XML as serde sees it (only the parts used; everything else is skipped).
mod raw {
    use serde::Deserialize;

    #[derive(Deserialize)]
    pub struct Fmi {
        #[serde(rename = "@fmiVersion")]
        pub fmi_version: String,
        #[serde(rename = "@modelName")]
        pub model_name: String,
        #[serde(rename = "@guid")]
        pub guid: String,
        #[serde(rename = "CoSimulation")]
        pub co_simulation: Option<CoSimulation>,
        #[serde(rename = "TypeDefinitions")]
        pub type_definitions: Option<TypeDefinitions>,
        #[serde(rename = "LogCategories")]
        pub log_categories: Option<LogCategories>,
        #[serde(rename = "ModelVariables")]
        pub model_variables: ModelVariables,
        #[serde(rename = "ModelStructure")]
        pub model_structure: Option<ModelStructure>,
    }

    #[derive(Deserialize)]
    pub struct CoSimulation {
        #[serde(rename = "@modelIdentifier")]
        pub model_identifier: String,
    }

    #[derive(Deserialize)]
    pub struct TypeDefinitions {
        #[serde(rename = "SimpleType", default)]
        pub simple_types: Vec<SimpleType>,
    }

    #[derive(Deserialize)]
    pub struct SimpleType {
        #[serde(rename = "@name")]
        pub name: String,
        #[serde(rename = "Enumeration")]
        pub enumeration: Option<Enumeration>,
    }

    #[derive(Deserialize)]
    pub struct Enumeration {
        #[serde(rename = "Item", default)]
        pub items: Vec<Item>,
    }

    #[derive(Deserialize)]
    pub struct Item {
        #[serde(rename = "@name")]
        pub name: String,
        #[serde(rename = "@value")]
        pub value: i32,
    }

    #[derive(Deserialize)]
    pub struct LogCategories {
        #[serde(rename = "Category", default)]
        pub categories: Vec<Category>,
    }

    #[derive(Deserialize)]
    pub struct Category {
        #[serde(rename = "@name")]
        pub name: String,
    }

    #[derive(Deserialize, Default)]
    pub struct ModelVariables {
        #[serde(rename = "ScalarVariable", default)]
        pub variables: Vec<ScalarVariable>,
    }

    #[derive(Deserialize)]
    pub struct ScalarVariable {
        #[serde(rename = "@name")]
        pub name: String,
        #[serde(rename = "@valueReference")]
        pub value_reference: u32,
        #[serde(rename = "@causality")]
        pub causality: Option<String>,
        #[serde(rename = "Real")]
        pub real: Option<super::Ignored>,
        #[serde(rename = "Integer")]
        pub integer: Option<super::Ignored>,
        #[serde(rename = "Boolean")]
        pub boolean: Option<super::Ignored>,
        #[serde(rename = "String")]
        pub string: Option<super::Ignored>,
        #[serde(rename = "Enumeration")]
        pub enumeration: Option<EnumerationVariable>,
    }

    #[derive(Deserialize)]
    pub struct EnumerationVariable {
        #[serde(rename = "@declaredType")]
        pub declared_type: String,
    }

    #[derive(Deserialize)]
    pub struct ModelStructure {
        #[serde(rename = "Outputs")]
        pub outputs: Option<Unknowns>,
    }

    #[derive(Deserialize)]
    pub struct Unknowns {
        #[serde(rename = "Unknown", default)]
        pub unknowns: Vec<Unknown>,
    }

    #[derive(Deserialize)]
    pub struct Unknown {
        #[serde(rename = "@index")]
        pub index: usize,
        #[serde(rename = "@dependencies")]
        pub dependencies: Option<String>,
    }
}

/// An element whose content does not matter, only its presence.
#[derive(Deserialize)]
pub struct Ignored {}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}">
  <CoSimulation modelIdentifier="m"/>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/></Enumeration></SimpleType>
    <SimpleType name="Voltage"><Real unit="V"/></SimpleType>
  </TypeDefinitions>
  <LogCategories><Category name="logStatusWarning"/><Category name="logCalls"/></LogCategories>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="1" causality="input"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="z" valueReference="4" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="5" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies="1 3"/>
      <Unknown index="4" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_variables_types_and_enumerations() {
        let md = ModelDescription::parse(XML, "m.fmu").unwrap();
        assert_eq!(md.model_identifier, "m");
        assert_eq!(md.names("input"), ["u", "v"]);
        assert_eq!(md.names("output"), ["x", "y", "z"]);
        let mode = md.variable("mode").unwrap();
        assert_eq!(mode.var_type, VarType::Enumeration);
        assert_eq!(md.enumeration_value(mode, "b"), Some(2));
        assert_eq!(md.enumeration_value(mode, "c"), None);
        assert_eq!(md.variable("v").unwrap().var_type, VarType::Integer);
        assert_eq!(md.log_categories, ["logStatusWarning", "logCalls"]);
    }

    #[test]
    fn an_empty_dependency_list_is_no_feedthrough_and_an_unlisted_output_is_full() {
        let md = ModelDescription::parse(XML, "m.fmu").unwrap();
        // x depends on input u (index 1) and on itself (a known that is no input).
        assert_eq!(md.direct_dependencies(2), [0]);
        assert_eq!(md.direct_dependencies(3), Vec::<usize>::new());
        // z is not listed: it may depend on every input.
        assert_eq!(md.direct_dependencies(4), [0, 1]);
    }

    #[test]
    fn rejects_model_exchange_only_and_other_versions() {
        let me = XML.replace("<CoSimulation modelIdentifier=\"m\"/>", "");
        let e = ModelDescription::parse(&me, "m.fmu")
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.fmu") && e.contains("Co-Simulation"), "{e}");
        let v3 = XML.replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\"");
        let e = ModelDescription::parse(&v3, "m.fmu")
            .unwrap_err()
            .to_string();
        assert!(e.contains("only FMI 2.0"), "{e}");
    }

    #[test]
    fn causalities_are_parsed_once_and_an_unknown_one_is_refused_by_name() {
        let md = ModelDescription::parse(XML, "m.fmu").unwrap();
        assert_eq!(md.variable("u").unwrap().causality, Causality::Input);
        assert_eq!(md.variable("mode").unwrap().causality, Causality::Parameter);
        let odd = XML.replace(
            r#"name="y" valueReference="3" causality="output""#,
            r#"name="y" valueReference="3" causality="outptu""#,
        );
        let e = ModelDescription::parse(&odd, "m.fmu")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("m.fmu") && e.contains("variable y") && e.contains("\"outptu\""),
            "{e}"
        );
    }
}
