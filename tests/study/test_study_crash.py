"""Sweep points whose FMU crashes the process running them (a NULL dereference, an
``exit(0)`` inside doStep): serial and in a pool, each is a failed row whose reason
names the call and the time (the point ran supervised, cosim.runtime.supervisor), stored like
other failures (a rerun reuses it and crashes nothing), and the other points are
computed."""

import csv
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim.cli import main
from cosim.process import scratch
from fmus.build import build_fmu

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False

MODELS = Path(__file__).resolve().parents[1] / "master" / "models"

BASE = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 0.2
step = 0.001
[components.src]
source = "constant"
value = 2.0
[components.plant]
fmu = "{fmu}"
parameters = {{ mode = 0, t_fail = 0.1 }}
"""
SWEEP = """
base = "base.toml"
[[axis]]
key = "components.plant.parameters.mode"
values = [0, 1, 5]
[[metric]]
name = "xmax"
kind = "max_abs"
signal = "plant.x"
"""
REASONS = {1: "plant: fmi2DoStep crashed (SIGSEGV) at t = 0.099",
           5: "plant: fmi2DoStep crashed (exit code 0 before the run ended) at t = 0.099"}


@pytest.fixture
def sweep_file(tmp_path_factory, tmp_path):
    fmu = build_fmu(MODELS / "StepCrash", tmp_path_factory.mktemp("fmu"), 2)
    (tmp_path / "base.toml").write_text(BASE.format(fmu=fmu))
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path / "sweep.toml"


def _rows(out):
    return {int(float(r["components.plant.parameters.mode"])): r
            for r in csv.DictReader(open(out / "summary.csv"))}


@pytest.mark.parametrize("workers", ["1", "2"], ids=["serial", "pool"])
def test_crashing_points_are_failed_rows_and_the_others_run(sweep_file, tmp_path, capsys,
                                                            workers, monkeypatch):
    """... and every FMU the points' processes extracted (the crashed ones' too) is in
    the sweep process's own temporary folder (cosim.process.scratch), which goes when
    that process exits: nothing else is left in the temporary directory."""
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    monkeypatch.setattr(scratch, "_root", [])
    out = tmp_path / "out"
    args = ["sweep", str(sweep_file), "--out", str(out), "--workers", workers,
            "--no-progress", "--no-report", "--save-runs"]
    assert main(args) == 0
    rows = _rows(out)
    assert rows[0]["status"] == "ok" and float(rows[0]["xmax"]) == pytest.approx(0.4, rel=1e-12)
    for mode, reason in REASONS.items():
        assert rows[mode]["status"] == "failed" and rows[mode]["reason"] == reason
        # the saved run: every row before the crash, result.json "crashed"
        run_dir = out / "runs" / rows[mode]["key"]
        data = read_csv(run_dir / "result.csv")
        np.testing.assert_array_equal(data["time"], np.arange(100) * 1e-3)
        meta = json.loads((run_dir / "result.json").read_text())
        assert meta["status"] == "crashed" and meta["message"] == reason
        assert meta["rows"] == 100
    stored = sorted(json.loads(p.read_text())["status"] for p in (out / "points").glob("*.json"))
    assert stored == ["failed", "failed", "ok"]  # a crash is a failure like others
    assert ('3 points (1 ok, 0 diverged, 2 failed: 1 x "plant: fmi2DoStep crashed (SIGSEGV) at '
            't = 0.099", 1 x "plant: fmi2DoStep crashed (exit code 0 before the run ended) at '
            't = 0.099"), 3 computed, 0 reused') in capsys.readouterr().out
    # the rerun reuses the three records: no point runs (and crashes) again
    assert main(args) == 0
    assert ('3 points (1 ok, 0 diverged, 2 failed: 1 x "plant: fmi2DoStep crashed (SIGSEGV) at '
            't = 0.099", 1 x "plant: fmi2DoStep crashed (exit code 0 before the run ended) at '
            't = 0.099"), 0 computed, 3 reused') in capsys.readouterr().out
    assert _rows(out)[1]["reason"] == REASONS[1]
    assert [name for name, pid in scratch._root] == [str(p) for p in temp.iterdir()]
    assert scratch._root[0][1] == os.getpid()  # made here, removed at this process's exit


def test_a_serial_point_killed_from_outside_is_retried_not_stored(loop_sweep, tmp_path):
    """SIGKILL of a point's process is no FMU's doing (kill -9, the out-of-memory
    killer): serial too, the point is retried once on its own and then computed."""
    from cosim.study import load_sweep

    flag = tmp_path / "die.flag"
    flag.write_text("")
    sweep_file = loop_sweep(num=4, gains="[2.0]",
                            extra=f', "die_once_flag" = "{flag}", "die_at" = 0.01')
    result = load_sweep(sweep_file).run(tmp_path / "out", workers=1)
    assert not flag.exists()  # the point's process did die
    assert [r["status"] for r in result.rows] == ["ok", "ok", "ok", "diverged"]
