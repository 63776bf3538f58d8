"""What a tool shows of the FMUs beside their model descriptions: the icons (FMI 2.0
model.png, FMI 3.0 terminalsAndIcons/icon.png), the FMI 3.0 terminals, the DefaultExperiment,
and the compatibility file set of dist/compatibility/ (the FMI cross-check rules), checked by
fmpy's validators and re-simulated with fmpy."""

import io
import struct
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.cross_check import validate_result
from fmpy.cross_check.validate_vendor_repo import validate_test_fmu
from fmpy.util import read_csv, read_ref_opt_file
from fmpy.validation import validate_fmu
from lxml import etree

from rip import compatibility, master

# fmpy.cross_check imports scipy.ndimage.filters, which scipy deprecates: theirs, not ours
pytestmark = pytest.mark.filterwarnings("ignore:Please import:DeprecationWarning")

FMUS = compatibility.fmu_files()
IDS = [f"{path.stem}-{version}" for version, path in FMUS]
SCHEMA = Path(fmpy.__file__).parent / "schema" / "fmi3" / "fmi3TerminalsAndIcons.xsd"


def png_size(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize(("fmi_version", "path"), FMUS, ids=IDS)
def test_fmpy_validates_the_fmu_and_it_has_an_icon(fmi_version, path):
    assert validate_fmu(str(path)) == []
    icon = "model.png" if fmi_version == "2.0" else "terminalsAndIcons/icon.png"
    with zipfile.ZipFile(path) as fmu:
        width, height = png_size(fmu.read(icon))
    assert width >= 100 and height >= 100


@pytest.mark.parametrize(("fmi_version", "path"), FMUS, ids=IDS)
def test_every_fmu_has_a_default_experiment(fmi_version, path):
    experiment = fmpy.read_model_description(str(path)).defaultExperiment
    assert float(experiment.startTime) == 0.0 and float(experiment.stopTime) > 0
    assert float(experiment.stepSize) == 1e-3


def terminals(path):
    """{terminal name: [(variable, member, kind)]} of an FMI 3.0 FMU, its XML validated by the
    standard's schema."""
    with zipfile.ZipFile(path) as fmu:
        xml = fmu.read("terminalsAndIcons/terminalsAndIcons.xml")
    schema = etree.XMLSchema(etree.parse(str(SCHEMA)))
    document = etree.parse(io.BytesIO(xml))
    schema.assertValid(document)
    assert document.getroot().find("GraphicalRepresentation/Icon") is not None
    return {t.get("name"): [(m.get("variableName"), m.get("memberName"), m.get("variableKind"))
                            for m in t.findall("TerminalMemberVariable")]
            for t in document.getroot().iter("Terminal")}


@pytest.mark.parametrize("path", [p for v, p in FMUS if v == "3.0"], ids=lambda p: p.stem)
def test_the_terminals_are_valid_and_name_variables_of_one_direction(path):
    variables = {v.name: v.causality for v in fmpy.read_model_description(str(path)).modelVariables}
    found = terminals(path)
    assert found
    for name, members in found.items():
        causalities = {variables[variable] for variable, _, _ in members}
        assert len(causalities) == 1 and causalities <= {"input", "output"}, (name, causalities)
        assert all(kind == "signal" for *_, kind in members)


def test_the_terminals_that_join_match_by_member_name():
    """The plant's state terminal plugs into the controller's, the ArmReference's reference
    into the controller's: the same member names, output to input."""
    folder = master.ROOT / "dist" / "fmi3"
    plant, controller, reference = (terminals(folder / f"{m}.fmu") for m in
                                    ("RotaryInvertedPendulum", "StateFeedbackController", "ArmReference"))
    members = lambda ts, name: [m for _, m, _ in ts[name]]  # noqa: E731
    assert members(plant, "state") == members(controller, "state") == ["theta1", "theta2", "omega1", "omega2"]
    assert members(reference, "reference") == members(controller, "reference") == ["theta1_ref"]
    assert members(plant, "motor") == members(controller, "motor") == ["u"]
    # the encoders plug into the state's angles, as output feedback uses them
    assert members(plant, "encoders") == ["theta1", "theta2"]


MODEL_DIRS = sorted((master.ROOT / "dist" / "compatibility").glob("*/cs/*/rip/*/*"))


def test_the_compatibility_set_covers_every_fmu():
    assert sorted((d.parts[-6], d.name) for d in MODEL_DIRS) == sorted((v, p.stem) for v, p in FMUS)


@pytest.mark.parametrize("model_dir", MODEL_DIRS, ids=lambda d: f"{d.name}-{d.parts[-6]}")
def test_the_compatibility_files_pass_fmpys_validator_and_resimulate(model_dir):
    assert validate_test_fmu(str(model_dir)) == []
    model = model_dir.name
    fmu = model_dir / f"{model}.fmu"
    version = model_dir.parts[-6]
    packed = (master.ROOT / "dist" / ("fmi3" if version == "3.0" else "") / f"{model}.fmu")
    assert fmu.read_bytes() == packed.read_bytes()
    options = read_ref_opt_file(str(model_dir / f"{model}_ref.opt"))
    reference = read_csv(str(model_dir / f"{model}_ref.csv"))
    inputs = model_dir / f"{model}_in.csv"
    result = fmpy.simulate_fmu(str(fmu), start_time=options["StartTime"], stop_time=options["StopTime"],
                               step_size=options["StepSize"], output_interval=options["StepSize"],
                               relative_tolerance=options["RelTol"],
                               input=read_csv(str(inputs)) if inputs.is_file() else None,
                               output=list(reference.dtype.names[1:]))
    assert validate_result(result, reference, options["StartTime"], options["StopTime"]) is None
    # the same FMU, engine and inputs: the same numbers, through the CSV's round trip
    for name in reference.dtype.names:
        np.testing.assert_array_equal(result[name], reference[name], err_msg=name)
    # a reference that moves: not a constant signal
    assert all(np.ptp(reference[name]) > 0 for name in reference.dtype.names[1:])
