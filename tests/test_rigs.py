"""Rig presets (rip.rigs, docs/rigs.md): each loads from its SSP in fmpy, the native engine and
Ecos and runs the same loop; the QUBE-Servo 2 linearization equals the one written here from
its published parameters with the courseware's textbook formulas; --rig balances the rig
within its voltage limit."""

import re
import subprocess
import sys

import numpy as np
import pytest

import engines
import rip
from rip import rigs, ssp

# Quanser's published QUBE-Servo 2 values (courseware parameter file)
RM, KT, KM = 8.4, 0.042, 0.042
MR, LR, MP, LP = 0.095, 0.085, 0.024, 0.129
DR, DP, G = 0.0015, 0.0005, 9.81


def quanser_linear_model():
    """The courseware's linear model of the rotary pendulum (pendulum angle alpha positive the
    other way, so alpha = -theta2), voltage input."""
    jr, jp = MR * LR**2 / 12, MP * LP**2 / 12
    jt = jr * jp + MP * (LP / 2) ** 2 * jr + jp * MP * LR**2
    a = np.array([
        [0, 0, jt, 0],
        [0, 0, 0, jt],
        [0, MP**2 * (LP / 2) ** 2 * LR * G, -(jp + MP * LP**2 / 4) * DR, -MP * LP * LR * DP / 2],
        [0, MP * G * LP * (jr + MP * LR**2) / 2, -MP * LP * LR * DR / 2, -(jr + MP * LR**2) * DP],
    ]) / jt
    b = np.array([0, 0, jp + MP * LP**2 / 4, MP * LP * LR / 2]) / jt
    a[2, 2] -= KT * KM / RM * b[2]
    a[3, 2] -= KT * KM / RM * b[3]
    b = KT / RM * b
    flip = np.diag([1, -1, 1, -1])  # alpha = -theta2
    return flip @ a @ flip, flip @ b


def test_the_qube_servo_2_linearization_equals_the_published_model(new_plant):
    plant = new_plant()
    plant.initialize(**rigs.RIGS["qube-servo-2"].plant)
    a = np.array(plant.get(*[f"A_{i}_{j}" for i in range(1, 5) for j in range(1, 5)])).reshape(4, 4)
    b = np.array(plant.get(*[f"B_{i}" for i in range(1, 5)]))
    want_a, want_b = quanser_linear_model()
    np.testing.assert_allclose(a, want_a, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b, want_b, rtol=1e-12, atol=1e-12)


def test_the_srv02_gearbox_folds_into_the_motor_constants():
    p = rigs.RIGS["srv02-rotpen"].physical
    assert p["Kt"] == pytest.approx(0.90 * 0.69 * 70 * 7.68e-3, rel=1e-15)
    assert p["Kb"] == pytest.approx(70 * 7.68e-3, rel=1e-15)


@pytest.mark.parametrize("name", list(rigs.RIGS))
def test_each_parameter_set_reads_back_as_its_preset(name):
    plant, controller = rigs.parameters(rigs.RIGS_DIR / f"{name}.ssv")
    assert plant == rigs.RIGS[name].plant and controller == rigs.RIGS[name].controller
    # the design model is the rig: every physical parameter equal in both FMUs
    assert {k: plant[k] for k in rigs.PHYSICAL} == {k: controller[k] for k in rigs.PHYSICAL}


STOP = 2.0
SIGNALS = ("plant.theta1", "plant.theta2", "plant.omega1", "plant.omega2")


@pytest.mark.parametrize("name", [n for n in rigs.RIGS if n != "paper"])
def test_each_rig_ssp_runs_alike_in_ecos_the_native_engine_and_fmpy(name):
    """The rig's SSP, loaded with its bound parameter sets by Ecos, by the native engine and by
    fmpy's SSP master, runs the loop that rip.simulate(rig=NAME) runs from the preset table."""
    import rip_cosim
    from fmpy.ssp.simulation import simulate_ssp

    path = rigs.RIGS_DIR / f"{name}.ssp"
    preset = rip.simulate(ordering="jacobi-ivp", stop_time=STOP, rig=name)
    ours = engines.master_columns(preset)
    ecos = engines.run_ecos(path, STOP, 1e-3, parameter_set=ssp.PARAMETER_SET)
    for s in SIGNALS:
        assert np.max(np.abs(ecos[s] - ours[s])) <= 1e-10 * max(1.0, np.max(np.abs(ours[s]))), s
    # the native engine from the SSP = the fmpy master from the preset, bit for bit
    raw = rip_cosim.System.from_ssp(str(path)).run(STOP, 1e-3, "jacobi-ivp")
    table = np.frombuffer(raw["values"], dtype=np.float64).reshape(raw["rows"], len(raw["columns"]))
    cols = preset.columns()
    for s in SIGNALS:
        np.testing.assert_array_equal(table[:, raw["columns"].index(s)], cols[s], err_msg=s)
    # fmpy's own SSP master (Jacobi from zero connectors: its own ordering) with the bound sets
    theirs = simulate_ssp(str(path), stop_time=STOP, step_size=1e-3, parameter_set=ssp.fmpy_parameter_set(path))
    jacobi = rip.simulate(ordering="jacobi", stop_time=STOP, rig=name)
    n = min(len(theirs), len(jacobi.time) - 1)  # simulate_ssp: row k holds the values at t_k+1
    np.testing.assert_array_equal(theirs["controller.u"][:n], jacobi.controller["u"][1 : n + 1])
    # the rig's own LQR design catches it from the default x0 = [0, 0.1, 0, 0]
    assert abs(ours["plant.theta2"][-1]) < 0.02


def test_the_rig_sets_the_plant_and_the_design_model_and_set_overrides_it():
    result = rip.simulate(rig="qube-servo-2", stop_time=0.01, plant_parameters={"b1": 0.002})
    assert result.parameters["plant.Rm"] == 8.4 and result.parameters["controller.Rm"] == 8.4
    assert result.parameters["plant.u_sat"] == 10.0 and result.parameters["controller.u_max"] == 10.0
    assert result.parameters["plant.encoder_counts"] == 2048
    assert result.parameters["plant.b1"] == 0.002 and result.parameters["controller.b1"] == 0.0015
    assert result.settings["rig"] == "qube-servo-2"


def test_an_unknown_rig_is_refused_with_the_close_names():
    with pytest.raises(ValueError, match="qube-servo-2"):
        rigs.parameters("qube-servo2")
    done = subprocess.run([sys.executable, "-m", "rip", "--rig", "qube-servo2"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "did you mean qube-servo-2" in done.stderr and "Traceback" not in done.stderr


MASS = '<ssv:Real value="0.024"/>'
PLANT_MASS = '<ssv:Parameter name="plant.m2">\n      '  # what the plant's mass follows
BAD_VALUES = [
    ('<ssv:Real value="abc"/>', "parameter 'plant.m2': Real value='abc' is not a number"),
    ('<ssv:Real/>', "parameter 'plant.m2': its Real element has no value attribute"),
    ('<ssv:Integer value="1.5"/>', "parameter 'plant.m2': Integer value='1.5' is not a whole number"),
    ('<ssv:String value="heavy"/>', "parameter 'plant.m2' has a String value; only Real, Integer and Boolean"),
    (MASS + MASS, "parameter 'plant.m2' must hold one Real, Integer or Boolean value, not 2 elements"),
    ("", "parameter 'plant.m2' must hold one Real, Integer or Boolean value, not 0 elements"),
]


@pytest.mark.parametrize("value, message", BAD_VALUES)
def test_a_bad_value_in_a_parameter_set_is_refused_naming_the_parameter(tmp_path, value, message):
    text = (rigs.RIGS_DIR / "qube-servo-2.ssv").read_text()
    assert text.count(PLANT_MASS + MASS) == 1
    path = tmp_path / "edited.ssv"
    path.write_text(text.replace(PLANT_MASS + MASS, PLANT_MASS + value))
    with pytest.raises(ValueError, match=re.escape(f"rig {path}: {message}")):
        rigs.parameters(path)


def test_a_comment_beside_a_value_is_not_a_value(tmp_path):
    text = (rigs.RIGS_DIR / "qube-servo-2.ssv").read_text()
    path = tmp_path / "commented.ssv"
    path.write_text(text.replace(PLANT_MASS + MASS, PLANT_MASS + '<!-- weighed --><ssv:Real value="0.025"/>'))
    assert rigs.parameters(path)[0]["m2"] == 0.025


def test_the_cli_balances_the_qube_servo_2_within_its_voltage_limit(tmp_path):
    done = subprocess.run([sys.executable, "-m", "rip", "--rig", "qube-servo-2", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = (tmp_path / "report.md").read_text()
    assert "Quanser QUBE-Servo 2" in report and "qube2_rotpen_param.m" in report
    import pandas as pd

    data = pd.read_csv(tmp_path / "trajectory_dlqr.csv")
    assert np.max(np.abs(data["controller.u"])) <= 10.0
    assert data["plant.theta2"].iloc[0] == pytest.approx(0.1) and abs(data["plant.theta2"].iloc[-1]) < 1e-3
