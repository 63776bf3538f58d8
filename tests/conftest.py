"""Fixtures shared by the tests: the plant FMU (tests/test_plant_*.py), the built packages, the
references and the measured figures."""

import os
import tempfile
import zipfile

import fmpy
import pytest

import fmi_raw
import measured as measured_figures
import reference


@pytest.fixture(scope="session", autouse=True)
def temporary_files(tmp_path_factory):
    """Every temporary file of the session (this process's, its children's and those of the
    libraries it calls: fmpy, Ecos, libcosim, Dask) inside pytest's own temporary folder, which
    pytest prunes to its last few runs: what a library leaves behind does not fill the disk."""
    folder = tmp_path_factory.mktemp("tmp", numbered=False)
    saved = os.environ.get("TMPDIR"), tempfile.tempdir
    os.environ["TMPDIR"] = str(folder)
    tempfile.tempdir = str(folder)
    yield folder
    if saved[0] is None:
        os.environ.pop("TMPDIR")
    else:
        os.environ["TMPDIR"] = saved[0]
    tempfile.tempdir = saved[1]


@pytest.fixture(scope="session")
def plant_fmu():
    """Path of the packed plant FMU (built by ./scripts/build)."""
    if not fmi_raw.FMU_PATH.is_file():
        pytest.fail(f"{fmi_raw.FMU_PATH} is missing: run ./scripts/build first", pytrace=False)
    return fmi_raw.FMU_PATH


@pytest.fixture(scope="session")
def built_package():
    """The members of a package ./scripts/build wrote (an SSP), {name: bytes}: `built_package(path)`."""

    def members(path):
        if not path.is_file():
            pytest.fail(f"{path} is missing: run ./scripts/build first", pytrace=False)
        with zipfile.ZipFile(path) as zf:
            return {name: zf.read(name) for name in zf.namelist()}

    return members


@pytest.fixture(scope="session")
def plant_dir(plant_fmu, tmp_path_factory):
    """The plant FMU extracted once for the whole session."""
    return fmpy.extract(str(plant_fmu), unzipdir=str(tmp_path_factory.mktemp("plant_fmu")))


@pytest.fixture(scope="session")
def plant_md(plant_dir):
    return fmi_raw.model_description(plant_dir)


@pytest.fixture
def new_plant(plant_dir):
    """Factory of plant instances (fmi_raw.Plant), all freed after the test."""
    made = []

    def make(**kwargs):
        plant = fmi_raw.Plant(plant_dir, **kwargs)
        made.append(plant)
        return plant

    yield make
    for plant in made:
        plant.free()


@pytest.fixture(scope="session")
def fall_reference():
    """The docs/model.md section 3 fall: released at rest from theta2 = 0.1, u = 0, 2 s (dense)."""
    return reference.simulate(reference.params(), [0.0, 0.1, 0.0, 0.0], 0.0, 2.0)


@pytest.fixture(scope="session")
def measured():
    """A dict the tests fill with measured figures (name -> value) for the summary."""
    return measured_figures.FIGURES


def pytest_terminal_summary(terminalreporter):
    if measured_figures.FIGURES:
        terminalreporter.section("measured figures")
        for name, value in measured_figures.FIGURES.items():
            terminalreporter.write_line(f"{name}: {value:.3g}")


# Tests whose oracle is a floating-point library (numpy.linalg, scipy, python-control): their
# last bits depend on the machine's OpenBLAS kernel, so ./scripts/test runs them again under
# other kernels (`-m library_oracle`). Found from the test module's source, so a new test of
# that kind is included without a list to keep.
LIBRARY_ORACLES = ("scipy", "import control", "np.linalg", "numpy.linalg", "lapack_eig", "import reference",
                   "controller_helpers", "_reference")


def pytest_configure(config):
    config.addinivalue_line("markers", "library_oracle: compares with numpy.linalg, scipy or python-control")


def pytest_collection_modifyitems(config, items):
    sources = {}
    for item in items:
        path = getattr(item, "path", None)
        if path is None:
            continue
        if path not in sources:
            text = path.read_text(errors="replace")
            sources[path] = any(word in text for word in LIBRARY_ORACLES)
        if sources[path]:
            item.add_marker(pytest.mark.library_oracle)
