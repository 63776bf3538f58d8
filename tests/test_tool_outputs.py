"""The build and benchmark tools (python -m rip.rigs, rip.compatibility, rip.icons, rip.ssp,
rip.mpc_bench) refuse an output folder they cannot make before they do any work, naming the
option, instead of a traceback at the end."""

import pytest

from rip import compatibility, icons, mpc_bench, rigs, ssp


@pytest.mark.parametrize("main, option, name, is_file", [
    (rigs.main, "--out", "rigs", False),
    (compatibility.main, "--out", "compatibility", False),
    (icons.main, "--out", "icons", False),
    (ssp.main, "--out", "loop.ssp", True),
    (mpc_bench.main, "--figure", "roa.png", True),
])
def test_an_output_folder_that_cannot_be_made_is_refused_naming_the_option(tmp_path, capsys, main, option, name,
                                                                          is_file):
    blocker = tmp_path / "a file"
    blocker.write_text("")
    path = blocker / name
    with pytest.raises(SystemExit) as e:
        main([option, str(path)])
    folder = path.parent if is_file else path
    err = capsys.readouterr().err
    assert e.value.code == 2 and f"{option} {path}: the folder {folder} cannot be made" in err, err
