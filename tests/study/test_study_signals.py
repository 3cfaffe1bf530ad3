"""SIGINT of ``cosim sweep`` in a subprocess: twice in a row, and during start-up (as
soon as cosim's code runs, with numpy loading, once the pool's workers exist), with
SIGINT inherited as the default or ignored.  Always exit code 130, no traceback, at
most one line (two for a second SIGINT); the points stored are kept.  The tests wait
on events (a file appears, a handler or library is in the process, a child exists)."""

import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from cosim.study import load_sweep

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False

LIMIT = 120.0   # a hang, not the machine's speed
SLOW_RUN = 600   # seconds the slow runs sleep: a sweep that waits for them exceeds LIMIT


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.fixture
def start_sweep(scenario_sweep, tmp_path):
    """``start_sweep(inherit_ignored) -> (Popen, out, sweep_file)``: a sweep whose two
    runs at h = 1.25 s sleep 600 s (far beyond :data:`LIMIT`: a sweep that waited for
    them fails on the limit, whatever the machine's speed), with --workers 2, in the
    interpreted engine (the points are 1000 steps of Python components: the compiled
    engine would be loaded anew, about 0.7 s of CPU, in the sweep's process and each
    worker; no test here is about the engine)."""
    sweep_file = scenario_sweep(periods="[0.01, 0.02, 0.05, 1.25]", bad=False,
                                set='"simulation.compiled" = false')
    procs = []

    def start(inherit_ignored=False):
        out = tmp_path / f"out{len(procs)}"
        cmd = [sys.executable, "-m", "cosim.cli", "sweep", str(sweep_file), "--out", str(out),
               "--workers", "2", "--no-report"]
        proc = subprocess.Popen(cmd, start_new_session=True, stderr=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, cwd=tmp_path,
                                env=dict(os.environ, STUDY_SLOW_STEP=f"1.25:{SLOW_RUN}"),
                                preexec_fn=_ignore_sigint if inherit_ignored else None)
        procs.append(proc)
        return proc, out, sweep_file

    yield start
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


def wait_until(condition, proc, what):
    end = time.monotonic() + LIMIT
    while not condition():
        assert proc.poll() is None, (what, proc.communicate())
        assert time.monotonic() < end, f"{what}: not within {LIMIT} s"
        time.sleep(0.005)


def stored(out):
    """The points stored (not a write's hidden temporary file)."""
    return lambda: len([p for p in (out / "points").glob("*.json") if not p.name.startswith(".")])


def catches_sigterm(proc):
    """cosim's start-up handler is installed (Python itself leaves SIGTERM alone)."""
    def check():
        try:
            with open(f"/proc/{proc.pid}/status") as f:
                mask = next(int(line.split()[1], 16) for line in f
                            if line.startswith("SigCgt:"))
        except (OSError, StopIteration):
            return False
        return bool(mask >> (signal.SIGTERM - 1) & 1)
    return check


def numpy_loaded(proc):
    def check():
        try:
            with open(f"/proc/{proc.pid}/maps") as f:
                return "_multiarray_umath" in f.read()
        except OSError:
            return False
    return check


def workers_started(proc):
    return lambda: len(psutil.Process(proc.pid).children()) >= 1


def check_quiet_130(proc, err, max_lines=1):
    assert proc.returncode == 130, err
    lines = err.splitlines()
    assert "Traceback" not in err and 1 <= len(lines) <= max_lines, err
    assert all(line.startswith("cosim: interrupted by SIGINT") for line in lines), err


@pytest.mark.parametrize("inherit_ignored", [False, True])
def test_a_second_sigint_ends_the_sweep_quietly(start_sweep, inherit_ignored):
    proc, out, sweep_file = start_sweep(inherit_ignored)
    wait_until(lambda: stored(out)() == 6, proc, "the fast points stored")
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=LIMIT)   # not the SLOW_RUN s runs (> LIMIT)
    check_quiet_130(proc, err, max_lines=2)
    assert stored(out)() == 6
    again = load_sweep(sweep_file).run(out, workers=1, progress=False)  # the lock is free
    assert again.n_reused == 6


@pytest.mark.parametrize("inherit_ignored", [False, True])
@pytest.mark.parametrize("point", [catches_sigterm, numpy_loaded, workers_started],
                         ids=["cosim-starts", "imports", "pool-started"])
def test_sigint_during_startup_ends_with_one_line(start_sweep, point, inherit_ignored):
    proc, out, _ = start_sweep(inherit_ignored)
    wait_until(point(proc), proc, point.__name__)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=LIMIT)
    check_quiet_130(proc, err)
    assert stored(out)() <= 6   # stopped: the slow points never finished
