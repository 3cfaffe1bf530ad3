"""pytest plugin: record every run of the Python loop the tests make, for the reference data.

Loaded by :mod:`tools.python_loop_references` (``-p python_loop_recorder``) into a
checkout of the revision whose Python loop (``cosim.master.loop.Stepper.run``) is the
reference.  Every :class:`cosim.master.Master` whose stepper is that Python loop is
noted, per test (its node id) in the order the test makes them: its last result (data,
metadata, status, message, failure time), the exception its ``advance`` raised (type,
arguments, attributes, message, partial result), and the calls noted by components that
keep a ``calls`` list.  At the end of the session everything is written to the file
given by ``--record-to`` (:func:`write`), read back by ``tests/python_loop_reference.py``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

#: the node id of the test running; per test, the Python-loop runs it made
_CURRENT: list[str] = [""]
_RUNS: dict[str, list[dict[str, Any]]] = {}


def pytest_addoption(parser: Any) -> None:
    parser.addoption("--record-to", help="the .npz file the Python loop's runs go to")


def pytest_configure(config: Any) -> None:
    from cosim.master.master import Master

    initialize, advance, result = Master.initialize, Master.advance, Master.result

    def noted(self: Any) -> dict[str, Any] | None:
        return self.__dict__.get("_python_loop_run")

    def initialize_noted(self: Any, *args: Any, **kwargs: Any) -> Any:
        out = initialize(self, *args, **kwargs)
        if type(self._stepper).__name__ == "Stepper":
            run: dict[str, Any] = {}
            _RUNS.setdefault(_CURRENT[0], []).append(run)
            self.__dict__["_python_loop_run"] = run
        return out

    def advance_noted(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return advance(self, *args, **kwargs)
        except Exception as exc:
            run = noted(self)
            if run is not None:
                run["error"] = exc
            raise

    def result_noted(self: Any, *args: Any, **kwargs: Any) -> Any:
        out = result(self, *args, **kwargs)
        run = noted(self)
        if run is not None:
            run["result"] = out
            run["calls"] = {c.name: list(c.calls) for c in self.components
                            if isinstance(getattr(c, "calls", None), list)}
        return out

    Master.initialize, Master.advance, Master.result = (initialize_noted, advance_noted,
                                                        result_noted)


def pytest_runtest_setup(item: Any) -> None:
    _CURRENT[0] = item.nodeid


def pytest_sessionfinish(session: Any) -> None:
    path = session.config.getoption("--record-to")
    if path:
        write(path, _RUNS)


def _plain(value: Any) -> Any:
    """``value`` as JSON (tuples and arrays as lists, numpy scalars as Python ones), or
    raise TypeError."""
    if isinstance(value, (str, bool, int, float)) or value is None:
        return value.item() if isinstance(value, np.generic) else value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    raise TypeError(type(value).__name__)


def write(path: str, runs: dict[str, list[dict[str, Any]]]) -> None:
    """The runs into ``path``: one structured array per result (``r<k>``) and the
    index (``index``, JSON): per node id, per run its result's fields and array, its
    error and its components' noted calls."""
    arrays: dict[str, np.ndarray] = {}

    def result(r: Any) -> dict[str, Any]:
        key = f"r{len(arrays)}"
        arrays[key] = np.ascontiguousarray(r.data)
        return {"data": key, "metadata": _plain(r.metadata), "status": r.status,
                "message": r.message, "failure_time": r.failure_time, "n_rows": r.n_rows}

    index: dict[str, list[dict[str, Any]]] = {}
    for node, noted in runs.items():
        out = index[node] = []
        for run in noted:
            entry: dict[str, Any] = {}
            if "result" in run:
                entry["result"] = result(run["result"])
                entry["calls"] = _plain(run["calls"])
            exc = run.get("error")
            if exc is not None:
                attrs = {}
                for k, v in vars(exc).items():
                    if k == "result" or k.startswith("__"):
                        continue
                    try:
                        attrs[k] = _plain(v)
                    except TypeError:
                        continue
                entry["error"] = {
                    "type": f"{type(exc).__module__}:{type(exc).__qualname__}",
                    "args": _plain([a for a in exc.args if isinstance(a, (str, int, float))]),
                    "attrs": attrs, "str": str(exc),
                    "result": result(exc.result) if getattr(exc, "result", None) is not None
                    else None}
            out.append(entry)
    np.savez_compressed(path, index=np.array(json.dumps(index)), **arrays)
