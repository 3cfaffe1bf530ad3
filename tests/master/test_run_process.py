"""``cosim run`` in a subprocess or a fork of this process (issue 12): an FMU that crashes in doStep (NULL
dereference, abort(), exit(3), exit(0), _exit(0), stack overflow), SIGINT and SIGTERM,
a wall-clock limit, an FMU call that never returns.  In every case the rows computed
before are in result.csv, on the exact time grid and equal to the analytic solution
x = 2 t, and result.json says how the run ended.  The run is supervised
(cosim.runtime.supervisor): a crash ends it with exit code 1, one line naming the component,
the call and the time, status "crashed", and every row computed before the crash."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim.runtime.watchdog import TIMEOUT_EXIT

H = 1e-3
T_FAIL = 0.5
SCENARIO = """
connections = ["src.y -> plant.u"]
[simulation]
stop = {stop}
step = 0.001
[components.src]
source = "constant"
value = 2.0
[components.plant]
fmu = "{fmu}"
parameters = {{ mode = {mode}, t_fail = {t_fail} }}
"""
#: StepCrash mode -> how the supervisor says the run's process ended
CRASHES = {1: "SIGSEGV", 2: "SIGABRT", 3: "exit code 3", 5: "exit code 0 before the run ended",
           6: "exit code 0 before the run ended", 7: "SIGSEGV"}
HANG = 4
#: StepCrash mode 8 from t_fail = 0: every evaluation sleeps 1 ms (about 80 steps a
#: second): the runs ended by their time limit take wall-clock time, not CPU
SLOW = 8


def _scenario(tmp_path, fmu, mode, stop, t_fail=T_FAIL):
    sc = tmp_path / f"s{mode}.toml"
    sc.write_text(SCENARIO.format(fmu=fmu, mode=mode, stop=stop, t_fail=t_fail))
    return sc, tmp_path / f"out{mode}"


@pytest.fixture
def run_here(build_test_fmu, tmp_path, capsys, monkeypatch):
    """``run_here(mode, stop, *args) -> (exit code, stdout, stderr, out)``: ``cosim run``
    of StepCrash through :func:`cosim.cli.main` in this process (the run is supervised
    all the same: its child, forked from here, crashes; no interpreter start-up, and
    the compiled loop loaded once here, inherited by every child as a sweep's are)."""
    import cosim.master.compiled_points  # noqa: F401 - inherited by the forked children
    from cosim.cli import main

    fmu = build_test_fmu("StepCrash", 2)
    monkeypatch.delenv("PYTHONFAULTHANDLER", raising=False)

    def run(mode, stop=1.0, *args):
        sc, out = _scenario(tmp_path, fmu, mode, stop)
        capsys.readouterr()
        code = main(["run", str(sc), "--out", str(out), "--no-plots", *args])
        stdout, err = capsys.readouterr()
        return code, stdout, err, out

    return run


@pytest.fixture
def start_run(build_test_fmu, tmp_path):
    """``start_run(mode, stop, *args) -> (Popen, out)``: ``cosim run`` of StepCrash."""
    fmu = build_test_fmu("StepCrash", 2)

    def start(mode, stop=1.0, *args):
        sc, out = _scenario(tmp_path, fmu, mode, stop)
        (tmp_path / "tmpdir").mkdir(exist_ok=True)
        env = {**os.environ, "PYTHONFAULTHANDLER": "", "TMPDIR": str(tmp_path / "tmpdir"),
               "STEPCRASH_HANG_FILE": str(tmp_path / f"hanging{mode}")}
        proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(sc), "--out",
                                 str(out), "--no-plots", *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        return proc, out

    return start


@pytest.fixture
def start_in_fork(build_test_fmu, tmp_path, start_cli_in_fork):
    """``start_in_fork(mode, stop, *args) -> (ForkedCommand, out)``: ``cosim run`` of
    StepCrash in a fork of this process (``start_cli_in_fork``: no interpreter start-up),
    for the signals' cases (a real process's signals: tests/master/test_cli_signals.py)."""
    fmu = build_test_fmu("StepCrash", 2)

    def start(mode, stop=1.0, *args):
        sc, out = _scenario(tmp_path, fmu, mode, stop)
        proc = start_cli_in_fork(["run", str(sc), "--out", str(out), "--no-plots", *args],
                                 env={"STEPCRASH_HANG_FILE": str(tmp_path / f"hanging{mode}")})
        return proc, out

    return start


def check_rows(out):
    """The CSV's rows: exact grid from 0, x = 2 t (dx/dt = 2: exact up to round-off)."""
    data = read_csv(out / "result.csv")
    t = np.arange(len(data)) * H
    np.testing.assert_array_equal(data["time"], t)
    # x is the sum of n increments: its round-off grows like n * eps
    rtol = max(1e-12, 4 * len(t) * np.finfo(float).eps)
    np.testing.assert_allclose(data["plant.x"], 2 * t, rtol=rtol, atol=1e-14)
    np.testing.assert_array_equal(data["src.y"], 2.0)
    return data


def wait_for_file(proc, path, limit=120.0):
    """Wait until ``path`` exists (an event the FMU or the run creates); ``limit`` only
    catches a hang."""
    end = time.monotonic() + limit
    while time.monotonic() < end:
        if path.exists():
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"no {path} after {limit} s")


def wait_for_rows(proc, out, rows, limit=120.0):
    csv = out / "result.csv"
    end = time.monotonic() + limit
    while time.monotonic() < end:
        if csv.exists() and csv.read_bytes().count(b"\n") > rows:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"no {rows} rows in {csv} after {limit} s")


def check_crashed(code, stdout, err, out, mode):
    """Exit code 1, one line naming plant's fmi2DoStep at t = 0.499, status "crashed",
    and the 500 rows t = 0, 0.001, ..., 0.499 (all of them: none lost in a buffer)."""
    assert code == 1, err
    message = f"plant: fmi2DoStep crashed ({CRASHES[mode]}) at t = 0.499"
    assert err == f"cosim: {message}; 500 rows kept in {out / 'result.csv'}\n"
    assert stdout == ""
    data = check_rows(out)
    np.testing.assert_array_equal(data["time"], np.arange(500) * H)
    block = np.loadtxt(out / "result.csv", delimiter=",", skiprows=1)
    assert block.shape == (500, 3) and block[-1, 0] == 0.499
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "crashed" and meta["message"] == message
    assert meta["rows"] == 500 and meta["time_reached"] == 0.499
    assert meta["failure_time"] == 0.499 and "pid" not in meta


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
@pytest.mark.parametrize("mode", sorted(CRASHES))
def test_fmu_crash_in_dostep_is_a_crashed_run_with_every_row(run_here, mode, compiled):
    """doStep from t = 0.499 evaluates the model at 0.5 = t_fail and dies there (each
    way of dying, in the Python and the compiled loop): see :func:`check_crashed`."""
    code, stdout, err, out = run_here(mode, 1.0, "--set",
                                      f"simulation.compiled={str(compiled).lower()}")
    check_crashed(code, stdout, err, out, mode)


def test_fmu_crash_in_dostep_from_the_command_line(start_run, tmp_path):
    """The same through the ``cosim`` command in a process of its own (SIGSEGV); the
    FMU the crashed child extracted is removed with the command's temporary folder
    (``TMPDIR``: nothing left in it)."""
    proc, out = start_run(1, 1.0)
    stdout, err = proc.communicate(timeout=120)
    check_crashed(proc.returncode, stdout, err, out, 1)
    assert list((tmp_path / "tmpdir").iterdir()) == []


def test_crash_during_initialization_names_the_call(run_here):
    """t_fail = 0: the model's first evaluation, in fmi2ExitInitializationMode, dies:
    the line names that call; the CSV holds its header and no row."""
    code, _, err, out = run_here(2, 1.0, "--set", "components.plant.parameters.t_fail=0")
    assert code == 1
    assert err == (f"cosim: plant: fmi2ExitInitializationMode crashed (SIGABRT) at t = 0; "
                   f"0 rows kept in {out / 'result.csv'}\n")
    assert (out / "result.csv").read_text() == '"time","src.y","plant.x"\n'
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "crashed" and meta["rows"] == 0 and meta["time_reached"] is None


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_writes_the_partial_result(start_in_fork, sig, code):
    proc, out = start_in_fork(0, 1e4)  # 1e7 points
    wait_for_rows(proc, out, 100)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code
    data = check_rows(out)
    meta = json.loads((out / "result.json").read_text())
    name = signal.Signals(sig).name
    assert meta["status"] == "interrupted" and meta["rows"] == len(data) > 100
    assert meta["message"] == f"interrupted by {name} at t = {in_ms(data['time'][-1])} s"
    assert err == f"cosim: {meta['message']}; partial result ({len(data)} points) " \
                  f"written to {out}\n"


def test_timeout_of_a_long_run(build_test_fmu, tmp_path, cli_in_fork):
    """``cosim run --timeout 2`` of a run of 1e7 steps (slowed down: :data:`SLOW`) in a
    fork of this process (a real process's limit: the never-returning call below):
    exit code 124, one line, the rows before the limit kept."""
    # the interpreted engine: inside the limit there is then no numba to load, only the
    # FMU's initialization, so that the 2 s leave many rows on a loaded machine too (the
    # compiled engine's limit:
    # tests/master/test_compiled_loop.py)
    sc, out = _scenario(tmp_path, build_test_fmu("StepCrash", 2), SLOW, 1e4, t_fail=0.0)
    proc = cli_in_fork(["run", str(sc), "--out", str(out), "--no-plots", "--timeout", "2",
                        "--set", "simulation.compiled=false"], timeout=60)
    err = proc.stderr
    assert proc.returncode == TIMEOUT_EXIT, err
    data = check_rows(out)
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "timeout" and meta["rows"] == len(data) > 10
    assert meta["message"] == f"timeout after 2 s at t = {in_ms(data['time'][-1])} s"
    assert err.count("\n") == 1 and err.startswith("cosim: timeout after 2 s at t = ")


def test_fmu_call_that_never_returns_is_ended_by_the_timeout(start_run):
    """doStep sleeps forever from t = 0.5: 5 s limit (the 500 steps before take
    milliseconds; the limit only needs to exceed them on a loaded machine), 2 s grace,
    then the watchdog writes every row recorded (all 500 before t = 0.5) and exits 124."""
    proc, out = start_run(HANG, 1.0, "--timeout", "5")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == TIMEOUT_EXIT
    data = check_rows(out)
    assert len(data) == 500
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "timeout" and meta["rows"] == 500
    assert meta["message"] == ("timeout after 5 s; plant: fmi2DoStep at t = 0.499 did not "
                               "return, process ended")
    assert err == f"cosim: {meta['message']}; partial result: 500 rows in " \
                  f"{out / 'result.csv'}\n"


def test_sigterm_while_an_fmu_call_never_returns(start_in_fork):
    proc, out = start_in_fork(HANG)
    wait_for_file(proc, out.parent / f"hanging{HANG}")  # doStep at t = 0.5 sleeps now
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143
    assert len(check_rows(out)) == 500
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "interrupted" and meta["rows"] == 500, (meta, err)
    assert err.count("\n") == 1 and "interrupted by SIGTERM" in err
    assert meta["message"] == ("interrupted by SIGTERM; plant: fmi2DoStep at t = 0.499 did not "
                               "return, process ended")


WRAPPER = ("import resource, subprocess, sys; rc = subprocess.run(sys.argv[1:]).returncode; "
           "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


@pytest.mark.parametrize("stop", [1e6, 1e15])
def test_huge_run_streams_in_bounded_memory(build_test_fmu, tmp_path, stop):
    """stop = 1e6 s at H = 1 ms (1e9 points: 22 GiB in memory) and 1e15 s: the rows
    stream to the CSV with a warning; the process stays under 300 MB (the steps slowed
    down, :data:`SLOW`: the 1 s limit costs no CPU)."""
    sc = tmp_path / "huge.toml"
    sc.write_text(SCENARIO.format(fmu=build_test_fmu("StepCrash", 2), mode=SLOW, stop=stop,
                                  t_fail=0.0))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", WRAPPER, sys.executable, "-m", "cosim.cli",
                           "run", str(sc), "--out", str(out), "--no-plots", "--timeout", "1",
                           "--set", "simulation.compiled=false"],  # no numba load in the 2 s
                          capture_output=True, text=True, timeout=60)
    rc, maxrss_kb = map(int, proc.stdout.split()[-2:])
    assert rc == TIMEOUT_EXIT
    assert maxrss_kb < 300 * 1024
    rows = int(stop / H) + 1
    assert f"{rows} points x 3 columns) is streamed to {out / 'result.csv'} and not kept " \
           f"in memory" in proc.stderr
    assert proc.stderr.splitlines()[-1].startswith("cosim: timeout after 1 s at t = ")
    data = check_rows(out)
    assert len(data) > 10 and json.loads((out / "result.json").read_text())["rows"] == len(data)


def in_ms(t):
    """A time as cosim's messages write it for a step of 1 ms: 3 decimals at most."""
    return f"{t:.3f}".rstrip("0").rstrip(".")
