"""Parameter identification (rip.identify, docs/identification.md) on data made with the
hardware-true plant: encoder quantization, measurement noise, Coulomb and viscous friction, a
driven run and a free swing. The oracle is the truth the data were made with."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

import rip
from rip import identify, rigs
from rip.identify import IdentificationError

RIG = "qube-servo-2"
# The Coulomb regularization's velocity scale: 1e-3 rad/s keeps a stuck joint's stiffness (and so
# each simulation) cheap; the data and the model share it.
OMEGA_C = 1e-3
HARDWARE = {"noise_std_1": 1.5e-3, "noise_std_2": 1.5e-3, "tau_c1": 1e-3, "omega_c": OMEGA_C}
TRUE = {"b1": rigs.RIGS[RIG].physical["b1"], "b2": rigs.RIGS[RIG].physical["b2"], "tau_c1": 1e-3}
HANGING = np.pi


def square(volts, period):
    return lambda t: volts if (t % period) < period / 2 else -volts


def runs(seed, duration=4.0, rate=50.0):
    driven = identify.synthesize(duration, rate, rig=RIG, plant_parameters=HARDWARE, voltage=square(2.0, 2.0),
                                 x0=(0, HANGING, 0, 0), seed=seed)
    swing = identify.synthesize(duration, rate, rig=RIG, plant_parameters=HARDWARE,
                                x0=(0, HANGING - 1.0, 0, 0), seed=seed + 1000)
    driven.name, swing.name = "driven", "swing"
    return [driven, swing]


def fit(data, free=("b1", "b2", "tau_c1"), **kw):
    kw.setdefault("plant_parameters", {"omega_c": OMEGA_C})
    return identify.fit(data, list(free), rig=RIG, fit_initial_state=True, **kw)


def test_the_true_parameters_lie_in_the_95_percent_intervals_in_90_percent_of_50_trials(measured):
    inside = {name: 0 for name in TRUE}
    trials = 50
    for seed in range(trials):
        f = fit(runs(seed))
        assert f.converged, f.message
        for name, true in TRUE.items():
            low, high = f.intervals[name]
            inside[name] += low <= true <= high
    for name, count in inside.items():
        measured[f"identify: 95 % interval coverage of {name} in {trials} trials"] = count / trials
        assert count >= 0.9 * trials, inside
    # and the intervals are informative, not wide enough to hold anything
    f = fit(runs(0))
    for name, true in TRUE.items():
        low, high = f.intervals[name]
        assert high - low < 0.2 * true, (name, low, high)


def test_the_estimates_converge_as_the_data_grow():
    errors = []
    for duration in (2.0, 4.0, 8.0):
        f = fit(runs(7, duration=duration))
        errors.append(max(f.standard_errors[n] / TRUE[n] for n in TRUE))
        for n in TRUE:
            assert abs(f.estimates[n] - TRUE[n]) <= 4 * f.standard_errors[n], (duration, n, f.estimates[n])
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 0.6 * errors[0], errors


def test_the_native_and_fmpy_engines_give_the_same_fit_bit_for_bit():
    data = runs(3, duration=2.0, rate=20.0)
    native = fit(data, free=("b2",), engine="native")
    reference = fit(data, free=("b2",), engine="fmpy")
    assert native.estimates == reference.estimates
    assert native.cost == reference.cost and native.standard_errors == reference.standard_errors


def test_a_free_arm_with_dominant_coulomb_friction_is_fitted_within_2_percent(measured):
    """No motor (Kt = Kb = 0), the pendulum released 30 deg from hanging, 20 Hz for 40 s: the
    Coulomb friction of both joints, not the viscous one, takes the swing's energy."""
    truth = {"Kt": 0.0, "Kb": 0.0, "b1": 1e-6, "b2": 1e-7, "tau_c1": 3e-5, "tau_c2": 1e-5, "omega_c": OMEGA_C,
             "noise_std_1": 1e-3, "noise_std_2": 1e-3}
    data = identify.synthesize(40.0, 20.0, rig=RIG, plant_parameters=truth, x0=(0, HANGING - np.radians(30), 0, 0),
                               seed=5)
    held = {k: truth[k] for k in ("Kt", "Kb", "b1", "omega_c")}
    f = identify.fit([data], ["tau_c1=1e-4", "tau_c2=1e-4", "b2=1e-6:0:1e-3"], rig=RIG, plant_parameters=held,
                     fit_initial_state=True)
    assert f.converged, f.message
    for name in ("tau_c1", "tau_c2"):
        error = abs(f.estimates[name] / truth[name] - 1)
        measured[f"identify: free arm, relative error of {name}"] = error
        assert error < 0.02, (name, f.estimates[name])


def test_parameters_the_data_cannot_tell_apart_are_reported_with_their_combination():
    """Kt and Rm enter the model only through Kt/Rm and Kb Kt/Rm: with Kb held they cannot both
    be fitted, and the report says so, naming the combination."""
    data = runs(2, duration=2.0)
    f = fit(data, free=("Kt", "Rm"))
    text = " ".join(f.warnings)
    assert "cannot tell apart" in text and "Kt" in text and "Rm" in text and "Kt/Rm" in text, f.warnings
    clean = fit(data, free=("Kt",))
    assert not any("tell apart" in w for w in clean.warnings), clean.warnings


def test_a_model_that_lacks_a_term_is_reported_by_its_residual():
    """Data with Coulomb friction fitted by a model without it: the residuals are not white."""
    data = runs(4, duration=4.0)
    f = identify.fit(data, ["b1", "b2"], rig=RIG, plant_parameters={"omega_c": OMEGA_C, "tau_c1": 0.0},
                     fit_initial_state=True)
    assert any("structure the model lacks" in w for w in f.warnings), f.warnings
    good = fit(data)
    assert not any("structure" in w for w in good.warnings), good.warnings


def test_a_parameter_the_angles_do_not_depend_on_is_reported_as_undetermined_in_strict_json(tmp_path):
    """m1 does not enter the model: the fit warns, and estimates.json, strict JSON, has null for
    its standard error and its interval (a JSON reader refuses Infinity)."""
    f = identify.fit(runs(3, duration=1.0), ["m1"], rig=RIG, plant_parameters={"omega_c": OMEGA_C})
    assert any("m1 does not change the simulated angles" in w for w in f.warnings), f.warnings
    identify.write_outputs(f, tmp_path)

    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")

    estimates = json.loads((tmp_path / "estimates.json").read_text(), parse_constant=refuse)
    assert estimates["standard_errors"] == {"m1": None}
    assert estimates["confidence_intervals_95"] == {"m1": [None, None]}
    assert estimates["estimates"]["m1"] == f.estimates["m1"]


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_a_bad_evaluation_limit_is_refused_naming_it(bad):
    with pytest.raises(IdentificationError, match=f"max_evaluations = {bad!r}: must be a whole number >= 1"):
        fit(runs(1, duration=0.5), max_evaluations=bad)


@pytest.mark.parametrize("free, held, message", [
    (("b1=0.001:2:0",), {}, "--fit b1: the lower bound 2 must be below the upper bound 0"),
    (("b1=5:0:1",), {}, "--fit b1: start 5 must be finite and within the bounds [0, 1]"),
    (("b1",), {"b1": 0.1}, "--fit b1: --set plant.b1 holds it at 0.1; to start the fit there, give --fit b1=0.1"),
])
def test_a_free_parameter_with_bad_bounds_or_one_held_by_set_is_refused(free, held, message):
    with pytest.raises(IdentificationError, match=re.escape(message)):
        fit(runs(1, duration=0.5), free=free, plant_parameters=held)


def test_an_output_that_cannot_be_written_is_an_error_without_a_traceback(tmp_path, capsys):
    blocker = tmp_path / "a file"
    blocker.write_text("")
    assert identify.main(["synthesize", "--duration", "1", "--out", str(blocker / "run.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(blocker) in err and "Traceback" not in err, err


def test_an_offset_that_is_not_a_number_is_refused_naming_it(tmp_path, capsys):
    data = tmp_path / "run.csv"
    data.write_text("time,theta1\n0,0\n0.1,0\n0.2,0\n")
    with pytest.raises(SystemExit) as e:
        identify.main(["identify", "--data", str(data), "--fit", "b1", "--offset", "theta1=abc",
                       "--out", str(tmp_path / "out")])
    assert e.value.code == 2 and "--offset theta1=abc: VALUE must be a number" in capsys.readouterr().err


def test_a_numpy_whole_number_is_an_evaluation_limit():
    assert fit(runs(1, duration=0.5), free=("b1",), max_evaluations=np.int64(1)).evaluations >= 1


def test_a_fit_that_stops_early_says_so():
    f = fit(runs(1, duration=2.0), free=("b1=0.01", "b2=0.01"), max_evaluations=2)
    assert not f.converged
    assert any("without converging" in w for w in f.warnings), f.warnings


def test_columns_are_mapped_with_sign_unit_offset_hanging_and_wrapping(tmp_path):
    m = runs(6, duration=2.0)[1]
    phi = -np.degrees(m.angles["theta1"]) + 12.5  # the user's arm angle: flipped, in degrees, offset
    alpha = np.degrees(np.angle(np.exp(1j * (m.angles["theta2"] - np.pi))))  # from hanging, wrapped
    path = tmp_path / "rig.csv"
    table = np.column_stack([m.time, phi, alpha, m.u])
    np.savetxt(path, table, delimiter=",", header="t,phi,alpha,volts", comments="", fmt="%.17g")
    read = identify.read_csv(path, columns={"theta1": "-phi", "theta2": "alpha", "u": "volts"}, degrees=True,
                             offsets={"theta1": 12.5}, hanging=True, wrapped=True)
    np.testing.assert_allclose(read.angles["theta1"], m.angles["theta1"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(read.angles["theta2"], m.angles["theta2"], rtol=0, atol=1e-12)
    assert read.has_u


@pytest.mark.parametrize("content, reason", [
    ("", "empty"),
    ("time,theta1\n", "no rows"),
    ("time,phi\n0,0\n0.1,0\n0.2,0\n", "no angle column"),
    ("time,theta1\n0,0\n0.2,0\n0.1,0\n", "time must increase"),
    ("time,theta1\n0,0\n0.1,nan\n0.2,0\n", "not a finite number"),
    ("seconds,theta1\n0,0\n0.1,0\n0.2,0\n", "no time column"),
])
def test_bad_files_get_a_clear_error_and_no_traceback(tmp_path, content, reason):
    path = tmp_path / "run.csv"
    path.write_text(content)
    with pytest.raises(IdentificationError, match=reason):
        identify.read_csv(path)
    done = subprocess.run([sys.executable, "-m", "rip", "identify", "--data", str(path), "--fit", "b1",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and reason in done.stderr and "Traceback" not in done.stderr, done.stderr


@pytest.mark.parametrize("argv, message", [
    (["--duration", "inf"], "duration = inf: must be a finite number of s > 0"),
    (["--duration", "-1"], "duration = -1.0: must be a finite number of s > 0"),
    (["--rate", "0"], "rate = 0.0: must be a finite number of Hz > 0"),
    (["--rate", "nan"], "rate = nan: must be a finite number of Hz > 0"),
    (["--duration", "0.01"], "duration = 0.01 s at rate = 20 Hz: 1 samples, must be 2 to 1e+07"),
    (["--duration", "1e9", "--rate", "1e9"], "samples, must be 2 to 1e+07"),
    (["--square", "1", "0"], "--square 1 0: the PERIOD must be a finite number of s > 0"),
])
def test_a_synthetic_run_of_no_length_or_of_no_end_is_refused_naming_the_option(tmp_path, capsys, argv, message):
    out = tmp_path / "run.csv"
    try:
        status = identify.main(["synthesize", *argv, "--out", str(out)])
    except SystemExit as e:
        status = e.code
    assert status == 2 and message in capsys.readouterr().err and not out.exists()


def test_a_missing_mapped_column_names_the_close_ones(tmp_path):
    path = tmp_path / "run.csv"
    path.write_text("time,theta_arm\n0,0\n0.1,0\n0.2,0\n")
    with pytest.raises(IdentificationError, match="theta_arm"):
        identify.read_csv(path, columns={"theta1": "theta_am"})


def test_the_command_line_fits_a_csv_and_writes_what_it_promises(tmp_path):
    """synthesize -> identify -> the parameter set loads as a rig -> validate reads the same cost."""
    csv = tmp_path / "swing.csv"
    run = [sys.executable, "-m", "rip"]
    done = subprocess.run(run + ["synthesize", "--rig", RIG, "--set", "plant.omega_c=1e-3",
                                 "--set", "plant.noise_std_2=1e-3", "--x0", "0", "2.6", "0", "0", "--duration", "5",
                                 "--rate", "50", "--square", "1.5", "2", "--out", str(csv)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "fit"
    done = subprocess.run(run + ["identify", "--data", str(csv), "--rig", RIG, "--set", "plant.omega_c=1e-3",
                                 "--fit", "b2=0.001:0:0.1", "--fit", "b1", "--fit-initial-state", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    estimates = json.loads((out / "estimates.json").read_text())
    assert set(estimates["estimates"]) >= {"b1", "b2"} and estimates["converged"]
    assert abs(estimates["estimates"]["b2"] / rigs.RIGS[RIG].physical["b2"] - 1) < 0.05
    for key in ("standard_errors", "confidence_intervals_95", "correlation", "cost_rad2", "fit_percent"):
        assert key in estimates
    assert (out / "fit.png").stat().st_size > 10_000 and "FIT" in done.stdout.upper()
    plant, controller = rigs.parameters(out / "identified.ssv")
    assert plant["b2"] == estimates["estimates"]["b2"] and controller["b2"] == plant["b2"]
    assert plant["u_sat"] == controller["u_max"] == 10.0
    # validate with the identified set reproduces the fit's cost (same model, no fit)
    val = tmp_path / "validate"
    done = subprocess.run(run + ["validate", "--data", str(csv), "--rig", str(out / "identified.ssv"),
                                 "--out", str(val)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads((val / "estimates.json").read_text())["estimates"] == {}


def test_non_uniform_sampling_is_fitted_as_well():
    """Samples at irregular instants (jittered 50 Hz, as a USB logger delivers them): each step of
    the model is the interval to the next sample."""
    rng = np.random.default_rng(8)
    times = np.cumsum(np.r_[0.0, rng.uniform(0.01, 0.03, 300)])
    assert np.ptp(np.diff(times)) > 0.015
    data = [identify.synthesize(times=times, rig=RIG, plant_parameters=HARDWARE, voltage=square(2.0, 2.0),
                                x0=(0, HANGING, 0, 0), seed=9)]
    f = fit(data)
    assert f.converged, f.message
    for name, true in TRUE.items():
        low, high = f.intervals[name]
        assert low <= true <= high and high - low < 0.2 * true, (name, low, high)


def test_the_identified_parameter_set_runs_in_an_ssp(tmp_path):
    """identified.ssv's values, bound to the loop's components in an SSP, run on the native
    engine as the same values given to rip.simulate."""
    import rip_cosim

    from rip import paper, ssp

    f = fit(runs(5, duration=2.0), free=("b2",))
    identify.write_outputs(f, tmp_path)
    plant, controller = rigs.parameters(tmp_path / "identified.ssv")
    loop = paper.ssp_parameters()
    loop["plant"].update(plant)
    loop["controller"].update(controller)
    path = ssp.write(tmp_path / "identified.ssp", parameters=loop)
    raw = rip_cosim.System.from_ssp(str(path)).run(1.0, 1e-3, "gauss-seidel")
    table = np.frombuffer(raw["values"], dtype=np.float64).reshape(raw["rows"], len(raw["columns"]))
    ref = rip.simulate(stop_time=1.0, plant_parameters=loop["plant"], controller_parameters=loop["controller"])
    np.testing.assert_array_equal(table[:, raw["columns"].index("plant.theta2")], ref.plant["theta2"])
    assert ref.parameters["plant.b2"] == f.estimates["b2"]
