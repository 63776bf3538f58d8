"""The packed Linux x86_64 FMU libraries load on glibc 2.17 (the manylinux2014 floor) and
compute what the native build computes.

./scripts/build links the packed libraries with cargo-zigbuild against glibc 2.17 and builds
the same crates natively in target/release. Here every shared library in every FMU of dist/
(the SSPs' embedded FMUs included) is read with pyelftools: the libraries it needs and the
symbol versions it requires from them (its VERNEED entries) must exist on a glibc 2.17
system. Then the native libraries are packed into FMUs with the same packers, and the
paper's experiment, the tracking loop and each FMU alone run with both: bit for bit alike.
"""

import io
import platform
import re
import shutil
import subprocess
import zipfile

import fmpy
import numpy as np
import pytest
from elftools.elf.dynamic import DynamicSection
from elftools.elf.elffile import ELFFile
from elftools.elf.gnuversions import GNUVerNeedSection, GNUVerSymSection

import rip
from rip import experiment, master

if (platform.system(), platform.machine()) != ("Linux", "x86_64"):
    pytest.skip("dist/ holds glibc-2.17 libraries on Linux x86_64 only (elsewhere the native ones)",
                allow_module_level=True)

DIST = master.ROOT / "dist"
NATIVE = master.ROOT / "target" / "release"  # the native build of ./scripts/build

# What a manylinux2014 system provides (PEP 599): glibc's libraries up to GLIBC_2.17 and
# libgcc_s up to GCC_4.8.0 (the unwinder, if a library links it dynamically).
FLOOR = {"GLIBC": (2, 17), "GCC": (4, 8, 0)}
SYSTEM_LIBRARIES = {"libc.so.6", "libm.so.6", "libpthread.so.0", "libdl.so.2", "librt.so.1",
                    "ld-linux-x86-64.so.2", "libgcc_s.so.1"}

# (model name, packer, library stem of the FMI 2.0 crate; the FMI 3.0 one ends in 3)
FMUS = [("RotaryInvertedPendulum", "pack-plant-fmu", "rotary_inverted_pendulum_fmu"),
        ("StateFeedbackController", "pack-controller-fmu", "state_feedback_controller_fmu"),
        ("ArmReference", "pack-arm-reference", "arm_reference_fmu")]
FMI_VERSIONS = ("2.0", "3.0")


def packed_path(name, fmi_version):
    return DIST / f"{name}.fmu" if fmi_version == "2.0" else DIST / "fmi3" / f"{name}.fmu"


def beyond_the_floor(elf_bytes):
    """Every requirement of the ELF shared library that a glibc 2.17 system cannot meet, as
    text naming the library and the symbol (an empty list: it loads there)."""
    elf = ELFFile(io.BytesIO(elf_bytes))
    sections = list(elf.iter_sections())
    problems = []
    for dynamic in (s for s in sections if isinstance(s, DynamicSection)):
        for tag in dynamic.iter_tags("DT_NEEDED"):
            if tag.needed not in SYSTEM_LIBRARIES:
                problems.append(f"needs {tag.needed}, not a manylinux2014 system library")

    needed = {}  # version index -> (library, version name)
    for verneed in (s for s in sections if isinstance(s, GNUVerNeedSection)):
        for library, versions in verneed.iter_versions():
            for version in versions:
                needed[version["vna_other"]] = (library.name, version.name)
    too_new = set()
    for index, (library, version) in needed.items():
        match = re.fullmatch(r"(GLIBC|GCC)_(\d+(?:\.\d+)*)", version)
        if match is None:
            problems.append(f"requires {version} of {library}, a version namespace beyond manylinux2014")
        elif tuple(int(p) for p in match[2].split(".")) > FLOOR[match[1]]:
            too_new.add(index)
    if too_new:
        versym = next(s for s in sections if isinstance(s, GNUVerSymSection))
        dynsym = elf.get_section_by_name(".dynsym")
        for i, symbol in enumerate(dynsym.iter_symbols()):
            index = versym.get_symbol(i)["ndx"]
            if index in too_new:
                library, version = needed[index]
                problems.append(f"{symbol.name}@{version} from {library}")
    return problems


def packed_libraries():
    """(where, bytes) of every shared library in every FMU of dist/, the SSPs' included."""
    def in_fmu(label, fmu):
        for member in fmu.namelist():
            if member.startswith("binaries/") and member.endswith(".so"):
                yield f"{label}:{member}", fmu.read(member)

    for path in sorted(DIST.rglob("*.fmu")):
        with zipfile.ZipFile(path) as fmu:
            yield from in_fmu(path.relative_to(DIST), fmu)
    for path in sorted(DIST.rglob("*.ssp")):
        with zipfile.ZipFile(path) as ssp:
            for member in (m for m in ssp.namelist() if m.endswith(".fmu")):
                with zipfile.ZipFile(io.BytesIO(ssp.read(member))) as fmu:
                    yield from in_fmu(f"{path.relative_to(DIST)}:{member}", fmu)


def test_every_packed_library_loads_on_glibc_2_17():
    libraries = list(packed_libraries())
    # the six FMUs of dist/ and dist/fmi3/, and the ones embedded in the two SSPs
    assert len(libraries) >= 6 + 2 + 3, [where for where, _ in libraries]
    problems = [f"{where}: {p}" for where, data in libraries for p in beyond_the_floor(data)]
    assert not problems, "\n".join(problems)


def test_the_check_finds_what_the_native_build_needs_beyond_2_17():
    """The native build links against this machine's glibc, whose newer symbol versions (of libm
    and of libc) a glibc 2.17 system lacks: the check names exactly those that binutils' readelf
    lists beyond 2.17."""
    if shutil.which("readelf") is None:
        pytest.skip("binutils' readelf is not installed")
    library = NATIVE / "libstate_feedback_controller_fmu.so"
    listing = subprocess.run(["readelf", "-W", "--dyn-syms", str(library)], capture_output=True, text=True,
                             check=True).stdout
    expected = {f"{m[1]}@{m[2]}" for m in re.finditer(r" UND (\S+)@(GLIBC_(\d+(?:\.\d+)*))", listing)
                if tuple(int(p) for p in m[3].split(".")) > FLOOR["GLIBC"]}
    if not expected:
        pytest.skip(f"this machine's glibc is {platform.libc_ver()[1]}: the native build meets the floor")
    found = {p.split(" from ")[0] for p in beyond_the_floor(library.read_bytes()) if "@GLIBC_" in p}
    assert found == expected


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory):
    """The native libraries of ./scripts/build packed into FMUs by the same packers:
    {(model name, FMI version): path}."""
    out = tmp_path_factory.mktemp("native_fmus")
    fmus = {}
    for name, packer, stem in FMUS:
        for fmi_version in FMI_VERSIONS:
            path = out / fmi_version / f"{name}.fmu"
            path.parent.mkdir(exist_ok=True)
            library = NATIVE / f"lib{stem}{'3' if fmi_version == '3.0' else ''}.so"
            flags = ["--fmi3"] if fmi_version == "3.0" else []
            icon = master.ROOT / "target" / "icons" / f"{name}.png"  # drawn by scripts/build
            subprocess.run([NATIVE / packer, *flags, "--library", library, "--icon", icon, "--out", path],
                           check=True)
            fmus[name, fmi_version] = path
    return fmus


def binary(fmu_path):
    with zipfile.ZipFile(fmu_path) as fmu:
        (member,) = (m for m in fmu.namelist() if m.startswith("binaries/") and m.endswith(".so"))
        return fmu.read(member)


def test_the_native_fmus_differ_from_the_packed_ones_only_in_their_binaries(native_fmus):
    """So the comparisons below are between two builds of the same FMUs."""
    for (name, fmi_version), native in native_fmus.items():
        packed = packed_path(name, fmi_version)
        assert binary(native) != binary(packed), f"{packed} holds the native library"
        with zipfile.ZipFile(native) as a, zipfile.ZipFile(packed) as b:
            assert a.namelist() == b.namelist()
            for member in a.namelist():
                if not member.startswith("binaries/"):
                    assert a.read(member) == b.read(member), f"{name} {fmi_version}: {member}"


def assert_same_result(packed, native, label):
    """Every recorded variable, the gains, the poles, every calculated value and parameter and
    the FMUs' log: exactly equal."""
    np.testing.assert_array_equal(packed.time, native.time, err_msg=label)
    for component, values in (packed.outputs or {"plant": packed.plant, "controller": packed.controller}).items():
        reference = (native.outputs or {"plant": native.plant, "controller": native.controller})[component]
        assert values.dtype.names == reference.dtype.names
        for name in values.dtype.names:
            np.testing.assert_array_equal(values[name], reference[name], err_msg=f"{label}: {component}.{name}")
    np.testing.assert_array_equal(packed.gains, native.gains, err_msg=label)
    np.testing.assert_array_equal(packed.closed_loop_poles, native.closed_loop_poles, err_msg=label)
    np.testing.assert_array_equal(packed.set_point, native.set_point, err_msg=label)
    assert packed.calculated == native.calculated, label
    assert packed.parameters == native.parameters, label
    assert packed.log == native.log, label


def test_the_papers_experiment_is_bit_identical_with_the_native_build(native_fmus):
    for run in experiment.paper_runs():
        packed = rip.simulate(**run.kwargs)
        native = rip.simulate(**run.kwargs, plant_fmu=native_fmus["RotaryInvertedPendulum", "2.0"],
                              controller_fmu=native_fmus["StateFeedbackController", "2.0"])
        assert_same_result(packed, native, run.label)
        assert np.abs(packed.state[-1]).max() < 1e-3, run.label  # each balances: a real run


def test_the_tracking_loop_is_bit_identical_with_the_native_build(native_fmus):
    """The three FMI 2.0 FMUs: ArmReference's square wave drives the controller's set-point."""
    kw = dict(stop_time=10.0, reference_parameters={"profile": "square", "amplitude": 0.5, "period": 8.0})
    packed = rip.simulate(**kw)
    native = rip.simulate(**kw, plant_fmu=native_fmus["RotaryInvertedPendulum", "2.0"],
                          controller_fmu=native_fmus["StateFeedbackController", "2.0"],
                          reference_fmu=native_fmus["ArmReference", "2.0"])
    assert_same_result(packed, native, "tracking")
    assert np.ptp(packed.plant["theta1"]) > 0.5  # the arm followed the square wave


# Start values that make each FMU alone move: the plant falls, the controller sees a tilt.
ALONE = {"RotaryInvertedPendulum": {"theta2_0": 0.1, "b1": 1e-4},
         "StateFeedbackController": {"theta2": 0.1},
         "ArmReference": {}}


@pytest.mark.parametrize("fmi_version", FMI_VERSIONS)
@pytest.mark.parametrize("name", [name for name, _, _ in FMUS])
def test_each_fmu_alone_is_bit_identical_with_the_native_build(native_fmus, name, fmi_version):
    kw = dict(stop_time=10.0, output_interval=1e-3, start_values=ALONE[name])
    packed = fmpy.simulate_fmu(str(packed_path(name, fmi_version)), **kw)
    native = fmpy.simulate_fmu(str(native_fmus[name, fmi_version]), **kw)
    assert packed.dtype.names == native.dtype.names
    for variable in packed.dtype.names:
        np.testing.assert_array_equal(packed[variable], native[variable], err_msg=variable)
    assert any(np.ptp(packed[v]) > 0 for v in packed.dtype.names if v != "time")  # not a constant
