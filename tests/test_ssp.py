"""dist/RotaryInvertedPendulumLoop.ssp: schema-valid SSP 1.0, derived from the FMUs, and
fmpy's SSP master runs it to exactly the Python master's Jacobi run."""

import os
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from lxml import etree

import rip
from rip import master, paper, ssp

SCHEMA = os.path.join(os.path.dirname(fmpy.__file__), "ssp", "schema")
NS = ssp.NS


@pytest.fixture(scope="module")
def package(built_package):
    return built_package(ssp.SSP)


@pytest.fixture(scope="module")
def ssd(package):
    return etree.fromstring(package["SystemStructure.ssd"])


@pytest.fixture(scope="module")
def ssv(package):
    """The components' parameter sets, by component."""
    return {c: etree.fromstring(package[ssp.ssv_name(c)]) for c in ("plant", "controller")}


@pytest.mark.parametrize(
    "member, xsd", [("SystemStructure.ssd", "SystemStructureDescription.xsd"),
                    (ssp.ssv_name("plant"), "SystemStructureParameterValues.xsd"),
                    (ssp.ssv_name("controller"), "SystemStructureParameterValues.xsd")]
)
def test_valid_against_the_ssp_1_0_schema(package, member, xsd):
    schema = etree.XMLSchema(file=os.path.join(SCHEMA, xsd))
    doc = etree.fromstring(package[member])
    assert schema.validate(doc), schema.error_log
    assert doc.get("version") == "1.0"


def test_components_are_the_built_fmus(package, ssd):
    comps = {c.get("name"): c.get("source") for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)}
    assert comps == {"plant": "resources/RotaryInvertedPendulum.fmu",
                     "controller": "resources/StateFeedbackController.fmu"}
    # the build packs the FMUs it has just written
    assert package[comps["plant"]] == master.PLANT_FMU.read_bytes()
    assert package[comps["controller"]] == master.CONTROLLER_FMU.read_bytes()


def test_connectors_carry_the_fmus_types_and_units(ssd):
    fmus = {"plant": master.load(master.PLANT_FMU), "controller": master.load(master.CONTROLLER_FMU)}
    for comp in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        f = fmus[comp.get("name")]
        names = []
        for conn in comp.iterfind("ssd:Connectors/ssd:Connector", NS):
            var = f.variables[conn.get("name")]
            assert conn.get("kind") == var.causality
            (typ,) = list(conn)
            assert etree.QName(typ).localname == var.type
            assert typ.get("unit") == var.unit
            names.append(var.name)
        assert set(f.names("output")) <= set(names)  # every output is exposed
    units = {u.get("name") for u in ssd.iterfind("ssd:Units/ssc:Unit", NS)}
    assert {"V", "rad", "rad/s", "V2.s"} <= units


def test_connections_close_the_loop(ssd):
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)}
    assert conns == {("plant", s, "controller", s) for s in ("theta1", "theta2", "omega1", "omega2")} | {
        ("controller", "u", "plant", "u")}


def test_default_experiment_and_parameter_bindings(ssd):
    exp = ssd.find("ssd:DefaultExperiment", NS)
    assert float(exp.get("startTime")) == 0.0 and float(exp.get("stopTime")) == 10.0
    # bound per component (Ecos and libcosim ignore a system-level binding)
    assert ssd.find("ssd:System/ssd:ParameterBindings", NS) is None
    for comp in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        (binding,) = comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS)
        assert binding.get("source") == ssp.ssv_name(comp.get("name"))


def ssv_values(ssv):
    values = {}
    for component, doc in ssv.items():
        assert doc.get("name") == ssp.PARAMETER_SET
        for p in doc.iterfind("ssv:Parameters/ssv:Parameter", NS):
            (v,) = list(p)
            kind = etree.QName(v).localname
            values[f"{component}.{p.get('name')}"] = float(v.get("value")) if kind == "Real" else v.get("value")
    return values


def test_parameter_set_holds_the_papers_defaults(ssv):
    values = ssv_values(ssv)
    expected = {f"{c}.{k}": v for c, d in paper.ssp_parameters().items() for k, v in d.items()}
    # design = dlqr is the controller's start value: left out, as Ecos and libcosim cannot
    # read an ssv:Enumeration
    assert expected.pop("controller.design") == "dlqr"
    assert master.load(master.CONTROLLER_FMU).variables["design"].start == "3"
    assert values == expected
    assert values["plant.theta2_0"] == 0.1 and values["plant.J1"] == 0.00215058 and values["plant.g"] == 9.8
    assert [values[f"controller.q{i}"] for i in range(1, 5)] == [100, 20, 10, 1]
    for doc in ssv.values():
        assert doc.find(".//ssv:Enumeration", NS) is None


def test_a_design_other_than_the_start_value_is_an_enumeration_that_fmpy_applies(tmp_path):
    parameters = paper.ssp_parameters()
    parameters["controller"]["design"] = "pole_placement"
    path = ssp.write(tmp_path / "fsf.ssp", parameters=parameters)
    with zipfile.ZipFile(path) as zf:
        doc = etree.fromstring(zf.read(ssp.ssv_name("controller")))
        schema = etree.XMLSchema(file=os.path.join(SCHEMA, "SystemStructureParameterValues.xsd"))
        assert schema.validate(doc), schema.error_log
    (enum,) = doc.iterfind(".//ssv:Enumeration", NS)
    assert enum.get("value") == "pole_placement"
    ours = rip.simulate(ordering="jacobi", stop_time=0.1, step=1e-3, plant_parameters=parameters["plant"],
                        controller_parameters=parameters["controller"])
    theirs = simulate_ssp(str(path), stop_time=0.1, step_size=1e-3, parameter_set=ssp.fmpy_parameter_set(path))
    n = min(len(theirs), len(ours.time) - 1)  # simulate_ssp: row k holds the values at t_k+1
    np.testing.assert_array_equal(theirs["controller.u"][:n], ours.controller["u"][1 : n + 1])
    dlqr = rip.simulate(ordering="jacobi", stop_time=0.1, step=1e-3)
    assert np.abs(ours.controller["u"] - dlqr.controller["u"]).max() > 0.1  # another design ran


def test_parameters_for_an_unknown_component_are_refused(tmp_path):
    with pytest.raises(ValueError, match="observer"):
        ssp.write(tmp_path / "x.ssp", parameters={"observer": {"a": 1.0}})


def test_writer_is_deterministic(tmp_path):
    a, b = ssp.write(tmp_path / "a.ssp"), ssp.write(tmp_path / "b.ssp")
    assert a.read_bytes() == b.read_bytes()


@pytest.fixture(scope="module")
def ssp_run():
    """fmpy's SSP master, 10 s at 1 ms, with the SSP's own parameter set."""
    return simulate_ssp(str(ssp.SSP), stop_time=10.0, step_size=1e-3, parameter_set=ssp.fmpy_parameter_set(ssp.SSP))


@pytest.fixture(scope="module")
def jacobi_run():
    p = paper.ssp_parameters()
    return rip.simulate(ordering="jacobi", stop_time=10.0, step=1e-3, plant_parameters=p["plant"],
                        controller_parameters=p["controller"])


def test_ssp_run_equals_the_jacobi_run_bitwise(ssp_run, jacobi_run):
    # simulate_ssp labels a row with the step's start time but records the values at its
    # end, and accumulates t += h, so its `while time < stop_time` takes one step more.
    n = len(jacobi_run.time) - 1
    assert len(ssp_run) == n + 1
    np.testing.assert_array_equal(ssp_run["time"][:n], jacobi_run.time[:-1])
    ours = jacobi_run.columns()
    for name in ssp_run.dtype.names[1:]:
        comp, var = name.split(".")
        if comp == "controller" and var in master.STATE:
            expected = ours[f"plant.{var}"]  # inputs after the copy = the plant's outputs
        elif name == "plant.u":
            expected = ours["controller.u"]
        else:
            expected = ours[name]
        np.testing.assert_array_equal(ssp_run[name][:n], expected[1:], err_msg=name)


def test_ssp_run_balances_the_pendulum(ssp_run):
    assert np.abs(ssp_run["plant.theta2"]).max() <= 0.1 + 1e-3
    final = [ssp_run[f"plant.{s}"][-1] for s in master.STATE]
    assert np.abs(final).max() < 1e-6


def test_ssp_without_parameter_set_runs_the_fmu_defaults_which_are_the_papers(ssp_run):
    defaults = simulate_ssp(str(ssp.SSP), stop_time=1.0, step_size=1e-3)
    n = len(defaults)
    for name in defaults.dtype.names:
        np.testing.assert_array_equal(defaults[name], ssp_run[name][:n], err_msg=name)


@pytest.mark.parametrize("argv, message", [
    (["--reference", "x.fmu"], "--reference is the arm reference FMU of the tracking loop: give --tracking too"),
    (["--plant", "missing.fmu"], "--plant missing.fmu: no such file"),
    (["--tracking", "--reference", "missing.fmu"], "--reference missing.fmu: no such file"),
])
def test_the_command_line_refuses_an_option_it_would_not_use_and_a_missing_fmu(tmp_path, capsys, argv, message):
    out = tmp_path / "loop.ssp"
    with pytest.raises(SystemExit) as e:
        ssp.main([*argv, "--out", str(out)])
    assert e.value.code == 2 and message in capsys.readouterr().err and not out.exists()
