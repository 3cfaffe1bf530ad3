"""Sample-rate sensitivity studies: sweeps, metrics, critical sample period, executors.

Typical use::

    from cosim.study import load_sweep
    result = load_sweep("scenarios/rascon2012_sample_rate.toml").run("out", workers=2)
    result.rows          # the summary table, one dict per grid point
    result.critical      # critical sample period per line

See ``docs/study.md`` for the sweep file format and the outputs.
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported on first use (below): the command line's start-up
    from .config import SweepConfig, read_sweep_config
    from .critical import CriticalResult, LogBisection, bracket_on_grid, find_critical_period
    from .executors import DaskExecutor, ProcessExecutor, SerialExecutor, make_executor
    from .lock import OutputLocked
    from .points import FunctionRunner, RunOutcome, compute_point, evaluate_metric
    from .runners import is_point_runner, point_runner
    from .store import PointStore
    from .sweep import Sweep, SweepResult, load_sweep

__all__ = [
    "Sweep", "SweepResult", "load_sweep", "SweepConfig", "read_sweep_config",
    "CriticalResult", "LogBisection", "bracket_on_grid", "find_critical_period",
    "SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor",
    "FunctionRunner", "RunOutcome", "compute_point", "evaluate_metric", "PointStore",
    "point_runner", "is_point_runner", "OutputLocked",
]

#: The module of each public name, imported on first use (``import cosim.study`` and
#: ``cosim --help`` load neither numpy nor the sweep machinery).
_LAZY = {"SweepConfig": "config", "read_sweep_config": "config",
         "CriticalResult": "critical", "LogBisection": "critical",
         "bracket_on_grid": "critical", "find_critical_period": "critical",
         "DaskExecutor": "executors", "ProcessExecutor": "executors",
         "SerialExecutor": "executors", "make_executor": "executors",
         "OutputLocked": "lock", "FunctionRunner": "points", "RunOutcome": "points",
         "compute_point": "points", "evaluate_metric": "points",
         "is_point_runner": "runners", "point_runner": "runners", "PointStore": "store",
         "Sweep": "sweep", "SweepResult": "sweep", "load_sweep": "sweep"}


def __getattr__(name: str):
    """The public API, imported on first use."""
    import importlib

    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'cosim.study' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
