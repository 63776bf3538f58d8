"""modelDescription.xml of the StateFeedbackController FMU: fmpy's validation, the
ModelStructure and the DesignMethod enumeration, read both through fmpy and from the raw
XML with lxml."""

from __future__ import annotations

import zipfile

import pytest
from fmpy.validation import validate_fmu
from lxml import etree

import controller_helpers as h

INPUTS = ["theta1", "theta2", "omega1", "omega2", "theta1_ref"]
# the estimate the control law uses (the state inputs with estimator = none)
ESTIMATES = ["theta1_hat", "theta2_hat", "omega1_hat", "omega2_hat"]
MPC_OUTPUTS = ["qp_status", "qp_iterations", "qp_solve_time"]
OUTPUTS = ["u", "effort", "cost", "mode", "energy_error", "switch_time"] + ESTIMATES + MPC_OUTPUTS
CALCULATED = (
    [f"K{i}" for i in range(1, 5)]
    + [f"cl_re_{i}" for i in range(1, 5)]
    + [f"cl_im_{i}" for i in range(1, 5)]
    + ["ctrb_rank", "ctrb_cond", "K_i"]
    + [f"L_{i}_{j}" for i in range(1, 5) for j in (1, 2)]
)
DESIGN_ITEMS = [("pole_placement", 1), ("lqr", 2), ("dlqr", 3), ("manual", 4), ("mpc", 5)]


@pytest.fixture(scope="module")
def md():
    return h.extracted()[1]


@pytest.fixture(scope="module")
def xml():
    with zipfile.ZipFile(h.fmu_copy_path()) as z:
        return etree.fromstring(z.read("modelDescription.xml"))


def test_fmpy_validation_finds_no_problems():
    assert validate_fmu(h.fmu_copy_path()) == []


def test_co_simulation_only_with_the_documented_identifier(md):
    assert md.fmiVersion == "2.0"
    assert md.coSimulation is not None and md.modelExchange is None
    assert md.coSimulation.modelIdentifier == "StateFeedbackController"


def test_causalities(md):
    by = {}
    for v in md.modelVariables:
        by.setdefault(v.causality, []).append(v.name)
    assert by["input"] == INPUTS
    assert by["output"] == OUTPUTS
    assert sorted(by["calculatedParameter"]) == sorted(CALCULATED)
    u = next(v for v in md.modelVariables if v.name == "u")
    assert u.variability == "discrete"


def test_u_depends_on_the_five_inputs_and_nothing_else(md):
    deps = {o.variable.name: [d.name for d in (o.dependencies or [])] for o in md.outputs}
    assert [o.variable.name for o in md.outputs] == OUTPUTS
    assert sorted(deps["u"]) == sorted(INPUTS)
    # effort and cost at t integrate over [t0, t): no direct dependency on the inputs at t
    assert deps["effort"] == [] and deps["cost"] == []
    for name in ESTIMATES:  # the estimates at a sample are functions of the state inputs
        assert sorted(deps[name]) == sorted(INPUTS[:4])
    for name in MPC_OUTPUTS:  # the MPC's QP at a sample is a function of the inputs, as u
        assert sorted(deps[name]) == sorted(INPUTS)


def test_initial_unknowns_are_the_outputs_and_the_calculated_parameters(md, xml):
    names = [u.variable.name for u in md.initialUnknowns]
    assert sorted(names) == sorted(OUTPUTS + CALCULATED)
    # FMI 2.0: the index list is sorted ascending and refers to ScalarVariables 1-based
    indices = [int(e.get("index")) for e in xml.find("ModelStructure/InitialUnknowns")]
    assert indices == sorted(indices)
    svs = xml.find("ModelVariables").findall("ScalarVariable")
    assert [svs[i - 1].get("name") for i in indices] == names


def test_raw_xml_output_dependencies(xml):
    svs = xml.find("ModelVariables").findall("ScalarVariable")
    outputs = xml.find("ModelStructure/Outputs")
    u = next(e for e in outputs if svs[int(e.get("index")) - 1].get("name") == "u")
    deps = [svs[int(i) - 1].get("name") for i in u.get("dependencies").split()]
    assert sorted(deps) == sorted(INPUTS)


def test_design_method_enumeration(md, xml):
    td = next(t for t in md.typeDefinitions if t.name == "DesignMethod")
    assert td.type == "Enumeration"
    assert [(i.name, int(i.value)) for i in td.items] == DESIGN_ITEMS
    design = next(v for v in md.modelVariables if v.name == "design")
    assert design.type == "Enumeration" and design.declaredType.name == "DesignMethod"
    assert design.causality == "parameter" and design.variability == "fixed"
    assert int(design.start) == 3  # dlqr by default
    items = xml.findall(".//SimpleType[@name='DesignMethod']/Enumeration/Item")
    assert [(i.get("name"), int(i.get("value"))) for i in items] == DESIGN_ITEMS


def test_parameter_start_values_are_the_documented_defaults(md):
    start = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    expected = {
        "p1_re": -2, "p2_re": -2, "p3_re": -5, "p4_re": -5,
        "p1_im": 1, "p2_im": -1, "p3_im": 3, "p4_im": -3,
        "q1": 100, "q2": 20, "q3": 10, "q4": 1, "r": 1, "sample_period": 0.001,
        "manual_K1": 0, "manual_K2": 0, "manual_K3": 0, "manual_K4": 0,
        **h.TABLE2,
    }  # fmt: skip
    for name, value in expected.items():
        assert float(start[name]) == value, (name, start[name], value)
    assert start["u_max"] == "INF" and float(start["u_max"]) == float("inf")
