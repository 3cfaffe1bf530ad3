"""Resume: SIGKILL a running sweep, rerun it, compare with an uninterrupted run."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cosim.study import load_sweep

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False
#: the scenario sweeps' points (1000 steps of Python components) in the interpreted
#: engine: the compiled one would be loaded anew (about 0.7 s of CPU) in the sweep's
#: process and in each of its workers, and no test here is about the engine
INTERPRETED = '"simulation.compiled" = false'



def _records(points_dir):
    return {p.stem: json.loads(p.read_text()) for p in points_dir.glob("*.json")}


def _wait_group_gone(pgid, limit=60.0):
    """Until no process of the group ``pgid`` exists (killed workers are reaped by
    init, not by the test: a worker could still run an instant after the kill)."""
    deadline = time.monotonic() + limit   # a hang, not the machine's speed
    while True:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return
        assert time.monotonic() < deadline, f"process group {pgid} still alive"
        time.sleep(0.01)


def _count(counter):
    return len(counter.read_text().splitlines()) if counter.exists() else 0


@pytest.mark.parametrize("kind", ["scenario", "function"])
def test_sigkill_then_rerun_computes_only_what_is_missing(kind, loop_sweep, scenario_sweep,
                                                          tmp_path, start_cli_in_fork):
    """``cosim sweep --workers 2`` (in a fork of this process, in a process group of its
    own) killed with its workers by SIGKILL after 3 points: the rerun computes only the
    points not stored, the stored ones untouched, and its tables are an uninterrupted
    run's."""
    counter = tmp_path / "counter.txt"
    if kind == "function":
        sweep_file = loop_sweep(num=10, gains="[2.0]",
                                extra=f', "sleep" = 0.1, "counter" = "{counter}"')
    else:  # the plant component counts its runs (one line per setup)
        sweep_file = scenario_sweep(bad=False, set=f'"components.plant.parameters.counter" = '
                                    f'"{counter}", "components.plant.parameters.sleep" = 0.1, '
                                    f'{INTERPRETED}')
    n_grid = len(load_sweep(sweep_file).points())
    out = tmp_path / "killed"
    proc = start_cli_in_fork(["sweep", str(sweep_file), "--out", str(out), "--workers", "2",
                              "--no-progress", "--no-report"], new_session=True)
    deadline = time.monotonic() + 60
    try:
        while len(list((out / "points").glob("*.json"))) < 3:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "sweep made no progress"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers
        proc.communicate()
        _wait_group_gone(proc.pid)  # no worker left to count a run after runs_before
    assert proc.returncode == -signal.SIGKILL
    done = _records(out / "points")
    k = len(done)
    assert 3 <= k < n_grid, "the kill must interrupt the grid"
    runs_before = _count(counter)

    # the rerun and the reference serially (the pool is not what is tested here)
    result = load_sweep(sweep_file).run(out, workers=1)
    total = n_grid + len(result.refinement)
    assert result.n_reused == k
    assert result.n_computed == total - k
    assert _count(counter) - runs_before == total - k  # counted by the point runs themselves
    after = _records(out / "points")
    for key, record in done.items():  # completed points untouched
        assert after[key] == record

    reference = load_sweep(sweep_file).run(tmp_path / "reference", workers=1)
    assert reference.n_computed == total and reference.n_reused == 0
    for name in ("summary.csv", "refinement.csv", "critical.json", "critical.csv"):
        assert (out / name).read_text() == (tmp_path / "reference" / name).read_text(), name


def test_a_killed_worker_is_replaced_and_its_points_rerun(loop_sweep, tmp_path):
    flag = tmp_path / "die.flag"
    flag.write_text("")
    sweep_file = loop_sweep(num=4, gains="[2.0]",
                            extra=f', "die_once_flag" = "{flag}", "die_at" = 0.01')
    result = load_sweep(sweep_file).run(tmp_path / "out", workers=2)
    assert not flag.exists()  # a worker did die
    assert [r["status"] for r in result.rows] == ["ok", "ok", "ok", "diverged"]
    log = (tmp_path / "out" / "runs.log").read_text().splitlines()
    assert len(log) == result.n_computed == 4 + len(result.refinement)


def test_points_that_keep_killing_workers_are_reported_not_stored(loop_sweep, tmp_path):
    flag = tmp_path / "die.flag"
    flag.write_text("")
    sweep_file = loop_sweep(num=4, gains="[2.0]", extra=f', "die_once_flag" = "{flag}", '
                            f'"die_at" = 0.01, "die_always" = true')
    out = tmp_path / "out"
    first = load_sweep(sweep_file).run(out, workers=2)
    row = first.rows[0]
    assert row["status"] == "failed"
    # (the point's supervised process is killed, not the worker: cosim.runtime.supervisor)
    assert row["reason"] == ("worker error: PointKilled: the point's process was killed by "
                             "SIGKILL (from outside: kill -9, the out-of-memory killer)")
    assert not (out / "points" / f"{row['key']}.json").exists()  # a rerun will retry it
    assert [r["status"] for r in first.rows[1:]] == ["ok", "ok", "diverged"]
    flag.unlink()
    second = load_sweep(sweep_file).run(out, workers=2)
    assert second.rows[0]["status"] == "ok"
    assert first.critical[0]["result"].status == "none" and not first.refinement
    assert second.n_reused == 3 and second.n_computed == 1 + len(second.refinement)


def _inherit(disposition):
    """preexec_fn: start the child with SIGINT ignored, as `cmd &` in a script does."""
    if disposition == "ignored":
        return lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)
    return None


def _wait(condition, proc, what, limit=120.0):
    """Wait for ``condition()`` (an event: a file appears, grows); the limit only
    catches a hang."""
    deadline = time.monotonic() + limit
    while not condition():
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, f"sweep made no progress: {what}"
        time.sleep(0.02)


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_interrupt_stops_promptly_and_keeps_completed_points(scenario_sweep, tmp_path,
                                                             inherited):
    """SIGINT to the sweep process stops it at once, whatever disposition it inherited
    (ignored: a background job of a script, where it used to run to the end, exit 0)."""
    # the two runs at h = 1.25 s sleep 600 s in the subprocess: Ctrl-C must not wait for
    # them (a sweep that waits fails on communicate's 120 s limit, a hang guard far above
    # a loaded machine's slow exit and far below the runs)
    counter = tmp_path / "counter.txt"   # one line per run started (its setup)
    sweep_file = scenario_sweep(periods="[0.01, 0.02, 0.05, 1.25]", bad=False,
                                set=f'"components.plant.parameters.counter" = "{counter}", '
                                    f'{INTERPRETED}')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "cosim.cli", "sweep", str(sweep_file), "--out", str(out),
           "--workers", "2"]
    env = dict(os.environ, STUDY_SLOW_STEP="1.25:600")
    with subprocess.Popen(cmd, start_new_session=True, stderr=subprocess.PIPE, env=env,
                          cwd=tmp_path, preexec_fn=_inherit(inherited)) as proc:
        _wait(lambda: len(list((out / "points").glob("*.json"))) == 6, proc, "fast points")
        _wait(lambda: _count(counter) == 8, proc, "the slow points started")
        # SIGINT to the sweep process only (a terminal's Ctrl-C reaches the workers too,
        # which leave it to the sweep): the sweep must stop its pool, not wait for it
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    err = err.decode()
    assert "Traceback" not in err
    assert err.splitlines() == [f"cosim: interrupted by SIGINT; 6 points stored in "
                                f"{out / 'points'}, the same command computes the others"]
    assert len(_records(out / "points")) == 6
    assert not (out / ".sweep.lock").exists()
    result = load_sweep(sweep_file).run(out, workers=2)  # without the slow step
    assert result.n_reused == 6 and result.n_computed == 2 + len(result.refinement)
    assert [r["status"] for r in result.rows[-2:]] == ["diverged", "diverged"]
