"""FMI 3.0 calls outside the states the standard allows them in (section 2.3, each state's
"Allowed Function Calls"): fmi3GetFloat64 in Instantiated, on all three FMUs, and
fmi3SetFloat64 of an input in Terminated, on the plant and the controller, answer fmi3Error
with "illegal call sequence", not OK. (tests/test_conformance_matrix.py checks every function
in every state; these are the two calls that once answered OK.)"""

from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

from fmi_raw import extracted

ROOT = Path(__file__).resolve().parents[2]
FMUS = {"plant": ("RotaryInvertedPendulum.fmu", "theta1", "u"),
        "controller": ("StateFeedbackController.fmu", "u", "theta2"),
        "reference": ("ArmReference.fmu", "theta1_ref", None)}
ERROR = 3


def call_in(which, state):
    """(status, log) of the call in `state` ('instantiated': a getter; 'terminated': a setter)."""
    name, output, input_ = FMUS[which]
    path = ROOT / "dist" / "fmi3" / name
    unzipdir, md = extracted(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log = []
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=which)
    fmu.instantiate(loggingOn=False, logMessage=lambda _e, _s, _c, m: log.append(m.decode(errors="replace")))
    try:
        if state == "instantiated":
            fmu.getFloat64([vr[output]])
        else:
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            fmu.terminate()
            fmu.setFloat64([vr[input_]], [0.1])
        return 0, log
    except FMICallException as e:
        return int(e.status), log


CASES = [("plant", "instantiated"), ("controller", "instantiated"), ("reference", "instantiated"),
         ("plant", "terminated"), ("controller", "terminated")]


@pytest.mark.parametrize("which, state", CASES)
def test_a_call_the_state_does_not_allow_is_an_error(child, which, state):
    status, log = child(call_in, which, state)
    assert status == ERROR, f"{which}: answered {status} in {state}"
    assert any("illegal call sequence" in m for m in log), log
