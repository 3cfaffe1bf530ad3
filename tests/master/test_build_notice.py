"""``cosim: building ...`` on stderr when an FMU is compiled, nothing on a cache hit."""

import pathlib
import re
import shutil
import subprocess
import sys

import pytest

from cosim.cli import configure_logging, notices_on_stderr
from fmus.build import build_cached

MODELS = pathlib.Path(__file__).parent / "models"



@pytest.fixture(autouse=True)
def _quiet_logging_after():
    yield
    configure_logging(0)


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("COSIM_FMU_CACHE", str(cache))
    return cache


@pytest.mark.parametrize("verbosity", [0, 1])
def test_a_compile_prints_two_lines_a_cache_hit_none(tmp_path, private_cache, capsys,
                                                     verbosity):
    model = shutil.copytree(MODELS / "LinearODE", tmp_path / "LinearODE")
    configure_logging(verbosity)
    with notices_on_stderr():                                 # what cosim.cli.main does
        fmu = build_cached(model, 2)
        err = capsys.readouterr().err.splitlines()
    assert fmu.is_file() and fmu.is_relative_to(private_cache)
    assert err[0] == "cosim: building LinearODE (FMI 2) from source, first use ..."
    assert re.fullmatch(r"cosim: built LinearODE \(FMI 2\) in \d+\.\d s", err[1]), err
    assert len(err) == 2
    with notices_on_stderr():
        assert build_cached(model, 2) == fmu                      # cache hit: silent
    assert capsys.readouterr().err == ""
    (model / "model.c").write_text((model / "model.c").read_text() + "\n/* edited */\n")
    assert build_cached(model, 2) != fmu          # a compile outside a command:
    err = capsys.readouterr().err.splitlines()    # the project's INFO log only, at -v
    if verbosity == 0:
        assert err == []
    else:
        assert err[0] == ("INFO fmus.build.notice: building LinearODE (FMI 2) from source, "
                          "first use ...")


def test_the_python_api_prints_nothing(tmp_path, private_cache):
    """Without the command line's logging set-up the notice is an INFO record only."""
    model = shutil.copytree(MODELS / "LinearODE", tmp_path / "LinearODE")
    code = ("import sys; from fmus.build import build_cached; "
            "print(build_cached(sys.argv[1], 3))")
    proc = subprocess.run([sys.executable, "-c", code, str(model)], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout.strip().endswith("LinearODE.fmu")


def test_cosim_info_of_a_plant_announces_its_build(private_cache):
    """End to end: a fresh cache, ``cosim info`` of a plant of fmus/ (compiled), twice."""
    cmd = [sys.executable, "-m", "cosim.cli", "info", "TwoMassContact"]
    first = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr
    lines = first.stderr.splitlines()
    assert lines[0] == "cosim: building TwoMassContact (FMI 2) from source, first use ..."
    assert re.fullmatch(r"cosim: built TwoMassContact \(FMI 2\) in \d+\.\d s", lines[1])
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert second.returncode == 0 and second.stderr == ""
    assert second.stdout == first.stdout


def test_docs_show_the_lines_printed():
    root = pathlib.Path(__file__).parents[2]
    doc = " ".join((root / "docs" / "master.md").read_text().split())
    assert ("prints `cosim: building TwoMassContact (FMI 2) from source, first use ...` and "
            "`cosim: built TwoMassContact (FMI 2) in 1.2 s` on stderr") in doc
    readme = " ".join((root / "fmus" / "README.md").read_text().split())
    assert ("the logger `fmus.build.notice`, which the `cosim` command prints as "
            "`cosim: building NAME (FMI 2) from source, first use ...`") in readme


def test_readme_quotes_the_line():
    root = pathlib.Path(__file__).parents[2]
    readme = " ".join((root / "README.md").read_text().split())
    assert ("saying so on stderr: `cosim: building TwoMassContact (FMI 2) from source, "
            "first use ...`") in readme
