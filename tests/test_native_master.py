"""The native master (cosim/, Python extension rip_cosim, engine="native") against the
fmpy master (rip.fmpy_master), the reference: the same FMUs, the same FMI calls in the same
order, so the same trajectories bit for bit; its SSP reading, its CLI and its errors."""

import subprocess
import zipfile

import numpy as np
import pytest
import rip_cosim  # built and installed into .venv by ./scripts/build

import rip
from rip import master, metrics, paper, ssp
from rip.native import Loop

CLI = master.ROOT / "target" / "release" / "cosim"
GAIN_NAMES = [f"controller.K{i}" for i in range(1, 5)]  # K1..K4 (K5 is the LQI integral gain)


def assert_same_run(fmpy_run, native_run, same_settings=True):
    """Every recorded array, the gains and every calculated parameter, bit for bit."""
    np.testing.assert_array_equal(native_run.time, fmpy_run.time)
    for part in ("plant", "controller"):
        ours, ref = getattr(native_run, part), getattr(fmpy_run, part)
        assert ours.dtype.names == ref.dtype.names
        for name in ref.dtype.names:
            np.testing.assert_array_equal(ours[name], ref[name], err_msg=f"{part}.{name}")
    np.testing.assert_array_equal(native_run.gains, fmpy_run.gains)
    np.testing.assert_array_equal(native_run.closed_loop_poles, fmpy_run.closed_loop_poles)
    assert native_run.calculated == fmpy_run.calculated
    assert native_run.parameters == fmpy_run.parameters
    np.testing.assert_array_equal(native_run.set_point, fmpy_run.set_point)
    assert native_run.log == fmpy_run.log  # the FMUs' messages, labelled alike
    if same_settings:
        assert native_run.settings == fmpy_run.settings


@pytest.fixture(scope="module")
def loop():
    return Loop()


@pytest.mark.parametrize("ordering", master.ORDERINGS)
def test_native_equals_fmpy_bit_for_bit(ordering):
    fmpy_run = rip.simulate(ordering=ordering)
    native_run = rip.simulate(ordering=ordering, engine="native")
    assert_same_run(fmpy_run, native_run)
    assert np.abs(native_run.state[-1]).max() < 1e-6  # and it is the balanced paper loop


def test_native_equals_fmpy_with_saturation_and_changed_parameters():
    scenario = dict(design="pole_placement", poles=(-3 + 1j, -3 - 1j, -6 + 2j, -6 - 2j), x0=(0.1, 0.25, 0, -0.5),
                    plant_parameters={"m2": 0.025, "b1": 1e-4}, controller_parameters={"u_max": 6.0},
                    stop_time=3.0, step=2e-3)
    fmpy_run = rip.simulate(**scenario)
    native_run = rip.simulate(**scenario, engine="native")
    assert np.abs(native_run.controller["u"]).max() == 6.0  # the limit is active
    assert_same_run(fmpy_run, native_run)


def test_the_ordering_matters_natively_as_in_fmpy(loop):
    """Jacobi differs from Gauss-Seidel (one step of delay); jacobi-ivp starts with u(t0)."""
    gs, jacobi, ivp = (loop.run(stop_time=0.05, ordering=o) for o in ("gauss-seidel", "jacobi", "jacobi-ivp"))
    x0 = gs.state[0]
    np.testing.assert_allclose(gs.controller["u"][0], -gs.gains @ x0, rtol=1e-14)
    assert jacobi.controller["u"][0] == 0.0 and jacobi.controller["u"][1] == 0.0
    assert ivp.controller["u"][0] == gs.controller["u"][0]
    assert ivp.plant["theta2"][1] == gs.plant["theta2"][1]  # the first step with u(t0) in both
    assert not np.array_equal(ivp.plant["theta2"], gs.plant["theta2"])


def test_run_batch_equals_runs_one_by_one(loop):
    scenarios = [dict(q=(1, 1, 1, 1)), dict(q=(100, 20, 10, 1), x0=(0, 0.2, 0, 0)),
                 dict(design="pole_placement", plant_parameters={"Rm": 2.8})]
    batch = loop.run_batch(scenarios, stop_time=2.0)
    assert len(batch) == 3
    for s, run in zip(scenarios, batch, strict=True):
        assert_same_run(loop.run(stop_time=2.0, **s), run)
    # and against the reference engine for one of them
    assert_same_run(rip.simulate(stop_time=2.0, **scenarios[1]), batch[1])



@pytest.mark.parametrize("ordering", master.ORDERINGS)
def test_recording_what_the_metrics_need_gives_the_same_values(loop, ordering):
    """record= reads less (sweeps record rip.metrics.NEEDS) but changes no value: the recorded
    outputs equal those of a run recording every output, and of the fmpy engine, bit for bit."""
    scenarios = [dict(q=(100, 20, 10, 1)), dict(design="pole_placement", controller_parameters={"u_max": 5.0})]
    few = loop.run_batch(scenarios, stop_time=2.0, ordering=ordering, record=metrics.NEEDS)
    every = loop.run_batch(scenarios, stop_time=2.0, ordering=ordering)
    reference = rip.simulate(stop_time=2.0, ordering=ordering, **scenarios[1])
    for f, e in zip(few, every, strict=True):
        assert set(f.plant.dtype.names) == {"theta1", "theta2", "omega1", "omega2"}
        assert set(f.controller.dtype.names) == {"u", "effort", "cost"}
        np.testing.assert_array_equal(f.time, e.time)
        for name in metrics.NEEDS:
            part, var = name.split(".")
            np.testing.assert_array_equal(getattr(f, part)[var], getattr(e, part)[var], err_msg=name)
        np.testing.assert_array_equal(f.gains, e.gains)
    for name in metrics.NEEDS:
        part, var = name.split(".")
        np.testing.assert_array_equal(getattr(few[1], part)[var], getattr(reference, part)[var], err_msg=name)
    assert metrics.compute(few[1]) == metrics.compute(reference)



@pytest.mark.parametrize("ordering", master.ORDERINGS)
def test_a_set_point_step_natively_equals_fmpy(ordering):
    """The master sets theta1_ref itself at every point (rip_cosim step_inputs): the same calls."""
    scenario = dict(design="pole_placement", x0=(0, 0, 0, 0), stop_time=4.0, set_point=(0.5, 1.0),
                    controller_parameters={"theta1_ref": 0.1}, ordering=ordering)
    fmpy_run = rip.simulate(**scenario)
    native_run = rip.simulate(**scenario, engine="native")
    assert_same_run(fmpy_run, native_run)
    i = int(np.searchsorted(native_run.time, 1.0 - 1e-12))
    assert np.all(native_run.set_point[:i] == 0.1) and np.all(native_run.set_point[i:] == 0.5)
    assert abs(native_run.plant["theta1"][-1] - 0.5) < 0.05  # the arm went there


@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi"])
def test_an_arm_reference_fmu_natively_equals_fmpy(ordering):
    scenario = dict(design="dlqr", x0=(0, 0, 0, 0), stop_time=3.0, ordering=ordering,
                    reference_parameters={"profile": "square", "amplitude": 0.3, "period": 2.0, "start_time": 0.5})
    fmpy_run = rip.simulate(**scenario)
    native_run = rip.simulate(**scenario, engine="native")
    assert_same_run(fmpy_run, native_run)
    np.testing.assert_array_equal(native_run.outputs["reference"]["theta1_ref"],
                                  fmpy_run.outputs["reference"]["theta1_ref"])
    assert set(native_run.set_point) == {0.0, 0.3, -0.3}


def test_step_inputs_are_checked(loop):
    with pytest.raises(rip_cosim.CosimError, match=r"controller\.theta1: a step input cannot also be connected"):
        loop.system.run(0.01, 1e-3, step_inputs=[("controller.theta1", 0.0, 1.0, 0.0)])
    with pytest.raises(rip_cosim.CosimError, match=r"controller\.q1: a step input must be a Real input"):
        loop.system.run(0.01, 1e-3, step_inputs=[("controller.q1", 0.0, 1.0, 0.0)])
    with pytest.raises(rip_cosim.CosimError, match="there is no component"):
        loop.system.run(0.01, 1e-3, step_inputs=[("arm.theta1_ref", 0.0, 1.0, 0.0)])


@pytest.mark.parametrize("threads", [0, -1])
def test_a_batch_on_no_thread_is_refused_naming_the_count(loop, threads):
    with pytest.raises(rip_cosim.CosimError, match=f"threads {threads}: at least one is needed"):
        loop.system.run_batch([[]], 0.01, 1e-3, threads=threads)


def ssv_values():
    p = paper.ssp_parameters()
    return p["plant"], p["controller"]


@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi"])
def test_the_project_ssp_runs_its_parameter_set(ordering):
    """The SSP natively = the fmpy master given the SSV's values, bit for bit."""
    system = rip_cosim.System.from_ssp(str(ssp.SSP))
    raw = system.run(10.0, 1e-3, ordering)
    table = np.frombuffer(raw["values"], dtype=np.float64).reshape(raw["rows"], len(raw["columns"]))
    plant_values, controller_values = ssv_values()
    ref = rip.simulate(ordering=ordering, plant_parameters=plant_values, controller_parameters=controller_values)
    np.testing.assert_array_equal(np.frombuffer(raw["time"]), ref.time)
    cols = ref.columns()
    for j, name in enumerate(raw["columns"]):
        np.testing.assert_array_equal(table[:, j], cols[name], err_msg=name)
    k = [v for n, v in raw["after_init"] if n in GAIN_NAMES]
    np.testing.assert_array_equal(k, ref.gains)


def test_a_changed_q1_in_the_ssv_changes_k(tmp_path):
    plant_values, controller_values = ssv_values()
    changed = dict(controller_values, q1=50.0)
    path = ssp.write(tmp_path / "q1_50.ssp", parameters={"plant": plant_values, "controller": changed})
    raw = rip_cosim.System.from_ssp(str(path)).run(0.01, 1e-3)
    k = np.array([v for n, v in raw["after_init"] if n in GAIN_NAMES])
    default = rip.simulate(stop_time=0.01, plant_parameters=plant_values, controller_parameters=controller_values)
    ref = rip.simulate(stop_time=0.01, plant_parameters=plant_values, controller_parameters=changed)
    assert np.all(k != default.gains)
    np.testing.assert_array_equal(k, ref.gains)  # computed by the FMU from the SSV's q1


def test_cli_runs_the_ssp_with_set_values(tmp_path, loop):
    out = tmp_path / "out.csv"
    done = subprocess.run([str(CLI), "run", str(ssp.SSP), "--stop-time", "1", "--step", "1e-3", "--ordering",
                           "gauss-seidel", "--set", "controller.q1=50", "-o", str(out)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    header = out.read_text().splitlines()[0].split(",")
    assert f"1001 rows of {len(header) - 1} variables" in done.stderr
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    plant_values, controller_values = ssv_values()
    ref = rip.simulate(stop_time=1.0, plant_parameters=plant_values,
                       controller_parameters=dict(controller_values, q1=50))
    cols = ref.columns()
    assert header == list(cols)
    for j, name in enumerate(header):
        np.testing.assert_array_equal(data[:, j], cols[name], err_msg=name)  # exact decimal round trip


def test_cli_writes_whole_number_outputs_as_whole_numbers():
    """Integer outputs (the controller's mode and qp_status) are written as 1, not 1.0; Real ones
    keep their round-trip form."""
    done = subprocess.run([str(CLI), "run", str(ssp.SSP), "--stop-time", "0.002", "--step", "1e-3",
                           "--record", "controller.mode", "--record", "controller.qp_status", "--record",
                           "controller.u"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "time,controller.mode,controller.qp_status,controller.u"
    for line in lines[1:]:
        time, mode, status, u = line.split(",")
        assert (mode, status) == ("1", "0") and "." in u and "." in time
    assert "3 rows of 3 variables" in done.stderr


def test_cli_counts_one_row_and_one_variable_in_the_singular():
    def run(*args):
        return subprocess.run([str(CLI), "run", str(ssp.SSP), "--stop-time", "0.001", "--step", "1e-3", "--record",
                               "controller.u", *args], capture_output=True, text=True, check=False)

    done = run()
    assert done.returncode == 0, done.stderr
    assert "cosim: 2 rows of 1 variable to standard output" in done.stderr, done.stderr
    done = run("--set", "plant.omega2_0=1e150")  # the first step fails: the start is the one row written
    assert done.returncode == 1 and "fmi2Discard" in done.stderr, done.stderr
    assert "cosim: 1 row of 1 variable to standard output" in done.stderr, done.stderr


def test_cli_errors_name_the_component_and_variable(tmp_path):
    def run(*args):
        return subprocess.run([str(CLI), "run", str(ssp.SSP), "--stop-time", "1", "--step", "1e-3", *args],
                              capture_output=True, text=True, check=False)

    done = run("--set", "controller.q9=1")
    assert done.returncode == 1 and "controller.q9" in done.stderr
    done = run("--set", "controller.design=fuzzy")
    assert done.returncode == 1 and "controller.design" in done.stderr and "pole_placement" in done.stderr
    done = run("--ordering", "zigzag")
    assert done.returncode == 1 and "gauss-seidel, jacobi, jacobi-ivp" in done.stderr
    done = run("--record", "plant.theta9")
    assert done.returncode == 1 and "plant.theta9" in done.stderr
    # A number beyond a double's range is refused as written, not set as inf or 0.
    done = run("--set", "plant.m2=1e400")
    assert done.returncode == 1 and "plant.m2=1e400" in done.stderr, done.stderr
    assert "1e400 is beyond the range of a double" in done.stderr, done.stderr
    done = run("--set", "plant.b1=1e-400")
    assert done.returncode == 1 and "1e-400 is below the smallest double" in done.stderr, done.stderr


def test_a_refused_step_stops_the_run_and_keeps_the_data(loop, tmp_path):
    # Positive feedback on theta2 drives the pendulum until the plant's solver gives up.
    scenario = dict(design="manual", gains=(0, 1e6, 0, 0))
    with pytest.raises(master.StepRefused) as reference:
        rip.simulate(**scenario)
    with pytest.raises(master.StepRefused, match=r"the plant FMU refused the step from t = 0\.61 s \(h = 0\.001 s\) "
                                                 r"with fmi2Discard: .*too many steps") as caught:
        loop.run(**scenario)
    native = caught.value
    assert (native.fmu, native.time, native.step, native.status) == ("plant", 0.61, 1e-3, 2)
    assert str(native) == str(reference.value)
    # The data until then, bit for bit as the reference engine keeps it.
    assert len(native.result.time) == 611 and native.result.time[-1] == 0.61
    assert_same_run(reference.value.result, native.result)
    # In a batch the failed run is reported in place and the others run.
    results = loop.run_batch([scenario, dict()], stop_time=1.0, errors="keep")
    assert isinstance(results[0], master.StepRefused) and len(results[0].result.time) == 611
    assert isinstance(results[1], rip.Result)
    with pytest.raises(master.StepRefused):
        loop.run_batch([dict(), scenario], stop_time=1.0)
    # The CLI writes the rows until the failure and exits with the message.
    out = tmp_path / "partial.csv"
    done = subprocess.run([str(CLI), "run", str(ssp.SSP), "--step", "1e-3", "--set", "controller.design=manual",
                           "--set", "controller.manual_K2=1e6", "-o", str(out)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 1
    assert "plant: fmi2DoStep(t = 0.61, h = 0.001) returned fmi2Discard" in done.stderr
    assert len(out.read_text().splitlines()) == 1 + 611


def broken_ssp(tmp_path, edit=lambda ssd: ssd, drop=()):
    out = tmp_path / "broken.ssp"
    with zipfile.ZipFile(ssp.SSP) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            if name in drop:
                continue
            data = src.read(name)
            dst.writestr(name, edit(data.decode()).encode() if name == "SystemStructure.ssd" else data)
    return str(out)


def test_load_errors_name_the_component_and_connector(tmp_path):
    with pytest.raises(rip_cosim.CosimError, match="component controller: FMU .*StateFeedbackController.fmu is missing"):
        rip_cosim.System.from_ssp(broken_ssp(tmp_path, drop=("resources/StateFeedbackController.fmu",)))
    wrong = broken_ssp(tmp_path, lambda s: s.replace('startConnector="omega1"', 'startConnector="omega9"'))
    with pytest.raises(rip_cosim.CosimError, match="connection plant.omega9 -> controller.omega1: plant has no "
                                                   "connector omega9"):
        rip_cosim.System.from_ssp(wrong)
    mismatch = broken_ssp(tmp_path, lambda s: s.replace(
        '<ssd:Connector name="u" kind="input" description="motor voltage (the paper\'s e)">\n'
        '            <ssc:Real unit="V"/>',
        '<ssd:Connector name="u" kind="input" description="motor voltage (the paper\'s e)">\n'
        '            <ssc:Boolean/>'))
    with pytest.raises(rip_cosim.CosimError, match="connection controller.u -> plant.u: type mismatch: Real output "
                                                   "into Boolean input"):
        rip_cosim.System.from_ssp(mismatch)
    with pytest.raises(FileNotFoundError, match="Nothing.fmu is missing"):
        Loop(plant_fmu=tmp_path / "Nothing.fmu")
