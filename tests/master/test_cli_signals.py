"""SIGINT and SIGTERM of ``cosim run`` in a subprocess, whatever the disposition it
inherited: with SIGINT ignored (a background job of a script), twice in a row, and
during start-up (imports, scenario loading, the FMU, numba).  Every case ends with
exit code 130, at most one line on stderr and no traceback; the rows computed before
are kept.  The tests wait on events (rows in the CSV, a library mapped into the
process), never on sleeps."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest
from fmpy.util import read_csv

SCENARIO = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 1e4
step = 0.001
[components.src]
source = "constant"
value = 2.0
[components.plant]
fmu = "{fmu}"
parameters = {{ mode = 0, t_fail = 1e300 }}
"""
#: A start-up hang (an event that never comes), not the machine's speed.
LIMIT = 120.0


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.fixture
def start_run(build_test_fmu, tmp_path):
    """``start_run(inherit_ignored=False) -> (Popen, out)``: ``cosim run`` of a long
    (1e7 points) StepCrash run."""
    fmu = build_test_fmu("StepCrash", 2)
    sc = tmp_path / "long.toml"
    sc.write_text(SCENARIO.format(fmu=fmu))
    procs = []

    def start(inherit_ignored=False):
        out = tmp_path / f"out{len(procs)}"
        proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(sc), "--out",
                                 str(out), "--no-plots", "--no-report"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                preexec_fn=_ignore_sigint if inherit_ignored else None)
        procs.append(proc)
        return proc, out

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


def wait_until(condition, proc, what):
    """Poll ``condition()`` (an event); the limit only catches a hang."""
    end = time.monotonic() + LIMIT
    while not condition():
        assert proc.poll() is None, (what, proc.communicate())
        assert time.monotonic() < end, f"{what}: not within {LIMIT} s"
        time.sleep(0.005)


def rows_written(out, n):
    csv = out / "result.csv"
    return lambda: csv.exists() and csv.read_bytes().count(b"\n") > n


def mapped(proc, name):
    """Whether the process, or the supervised child it forked for the run, has a file
    whose path contains ``name`` mapped (a shared library loaded: numpy's core, the
    FMU's binary, llvmlite)."""
    def check():
        try:
            pids = [proc.pid] + [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        except psutil.Error:
            return False
        for pid in pids:
            try:
                with open(f"/proc/{pid}/maps") as f:
                    if name in f.read():
                        return True
            except OSError:
                pass
        return False
    return check


def check_partial(out):
    """The CSV's rows: the exact grid from 0, x = 2 t; result.json says interrupted."""
    data = read_csv(out / "result.csv")
    t = np.arange(len(data)) * 1e-3
    np.testing.assert_array_equal(data["time"], t)
    np.testing.assert_allclose(data["plant.x"], 2 * t, rtol=max(1e-12, 4 * len(t) * 2.3e-16),
                               atol=1e-14)
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "interrupted" and meta["rows"] == len(data)
    return data, meta


def test_sigint_stops_a_run_that_inherited_sigint_ignored(start_run):
    proc, out = start_run(inherit_ignored=True)
    wait_until(rows_written(out, 100), proc, "rows")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=LIMIT)
    assert proc.returncode == 130
    data, meta = check_partial(out)
    assert len(data) > 100
    assert meta["message"] == f"interrupted by SIGINT at t = {in_ms(data['time'][-1])} s"
    assert err == f"cosim: {meta['message']}; partial result ({len(data)} points) " \
                  f"written to {out}\n"


@pytest.mark.parametrize("inherit_ignored", [False, True])
def test_a_second_sigint_ends_quietly(start_run, inherit_ignored):
    """Two SIGINTs back to back: the second comes while the first's clean-up runs (or
    after it); the result is finished either way, exit 130, no traceback."""
    proc, out = start_run(inherit_ignored)
    wait_until(rows_written(out, 100), proc, "rows")
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=LIMIT)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and 1 <= len(err.splitlines()) <= 2
    assert all(line.startswith("cosim: interrupted by SIGINT") for line in err.splitlines())
    data, _ = check_partial(out)
    assert len(data) > 100


#: Points of start-up: a library mapped into the process (numpy: imports; StepCrash:
#: the FMU loaded).
STARTUP_POINTS = ["_multiarray_umath", "StepCrash"]


@pytest.mark.parametrize("point", STARTUP_POINTS)
def test_sigint_during_startup_ends_with_one_line(start_run, point):
    proc, out = start_run()
    wait_until(mapped(proc, point), proc, f"{point} loaded")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=LIMIT)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert err.startswith("cosim: interrupted by SIGINT")


def catches(proc, signum):
    """Whether the process has a handler for ``signum`` (``SigCgt`` of its status): for
    SIGTERM, which Python itself leaves alone, cosim's start-up handler is installed."""
    def check():
        try:
            with open(f"/proc/{proc.pid}/status") as f:
                mask = next(int(line.split()[1], 16) for line in f
                            if line.startswith("SigCgt:"))
        except (OSError, StopIteration):
            return False
        return bool(mask >> (signum - 1) & 1)
    return check


@pytest.mark.parametrize("inherit_ignored", [False, True])
def test_sigint_as_soon_as_cosim_runs(start_run, inherit_ignored):
    """As soon as cosim's first code runs (``import cosim``, before numpy and the rest):
    130 and one line, also when SIGINT was inherited ignored."""
    proc, out = start_run(inherit_ignored)
    wait_until(catches(proc, signal.SIGTERM), proc, "cosim's start-up handler")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=LIMIT)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert err.startswith("cosim: interrupted by SIGINT")
    assert not (out / "result.csv").exists()


def test_sigterm_during_startup_exits_143(start_run):
    proc, out = start_run(inherit_ignored=True)
    wait_until(mapped(proc, "_multiarray_umath"), proc, "numpy loaded")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=LIMIT)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and err.startswith("cosim: interrupted by SIGTERM")


def test_main_restores_the_handlers_it_found():
    """In process (tests, notebooks), cosim.cli.main leaves the SIGINT/SIGTERM handlers
    as it found them."""
    from cosim.cli import main

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit):
        main(["--help"])
    assert main(["info", "NoSuchModelAnywhere"]) == 2
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def in_ms(t):
    """A time as cosim's messages write it for a step of 1 ms: 3 decimals at most."""
    return f"{t:.3f}".rstrip("0").rstrip(".")
