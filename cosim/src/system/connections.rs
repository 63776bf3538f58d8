//! The connections and parameters of a system checked against its FMUs, each
//! resolved to component and variable indices once, when the system is loaded
//! or a run is planned: a run compares no names.

use crate::model_description::{Causality, ModelDescription, VarType};
use crate::ssp::{Connection, Package};
use crate::{Error, Parameter, Value};

use super::settings::{Drive, StepInput};
use super::state::{Kind, PerKind, kind_of};
use super::{Component, System};

/// A connection resolved to component and variable indices.
#[derive(Clone, Debug)]
pub(super) struct Link {
    pub(super) src: usize,
    pub(super) src_var: usize,
    pub(super) dst: usize,
    pub(super) dst_var: usize,
    pub(super) kind: Kind,
    /// Position among the links of its kind: its connector value's slot.
    pub(super) slot: usize,
}

pub(super) fn coupling(context: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Coupling {
        context: context.into(),
        reason: reason.into(),
    }
}

/// Each connection resolved: an output into an input of the same type, each
/// input connected once, with its connector slot among the links of its kind.
pub(super) fn links(
    components: &[Component],
    connections: &[Connection],
) -> Result<Vec<Link>, Error> {
    let mut links: Vec<Link> = Vec::new();
    let mut slots: PerKind<usize> = PerKind::default();
    for conn in connections {
        let context = describe(conn);
        let find = |element: &str, connector: &str, causality: Causality| {
            let c = components
                .iter()
                .position(|c| c.name == element)
                .ok_or_else(|| coupling(&context, format!("there is no component {element}")))?;
            let md = &components[c].fmu.model_description;
            let v = md.index_of(connector).ok_or_else(|| {
                coupling(
                    &context,
                    format!(
                        "{element} ({}) has no variable {connector}",
                        components[c].fmu.file
                    ),
                )
            })?;
            if md.variables[v].causality != causality {
                return Err(coupling(
                    &context,
                    format!(
                        "{element}.{connector} is a {}, not an {causality}",
                        md.variables[v].causality
                    ),
                ));
            }
            Ok((c, v))
        };
        let (src, src_var) = find(
            &conn.start_element,
            &conn.start_connector,
            Causality::Output,
        )?;
        let (dst, dst_var) = find(&conn.end_element, &conn.end_connector, Causality::Input)?;
        let src_type = components[src].fmu.model_description.variables[src_var].var_type;
        let dst_type = components[dst].fmu.model_description.variables[dst_var].var_type;
        if src_type != dst_type {
            return Err(coupling(
                &context,
                format!(
                    "type mismatch: {}.{} is {src_type}, {}.{} is {dst_type}",
                    conn.start_element, conn.start_connector, conn.end_element, conn.end_connector
                ),
            ));
        }
        let kind = kind_of(src_type)
            .ok_or_else(|| coupling(&context, "String connections are not supported"))?;
        if let Some(other) = links
            .iter()
            .position(|l| l.dst == dst && l.dst_var == dst_var)
        {
            return Err(coupling(
                &context,
                format!(
                    "the input is already connected by {}",
                    describe(&connections[other])
                ),
            ));
        }
        let slot = &mut slots[kind];
        links.push(Link {
            src,
            src_var,
            dst,
            dst_var,
            kind,
            slot: *slot,
        });
        *slot += 1;
    }
    Ok(links)
}

impl System {
    /// Each step input checked: a Real input of its FMU that no connection
    /// drives, set once.
    pub(super) fn resolve_step_inputs(&self, steps: &[StepInput]) -> Result<Vec<Drive>, Error> {
        let mut drives: Vec<Drive> = Vec::new();
        for step in steps {
            let (c, v) = self.locate(&step.variable, "step input")?;
            let md = &self.components[c].fmu.model_description;
            let var = &md.variables[v];
            let (component, variable) = step.variable.split_once('.').expect("located");
            let error = |reason: String| Error::Parameter {
                component: component.to_owned(),
                variable: variable.to_owned(),
                reason,
            };
            if var.causality != Causality::Input || var.var_type != VarType::Real {
                return Err(error(format!(
                    "a step input must be a Real input; it is a {} {}",
                    var.var_type, var.causality
                )));
            }
            if let Some(l) = self.links.iter().position(|l| l.dst == c && l.dst_var == v) {
                return Err(error(format!(
                    "a step input cannot also be connected ({})",
                    describe(&self.connections[l])
                )));
            }
            if drives
                .iter()
                .any(|d| d.comp == c && d.vr == var.value_reference)
            {
                return Err(error("is given two step inputs".into()));
            }
            if ![step.before, step.after, step.at]
                .iter()
                .all(|x| x.is_finite())
            {
                return Err(error(format!(
                    "step input {} -> {} at {}: the values and the time must be finite",
                    crate::short(step.before),
                    crate::short(step.after),
                    crate::short(step.at)
                )));
            }
            drives.push(Drive {
                comp: c,
                vr: var.value_reference,
                input: step.clone(),
            });
        }
        Ok(drives)
    }

    /// Each parameter checked against its FMU variable and converted to the
    /// variable's type.
    pub(crate) fn resolve_parameters(
        &self,
        parameters: &[Parameter],
    ) -> Result<Vec<(usize, u32, Typed)>, Error> {
        parameters
            .iter()
            .map(|p| {
                let (c, v) =
                    self.locate(&format!("{}.{}", p.component, p.variable), "parameter")?;
                let md = &self.components[c].fmu.model_description;
                let var = &md.variables[v];
                let error = |reason: String| Error::Parameter {
                    component: p.component.clone(),
                    variable: p.variable.clone(),
                    reason,
                };
                if !matches!(var.causality, Causality::Parameter | Causality::Input) {
                    return Err(error(format!(
                        "is a {}, not a parameter or input",
                        var.causality
                    )));
                }
                Ok((
                    c,
                    var.value_reference,
                    typed(md, var, &p.value).map_err(error)?,
                ))
            })
            .collect()
    }
}

/// `a.x -> b.y`
pub(super) fn describe(c: &Connection) -> String {
    format!(
        "connection {}.{} -> {}.{}",
        c.start_element, c.start_connector, c.end_element, c.end_connector
    )
}

/// The SSD's connections against its own connectors: each end is declared,
/// and both ends have the same type.
pub(super) fn check_ssd_connections(package: &Package) -> Result<(), Error> {
    for conn in &package.connections {
        let mut types = Vec::new();
        for (element, connector) in [
            (&conn.start_element, &conn.start_connector),
            (&conn.end_element, &conn.end_connector),
        ] {
            let component = package
                .components
                .iter()
                .find(|c| &c.name == element)
                .ok_or_else(|| {
                    coupling(describe(conn), format!("there is no component {element}"))
                })?;
            let declared = component
                .connectors
                .iter()
                .find(|k| &k.name == connector)
                .ok_or_else(|| {
                    coupling(
                        describe(conn),
                        format!("{element} has no connector {connector} in the SSD"),
                    )
                })?;
            types.push(declared.var_type);
        }
        if let [Some(a), Some(b)] = types[..]
            && a != b
        {
            return Err(coupling(
                describe(conn),
                format!("type mismatch: {a} output into {b} input"),
            ));
        }
    }
    Ok(())
}

/// The SSD's connectors of a component against its FMU: each is a variable of
/// the same causality and type.
pub(super) fn check_connectors(
    component: &crate::ssp::Component,
    md: &ModelDescription,
    file: &str,
) -> Result<(), Error> {
    for connector in &component.connectors {
        let context = format!("component {}, connector {}", component.name, connector.name);
        let var = md
            .variable(&connector.name)
            .ok_or_else(|| coupling(&context, format!("{file} has no such variable")))?;
        if connector.kind != var.causality.name()
            && !(connector.kind == "inout"
                && matches!(var.causality, Causality::Input | Causality::Output))
        {
            return Err(coupling(
                &context,
                format!(
                    "kind {} in the SSD, causality {} in the FMU",
                    connector.kind, var.causality
                ),
            ));
        }
        if let Some(t) = connector.var_type
            && t != var.var_type
        {
            return Err(coupling(
                &context,
                format!("type mismatch: {t} in the SSD, {} in the FMU", var.var_type),
            ));
        }
    }
    Ok(())
}

/// A parameter value in the variable's own type.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Typed {
    Real(f64),
    Int(i32),
    Bool(bool),
}

pub(super) fn typed(
    md: &ModelDescription,
    var: &crate::model_description::Variable,
    value: &Value,
) -> Result<Typed, String> {
    let int =
        |i: i64| i32::try_from(i).map_err(|_| format!("{i} is out of the range of an fmi2Integer"));
    match (var.var_type, value) {
        (VarType::Real, Value::Real(x)) => Ok(Typed::Real(*x)),
        (VarType::Real, Value::Integer(i)) => Ok(Typed::Real(*i as f64)),
        (VarType::Integer | VarType::Enumeration, Value::Integer(i)) => int(*i).map(Typed::Int),
        (VarType::Integer | VarType::Enumeration, Value::Real(x)) if x.fract() == 0.0 => {
            int(*x as i64).map(Typed::Int)
        }
        (VarType::Enumeration, Value::Text(item)) => md
            .enumeration_value(var, item)
            .map(Typed::Int)
            .ok_or_else(|| {
                format!(
                    "{item:?} is not an item of {}: one of {}",
                    var.declared_type.as_deref().unwrap_or("its enumeration"),
                    md.enumeration_items(var).join(", ")
                )
            }),
        (VarType::Boolean, Value::Boolean(b)) => Ok(Typed::Bool(*b)),
        (VarType::Boolean, Value::Integer(i @ (0 | 1))) => Ok(Typed::Bool(*i == 1)),
        (VarType::String, _) => Err("String parameters are not supported".into()),
        (t, v) => Err(format!("{v} is not a valid {t} value")),
    }
}
