"""The native master on hostile SSP files: a malformed or truncated package, malformed XML, entries
that point outside the archive or write outside it when extracted, entries far larger than any
SSP or FMU needs, missing FMUs, unknown or mistyped connectors, and zero, negative or NaN times.

Each run must end with a clear error naming what is wrong, a non-zero exit, nothing written
outside the master's temporary folder, and no temporary folder left behind. The master runs with
its own empty TMPDIR and working directory, so both can be checked afterwards."""

import io
import re
import subprocess
import zipfile

import pytest

from rip import master, ssp

CLI = master.ROOT / "target" / "release" / "cosim"
SSD = "SystemStructure.ssd"
PLANT = "resources/RotaryInvertedPendulum.fmu"


def entries(path=ssp.SSP):
    with zipfile.ZipFile(path) as z:
        return {i.filename: z.read(i) for i in z.infolist()}


def packed(files, compression=zipfile.ZIP_DEFLATED):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression) as z:
        for name, data in files.items():
            z.writestr(name, data)
    return buffer.getvalue()


def with_ssd(edit):
    files = entries()
    files[SSD] = edit(files[SSD].decode()).encode()
    return packed(files)


def with_plant_fmu(edit):
    """The loop's SSP with its plant FMU's entries edited (a dict of name -> bytes). Python's
    zipfile strips a leading "/" from entry names, so an absolute name is written under a
    stand-in of the same length and put back in the archive's bytes."""
    files = entries()
    with zipfile.ZipFile(io.BytesIO(files[PLANT])) as z:
        fmu = {i.filename: z.read(i) for i in z.infolist()}
    edited = edit(fmu)
    absolute = [name for name in edited if name.startswith("/")]
    fmu_bytes = packed({("X" + name[1:] if name.startswith("/") else name): data for name, data in edited.items()})
    for name in absolute:
        fmu_bytes = fmu_bytes.replace(("X" + name[1:]).encode(), name.encode())
    files[PLANT] = fmu_bytes
    return packed(files)


def large_entry(name, size, files=None):
    """A zip with one entry of `size` bytes of spaces, deflated (a few MB per GB), streamed so
    that the test never holds it in memory."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as z:
        for other, data in (files or {}).items():
            z.writestr(other, data)
        info = zipfile.ZipInfo(name)
        info.compress_type = zipfile.ZIP_DEFLATED
        with z.open(info, "w", force_zip64=True) as entry:
            chunk = b" " * (1 << 24)
            for _ in range(size // len(chunk)):
                entry.write(chunk)
    return buffer.getvalue()


def run(tmp_path, package, *options, times=("--step", "0.001", "--stop-time", "0.01")):
    """Runs the master on `package` (bytes) with `times` and `options`, in an empty working
    directory with an empty TMPDIR; returns (exit code, stderr, files left in either)."""
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    path = tmp_path / "hostile.ssp"
    path.write_bytes(package)
    args = dict(zip(times[::2], times[1::2]))
    args.update(dict(zip(options[::2], options[1::2])))
    done = subprocess.run([str(CLI), "run", str(path), *[x for kv in args.items() for x in kv],
                           "-o", str(tmp_path / "out.csv")],
                          cwd=work, env={"TMPDIR": str(tmp), "PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True, timeout=120)
    left = sorted(str(p.relative_to(tmp_path)) for p in [*work.rglob("*"), *tmp.rglob("*")])
    return done.returncode, done.stderr, left


def refused(tmp_path, package, *options, says, **run_options):
    code, stderr, left = run(tmp_path, package, *options, **run_options)
    assert code != 0, stderr
    assert left == [], f"left behind: {left}"
    assert re.search(says, stderr), stderr
    assert len(stderr) < 2000 and "panicked" not in stderr, stderr
    return stderr


def test_a_clean_run_leaves_no_temporary_folder(tmp_path):
    """The baseline: the shipped SSP runs, and its extracted FMUs are removed afterwards."""
    code, stderr, left = run(tmp_path, ssp.SSP.read_bytes())
    assert code == 0, stderr
    assert left == [], left


PACKAGES = {
    "not a zip": lambda: b"this is not a zip archive\n" * 100,
    "empty file": lambda: b"",
    "truncated zip": lambda: ssp.SSP.read_bytes()[: len(ssp.SSP.read_bytes()) // 2],
    "no SystemStructure.ssd": lambda: packed({k: v for k, v in entries().items() if k != SSD}),
    "SSD truncated": lambda: with_ssd(lambda t: t[: len(t) // 2]),
    "SSD not XML": lambda: with_ssd(lambda t: "{ \"json\": true }"),
    "SSD not UTF-8": lambda: packed({**entries(), SSD: b"\xff\xfe<\x00s\x00"}),
    "SSD with an entity bomb": lambda: with_ssd(lambda t: t.replace(
        "<ssd:SystemStructureDescription",
        '<!DOCTYPE x [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
        '<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;"><!ENTITY d "&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;">]>'
        "<ssd:SystemStructureDescription", 1).replace('name="plant"', 'name="&d;"', 1)),
    "SSD with an external entity": lambda: with_ssd(lambda t: t.replace(
        "<ssd:SystemStructureDescription",
        '<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]><ssd:SystemStructureDescription', 1)
        .replace('name="plant"', 'name="&e;"', 1)),
    "parameter set malformed": lambda: packed({**entries(), "resources/PaperDefaults.plant.ssv": b"<ssv:Parame"}),
    "parameter set missing": lambda: packed({k: v for k, v in entries().items()
                                             if k != "resources/PaperDefaults.plant.ssv"}),
}

SAYS = {
    "not a zip": "not a zip", "empty file": "not a zip", "truncated zip": "not a zip",
    "no SystemStructure.ssd": "no SystemStructure.ssd", "SSD truncated": "SystemStructure.ssd",
    "SSD not XML": "SystemStructure.ssd", "SSD not UTF-8": "SystemStructure.ssd",
    "SSD with an entity bomb": "SystemStructure.ssd|entit", "SSD with an external entity": "SystemStructure.ssd|entit",
    "parameter set malformed": "PaperDefaults.plant.ssv", "parameter set missing": "PaperDefaults.plant.ssv",
}


@pytest.mark.parametrize("case", PACKAGES)
def test_a_malformed_package_is_refused_with_its_reason(tmp_path, case):
    refused(tmp_path, PACKAGES[case](), says=SAYS[case])


# Component sources that point outside the archive, or nowhere.
SOURCES = ["../../../RotaryInvertedPendulum.fmu", "/etc/passwd", "resources/none.fmu", "resources/",
           "file:///etc/passwd", "C:\\\\Windows\\\\win.ini", ""]


@pytest.mark.parametrize("source", SOURCES)
def test_a_component_source_outside_the_archive_is_a_missing_fmu(tmp_path, source):
    stderr = refused(tmp_path, with_ssd(lambda t: t.replace(f'source="{PLANT}"', f'source="{source}"')),
                     says="plant")
    assert "FMU" in stderr or "fmu" in stderr, stderr


FMUS = {
    "not a zip": lambda fmu: None,
    "no modelDescription.xml": lambda fmu: {k: v for k, v in fmu.items() if k != "modelDescription.xml"},
    "modelDescription.xml truncated": lambda fmu: {**fmu, "modelDescription.xml": fmu["modelDescription.xml"][:500]},
    "no binary": lambda fmu: {k: v for k, v in fmu.items() if not k.startswith("binaries/")},
    "binary not a library": lambda fmu: {**fmu, "binaries/linux64/RotaryInvertedPendulum.so": b"\x7fELF garbage"},
}


@pytest.mark.parametrize("case", FMUS)
def test_a_broken_fmu_is_named_with_its_component(tmp_path, case):
    if case == "not a zip":
        files = entries()
        files[PLANT] = b"not a zip archive" * 100
        package = packed(files)
    else:
        package = with_plant_fmu(FMUS[case])
    refused(tmp_path, package, says="plant")


@pytest.mark.parametrize("name", ["../../escaped.txt", "../work/escaped.txt", "/tmp/escaped-from-fmu.txt",
                                  "resources/../../../escaped.txt", "C:/escaped.txt", "\\\\server\\escaped.txt"])
def test_an_fmu_entry_that_escapes_its_folder_writes_nothing_outside(tmp_path, name):
    """Zip slip: an FMU entry named to land outside the extraction folder. The FMU is refused
    before anything is extracted, naming the entry; nothing appears outside."""
    target = tmp_path / "escaped.txt"
    outside = [target, tmp_path / "work" / "escaped.txt", tmp_path.parent / "escaped.txt"]
    package = with_plant_fmu(lambda fmu: {**fmu, name: b"escaped"})
    stderr = refused(tmp_path, package, says="plant")
    assert "outside the FMU" in stderr, stderr
    assert not any(p.exists() for p in outside), stderr


GIB = 1 << 30


def test_a_very_large_ssd_is_refused_without_reading_it(tmp_path):
    files = {k: v for k, v in entries().items() if k != SSD}
    stderr = refused(tmp_path, large_entry(SSD, GIB, files), says="SystemStructure.ssd")
    assert "larger than" in stderr, stderr


def test_a_very_large_fmu_entry_is_refused_without_extracting_it(tmp_path):
    files = entries()
    with zipfile.ZipFile(io.BytesIO(files[PLANT])) as z:
        fmu = {i.filename: z.read(i) for i in z.infolist()}
    files[PLANT] = large_entry("resources/huge.bin", 5 * GIB // 4, fmu)
    stderr = refused(tmp_path, packed(files), says="plant")
    assert "larger than" in stderr, stderr


CONNECTORS = {
    "unknown connector": (lambda t: t.replace('startConnector="theta1"', 'startConnector="no_such_output"', 1),
                          "no_such_output"),
    "unknown component": (lambda t: t.replace('startElement="plant"', 'startElement="nobody"', 1), "nobody"),
    "mistyped connector": (lambda t: re.sub(r'(<ssd:Connector name="u" kind="input"[^>]*>\s*)<ssc:Real[^>]*/>',
                                            r"\1<ssc:Integer/>", t, count=1), r"\bu\b"),
    "input to input": (lambda t: t.replace('startElement="plant" startConnector="theta1"',
                                           'startElement="plant" startConnector="u"', 1), r"\bu\b"),
}


@pytest.mark.parametrize("case", CONNECTORS)
def test_a_bad_connection_is_named(tmp_path, case):
    edit, says = CONNECTORS[case]
    ssd = entries()[SSD].decode()
    assert edit(ssd) != ssd, "the edit did not apply to the shipped SSD"
    refused(tmp_path, with_ssd(edit), says=says)


@pytest.mark.parametrize("option, value", [("--step", "0"), ("--step", "-0.001"), ("--step", "nan"),
                                           ("--step", "inf"), ("--stop-time", "nan"), ("--stop-time", "inf"),
                                           ("--start-time", "nan"), ("--start-time", "inf"),
                                           ("--stop-time", "-1")])
def test_a_zero_negative_or_non_finite_time_is_refused(tmp_path, option, value):
    name = option.lstrip("-").replace("-", "_")
    refused(tmp_path, ssp.SSP.read_bytes(), option, value, says=name)


@pytest.mark.parametrize("attribute, value", [("startTime", "nan"), ("stopTime", "nan"), ("stopTime", "-1"),
                                              ("stopTime", "1e400"), ("startTime", "abc")])
def test_a_bad_default_experiment_is_refused(tmp_path, attribute, value):
    """The SSD's DefaultExperiment gives the times the command line leaves out."""
    ssd = entries()[SSD].decode()
    assert "<ssd:DefaultExperiment" in ssd
    edit = lambda t: re.sub(rf'(<ssd:DefaultExperiment[^>]*?){attribute}="[^"]*"', rf'\1{attribute}="{value}"', t)
    if edit(ssd) == ssd:
        edit = lambda t: t.replace("<ssd:DefaultExperiment", f'<ssd:DefaultExperiment {attribute}="{value}"', 1)
    times = ("--step", "0.001") if attribute == "stopTime" else ("--step", "0.001", "--stop-time", "0.01")
    snake = re.sub("([A-Z])", r"_\1", attribute).lower()
    refused(tmp_path, with_ssd(edit), times=times, says=f"{attribute}|{snake}")
