"""The per-sample timing of a run on disk: ``timing.csv`` beside ``result.csv``.

One row per sample of every timed component (columns
:data:`cosim.timing.samples.TIMING_COLUMNS`): the nominal and the actual sampling
instant, whether the measurement was lost, the job's start and finish on its processor
(empty without one), the actuation instant and the input-output delay, whether the
output was lost, whether it was applied and when it acted in the run.  Times are
written with 17 significant digits (they read back bit for bit); flags as 0 / 1.
"""

from __future__ import annotations

import csv
import pathlib
from collections.abc import Mapping

import numpy as np

from .samples import TIMING_COLUMNS, SampleSchedule

__all__ = ["write_timing_csv", "timing_file_name"]


def timing_file_name(stem: str) -> str:
    """``timing.csv`` for the result stem ``result``, ``timing_<variant>.csv`` for
    ``result_<variant>``.

    Parameters
    ----------
    stem : str
        The stem of the run's result file.

    Returns
    -------
    str
    """
    return ("timing" + stem[len("result"):] if stem.startswith("result")
            else f"{stem}_timing") + ".csv"


def _cell(x: object) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "1" if x else "0"
    if isinstance(x, (float, np.floating)):
        return "" if np.isnan(x) else repr(float(x))
    return str(x)


def write_timing_csv(schedules: Mapping[str, SampleSchedule], path: str | pathlib.Path) \
        -> pathlib.Path:
    """Write the samples of every schedule to one CSV file.

    Parameters
    ----------
    schedules : mapping of str to SampleSchedule
        By component name (:attr:`cosim.Master.timing_schedules`).
    path : path
        The file.

    Returns
    -------
    pathlib.Path
    """
    path = pathlib.Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(TIMING_COLUMNS)
        for sched in schedules.values():
            table = sched.table()
            cols = [table[c] for c in TIMING_COLUMNS]
            for k in range(sched.n_samples):
                w.writerow([_cell(col[k]) for col in cols])
    return path
