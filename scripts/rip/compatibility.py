"""The compatibility file set of the FMI community's cross-check rules for the exported FMUs,
written by the build (scripts/build) after the FMUs are packed:

    python -m rip.compatibility --out dist/compatibility

For each FMU of dist/ (FMI 2.0) and dist/fmi3/ (FMI 3.0), Co-Simulation, the folder
VERSION/cs/PLATFORM/rip/TOOL_VERSION/MODEL/ holds the FMU, MODEL_ref.opt (start and stop time,
step size, relative tolerance), MODEL_in.csv (the inputs, where the model has any), MODEL_ref.csv
(the reference result: fmpy simulating the FMU with those inputs and options) and ReadMe.md.

The experiments: the plant released from theta2 = 0.1 rad under a voltage profile (steps and a
sine); the controller fed the states of the paper's closed loop (discrete LQR Q3), its
effort and cost as the result; the ArmReference's default square wave.
"""

import argparse
import shutil
from importlib.metadata import version as package_version
from pathlib import Path

import fmpy
import numpy as np
from fmpy.util import write_csv

from .master import CONTROLLER_FMU, DIST, PLANT_FMU, REFERENCE_FMU, STATE, simulate

TOOL = "rip"
STOP, STEP, REL_TOL = 5.0, 1e-3, 1e-6
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}


def grid():
    return np.round(np.arange(0.0, STOP + STEP / 2, STEP), 12)


def plant_inputs():
    t = grid()
    u = np.where(t < 1.0, 0.0, np.where(t < 2.0, 1.0, -1.0)) + 0.5 * np.sin(2 * np.pi * 0.8 * t) * (t >= 3.0)
    return np.rec.fromarrays([t, u, np.zeros_like(t)], names=["time", "u", "tau_dist"])


def controller_inputs():
    run = simulate(design="dlqr", q=(100, 20, 10, 1), r=1.0, x0=(0, 0.1, 0, 0), stop_time=STOP, step=STEP)
    return np.rec.fromarrays([run.time] + [run.plant[s] for s in STATE] + [np.zeros_like(run.time)],
                             names=["time", *STATE, "theta1_ref"])


EXPERIMENTS = {
    # model: (inputs or None, outputs recorded in the reference, what the experiment is)
    "RotaryInvertedPendulum": (plant_inputs, ("theta1", "theta2", "omega1", "omega2", "energy"),
                               "released from theta2 = 0.1 rad (the default) under the voltage u of the "
                               "inputs: 0 V, a 1 V step at 1 s, -1 V from 2 s, a 0.8 Hz sine of 0.5 V added "
                               "from 3 s; no disturbance torque"),
    "StateFeedbackController": (controller_inputs, ("u", "effort", "cost"),
                                "the default design (discrete LQR) fed the states of the paper's closed loop "
                                "(Q3 = diag(100, 20, 10, 1), R = 1, x0 = [0, 0.1, 0, 0]); design = dlqr with "
                                "its default weights"),
    "ArmReference": (None, ("theta1_ref",), "its default profile"),
}


def fmu_files():
    """(FMI version, FMU path) of every packed FMU."""
    out = []
    for fmi_version, folder in (("2.0", DIST), ("3.0", DIST / "fmi3")):
        for path in (PLANT_FMU, CONTROLLER_FMU, REFERENCE_FMU):
            out.append((fmi_version, folder / path.name))
    return out


def reference_result(fmu, inputs, outputs):
    return fmpy.simulate_fmu(str(fmu), start_time=0.0, stop_time=STOP, step_size=STEP, output_interval=STEP,
                             relative_tolerance=REL_TOL, input=inputs, output=list(outputs))


def write_model(fmi_version, fmu, out_root, tool_version):
    model = fmu.stem
    make_inputs, outputs, what = EXPERIMENTS[model]
    folder = Path(out_root) / fmi_version / "cs" / PLATFORMS[fmi_version] / TOOL / tool_version / model
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    shutil.copyfile(fmu, folder / f"{model}.fmu")
    (folder / f"{model}_ref.opt").write_text(
        f"StartTime, 0.0\nStopTime, {STOP}\nStepSize, {STEP}\nRelTol, {REL_TOL}\n")
    inputs = make_inputs() if make_inputs else None
    if inputs is not None:
        write_csv(folder / f"{model}_in.csv", inputs)
    result = reference_result(folder / f"{model}.fmu", inputs, outputs)
    write_csv(folder / f"{model}_ref.csv", result)
    (folder / "ReadMe.md").write_text(
        f"# {model} (FMI {fmi_version}, Co-Simulation)\n\n"
        f"Exported by the rotary inverted pendulum project ({TOOL} {tool_version}), packed by scripts/build.\n\n"
        f"Experiment: {what}; {STOP} s at communication steps of {STEP} s.\n\n"
        f"`{model}_ref.csv` is the result of fmpy {package_version('fmpy')} simulating `{model}.fmu` with "
        f"{'the inputs of `' + model + '_in.csv` and ' if inputs is not None else ''}the options of "
        f"`{model}_ref.opt`.\n")
    return folder


def write_all(out_root):
    tool_version = package_version("rip")
    return [write_model(v, fmu, out_root, tool_version) for v, fmu in fmu_files()]


def main(argv=None):
    from .sweep import output_folder

    p = argparse.ArgumentParser(prog="python -m rip.compatibility", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default=str(DIST / "compatibility"), help="root folder (default dist/compatibility)")
    args = p.parse_args(argv)
    output_folder(p, "--out", args.out)
    for folder in write_all(args.out):
        print(f"wrote {folder}")


if __name__ == "__main__":
    main()
