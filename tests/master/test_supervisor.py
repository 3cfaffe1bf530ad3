"""The supervisor (cosim.runtime.supervisor) and the breadcrumbs it reads (cosim.process.breadcrumbs):
a value or an exception comes back from the child; a child ending without reporting
(``os._exit(0)``) crashed; the rows of a streamed run in a crashing child reach the
CSV whatever the recorder's mode (kept in memory, a ring of chunks, decimated);
``-v`` logging works through a supervised ``cosim run`` and its child writes to the
same terminal; Ctrl-C at its terminal reaches the run once."""

import json
import os
import pty
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from fmpy.util import read_csv

import cosim
from cosim.process import breadcrumbs
from cosim.results import recording, streaming
from cosim.runtime import supervisor

H = 1e-3


def _double(x):
    return 2 * x


def _raise(message):
    raise ValueError(message)


def _exit_quietly():
    os._exit(0)


def test_value_and_exception_come_back_from_the_child():
    out = supervisor.run(_double, 21)
    assert out.returned and out.value == 42 and out.crash is None and out.pid != os.getpid()
    with pytest.raises(ValueError, match="^no good$"):
        supervisor.run(_raise, "no good")
    assert breadcrumbs.current() is None  # the parent is no supervised child


def test_a_child_ending_without_reporting_crashed():
    out = supervisor.run(_exit_quietly)
    assert not out.returned and out.exit_code == 0
    assert out.crash.how == "exit code 0 before the run ended" and out.crash.error is None
    assert out.crash.message == ("the run's process crashed (exit code 0 before the run "
                                 "ended) before any FMU call")


@pytest.fixture
def crashing(build_test_fmu, tmp_path):
    fmu = build_test_fmu("StepCrash", 2)

    def make(mode=1, every=1, stop=1.0):
        return cosim.Scenario.from_dict({
            "simulation": {"stop": stop, "step": H},
            "recording": {"every": every},
            "components": {"src": {"source": "constant", "value": 2.0},
                           "plant": {"fmu": str(fmu),
                                     "parameters": {"mode": mode, "t_fail": 0.5}}},
            "connections": ["src.y -> plant.u"],
        }, base_dir=tmp_path)

    return make


def _run_in_child(scenario, out):
    scenario.run(out, progress=False)


@pytest.mark.parametrize("ring, every", [(False, 1), (True, 1), (True, 7), (False, 3)],
                         ids=["kept", "ring", "ring-every-7", "kept-every-3"])
def test_every_recorded_row_reaches_the_csv(crashing, tmp_path, monkeypatch, ring, every):
    """The recording kept in memory, or a ring of 16-row chunks (a recording too large
    for memory); every point or every k-th: the CSV holds exactly the rows recorded
    before doStep from t = 0.499 died (t = 0, k H, 2 k H, ... <= 0.499)."""
    if ring:
        monkeypatch.setattr(recording, "MEMORY_LIMIT", 1000)
        monkeypatch.setattr(streaming, "MAX_CHUNK_ROWS", 16)
    out = tmp_path / "out"
    result = supervisor.run(_run_in_child, crashing(every=every), out)
    assert result.crash.message == "plant: fmi2DoStep crashed (SIGSEGV) at t = 0.499"
    n = 499 // every + 1
    assert result.crash.kept == [(str(out / "result.csv"), n)]
    data = read_csv(out / "result.csv")
    np.testing.assert_array_equal(data["time"], np.arange(n) * every * H)
    np.testing.assert_allclose(data["plant.x"], 2 * data["time"], rtol=1e-12, atol=1e-14)
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "crashed" and meta["rows"] == n


def test_a_torn_last_line_is_cut_before_the_rows_are_appended(tmp_path):
    csv = tmp_path / "result.csv"
    csv.write_bytes(b'"time","x"\n0,1\n0.001,2\n0.002,3')  # killed in the middle of a line
    assert supervisor._csv_tail(str(csv)) == (2, 0.001)
    assert csv.read_bytes() == b'"time","x"\n0,1\n0.001,2\n'
    csv.write_bytes(b'"time","x"\n')
    assert supervisor._csv_tail(str(csv)) == (0, -np.inf)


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
parameters = {{ mode = {mode}, t_fail = 0.5 }}
"""


def test_verbose_log_through_the_supervisor(build_test_fmu, tmp_path, cli_in_fork):
    """``cosim -v run`` (in a fork of this process: ``cli_in_fork``) of a run whose child
    crashes: the child's log lines reach the command's standard error, then the crash's
    line."""
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO.format(fmu=build_test_fmu("StepCrash", 2), mode=2, stop=1.0))
    proc = cli_in_fork(["-v", "run", str(sc), "--out", str(tmp_path / "out"), "--no-plots"])
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    assert "INFO cosim.scenario: base: 1000 steps of 0.001 s, t = 0 .. 1; components: src " \
           "(source constant); plant (fmu StepCrash.fmu)" in lines
    assert lines[-1].startswith("cosim: plant: fmi2DoStep crashed (SIGABRT) at t = 0.499; ")


CHILD_TTY = ("import os, sys; from cosim.runtime import supervisor; "
             "out = supervisor.run(lambda: (sys.stderr.isatty(), os.getpgrp() != os.getpid()));"
             "print(out.value)")


def test_the_child_shares_the_terminal(tmp_path):
    """The child writes to the terminal of ``cosim run`` (its progress bar and log go
    there as before), from its own process group."""
    leader, follower = pty.openpty()
    try:
        proc = subprocess.run([sys.executable, "-c", CHILD_TTY], stdout=subprocess.PIPE,
                              stderr=follower, text=True, timeout=60)
    finally:
        os.close(follower)
        os.close(leader)
    assert proc.returncode == 0 and proc.stdout == "(True, False)\n"


def test_ctrl_c_reaches_the_run_once(build_test_fmu, tmp_path):
    """SIGINT to the process group of ``cosim run``, as a terminal's Ctrl-C: the
    supervisor forwards it to its child, in a group of its own, which ends the run
    once (one line, exit 130, status interrupted, the partial result)."""
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO.format(fmu=build_test_fmu("StepCrash", 2), mode=0, stop=1e4))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(sc), "--out",
                             str(out), "--no-plots"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True, text=True)
    try:
        end = time.monotonic() + 120
        csv = out / "result.csv"
        while not (csv.exists() and csv.read_bytes().count(b"\n") > 100):  # running
            assert proc.poll() is None and time.monotonic() < end
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)  # the group of `cosim run`, not of its child
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "interrupted"
    assert err == f"cosim: {meta['message']}; partial result ({meta['rows']} points) " \
                  f"written to {out}\n"
    assert len(read_csv(out / "result.csv")) == meta["rows"] > 100


def _import(name):
    __import__(name)
    return 0


def _command_importing(name):
    return lambda args: _import(name)


def test_the_compiled_loop_loaded_by_a_child_is_loaded_for_the_next(tmp_path, monkeypatch):
    """A sweep point's child that loaded numba and the compiled loop: the parent loads
    them too, so that the next point's child inherits them (not 0.5 s of CPU each);
    ``cosim run`` (:func:`supervisor.run_command`, no child follows) does not.  A module
    of tmp_path stands for the compiled loop (this process may have loaded that one)."""
    assert supervisor.PRELOAD == ("cosim.master.compiled_points",)
    for name in ("preloaded_by_run", "not_preloaded_by_command"):
        (tmp_path / f"{name}.py").write_text("VALUE = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(supervisor, "PRELOAD", ("preloaded_by_run", "not_preloaded_by_command"))
    for name in supervisor.PRELOAD:
        monkeypatch.delitem(sys.modules, name, raising=False)
    out = supervisor.run(_import, "preloaded_by_run")
    assert out.returned and "preloaded_by_run" in sys.modules
    code = supervisor.run_command(_command_importing("not_preloaded_by_command"), None)
    assert code == 0 and "not_preloaded_by_command" not in sys.modules
