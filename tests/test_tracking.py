"""ArmReference FMU (profiles against their closed forms, fmpy validation, errors), the
three-FMU tracking SSP (schema-valid, runs in fmpy to the master's Jacobi run bit for bit)
and tracking of a +-30 deg square wave with the pendulum balanced."""

import os

import fmpy
import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.validation import validate_fmu
from lxml import etree

import rip
from measured import note
from rip import master, ssp

REFERENCE = str(master.REFERENCE_FMU)
SCHEMA = os.path.join(os.path.dirname(fmpy.__file__), "ssp", "schema")
AMPLITUDE = np.radians(30.0)
# steady-state arm error at the end of each half period (3.5 s or more after a transition)
STEADY_STATE_BOUND = 2e-3  # rad, the settling band of the paper's metrics


PROFILES = {"constant": 0, "step": 1, "square": 2, "sine": 3, "smooth": 4}


def reference(profile, stop_time=10.0, **parameters):
    # fmpy's simulate_fmu takes an enumeration's value, not its item name
    res = fmpy.simulate_fmu(REFERENCE, stop_time=stop_time, output_interval=1e-2,
                            start_values={"profile": PROFILES[profile], **parameters}, output=["theta1_ref"])
    return res["time"], res["theta1_ref"]


def test_fmpy_validation_finds_no_problems():
    assert validate_fmu(REFERENCE) == []


def min_jerk(r):
    r = np.clip(r, 0, 1)
    return 10 * r**3 - 15 * r**4 + 6 * r**5


P = {"amplitude": 0.4, "period": 3.0, "offset": -0.1, "start_time": 0.5}


@pytest.mark.parametrize("profile, closed_form", [
    ("constant", lambda t: np.full_like(t, -0.1 + 0.4)),
    ("step", lambda t: np.where(t >= 0.5, 0.3, -0.1)),
    ("square", lambda t: np.where(t < 0.5, -0.1, -0.1 + 0.4 * np.where(np.mod(t - 0.5, 3.0) < 1.5, 1, -1))),
    ("sine", lambda t: np.where(t < 0.5, -0.1, -0.1 + 0.4 * np.sin(2 * np.pi * (t - 0.5) / 3.0))),
])
def test_profiles_are_their_closed_forms(profile, closed_form):
    t, y = reference(profile, **P)
    # away from the square wave's jumps, where a sample may fall on either side
    tau = np.mod(t - 0.5, 1.5)
    away = (np.minimum(tau, 1.5 - tau) > 1e-6) | (profile in ("constant", "sine"))
    np.testing.assert_allclose(y[away], closed_form(t)[away], rtol=1e-12, atol=1e-12)


def test_smooth_profile_is_the_square_wave_with_minimum_jerk_transitions():
    t, y = reference("smooth", transition_time=0.6, **P)
    tau = t - 0.5
    half = np.floor(tau / 1.5)
    level = np.where(np.mod(half, 2) == 0, 0.4, -0.4)
    previous = np.where(half <= 0, 0.0, -level)
    expected = np.where(tau < 0, -0.1, -0.1 + previous + (level - previous) * min_jerk((tau - 1.5 * half) / 0.6))
    np.testing.assert_allclose(y, expected, rtol=1e-12, atol=1e-12)
    # no jump: the steepest 1e-2 s of a 2 A transition rises at most the blend's peak slope 15/8 (2 A) / T
    assert np.abs(np.diff(y)).max() < 2 * 0.4 * 0.01 * 1.875 / 0.6 + 1e-9


@pytest.mark.parametrize("name, value", [("period", 0.0), ("transition_time", -1.0)])
def test_invalid_parameters_are_named(name, value):
    with pytest.raises(Exception):
        fmpy.simulate_fmu(REFERENCE, stop_time=1.0, start_values={name: value})
    with pytest.raises(master.SimulationError, match=name):
        rip.simulate(stop_time=0.01, reference_parameters={name: value})


# ---- the three-FMU SSP


@pytest.fixture(scope="module")
def package(built_package):
    return built_package(ssp.TRACKING_SSP)


def test_tracking_ssp_is_valid_against_the_ssp_1_0_schemas(package):
    ssd_schema = etree.XMLSchema(file=os.path.join(SCHEMA, "SystemStructureDescription.xsd"))
    ssv_schema = etree.XMLSchema(file=os.path.join(SCHEMA, "SystemStructureParameterValues.xsd"))
    ssd = etree.fromstring(package["SystemStructure.ssd"])
    assert ssd_schema.validate(ssd), ssd_schema.error_log
    ssvs = [n for n in package if n.endswith(".ssv")]
    assert ssp.ssv_name("reference") in ssvs
    for name in ssvs:
        doc = etree.fromstring(package[name])
        assert ssv_schema.validate(doc), (name, ssv_schema.error_log)


def test_tracking_ssp_names_all_connections(package):
    ssd = etree.fromstring(package["SystemStructure.ssd"])
    ns = ssp.NS
    comps = {c.get("name"): c.get("source") for c in ssd.iterfind("ssd:System/ssd:Elements/ssd:Component", ns)}
    assert comps == {"reference": "resources/ArmReference.fmu", "plant": "resources/RotaryInvertedPendulum.fmu",
                     "controller": "resources/StateFeedbackController.fmu"}
    conns = {(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.iterfind("ssd:System/ssd:Connections/ssd:Connection", ns)}
    assert conns == set(master.REFERENCE_CONNECTIONS)
    assert ("reference", "theta1_ref", "controller", "theta1_ref") in conns
    assert package["resources/ArmReference.fmu"] == master.REFERENCE_FMU.read_bytes()


def test_tracking_ssp_runs_in_fmpy_as_the_masters_jacobi_run():
    ours_ssp = simulate_ssp(str(ssp.TRACKING_SSP), stop_time=10.0, step_size=1e-3,
                            parameter_set=ssp.fmpy_parameter_set(ssp.TRACKING_SSP))
    p = rip.paper.ssp_parameters()
    run = rip.simulate(ordering="jacobi", stop_time=10.0, step=1e-3, plant_parameters=p["plant"],
                       controller_parameters=p["controller"], reference_parameters=ssp.TRACKING_REFERENCE)
    n = len(run.time) - 1
    cols = run.columns()
    for name in ("plant.theta1", "plant.theta2", "controller.u", "reference.theta1_ref"):
        np.testing.assert_array_equal(ours_ssp[name][:n], cols[name][1:], err_msg=name)
    # and it tracks: at the end of the first full half period (t = 9 s) the arm is at -30 deg
    k = np.searchsorted(run.time, 9.0 - 1e-9) - 1
    assert run.outputs["reference"]["theta1_ref"][k] == -ssp.TRACKING_REFERENCE["amplitude"]
    assert abs(run.plant["theta1"][k] + ssp.TRACKING_REFERENCE["amplitude"]) < 1e-2


# ---- tracking a +-30 deg square wave


SQUARE = {"profile": "square", "amplitude": AMPLITUDE, "period": 8.0, "start_time": 1.0}


@pytest.mark.parametrize("design", ["dlqr", "pole_placement"])
def test_square_wave_is_tracked_with_the_pendulum_balanced(design):
    run = rip.simulate(design=design, x0=(0, 0, 0, 0), stop_time=17.0, reference_parameters=SQUARE,
                       controller_parameters={"u_max": 10.0})
    t, theta1 = run.time, run.plant["theta1"]
    ref = run.outputs["reference"]["theta1_ref"]
    np.testing.assert_array_equal(run.controller["u"][:5], 0.0)  # at rest on the set-point before t = 1 s
    worst = 0.0
    for end in (5.0, 9.0, 13.0, 17.0):  # the end of each half period
        k = np.searchsorted(t, end - 1e-9) - 1
        worst = max(worst, abs(theta1[k] - ref[k]))
    assert worst < STEADY_STATE_BOUND, worst
    assert np.abs(run.plant["theta2"]).max() < 0.3  # balanced throughout
    note(f"tracking +-30 deg square ({design}): steady-state arm error (rad)", worst)
