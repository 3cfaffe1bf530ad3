"""Sample-rate sensitivity studies: sweeps, metrics, critical sample period, executors.

Typical use::

    from cosim.study import load_sweep
    result = load_sweep("scenarios/rascon2012_sample_rate.toml").run("out", workers=2)
    result.rows          # the summary table, one dict per grid point
    result.critical      # critical sample period per line

See ``docs/study.md`` for the sweep file format and the outputs.
"""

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
