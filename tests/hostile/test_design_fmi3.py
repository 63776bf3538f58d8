"""The design families through FMI 3.0: for every design case of the blame, message and
Riccati-scaling families, the FMI 3.0 controller (driven through fmpy's FMI 3.0 API) ends the
initialization as the FMI 2.0 one does: the same refusal with the same message (but the
function's name), or the same gain, bit for bit (both FMUs compute it with the same code)."""

import math
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

import controller_helpers as ch
from controller_cases import designed_with
from fmi_raw import extracted

ROOT = Path(__file__).resolve().parents[2]
FMU3 = ROOT / "dist" / "fmi3" / "StateFeedbackController.fmu"
ERROR = 3


def designed3_with(params):
    """(exit status, error messages, K or None) of one design by the FMI 3.0 controller."""
    unzipdir, md = extracted(FMU3)
    var = {v.name: v for v in md.modelVariables}
    log = []
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ctl")
    fmu.instantiate(loggingOn=True, logMessage=lambda _e, status, _c, m: log.append(
        (int(status), m.decode(errors="replace"))))
    fmu.enterInitializationMode(startTime=0.0)
    for name, value in params.items():
        v = var[name]
        if v.type == "Float64":
            fmu.setFloat64([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            fmu.setBoolean([v.valueReference], [bool(value)])
        elif v.type == "Int32":
            fmu.setInt32([v.valueReference], [int(value)])
        else:
            fmu.setInt64([v.valueReference], [int(value)])
    try:
        status = int(fmu.fmi3ExitInitializationMode(fmu.component))  # the status, warnings too
        k = fmu.getFloat64([var[f"K{i}"].valueReference for i in range(1, 5)])
    except FMICallException as e:
        status, k = int(e.status), None
    return status, [m for s, m in log if s >= ERROR], k


def designed2_with(params):
    status, messages = designed_with(params)
    k = None
    if status <= 1:
        with ch.Controller() as c:
            c.setup()
            c.set(**params)
            c.exit_init()
            k = list(c.gains())
    return status, [m for m in messages], k


def p(method, **kw):
    return ch.design_params(method, **kw)


CASES = {
    # test_design_blame
    **{f"{d} {n} = {v:g}": p(d, plant={n: v}) for d, n, v in [
        ("dlqr", "J1", 1e300), ("dlqr", "Rm", 1e300), ("dlqr", "Kt", 1e154), ("lqr", "Kb", 1e154),
        ("dlqr", "b1", 1e154), ("dlqr", "b2", 1e154), ("dlqr", "Rm", 1e-300), ("pole_placement", "Kt", 1e154)]},
    # test_design_messages
    "dlqr Rm = 5e-324": p("dlqr", plant={"Rm": 5e-324}),
    "lqr r = 1e-300": p("lqr", q=ch.Q3, r=1e-300),
    "lqr q2 = 1e154": p("lqr", q=(1.0, 1e154, 1.0, 1.0), r=1.0),
    "dlqr Ts = 1e-15": p("dlqr", q=ch.Q3, r=1.0, ts=1e-15),
    "dlqr Ts = 10": p("dlqr", q=ch.Q3, r=1.0, ts=10.0),
    "lqr r = 1e-12": p("lqr", q=ch.Q3, r=1e-12),
    "lqr g = 0": p("lqr", plant={"g": 0.0}),
    "pole placement c2 = 0": p("pole_placement", plant={"c2": 0.0}),
    # test_riccati_scaling: solved, and refused
    "lqr r = 1e24": p("lqr", q=ch.Q3, r=1e24),
    "lqr r = 1e32": p("lqr", q=ch.Q3, r=1e32),
    "dlqr r = 1e28": p("dlqr", q=ch.Q3, r=1e28),
    "dlqr r = 1e14": p("dlqr", q=ch.Q3, r=1e14),
    "dlqr r = 1e-20": p("dlqr", q=ch.Q3, r=1e-20),
    "dlqr Ts = 2, r = 1e10": p("dlqr", q=ch.Q3, r=1e10, ts=2.0),
    "lqr Q3 x 1e14": p("lqr", q=tuple(1e14 * v for v in ch.Q3), r=1e14),
    "lqr r = 1e40": p("lqr", q=ch.Q3, r=1e40),
    "dlqr r = 1e-300": p("dlqr", q=ch.Q3, r=1e-300),
    # the parameters family's finds
    "pole placement p1_re = 1e308": {**p("pole_placement"), "p1_re": 1e308},
    "manual K2 = 1e308": {**p("manual"), "manual_K1": -1.0, "manual_K2": 1e308, "manual_K3": -1.0,
                          "manual_K4": -7.0},
}


@pytest.mark.parametrize("case", CASES)
def test_the_fmi3_controller_designs_as_the_fmi2_one(child, case):
    params = CASES[case]
    status2, messages2, k2 = child(designed2_with, params)
    status3, messages3, k3 = child(designed3_with, params)
    assert status3 == status2, (messages2, messages3)
    assert [m.replace("fmi3", "fmi2") for m in messages3] == messages2
    if k2 is not None:
        assert all(math.isfinite(x) for x in k3) and list(k3) == list(k2), (k2, k3)
