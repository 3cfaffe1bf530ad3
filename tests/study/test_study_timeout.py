"""A wall-clock limit per sweep point (issue 12): a point over it is a failed row
"timeout after X s", not stored (a rerun computes it again); a worker stuck in an FMU
call that never returns is ended and replaced, and the other points are computed."""

import csv
import json
from pathlib import Path

import pytest

from cosim import watchdog
from cosim.cli import main
from fmus.build import build_fmu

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
values = [0, 4]
[[axis]]
key = "simulation.stop"
values = [0.2, 1e4]
[[metric]]
name = "xmax"
kind = "max_abs"
signal = "plant.x"
"""


@pytest.fixture
def sweep_file(tmp_path_factory, tmp_path):
    fmu = build_fmu(MODELS / "StepCrash", tmp_path_factory.mktemp("fmu"), 2)
    (tmp_path / "base.toml").write_text(BASE.format(fmu=fmu))
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path / "sweep.toml"


def test_points_over_the_limit_are_failed_rows(sweep_file, tmp_path, capsys):
    """mode 0, stop 0.2: ok, x(0.2) = 0.4; mode 0, stop 1e4 (1e7 points): over the
    limit while stepping; mode 4 (doStep sleeps forever from t = 0.1): the worker is
    ended and replaced."""
    out = tmp_path / "out"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "2", "--timeout",
                 "1", "--no-progress", "--no-report"]) == 0
    assert watchdog.EXIT_ON_HANG is False  # restored after the command
    rows = {(int(float(r["components.plant.parameters.mode"])),
             float(r["simulation.stop"])): r
            for r in csv.DictReader(open(out / "summary.csv"))}
    ok = rows[(0, 0.2)]
    assert ok["status"] == "ok" and float(ok["xmax"]) == pytest.approx(0.4, rel=1e-12)
    slow = rows[(0, 1e4)]
    assert slow["status"] == "failed" and slow["reason"].startswith("timeout after 1 s at t = ")
    for stop in (0.2, 1e4):
        hung = rows[(4, stop)]
        assert hung["status"] == "failed"
        assert hung["reason"] == ("timeout after 1 s; plant: fmi2DoStep at t = 0.099 did not "
                                  "return, process ended")
    stored = [json.loads(p.read_text())["status"] for p in (out / "points").glob("*.json")]
    assert stored == ["ok"]  # timeouts are not stored: a rerun computes them again
    assert "4 points (1 ok, 0 diverged, 3 failed), 1 computed, 0 reused" in capsys.readouterr().out
