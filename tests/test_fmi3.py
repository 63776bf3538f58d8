"""The FMI 3.0 FMUs (dist/fmi3/): valid against the FMI 3.0 schema and fmpy's rules,
generated from the same tables as the FMI 2.0 ones, and computing the same numbers
bit for bit (Co-Simulation, Model Exchange, the closed loop); the FMI 3.0 specifics
(Int64 enumerations, the independent variable time, adjoint derivatives, refusals)
through fmpy's FMI 3.0 classes."""

import ctypes
import os

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from lxml import etree

import fmi3_support as f3
from fmi_raw import extracted
from rip import master

PAIRS = [(f3.PLANT_FMU3, master.PLANT_FMU), (f3.CONTROLLER_FMU3, master.CONTROLLER_FMU),
         (f3.ROOT / "dist" / "fmi3" / "ArmReference.fmu", f3.ROOT / "dist" / "ArmReference.fmu")]
IDS = ["plant", "controller", "arm-reference"]


@pytest.mark.parametrize("fmu3, fmu2", PAIRS, ids=IDS)
def test_fmpy_validates_the_fmi3_fmu_against_the_schema_and_its_rules(fmu3, fmu2):
    assert validate_fmu(str(fmu3)) == []
    # the schema shipped with fmpy, read at test time
    schema = etree.XMLSchema(file=os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi3",
                                               "fmi3ModelDescription.xsd"))
    unzipdir, _ = extracted(fmu3)
    doc = etree.parse(os.path.join(unzipdir, "modelDescription.xml"))
    assert schema.validate(doc), schema.error_log
    assert os.path.isfile(os.path.join(unzipdir, "binaries", "x86_64-linux",
                                       f"{doc.getroot().find('CoSimulation').get('modelIdentifier')}.so"))


@pytest.mark.parametrize("fmu3, fmu2", PAIRS, ids=IDS)
def test_the_fmi3_description_is_the_fmi2_table(fmu3, fmu2):
    _, md3 = extracted(fmu3)
    md2 = fmpy.read_model_description(str(fmu2))
    assert md3.fmiVersion == "3.0" and md2.fmiVersion == "2.0"
    assert md3.instantiationToken == md2.guid
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "Enumeration": "Enumeration"}

    def unit(v):  # FMI 3.0: the declared type carries the unit
        return v.unit or (v.declaredType.unit if v.declaredType is not None else None)

    v3 = {v.name: v for v in md3.modelVariables}
    for v in md2.modelVariables:
        w = v3.pop(v.name)
        assert (w.valueReference, w.type, w.causality, w.variability, w.start, unit(w)) == (
            v.valueReference, types[v.type], v.causality, v.variability, v.start, v.unit), v.name
        assert w.dimensions == []
    # what FMI 3.0 adds: the independent variable, after the table
    (time,) = v3.values()
    assert (time.name, time.causality, time.type, unit(time)) == ("time", "independent", "Float64", "s")
    assert time.valueReference == len(md2.modelVariables)
    assert [u.variable.name for u in md3.outputs] == [u.variable.name for u in md2.outputs]
    assert [u.variable.name for u in md3.derivatives] == [u.variable.name for u in md2.derivatives]
    assert {u.variable.name for u in md3.initialUnknowns} == {u.variable.name for u in md2.initialUnknowns}
    assert [c.name for c in md3.logCategories] == [c.name for c in md2.logCategories]
    assert md3.defaultExperiment.stepSize == md2.defaultExperiment.stepSize
    assert (md3.modelExchange is None) == (md2.modelExchange is None)
    assert md3.coSimulation.providesAdjointDerivatives == md2.coSimulation.providesDirectionalDerivative


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmpy_simulates_the_fmi3_plant_as_the_fmi2_one_bit_for_bit(fmi_type):
    kw = dict(fmi_type=fmi_type, stop_time=2.0, output_interval=1e-3, start_values={"theta2_0": 0.1, "b1": 1e-4})
    r3 = fmpy.simulate_fmu(str(f3.PLANT_FMU3), **kw)
    r2 = fmpy.simulate_fmu(str(master.PLANT_FMU), **kw)
    assert len(r3) == len(r2) == 2001
    for name in r2.dtype.names:
        np.testing.assert_array_equal(r3[name], r2[name], err_msg=name)
    assert np.abs(r3["theta2"]).max() > 1.0  # it fell: a real trajectory, not a constant


def test_fmpy_simulates_the_fmi3_controller_with_an_enumeration_set_as_int64():
    kw = dict(stop_time=0.01, output_interval=1e-3, start_values={"design": 2, "theta2": 0.1})  # 2 = lqr
    r3 = fmpy.simulate_fmu(str(f3.CONTROLLER_FMU3), **kw)
    r2 = fmpy.simulate_fmu(str(master.CONTROLLER_FMU), **kw)
    np.testing.assert_array_equal(r3["u"], r2["u"])
    dlqr = fmpy.simulate_fmu(str(f3.CONTROLLER_FMU3), stop_time=0.01, output_interval=1e-3,
                             start_values={"theta2": 0.1})
    assert r3["u"][0] != dlqr["u"][0]  # the design parameter took effect


@pytest.mark.parametrize("case", [
    ({}, {}),
    ({"theta2_0": 0.05, "b1": 1e-4}, {"design": "pole_placement", "u_max": 5.0}),
], ids=["paper", "changed"])
def test_the_fmi3_closed_loop_equals_the_fmi2_closed_loop_bit_for_bit(case, measured):
    plant_values, controller_values = case
    time3, plant3, controller3 = f3.closed_loop(10.0, 1e-3, plant_values, controller_values)
    time2, plant2, controller2 = f3.closed_loop_fmi2(10.0, 1e-3, plant_values, controller_values)
    np.testing.assert_array_equal(time3, time2)
    for name in plant2:
        np.testing.assert_array_equal(plant3[name], plant2[name], err_msg=name)
    for name in controller2:
        np.testing.assert_array_equal(controller3[name], controller2[name], err_msg=name)
    assert np.abs(plant3["theta2"][-1]) < 1e-4  # balanced


@pytest.fixture
def plant():
    inst = f3.Fmi3(f3.PLANT_FMU3, "plant")
    yield inst
    inst.fmu.freeInstance()


@pytest.fixture
def controller():
    inst = f3.Fmi3(f3.CONTROLLER_FMU3, "controller")
    yield inst
    inst.fmu.freeInstance()


def test_time_is_readable_and_not_settable(plant):
    (time_vr,) = plant.vr(["time"])
    plant.initialize(start_time=0.5)
    assert plant.fmu.getFloat64([time_vr]) == [0.5]
    plant.fmu.doStep(0.5, 0.25)
    theta2, t = plant.fmu.getFloat64(plant.vr(["theta2", "time"]))
    assert t == 0.75 and theta2 > 0.1
    with pytest.raises(FMICallException):
        plant.fmu.setFloat64([time_vr], [1.0])
    assert "cannot set time" in plant.log[-1][2]


def test_enumerations_are_int64_and_integers_int32(controller):
    design, rank = controller.vr(["design", "ctrb_rank"])
    # getters are not among Instantiated's calls (FMI 3.0 section 2.3): read in Initialization Mode
    controller.fmu.enterInitializationMode(startTime=0.0)
    assert controller.fmu.getInt64([design]) == [3]  # dlqr
    controller.fmu.setInt64([design], [1])
    assert controller.fmu.getInt64([design]) == [1]
    for bad in ([0], [2**40]):  # not an item; beyond the 32-bit values of the table
        with pytest.raises(FMICallException):
            controller.fmu.setInt64([design], bad)
    assert controller.fmu.getInt64([design]) == [1]  # nothing was set
    with pytest.raises(FMICallException):
        controller.fmu.getInt32([design])
    assert "Enumeration" in controller.log[-1][2] and "not Int32" in controller.log[-1][2]
    controller.fmu.exitInitializationMode()
    assert controller.fmu.getInt32([rank]) == [4]


def test_types_without_variables_accept_nothing_but_an_empty_request(plant):
    plant.initialize()
    (u,) = plant.vr(["u"])
    assert plant.fmu.getFloat32([]) == []
    for call in (lambda: plant.fmu.getFloat32([u]), lambda: plant.fmu.getUInt64([u]),
                 lambda: plant.fmu.setString([u], ["x"])):
        with pytest.raises(FMICallException):
            call()
        assert "is of type Float64" in plant.log[-1][2]


def test_a_values_array_longer_than_its_vr_array_is_refused_naming_both_lengths(plant):
    plant.initialize()
    vrs = (ctypes.c_uint32 * 2)(*plant.vr(["theta1", "theta2"]))
    values = (ctypes.c_double * 3)()
    with pytest.raises(FMICallException):
        plant.fmu.fmi3GetFloat64(plant.fmu.component, vrs, 2, values, 3)
    assert plant.log[-1][0] == 3
    assert plant.log[-1][2] == "fmi3GetFloat64: nValues = 3, expected 2 (every variable is a scalar)"
    assert plant.fmu.getFloat64(list(vrs)) == [0.0, 0.1]  # the instance is still usable


def test_configuration_mode_is_refused_with_the_reason(plant):
    with pytest.raises(FMICallException):
        plant.fmu.fmi3EnterConfigurationMode(plant.fmu.component)
    assert plant.log[-1][0] == 3 and "no structural parameters" in plant.log[-1][2]
    plant.initialize()  # the instance is still usable
    plant.fmu.doStep(0.0, 1e-3)


def test_instantiation_refusals_are_logged():
    for fmu, kw, reason in [(f3.PLANT_FMU3, {"eventModeUsed": True}, "hasEventMode = false"),
                            (f3.CONTROLLER_FMU3, {"interface": "ModelExchange"}, "Co-Simulation only")]:
        log = []
        with pytest.raises(Exception, match="instantiate"):
            f3.Fmi3(fmu, log=log, **kw)
        assert log[-1][0] == 3 and reason in log[-1][2]
    me = f3.Fmi3(f3.PLANT_FMU3, interface="ModelExchange")
    me.fmu.freeInstance()


def test_adjoint_derivative_is_the_transpose_of_the_directional_one(plant):
    plant.set("theta2_0", 0.3)
    plant.set("omega1_0", 0.5)
    plant.initialize()
    plant.fmu.setFloat64(plant.vr(["u"]), [2.0])
    unknowns = plant.vr(["omega1", "omega2", "tau1", "energy"])
    knowns = plant.vr(["theta2", "omega1", "omega2", "u"])
    # J column by column from directional derivatives (fmpy has no adjoint call)
    columns = [plant.fmu.getDirectionalDerivative(unknowns, knowns, list(np.eye(4)[j])) for j in range(4)]
    jacobian = np.array(columns).T
    assert np.abs(jacobian).max() > 0.1
    seed = [0.7, -1.3, 2.1, 0.4]
    sensitivity = (ctypes.c_double * 4)()
    status = plant.fmu.fmi3GetAdjointDerivative(
        plant.fmu.component, (ctypes.c_uint32 * 4)(*unknowns), 4, (ctypes.c_uint32 * 4)(*knowns), 4,
        (ctypes.c_double * 4)(*seed), 4, sensitivity, 4)
    assert status == 0
    np.testing.assert_allclose(list(sensitivity), jacobian.T @ seed, rtol=1e-14, atol=1e-15)


def test_fmu_state_serialization_round_trips_bit_for_bit(plant):
    plant.initialize()
    for k in range(10):
        plant.fmu.doStep(k * 1e-3, 1e-3)
    state = plant.fmu.getFMUState()
    data = plant.fmu.serializeFMUState(state)
    plant.fmu.freeFMUState(state)

    def run():
        return [plant.fmu.doStep(k * 1e-3, 1e-3) and plant.fmu.getFloat64(plant.vr(["theta2"]))[0]
                or plant.fmu.getFloat64(plant.vr(["theta2"]))[0] for k in range(10, 20)]

    first = run()
    restored = plant.fmu.deserializeFMUState(data)
    plant.fmu.setFMUState(restored)
    plant.fmu.freeFMUState(restored)
    assert run() == first
    with pytest.raises(FMICallException):
        plant.fmu.deserializeFMUState(bytes(data[:-1]))
