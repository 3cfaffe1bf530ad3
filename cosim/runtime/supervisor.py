"""Supervised runs: a run in a child process whose death is a failure, not the end.

``cosim run`` runs in a child process forked by :func:`run`, while the parent waits;
each sweep point (:func:`cosim.study.points.compute_point`) in the child a
:class:`cosim.runtime.point_process.PointProcess` keeps across a sweep's points, which
this module's child code serves (:func:`child_setup`, :func:`child_call`,
:func:`outcome`).  Whatever an FMU does in
the child (a signal: NULL dereference, ``abort()``, a stack overflow; ``exit(3)``,
``exit(0)`` or ``_exit(0)``), the parent survives it and:

* names the call that was running, from the breadcrumb the child left in shared
  memory (:mod:`cosim.process.breadcrumbs`): ``plant: fmi2DoStep crashed (SIGSEGV) at t = 0.5``;
* appends to each streamed ``result.csv`` of the child whose ``result.json`` still
  says ``running`` the rows recorded but not yet written (the recorder's buffer and the
  compiled loop's block are in that shared memory), after cutting a torn last line,
  and replaces the JSON with status ``"crashed"`` and that message
  (:func:`recover_streams`);
* returns a :class:`Supervised` with the :class:`Crash`.

The child reports its end in the shared memory before it exits
(:func:`cosim.process.breadcrumbs.report_exit`): a child that ended without that report crashed,
whatever its exit code (an FMU calling ``exit(0)`` inside ``doStep``).  The run itself
costs nothing more per step than the breadcrumbs: one store per FMU call and one per
point.

Signals: the child runs in its own process group (a Ctrl-C at the terminal reaches
only the parent) and dies with the parent (``PR_SET_PDEATHSIG`` on Linux).  The parent
forwards SIGINT and SIGTERM to the child (unless they are ignored), which ends its run
as documented (status ``interrupted``, exit 130 / 143; its wall-clock limit: 124); for
a sweep point the parent then receives the signal itself again, under its own
disposition.  Where ``os.fork`` does not exist, runs are not supervised.  The Python
API (``Scenario.run``, ``Master.run``) runs in the caller's process.
"""

from __future__ import annotations

import gc
import json
import os
import pickle
import signal
import sys
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NoReturn

import numpy as np

from cosim.errors import ComponentCrashed
from cosim.process import breadcrumbs, scratch
from cosim.process.parent_death import die_with_parent
from cosim.runtime import watchdog

__all__ = ["ENABLED", "PRELOAD", "available", "run", "run_command", "Supervised", "Crash", "recover_streams",
           "outcome", "child_setup", "child_call", "forwarder", "install_forwarding",
           "restore_handlers", "exit_child", "print_child_error", "write_all", "wait_exit_code",
           "describe_end", "flush_standard_streams"]

_FORWARDED = (signal.SIGINT, signal.SIGTERM)

#: Modules a child imported that the parent imports too, so that the next child (the
#: next sweep point) inherits them loaded: the compiled loop (numba and its cached
#: machine code, about 0.5 s of CPU to load).
PRELOAD = ("cosim.master.compiled_points",)

#: Supervise ``cosim run`` and sweep points; ``False`` runs them in this process (a test
#: that inspects the objects a ``cosim run`` made in-process, such as its figures).
ENABLED = True


def available() -> bool:
    """Whether runs can be supervised here (:data:`ENABLED`, ``os.fork`` exists, and
    this is not already a supervised child)."""
    return ENABLED and hasattr(os, "fork") and breadcrumbs.current() is None


@dataclass
class Crash:
    """How a supervised child died.

    Attributes
    ----------
    error : ComponentCrashed or None
        The call it died in (from the breadcrumb), ``None`` if no FMU call had started.
    how : str
        ``"SIGSEGV"``, ``"exit code 3"``, ``"exit code 0 before the run ended"``.
    message : str
        One line: ``plant: fmi2DoStep crashed (SIGSEGV) at t = 0.5``.
    kept : list of (str, int)
        Each result CSV completed and the rows it holds.
    """

    error: ComponentCrashed | None
    how: str
    message: str
    kept: list[tuple[str, int]] = field(default_factory=list)
    #: it died of the SIGINT / SIGTERM the supervisor forwarded (before its run could
    #: handle it): status ``interrupted``, not a crash
    interrupted: bool = False

    def line(self) -> str:
        """The message and the rows kept: ``...; 500 rows kept in out/result.csv``."""
        if not self.kept:
            return self.message
        return self.message + "; " + ", ".join(
            f"{n} row{'' if n == 1 else 's'} kept in {p}" for p, n in self.kept)


@dataclass
class Supervised:
    """The end of a supervised call.

    Attributes
    ----------
    value : object
        What the function returned (when :attr:`returned`).
    returned : bool
        The function returned in the child.
    exit_code : int or None
        The code the child reported when it ended without returning (the watchdog's
        :func:`~cosim.runtime.watchdog.exit_process`: 124, 130, 143), or its exit code after a
        crash.
    exit_message : str
        The line the watchdog reported with it.
    crash : Crash or None
        Set when the child died without reporting its end.
    pid : int
        The child's process id.
    signal : int or None
        A signal forwarded to the child.
    """

    value: Any = None
    returned: bool = False
    exit_code: int | None = None
    exit_message: str = ""
    crash: Crash | None = None
    pid: int = 0
    signal: int | None = None


def describe_end(code: int) -> str:
    """``"SIGSEGV"`` for a death by signal (``code < 0``; SIGKILL says it came from
    outside), ``"exit code N"`` else (``N = 0``: ``"... before the run ended"``).

    Parameters
    ----------
    code : int
        As :attr:`subprocess.Popen.returncode`.

    Returns
    -------
    str
    """
    if code == -signal.SIGKILL:  # no FMU's doing
        return "SIGKILL: from outside, kill -9 or the out-of-memory killer"
    if code < 0:
        try:
            return signal.Signals(-code).name
        except ValueError:
            return f"signal {-code}"
    return f"exit code {code}" + (" before the run ended" if code == 0 else "")


def run(fn: Callable[..., Any], *args: Any, redeliver: bool = True,
        quiet: bool = False, preload: bool = True) -> Supervised:
    """Call ``fn(*args)`` in a forked child; return its value or how it died.

    Parameters
    ----------
    fn : callable
        Run in the child; its value must be picklable.
    *args
        Its arguments (inherited by the fork, not pickled).
    redeliver : bool
        After the child ended, send a SIGINT / SIGTERM that was forwarded to it to
        this process too (under its own disposition).
    quiet : bool
        The child's watchdog prints no line of its own (a sweep point: its row says it).
    preload : bool
        Import the :data:`PRELOAD` modules the child loaded into this process too, for
        the next child (a sweep's next point); ``False`` where no child follows (``cosim
        run``: numba's start-up would cost the command about 1 s of CPU more).

    Returns
    -------
    Supervised
    """
    region = breadcrumbs.SharedRegion()
    r, w = os.pipe()
    state: dict = {"pid": 0, "signals": []}
    forward = forwarder(state)
    with watchdog.supervising():  # the child ends the run on a signal, then this process
        return _run_and_wait(fn, args, region, r, w, state, forward, redeliver, quiet, preload)


def forwarder(state: dict) -> Callable[[int, Any], None]:
    """A SIGINT / SIGTERM handler that records the signal in ``state["signals"]`` and
    sends it on to the child ``state["pid"]`` (once forked; 0 before).

    Parameters
    ----------
    state : dict
        ``{"pid": int, "signals": list}``, shared with the caller.

    Returns
    -------
    callable
        The handler, for :func:`signal.signal`.
    """
    def forward(signum, frame):
        state["signals"].append(signum)
        if state["pid"]:
            try:
                os.kill(state["pid"], signum)
            except ProcessLookupError:
                pass

    return forward


def _run_and_wait(fn, args, region, r, w, state, forward, redeliver, quiet,
                  preload) -> Supervised:
    scratch.scratch_root()  # this process's: what the child extracts goes even if it dies
    old = install_forwarding(forward)
    flush_standard_streams()
    parent = os.getpid()
    gc.freeze()  # the child's collections leave the inherited objects (and their pages) alone
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child (measured by the subprocess tests)
        os.close(r)
        _child(fn, args, w, region, old, quiet, own_group=old is not None, parent=parent)
    gc.unfreeze()
    os.close(w)
    state["pid"] = pid
    for signum in state["signals"]:  # arrived before the fork returned
        os.kill(pid, signum)
    try:
        data = _read_all(r)
        code = wait_exit_code(pid)
    finally:
        os.close(r)
        restore_handlers(old)
    try:
        out = outcome(data, region, pid, state["signals"][-1] if state["signals"] else None,
                      preload, lambda: code)
    finally:
        region.close()
    if redeliver and out.signal is not None and not out.returned:
        signal.raise_signal(out.signal)
    return out


def outcome(data: bytes, region: breadcrumbs.SharedRegion, pid: int,
            forwarded: int | None, preload: bool, wait: Callable[[], int]) -> Supervised:
    """The end of one supervised call, from the child's reply and its region.

    Parameters
    ----------
    data : bytes
        The child's pickled reply (empty: it sent none, it died).
    region : cosim.process.breadcrumbs.SharedRegion
        The child's region (read when it did not return).
    pid : int
        The child.
    forwarded : int or None
        The last signal forwarded to it during the call.
    preload : bool
        Import the :data:`PRELOAD` modules it loaded.
    wait : callable
        Reaps the child and returns its exit code (as
        :attr:`subprocess.Popen.returncode`); called when it did not return a value.

    Returns
    -------
    Supervised

    Raises
    ------
    BaseException
        What the function raised in the child.
    """
    out = Supervised(pid=pid, signal=forwarded)
    kind, value = "none", None
    if data:
        kind, value, written, (extracted, loaded) = pickle.loads(data)
        from cosim.fmi import fmu_description  # (here: fmpy loads with the first FMU)

        fmu_description.adopt_extracted(extracted)
        if preload:
            _preload(loaded)
        for name, text in written.items():  # the child's text of a captured stream
            getattr(sys, name).write(text)
    if kind == "value":
        out.value, out.returned = value, True
        return out
    code = wait()
    if kind == "raise":
        assert isinstance(value, BaseException)  # (child_call sends one)
        raise value
    snap = region.read()
    if snap.exit_code is not None:
        out.exit_code, out.exit_message = snap.exit_code, snap.exit_message
    else:
        out.exit_code = code
        out.crash = _crash(region, snap, code, pid, forwarded)
    return out


def run_command(func: Callable[[Any], int], args: Any) -> int:
    """A ``cosim`` sub-command run supervised: its exit code, or 1 after a crash.

    ``func`` handles user errors and interrupts itself (the command line passes its
    sub-command through :func:`cosim.cli.call_command`: one line, exit code 2 / 130); an
    exception that escapes it is a bug, printed with its traceback (exit code 1); after
    a crash the parent prints ``cosim: <Crash.line()>`` on stderr.

    Parameters
    ----------
    func : callable
        The sub-command (``args -> exit code``).
    args : argparse.Namespace
        Its arguments.

    Returns
    -------
    int
    """
    out = run(_command, func, args, redeliver=False, preload=False)  # no child follows
    if out.returned:
        return int(out.value)
    if out.crash is None:  # the watchdog ended it, after printing its line
        return int(out.exit_code or 0)
    print(f"cosim: {out.crash.line()}", file=sys.stderr)
    if out.crash.interrupted:
        assert out.signal is not None  # it died of the signal forwarded to it (_crash)
        return 128 + out.signal
    return 1


def _command(func, args) -> int:
    try:
        return int(func(args) or 0)
    except Exception:  # noqa: BLE001 - a bug: its traceback, as Python prints it
        traceback.print_exc()
        return 1


# ---------------------------------------------------------------------- the child
def _child(fn, args, w: int, region, old, quiet: bool, own_group: bool,
           parent: int) -> None:
    """Run ``fn(*args)``; send ``("value", x)`` or ``("raise", exc)``; exit."""
    code = 0
    try:
        texts = child_setup(region, old, quiet, own_group, parent)
        code, data = child_call(fn, args, texts)
        write_all(w, data)
    except BaseException:  # noqa: BLE001 - never return into the parent's code
        code = code or 1
        print_child_error()
    finally:
        exit_child(region, code)


def print_child_error() -> None:
    """In a supervised child, print the traceback of the exception being handled (an
    error of the supervision itself, not of the call), if stderr still takes it."""
    try:
        traceback.print_exc()
    except Exception:  # noqa: BLE001 - stderr gone: nothing to tell
        pass


def exit_child(region: breadcrumbs.SharedRegion, code: int) -> NoReturn:
    """End a supervised child: flush the standard streams, report ``code`` in
    ``region`` (the parent then knows the child ended on purpose) and ``os._exit``.

    Parameters
    ----------
    region : cosim.process.breadcrumbs.SharedRegion
    code : int
    """
    flush_standard_streams()
    region.report_exit(code)
    os._exit(code)


def write_all(fd: int, data: bytes) -> None:
    """Write every byte of ``data`` to the (blocking) descriptor ``fd``.

    Parameters
    ----------
    fd : int
    data : bytes
    """
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def child_setup(region: breadcrumbs.SharedRegion, old: dict | None, quiet: bool,
                own_group: bool, parent: int) -> dict:
    """Make a forked process a supervised child: it dies with ``parent``, ends its run
    itself on a signal (under the handlers ``old`` the parent had before forwarding),
    in its own process group (``own_group``), leaves its breadcrumbs in ``region``.

    Parameters
    ----------
    region : cosim.process.breadcrumbs.SharedRegion
        Created by the parent before the fork.
    old : dict or None
        The parent's SIGINT / SIGTERM handlers before it installed its forwarding
        (``None``: it installed none, outside the main thread).
    quiet : bool
        The watchdog prints no line of its own.
    own_group : bool
        Leave the parent's process group (a terminal's Ctrl-C reaches only the parent).
    parent : int
        The parent's process id.

    Returns
    -------
    dict
        The standard streams captured in memory (:func:`_collect_streams`), for
        :func:`child_call`.
    """
    die_with_parent(parent)
    watchdog.end_supervising()  # this process ends its run itself on a signal
    restore_handlers(old)
    if own_group:
        try:
            os.setpgid(0, 0)
        except OSError:
            pass
    _quiet_faulthandler()
    breadcrumbs.set_current(region)
    region.quiet = quiet
    return _collect_streams()


def child_call(fn: Callable[..., Any], args: tuple, texts: dict) -> tuple[int, bytes]:
    """In a supervised child: call ``fn(*args)`` and make the reply for the parent.

    Parameters
    ----------
    fn : callable
    args : tuple
    texts : dict
        The captured streams of :func:`child_setup` (emptied here).

    Returns
    -------
    (int, bytes)
        The exit code the call asks for (0 after a value) and the pickled reply
        ``(kind, value, written, (extracted, loaded))``: ``kind`` ``"value"``,
        ``"raise"`` or ``"none"`` (interrupted), the streams' text, the FMUs extracted
        during the call and the :data:`PRELOAD` modules loaded (read by
        :func:`outcome`).
    """
    from cosim.fmi import fmu_description  # (here: fmpy loads with the first FMU)

    code = 0
    unzipped = fmu_description.extracted_count()
    try:
        payload = ("value", fn(*args))
    except KeyboardInterrupt as exc:
        code, payload = 128 + (getattr(exc, "signum", None) or signal.SIGINT), ("none", None)
    except BaseException as exc:  # noqa: BLE001 - sent to the parent
        code = 1
        try:
            pickle.dumps(exc)
            payload = ("raise", exc)
        except Exception:  # noqa: BLE001 - not picklable: its text
            payload = ("raise", RuntimeError("".join(
                traceback.format_exception_only(type(exc), exc)).strip()))
    extracted = (fmu_description.hand_over_extracted(unzipped),
                 [m for m in PRELOAD if m in sys.modules])
    written = {}
    for name, io in texts.items():
        written[name] = io.getvalue()
        io.seek(0)
        io.truncate()
    try:
        data = pickle.dumps((*payload, written, extracted))
    except Exception as exc:  # noqa: BLE001
        code = code or 1
        data = pickle.dumps(("raise", RuntimeError(f"result not picklable: {exc}"), written,
                             extracted))
    return code, data


def flush_standard_streams() -> None:
    """Flush ``sys.stdout`` and ``sys.stderr``, whatever they are: before a fork (the
    child would write the buffered text again) and before ``os._exit`` (which does not
    flush); a stream that cannot be flushed (closed, its descriptor gone) is passed over.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a closed or broken stream: nothing to save
            pass


def _preload(modules: list) -> None:
    import importlib

    for name in modules:
        if name not in sys.modules:
            try:
                importlib.import_module(name)
            except Exception:  # noqa: BLE001 - only an optimization
                pass


def _collect_streams() -> dict:
    """Replace ``sys.stdout`` / ``sys.stderr`` by memory when they write to no file
    descriptor (a test harness's capture): their text goes to the parent at the end."""
    import io

    texts = {}
    for name in ("stdout", "stderr"):
        try:
            getattr(sys, name).fileno()
        except (AttributeError, OSError, ValueError):
            texts[name] = io.StringIO()
            setattr(sys, name, texts[name])
    return texts


def _quiet_faulthandler() -> None:
    """No traceback dump at a crash the parent reports in one line, unless the user
    asked for it (``PYTHONFAULTHANDLER``, ``-X faulthandler``; a test harness's is off)."""
    import faulthandler

    if faulthandler.is_enabled() and not (os.environ.get("PYTHONFAULTHANDLER")
                                          or "faulthandler" in sys._xoptions):
        faulthandler.disable()



# ---------------------------------------------------------------------- the parent
def install_forwarding(handler: Callable[[int, Any], None]) -> dict | None:
    """Install ``handler`` (:func:`forwarder`) for SIGINT / SIGTERM, except where they
    are ignored.

    Parameters
    ----------
    handler : callable
        The signal handler.

    Returns
    -------
    dict or None
        The replaced handlers, for :func:`restore_handlers`; ``None`` outside the main
        thread (nothing installed).
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    old = {}
    for s in _FORWARDED:
        current = signal.getsignal(s)
        if current is signal.SIG_IGN or current is None:
            continue
        old[s] = signal.signal(s, handler)
    return old


def restore_handlers(old: dict | None) -> None:
    """Put back the handlers :func:`install_forwarding` replaced.

    Parameters
    ----------
    old : dict or None
        What :func:`install_forwarding` returned.
    """
    for s, h in (old or {}).items():
        signal.signal(s, h)


def _read_all(fd: int) -> bytes:
    chunks: list[bytes] = []
    while True:
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def wait_exit_code(pid: int) -> int:
    """Wait for the child ``pid`` to end; its exit code (as
    :attr:`subprocess.Popen.returncode`: ``-N`` for signal N; 0 if it was reaped
    elsewhere).

    Parameters
    ----------
    pid : int

    Returns
    -------
    int
    """
    try:
        _, status = os.waitpid(pid, 0)
    except ChildProcessError:  # pragma: no cover - reaped elsewhere
        return 0
    return os.waitstatus_to_exitcode(status)


def _crash(region, snap, code: int, pid: int, forwarded: int | None) -> Crash:
    how = describe_end(code)
    error = None
    if forwarded is not None and code == -forwarded:  # the signal it was sent
        crash = Crash(None, how, f"interrupted by {how}", interrupted=True)
        crash.kept = recover_streams(region, snap, crash.message, pid, None,
                                     status="interrupted")
        return crash
    if snap.component is not None:
        error = ComponentCrashed(snap.component, snap.time, snap.call, how)
        message = str(error)
    else:
        message = f"the run's process crashed ({how}) before any FMU call"
    crash = Crash(error, how, message)
    crash.kept = recover_streams(region, snap, message, pid,
                                 None if error is None else error.time)
    return crash


def recover_streams(region, snap, message: str, pid: int, failure_time: float | None,
                    status: str = "crashed") -> list[tuple[str, int]]:
    """Complete the streamed results the dead child left ``running``.

    For each ``result.json`` of the child (``status`` ``running``, its ``pid``): cut a
    torn last line of the CSV, append the rows of the shared buffers later than its
    last row, write the JSON with ``status`` (``"crashed"``), ``message``,
    ``failure_time``, ``rows``, ``time_reached``.

    Parameters
    ----------
    region : cosim.process.breadcrumbs.SharedRegion
    snap : cosim.process.breadcrumbs.Snapshot
    message : str
    pid : int
        The child.
    failure_time : float or None
    status : str
        ``"crashed"``, or ``"interrupted"`` (killed by the signal forwarded to it).

    Returns
    -------
    list of (str, int)
        Each CSV and the rows it holds.
    """
    from cosim.results.streaming import ResultWriteError, format_rows, write_json_atomic

    streams: dict[tuple[str, str], list] = {}
    for b in snap.buffers:
        streams.setdefault((b.csv, b.json), []).append(b)
    kept = []
    for (csv, json_path), buffers in streams.items():
        try:
            with open(json_path, encoding="utf-8") as fh:
                meta = json.load(fh)
        except (OSError, ValueError):
            continue
        if meta.get("status") != "running" or meta.get("pid") != pid:
            continue
        try:
            rows, last = _csv_tail(csv)
            new = _pending_rows(region, buffers, snap.block_rows, last)
            if len(new):
                fd = os.open(csv, os.O_WRONLY | os.O_APPEND)
                try:
                    data = memoryview(format_rows(new))
                    while data:
                        data = data[os.write(fd, data):]
                    os.fsync(fd)
                finally:
                    os.close(fd)
                rows, last = rows + len(new), float(new[-1, 0])
        except OSError as exc:
            message = f"{message}; the rows not yet written are lost ({exc})"
        meta.update(status=status, message=message, failure_time=failure_time,
                    rows=rows, time_reached=None if last == -np.inf else last)
        meta.pop("pid", None)
        try:
            write_json_atomic(json_path, meta)
        except ResultWriteError:
            pass
        kept.append((csv, rows))
    return kept


def _csv_tail(path: str) -> tuple[int, float]:
    """Rows of a streamed CSV (after its header) and the time of the last one; a torn
    last line (no newline) is cut off first."""
    with open(path, "rb+") as fh:
        size = fh.seek(0, os.SEEK_END)
        end = size
        while end > 0:  # the last newline
            start = max(0, end - (1 << 16))
            fh.seek(start)
            k = fh.read(end - start).rfind(b"\n")
            if k >= 0:
                end = start + k + 1
                break
            end = start
        if end != size:
            fh.truncate(end)
        fh.seek(0)
        lines = 0
        while chunk := fh.read(1 << 20):
            lines += chunk.count(b"\n")
        if lines <= 1:
            return 0, -np.inf
        fh.seek(max(0, end - (1 << 16)))
        tail = fh.read().splitlines()[-1]
    return lines - 1, float(tail.split(b",", 1)[0])


def _pending_rows(region, buffers, block_rows: int, last: float) -> np.ndarray:
    """The rows of the shared buffers later than ``last``, in time order."""
    parts = []
    for b in buffers:
        if b.text:  # text codes of the dead process: not recoverable
            continue
        arr = region.rows(b)
        if b.kind == "block":
            arr = arr[:max(0, min(block_rows, len(arr)))]
        else:
            t = arr[:, 0]
            ok = np.isfinite(t)
            ok[1:] &= t[1:] > t[:-1]
            arr = arr[:len(t) if ok.all() else int(np.argmin(ok))]
        parts.append(arr[arr[:, 0] > last])
    if not parts:
        return np.zeros((0, 1))
    rows = np.concatenate(parts)
    _, first = np.unique(rows[:, 0], return_index=True)  # sorted by time, each once
    return rows[first]
