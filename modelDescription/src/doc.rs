//! `documentation/index.html`: the model's equations and its variable table,
//! generated from the same table as the XML.

use crate::{Causality, Kind, ModelInfo, format_real};

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn causality_label(c: Causality) -> &'static str {
    match c {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculated parameter",
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

/// The variable table as HTML rows: name, value reference, causality, type, unit, start, description.
pub fn variable_table_html(info: &ModelInfo) -> String {
    let mut html = String::from(
        "<table>\n<tr><th>name</th><th>vr</th><th>causality</th><th>variability</th>\
         <th>type</th><th>unit</th><th>start</th><th>description</th></tr>\n",
    );
    for (vr, v) in info.variables.iter().enumerate() {
        let (ty, unit, start) = match v.kind {
            Kind::Real {
                declared_type,
                start,
                ..
            } => (
                "Real".to_string(),
                declared_type.unit.name.to_string(),
                start.map(format_real).unwrap_or_default(),
            ),
            Kind::Integer { start, .. } => (
                "Integer".to_string(),
                String::new(),
                start.map(|s| s.to_string()).unwrap_or_default(),
            ),
            Kind::Boolean { start } => (
                "Boolean".to_string(),
                String::new(),
                start.map(|s| s.to_string()).unwrap_or_default(),
            ),
            Kind::Enumeration {
                declared_type,
                start,
            } => (
                format!("Enumeration {}", declared_type.name),
                String::new(),
                start
                    .and_then(|s| declared_type.item(s))
                    .map(|item| format!("{} ({})", item.name, item.value))
                    .unwrap_or_default(),
            ),
        };
        html.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{vr}</td><td>{}</td><td>{:?}</td><td>{ty}</td>\
             <td>{}</td><td>{}</td><td>{}</td></tr>\n",
            v.name,
            causality_label(v.causality),
            v.variability,
            escape(&unit),
            escape(&start),
            escape(v.description),
        ));
    }
    html.push_str("</table>\n");
    html
}

/// The whole documentation page; `standard` names the FMI version and interfaces.
pub fn index_html(info: &ModelInfo, standard: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\">\
         <title>{name}</title>\n<style>body{{font-family:sans-serif;max-width:60em;margin:auto}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:2px 6px}}\
         pre{{background:#f4f4f4;padding:6px}}</style></head>\n<body>\n<h1>{name}</h1>\n\
         <p>{description}</p>\n<p>{standard}, model identifier <code>{id}</code>, \
         version {version}, GUID <code>{guid}</code>.</p>\n{equations}\n\
         <h2>Variables</h2>\n<p>The value reference of each variable is its index in this table.</p>\n\
         {table}</body>\n</html>\n",
        name = info.model_name,
        description = escape(info.description),
        id = info.model_identifier,
        version = info.version,
        guid = info.guid(),
        equations = info.documentation,
        table = variable_table_html(info),
    )
}

/// The variable table as Markdown (kept in the README; a test checks it is current).
pub fn variable_table_markdown(info: &ModelInfo) -> String {
    let mut md = String::from(
        "| name | causality | variability | type | unit | start | description |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for v in info.variables {
        let (ty, unit, start) = match v.kind {
            Kind::Real {
                declared_type,
                start,
                ..
            } => (
                "Real",
                declared_type.unit.name,
                start.map(format_real).unwrap_or_default(),
            ),
            Kind::Integer { start, .. } => (
                "Integer",
                "",
                start.map(|s| s.to_string()).unwrap_or_default(),
            ),
            Kind::Boolean { start } => (
                "Boolean",
                "",
                start.map(|s| s.to_string()).unwrap_or_default(),
            ),
            Kind::Enumeration {
                declared_type,
                start,
            } => (
                "Enumeration",
                "",
                start
                    .and_then(|s| declared_type.item(s))
                    .map(|item| format!("{} ({})", item.name, item.value))
                    .unwrap_or_default(),
            ),
        };
        md.push_str(&format!(
            "| `{}` | {} | {:?} | {ty} | {unit} | {start} | {} |\n",
            v.name,
            causality_label(v.causality),
            v.variability,
            v.description.replace('|', "\\|"),
        ));
    }
    md
}

/// Checks that `reference` (docs/reference.md) holds the current table of `info` between the
/// lines `<!-- variables:NAME -->` and `<!-- /variables:NAME -->`.
pub fn reference_table_is_current(reference: &str, info: &ModelInfo) -> Result<(), String> {
    let open = format!("<!-- variables:{} -->\n", info.model_identifier);
    let close = format!("<!-- /variables:{} -->", info.model_identifier);
    let start = reference
        .find(&open)
        .ok_or_else(|| format!("docs/reference.md lacks the marker {open}"))?
        + open.len();
    let end = reference[start..]
        .find(&close)
        .ok_or_else(|| format!("docs/reference.md lacks the marker {close}"))?
        + start;
    if reference[start..end] == variable_table_markdown(info) {
        Ok(())
    } else {
        Err(format!(
            "the variable table of {} in docs/reference.md is out of date; regenerate it \
             with the packing binary's --reference-table flag (see docs/reference.md)",
            info.model_identifier
        ))
    }
}
