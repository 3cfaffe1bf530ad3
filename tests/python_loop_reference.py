"""The Python loop's runs of the differential tests, as recorded (tests/data/python_loop.npz).

The master's Python loop (``cosim.master.loop.Stepper.run`` of revision
``tools/python_loop_references.py:REVISION``) was the reference the engine was checked
against, side by side; its runs of these tests were recorded by
``python tools/python_loop_references.py``.  :func:`python_loop_run` gives a test the
next of the runs it made there, in the order it made them: the result
(:class:`~cosim.results.run_result.RunResult`, bit for bit the recorded data), or the
exception its ``advance`` raised (of the same type, attributes and message, its
partial result in ``.result``), and the calls its components noted.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import pathlib
from typing import Any

import numpy as np

from cosim.results.run_result import RunResult

FILE = pathlib.Path(__file__).resolve().parent / "data" / "python_loop.npz"
_TAKEN: dict[str, int] = {}


@functools.cache
def _recorded() -> tuple[dict[str, list[dict[str, Any]]], Any]:
    stored = np.load(FILE)
    return json.loads(str(stored["index"])), stored


def _tuples(value: Any) -> Any:
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _result(fields: dict[str, Any]) -> RunResult:
    _, stored = _recorded()
    return RunResult(stored[fields["data"]], fields["metadata"], fields["status"],
                     fields["message"], fields["failure_time"], n_rows=fields["n_rows"])


def _error(fields: dict[str, Any]) -> Exception:
    module, name = fields["type"].split(":")
    cls = importlib.import_module(module)
    for part in name.split("."):
        cls = getattr(cls, part)
    exc = cls.__new__(cls)
    exc.args = tuple(fields["args"])
    vars(exc).update(fields["attrs"])
    exc.result = _result(fields["result"]) if fields["result"] else None
    assert str(exc) == fields["str"], (str(exc), fields["str"])
    return exc


def python_loop_run() -> tuple[RunResult | Exception, dict[str, list[Any]]]:
    """The current test's next recorded run of the Python loop.

    Returns
    -------
    (RunResult or Exception, dict)
        The result, or the exception ``advance`` raised; the calls noted by components
        keeping a ``calls`` list, by component name (as tuples).
    """
    node = os.environ["PYTEST_CURRENT_TEST"].rsplit(" (", 1)[0]
    index, _ = _recorded()
    runs = index.get(node, [])
    k = _TAKEN[node] = _TAKEN.get(node, -1) + 1
    assert k < len(runs), (
        f"no recorded Python-loop run {k} of {node} in {FILE.name}: record them with "
        f"python tools/python_loop_references.py")
    run = runs[k]
    calls = {name: [_tuples(c) for c in noted] for name, noted in run.get("calls", {}).items()}
    if "error" in run:
        return _error(run["error"]), calls
    return _result(run["result"]), calls


def python_loop_result() -> RunResult | Exception:
    """As :func:`python_loop_run`, the result or exception only.

    Returns
    -------
    RunResult or Exception
    """
    return python_loop_run()[0]


def advance_with_rollback(master: Any, before: int, after: int) -> None:
    """The rollback of the differential tests: advance ``before`` steps, snapshot,
    advance ``after`` more, restore the snapshot, advance to the end (as the recorded
    runs of the Python loop did).

    Parameters
    ----------
    master : cosim.master.Master
        An initialized master.
    before, after : int
        The steps before the snapshot and the steps then rolled back.
    """
    master.advance(before)
    snap = master.snapshot()
    master.advance(after)
    master.restore(snap)
    master.advance()
