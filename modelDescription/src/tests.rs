//! Unit tests of the variable-table types, the GUID and the model-description writer.

use super::*;
use crate::pack::FmiVersion;
use Causality::*;
use Variability::*;

fn info(variables: &[Variable]) -> ModelInfo {
    let variables: &'static [Variable] = Box::leak(variables.to_vec().into_boxed_slice());
    ModelInfo::new("M", variables)
}

const U: Variable = Variable::real(&units::VOLTAGE, Input, Continuous)
    .start(0.0)
    .named("u");
const Y: Variable = Variable::real(&units::VOLTAGE, Output, Continuous)
    .depends_on(&["u"])
    .named("y");
const K: Variable = Variable::real(&units::DIMENSIONLESS, Parameter, Fixed)
    .start(2.0)
    .named("k");
const K_OTHER_START: Variable = K.start(3.0);
const C: Variable = Variable::real(&units::DIMENSIONLESS, CalculatedParameter, Fixed).named("c");

#[test]
fn guid_is_deterministic_and_follows_every_change_of_the_table() {
    let a = info(&[U, Y, K]);
    assert_eq!(a.guid(), info(&[U, Y, K]).guid());
    assert_ne!(a.guid(), info(&[U, Y, K_OTHER_START]).guid());
    assert_ne!(a.guid(), info(&[U, Y, K.describe("gain")]).guid());
    assert_ne!(a.guid(), info(&[U, Y]).guid());
    assert_ne!(
        a.guid(),
        info(&[Y, U, K]).guid(),
        "value references changed"
    );
    let g = a.guid();
    assert_eq!(g.len(), 38);
    assert!(g.starts_with('{') && g.ends_with('}'));
}

#[test]
fn table_check_enforces_the_fmi_rules() {
    assert!(info(&[U, Y, K, C]).check().is_ok());
    let errors = [
        info(&[U, U]).check(),
        info(&[U.initial(Initial::Exact)]).check(),
        info(&[C.start(1.0)]).check(),
        info(&[Variable::real(&units::DIMENSIONLESS, Parameter, Fixed).named("p")]).check(),
        info(&[Y]).check(),
        info(&[K.named("bad.name")]).check(),
        info(&[Variable::integer(Input, Continuous)
            .start_integer(0)
            .named("i")])
        .check(),
    ];
    for e in errors {
        assert!(e.is_err());
    }
}

#[test]
fn initial_unknowns_are_outputs_and_calculated_parameters_in_order() {
    let m = info(&[U, Y, K, C]);
    assert_eq!(m.initial_unknowns(), vec![1, 3]);
}

#[test]
fn xml_declares_structure_from_the_table() {
    let m = info(&[U, Y, K, C]);
    let xml = xml::model_description_xml(&m, FmiVersion::V2);
    assert!(xml.contains(&format!("guid=\"{}\"", m.guid())));
    assert!(xml.contains("<Unknown index=\"2\" dependencies=\"1\"/>"));
    assert!(xml.contains("<InitialUnknowns>"));
    assert!(xml.contains("name=\"k\" valueReference=\"2\""));
    assert!(xml.contains("<BaseUnit kg=\"1\" m=\"2\" s=\"-3\" A=\"-1\"/>"));
}

#[test]
fn fmi3_xml_declares_the_same_table_by_value_reference() {
    let m = info(&[U, Y, K, C]);
    let xml = xml::model_description_xml(&m, FmiVersion::V3);
    assert!(xml.contains("fmiVersion=\"3.0\""));
    assert!(xml.contains(&format!("instantiationToken=\"{}\"", m.guid())));
    assert!(
        !xml.contains(" guid=") && !xml.contains("<Dimension") && !xml.contains("ScalarVariable")
    );
    assert!(xml.contains("<Float64 name=\"u\" valueReference=\"0\""));
    assert!(xml.contains("<Float64 name=\"k\" valueReference=\"2\""));
    // ModelStructure refers to value references, not to 1-based indices
    assert!(xml.contains("<Output valueReference=\"1\" dependencies=\"0\"/>"));
    assert!(xml.contains("<InitialUnknown valueReference=\"3\"/>"));
    // the independent variable FMI 3.0 requires, after the table, in seconds
    assert_eq!(m.time_value_reference(), 4);
    assert!(xml.contains(
        "<Float64 name=\"time\" valueReference=\"4\" description=\"simulation time\" \
         causality=\"independent\" variability=\"continuous\" declaredType=\"Time\"/>"
    ));
    assert!(xml.contains("<Unit name=\"s\">"));
    assert!(xml.contains("<Float64Type name=\"Voltage\""));
    assert!(xml.contains("fmi3Error") && !xml.contains("fmi2"));
    // the FMI 2.0 XML of the same table is unchanged by all this
    assert!(xml::model_description_xml(&m, FmiVersion::V2).contains("fmiVersion=\"2.0\""));
}

#[test]
fn real_formatting_round_trips() {
    for x in [
        0.0,
        1.0,
        -2.5,
        1e-10,
        0.00215058,
        6.02e23,
        57.29577951308232,
        -1e-300,
    ] {
        let s = format_real(x);
        assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
    }
    assert_eq!(format_real(f64::INFINITY), "INF");
    assert_eq!(format_real(f64::NEG_INFINITY), "-INF");
}
