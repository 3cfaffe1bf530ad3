"""The SSP commands: ``cosim run SYSTEM.ssp`` and ``cosim export ssp`` (each in a fork of
the test process, ``cli_in_fork`` of tests/conftest.py: the command's exit code and what
it prints, without an interpreter's start-up), ``cosim scenario from-ssp`` (in process)."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

import cosim
import ssp_systems as S
from cosim.cli import main


@pytest.fixture
def cosim_command(cli_in_fork, monkeypatch):
    """``cosim ARGS`` run in folder ``cwd`` (a fork of this process: ``cli_in_fork``),
    without a progress bar (CI)."""

    def run(*args, cwd):
        monkeypatch.chdir(cwd)
        monkeypatch.setenv("CI", "true")
        return cli_in_fork(list(args), timeout=300)

    return run


def test_cosim_run_on_an_ssp_archive(loop_system, tmp_path, cosim_command):
    out = tmp_path / "out"
    # the interpreted engine (the compiled one on an imported system: test_ssp_import.py)
    done = cosim_command("run", str(loop_system["ssp"]), "--out", str(out), "--no-plots",
                         "--set", "simulation.compiled=false", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("Loop: ok: 201 points, t = 0 .. 2, ")
    assert done.stdout.rstrip().endswith(f"-> {out}")
    table = np.genfromtxt(out / "result.csv", delimiter=",", names=True)
    np.testing.assert_allclose(np.column_stack([table["lag1x"], table["sub__lag2x"]]),
                               S.loop_reference(), rtol=0, atol=1e-8)
    want = cosim.load_scenario(loop_system["ssp"]).run(plots=False)
    np.testing.assert_array_equal(table["lag1x"], want["lag1.x"])  # %.17g: exact
    assert (out / "report.html").is_file()


def test_cosim_export_ssp_names_what_it_leaves_out(ssp_fmus, tmp_path, capsys, cosim_command):
    (tmp_path / "s.toml").write_text(f"""\
title = "lag and source"
connections = ["push.y -> lag.u"]
[simulation]
stop = 1.0
step = 0.01
[components.lag]
fmu = {str(ssp_fmus["Lag"])!r}
parameters = {{tau = 0.5}}
[components.push]
source = "expression"
expression = "sin(t)"
""")
    done = cosim_command("export", "ssp", "s.toml", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "wrote s.ssp: 1 FMU component (lag)",
        "  push: left out: a Python component (source 'expression') has no FMU to pack; "
        "its connections are left out too: push.y -> lag.u"]
    with zipfile.ZipFile(tmp_path / "s.ssp") as zf:
        assert "resources/Lag.fmu" in zf.namelist()
    target = tmp_path / "s.ssp"
    assert main(["export", "ssp", str(tmp_path / "s.toml"), "--out", str(target)]) == 2
    assert capsys.readouterr().err == (f"cosim: error: {target}: exists already; use --force "
                                       f"to overwrite it\n")


def test_scenario_from_ssp_writes_a_scenario_that_runs(loop_system, tmp_path, capsys):
    out = tmp_path / "loop.toml"
    assert main(["scenario", "from-ssp", str(loop_system["ssd"]), "--out", str(out)]) == 0
    assert capsys.readouterr().out == f"wrote {out}; run it with: cosim run {out}\n"
    result = cosim.load_scenario(out).run(plots=False)
    np.testing.assert_allclose(result["sub__lag2.x"], S.loop_reference()[:, 1],
                               rtol=0, atol=1e-8)


def test_export_with_overrides_and_force(loop_system, tmp_path, capsys):
    out = tmp_path / "x.ssp"
    out.write_bytes(b"old")
    args = ["export", "ssp", str(loop_system["ssd"]), "--out", str(out), "--force",
            "--set", "components.lag1.parameters.tau=0.125"]
    assert main(args) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"wrote {out}: 3 FMU components (lag1, sub__gain, sub__lag2)"]
    with zipfile.ZipFile(out) as zf:
        ssv = zf.read("resources/lag1.ssv").decode()
    assert '<ssv:Parameter name="tau">\n      <ssv:Real value="0.125"/>' in ssv
