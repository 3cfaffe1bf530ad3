"""A wall-clock limit per sweep point (issue 12): a point over it is a failed row
"timeout after X s", not stored (a rerun computes it again); a worker stuck in an FMU
call that never returns is ended and replaced, and the other points are computed."""

import csv
import json
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.runtime import watchdog
from fmus.build import build_cached

MODELS = Path(__file__).resolve().parents[1] / "master" / "models"

BASE = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 0.2
step = 0.001
compiled = false   # the interpreted engine: no numba load inside a point's limit
[components.src]
source = "constant"
value = 2.0
[components.plant]
fmu = "{fmu}"
parameters = {{ mode = 0, t_fail = 0.1 }}
"""
#: StepCrash from t_fail = 0.1: mode 8 sleeps 1 ms in every evaluation (a long run that
#: takes wall-clock time, not CPU), mode 4 sleeps forever in its first
SLOW, HANG = 8, 4
SWEEP = """
base = "base.toml"
[[axis]]
key = "components.plant.parameters.mode"
values = [8, 4]
[[axis]]
key = "simulation.stop"
values = [0.1, 1e4]
[[metric]]
name = "xmax"
kind = "max_abs"
signal = "plant.x"
"""


@pytest.fixture
def sweep_file(tmp_path_factory, tmp_path):
    fmu = build_cached(MODELS / "StepCrash", 2)
    (tmp_path / "base.toml").write_text(BASE.format(fmu=fmu))
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path / "sweep.toml"


def test_points_over_the_limit_are_failed_rows(sweep_file, tmp_path, capsys):
    """mode 8, stop 0.1: ok, x(0.1) = 0.2 (it ends where the slowing down starts); mode
    8, stop 1e4 (1e7 points, slowed down from t = 0.1): over the limit while stepping;
    mode 4 (doStep sleeps forever from t = 0.1): the worker is ended and replaced."""
    out = tmp_path / "out"
    # 3 s: the short point needs milliseconds, the long one's stepping starts within a
    # fraction of a second, on a loaded machine too
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "2", "--timeout",
                 "3", "--no-progress", "--no-report"]) == 0
    assert watchdog.EXIT_ON_HANG is False  # restored after the command
    rows = {(int(float(r["components.plant.parameters.mode"])),
             float(r["simulation.stop"])): r
            for r in csv.DictReader(open(out / "summary.csv"))}
    ok = rows[(SLOW, 0.1)]
    assert ok["status"] == "ok" and float(ok["xmax"]) == pytest.approx(0.2, rel=1e-12)
    slow = rows[(SLOW, 1e4)]
    assert slow["status"] == "failed" and slow["reason"].startswith("timeout after 3 s at t = ")
    for stop in (0.1, 1e4):
        hung = rows[(HANG, stop)]
        assert hung["status"] == "failed"
        assert hung["reason"] == ("timeout after 3 s; plant: fmi2DoStep at t = 0.099 did not "
                                  "return, process ended")
    stored = [json.loads(p.read_text())["status"] for p in (out / "points").glob("*.json")]
    assert stored == ["ok"]  # timeouts are not stored: a rerun computes them again
    line = capsys.readouterr().out
    assert ('4 points (1 ok, 0 diverged, 3 failed: 2 x "timeout after 3 s; plant: fmi2DoStep at '
            't = 0.099 did not return, process ended", 1 x "timeout after 3 s at t = ') in line
    assert '"), 1 computed, 0 reused' in line


ISOLATED_SWEEP = """
base = "base.toml"
set = {{ "components.plant.isolation" = "process", "components.plant.isolation_timeout" = {limit}, "simulation.on_failure" = "{on_failure}" }}
[[axis]]
key = "components.plant.parameters.mode"
values = [0, 4]
[[metric]]
name = "xmax"
kind = "max_abs"
signal = "plant.x"
"""


@pytest.mark.parametrize("on_failure", ["error", "diverged"])
def test_isolation_timeouts_are_not_stored(sweep_file, tmp_path, on_failure):
    """mode 4 (doStep sleeps forever from t = 0.1) in its own process: the call over
    isolation_timeout is a failed row, computed again by a rerun with a larger limit
    (isolation_timeout is not part of the key: the rerun looks up the same points)."""
    from cosim.study import load_sweep

    out = tmp_path / "out"
    rows = {}
    # "computed" counts the stored points; the failed row's reason shows it was run again
    for limit, computed, reused in ((1, 1, 0), (1.5, 0, 1)):
        sweep = tmp_path / "isolated.toml"
        sweep.write_text(ISOLATED_SWEEP.format(limit=limit, on_failure=on_failure))
        result = load_sweep(sweep).run(out, workers=1, progress=False)
        assert (result.n_computed, result.n_reused) == (computed, reused)
        ok, hung = result.rows
        assert ok["status"] == "ok" and ok["xmax"] == pytest.approx(0.4, rel=1e-12)
        assert hung["status"] == "failed"
        raised = "CallTimedOut: " if on_failure == "error" else ""  # else: the run's message
        assert hung["reason"] == raised + (f"plant: doStep did not return within {limit:g} s at "
                                  f"t = 0.099; the isolated FMU process was killed "
                                  f"(isolation_timeout)")
        rows[limit] = result.rows
        stored = [json.loads(p.read_text())["status"] for p in (out / "points").glob("*.json")]
        assert stored == ["ok"]
    assert rows[1][0]["key"] == rows[1.5][0]["key"] and rows[1][1]["key"] == rows[1.5][1]["key"]


def _raises_timeout(overrides):
    raise TimeoutError("the license server did not answer within 3 s")


def _reports_wall_clock(overrides):
    from cosim.study.points import RunOutcome

    return RunOutcome(None, "diverged", "over my own limit", {"wall_clock_failure": True})


def _raises_value_error(overrides):
    raise ValueError("k = -1: expected k > 0")


@pytest.mark.parametrize("fn,status,timed_out", [
    (_raises_timeout, "failed", True), (_reports_wall_clock, "failed", True),
    (_raises_value_error, "failed", False)])
def test_wall_clock_failures_of_point_functions_are_marked(fn, status, timed_out):
    """compute_point marks what the sweep must not store: a TimeoutError raised, or an
    outcome whose metadata says wall_clock_failure; an ordinary failure is stored."""
    from cosim.study.points import FunctionRunner, PointTask, compute_point

    record = compute_point(PointTask("k", FunctionRunner(fn), {}, ()))
    assert record["status"] == status and record["diverged_time"] is None
    assert record.get("timed_out", False) is timed_out
