"""One supervised child for a sweep's successive points (cosim.runtime.point_process):
the serial executor and each pool worker fork it at their first point and keep it; a
point that crashes it (SIGSEGV), hangs past its limit or exits is a failed row, the
child is replaced and the other points are computed as before.  The child is also
replaced after ``max_points`` calls, after a call during which a signal was forwarded
to it, and when this process is interrupted while waiting for a reply; it ends with its
executor and dies with its parent (``kill -9``); a new sweep's child sees the parent's
state of then; a call whose arguments cannot be pickled runs in a child of its own."""

import ctypes
import os
import signal
import time

import numpy as np
import pytest

from cosim.runtime import point_process
from cosim.runtime.point_process import PointProcess
from cosim.study.config import MetricSpec
from cosim.study.executors import ProcessExecutor, SerialExecutor
from cosim.study.points import FunctionRunner, PointTask, RunOutcome, compute_point

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False

#: read by a point: changed in this process between two sweeps
SETTING = {"scale": 1.0}

METRIC = (MetricSpec("xmax", "max_abs", "x"),)


def _point(ov):
    """x(t) = a t on [0, 1] (max |x| = |a|); ``crash``, ``hang``, ``exit`` end the process."""
    what = ov.get("what")
    if what == "crash":
        ctypes.string_at(0)  # a NULL dereference: SIGSEGV
    elif what == "hang":
        ctypes.CDLL(None).sleep(60)  # a foreign call that ignores the limit
    elif what == "exit":
        os._exit(0)
    t = np.linspace(0.0, 1.0, 11)
    data = np.zeros(t.size, dtype=[("time", float), ("x", float), ("pid", float)])
    data["time"], data["x"] = t, ov["a"] * SETTING["scale"] * t
    return RunOutcome(data, metadata={"pid": os.getpid()})


RUNNER = FunctionRunner(_point)


def _task(i, what=None, timeout=None):
    return PointTask(f"k{i}", RUNNER, {"a": float(i + 1), "what": what}, METRIC,
                     timeout=timeout)


def _run(executor, tasks):
    out = {}
    for i, record, error in executor.imap_unordered(compute_point, tasks):
        assert error is None
        out[i] = record
    return [out[i] for i in range(len(tasks))]


def _gone(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:  # a zombie is gone too (not reaped yet)
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:  # reaped meanwhile
        return True


def test_serial_points_share_one_child_that_ends_with_the_executor():
    executor = SerialExecutor()
    with executor:
        records = _run(executor, [_task(i) for i in range(6)])
        records += _run(executor, [_task(i) for i in range(6, 8)])  # a second batch
        child = executor._points.pid
        assert executor._points.forks == 1
    assert [r["status"] for r in records] == ["ok"] * 8
    assert [r["metrics"]["xmax"] for r in records] == [float(i + 1) for i in range(8)]
    assert {r["pid"] for r in records} == {child} and child != os.getpid()
    assert _gone(child)  # ended with the executor


@pytest.mark.parametrize("what, reason", [
    ("crash", "the run's process crashed (SIGSEGV) before any FMU call"),
    ("exit", "the run's process crashed (exit code 0 before the run ended) before any FMU call"),
])
def test_a_crashing_point_is_failed_and_the_child_replaced(what, reason):
    with SerialExecutor() as executor:
        records = _run(executor, [_task(0), _task(1, what), _task(2), _task(3)])
        assert executor._points.forks == 2
    assert [r["status"] for r in records] == ["ok", "failed", "ok", "ok"]
    assert records[1]["reason"] == reason and "timed_out" not in records[1]
    assert [records[i]["metrics"]["xmax"] for i in (0, 2, 3)] == [1.0, 3.0, 4.0]
    assert records[1]["metrics"] == {"xmax": None}
    assert records[0]["pid"] == records[1]["pid"] != records[2]["pid"] == records[3]["pid"]


def test_a_point_hung_past_its_limit_ends_the_child_and_is_marked_timed_out():
    with SerialExecutor() as executor:
        records = _run(executor, [_task(0), _task(1, "hang", timeout=0.1), _task(2)])
    assert [r["status"] for r in records] == ["ok", "failed", "ok"]
    assert records[1]["timed_out"] is True
    assert records[1]["reason"].startswith("timeout after 0.1 s; the FMU call did not return")
    assert records[2]["metrics"]["xmax"] == 3.0 and records[0]["pid"] != records[2]["pid"]


def test_the_child_is_replaced_after_max_points():
    with PointProcess(max_points=2) as process, point_process.using(process):
        records = [compute_point(_task(i)) for i in range(5)]
        assert process.forks == 3
    pids = [r["pid"] for r in records]
    assert pids[0] == pids[1] != pids[2] == pids[3] != pids[4]
    assert [r["metrics"]["xmax"] for r in records] == [1.0, 2.0, 3.0, 4.0, 5.0]


def test_a_new_sweep_sees_the_parent_state_of_then(monkeypatch):
    with SerialExecutor() as executor:
        first = _run(executor, [_task(1)])
    monkeypatch.setitem(SETTING, "scale", 10.0)
    with SerialExecutor() as executor:
        second = _run(executor, [_task(1)])
    assert first[0]["metrics"]["xmax"] == 2.0 and second[0]["metrics"]["xmax"] == 20.0


def test_a_child_killed_while_idle_is_replaced():
    with PointProcess() as process:
        assert process.call(abs, -2).value == 2
        os.kill(process.pid, signal.SIGKILL)
        while not _gone(process.pid):  # (a zombie: its parent has not reaped it)
            os.sched_yield()
        out = process.call(abs, -3)
        assert out.returned and out.value == 3 and process.forks == 2


def test_arguments_that_cannot_be_pickled_run_in_a_child_of_their_own():
    local = 5
    with PointProcess() as process:
        kept = process.call(os.getpid).value
        out = process.call(lambda: (os.getpid(), local))
        assert out.returned and out.value[1] == 5
        assert out.value[0] not in (kept, os.getpid())
        assert process.call(os.getpid).value == kept and process.forks == 1


def test_an_exception_comes_back_and_the_next_call_gets_a_new_child():
    with PointProcess() as process:
        first = process.call(os.getpid).value
        with pytest.raises(ValueError, match="invalid literal"):
            process.call(int, "x")
        assert process.call(os.getpid).value != first


def test_a_pool_worker_keeps_one_child(tmp_path):
    counter = tmp_path / "pids"
    tasks = [PointTask(f"k{i}", FunctionRunner(_point_writing_pid),
                       {"a": float(i), "counter": str(counter)}, METRIC) for i in range(4)]
    with ProcessExecutor(1) as executor:
        records = _run(executor, tasks)
    pids = counter.read_text().split()
    assert len(pids) == 4 and len(set(pids)) == 1
    assert {r["pid"] for r in records} == {int(pids[0])} != {os.getpid()}
    assert [r["metrics"]["xmax"] for r in records] == [0.0, 1.0, 2.0, 3.0]


def _point_writing_pid(ov):
    with open(ov["counter"], "a") as f:
        f.write(f"{os.getpid()}\n")
    return _point(ov)


def test_the_child_dies_with_its_parent_killed_by_sigkill():
    r, w = os.pipe()
    parent = os.fork()
    if parent == 0:  # a sweep's process: it starts its point child, says its pid, waits
        try:
            process = PointProcess()
            child = process.call(os.getpid).value
            os.write(w, f"{child}\n".encode())
            signal.pause()
        finally:
            os._exit(1)
    os.close(w)
    with os.fdopen(r) as f:
        child = int(f.readline())
    assert not _gone(child)
    os.kill(parent, signal.SIGKILL)
    os.waitpid(parent, 0)
    deadline = time.monotonic() + 60  # only against a hang: PR_SET_PDEATHSIG acts at once
    while not _gone(child) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert _gone(child)


class _Stop(Exception):
    pass


def _stop(signum, frame):
    raise _Stop


def test_a_call_interrupted_in_this_process_ends_its_child():
    old = signal.signal(signal.SIGALRM, _stop)
    try:
        with PointProcess() as process:
            first = process.call(os.getpid).value
            signal.setitimer(signal.ITIMER_REAL, 0.3)  # while the child sleeps
            with pytest.raises(_Stop):
                process.call(time.sleep, 60)
            assert process.pid == 0 and _gone(first)  # not left to answer the next call
            assert process.call(abs, -4).value == 4 and process.forks == 2
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _term_parent_then_return():
    os.kill(os.getppid(), signal.SIGTERM)  # forwarded back here by the parent
    time.sleep(0.2)  # (the forwarded signal arrives meanwhile: recorded, not fatal)
    return os.getpid()


def test_a_child_a_signal_was_forwarded_to_is_replaced_after_its_call():
    received = []
    old = signal.signal(signal.SIGTERM, lambda signum, frame: received.append(signum))
    try:
        with PointProcess() as process:
            out = process.call(_term_parent_then_return, redeliver=False)
            assert out.returned and out.signal == signal.SIGTERM
            assert process.pid == 0 and _gone(out.value)  # ended after its reply
            assert process.call(abs, -5).value == 5 and process.forks == 2
        assert received == []  # this process's handler was not called: forwarded only
    finally:
        signal.signal(signal.SIGTERM, old)
