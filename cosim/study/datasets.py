"""A sweep's summary as an :class:`xarray.Dataset` (:meth:`SweepResult.to_xarray`).

The grid is a product of the variants and of the axis groups (an axis without
``group`` is its own group; ``combine = "zip"`` makes one group of all axes), so the
summary table reshapes to an array with one dimension per factor:

* ``variant``, the variants' names;
* one dimension per group: named by its axis's key for a single axis (the coordinate
  of that name holds the values), by ``group:<name>`` for zipped axes (``point`` for
  ``combine = "zip"``), each of its axes' keys a coordinate along it.

Each metric is a float variable over those dimensions (``nan`` where the point has no
value: diverged, failed), with ``units`` and ``long_name`` as the plots label it; the
``meets_<criterion>`` columns are booleans; ``status``, ``reason`` and ``key`` are
strings; ``diverged_time`` is in s.  The bisection runs of the critical search, off
the grid, are not in the dataset (they stay in :attr:`SweepResult.refinement`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.results.datasets import import_xarray

from .grid import group_indices
from .labels import base_signal_info, metric_axis_label
from .metrics import metric_unit

__all__ = ["sweep_dataset"]


def _dimension(cfg, group: list[int]) -> str:
    if len(group) == 1:
        return cfg.axes[group[0]].key
    name = cfg.axes[group[0]].group
    return "point" if name == "__zip__" else f"group:{name}"


def sweep_dataset(result) -> Any:
    """The summary table of a :class:`~cosim.study.sweep.SweepResult` over its grid.

    Parameters
    ----------
    result : cosim.study.sweep.SweepResult

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    cosim.errors.MissingDependency
        xarray is not installed.
    """
    xr = import_xarray("SweepResult.to_xarray()")
    cfg = result.config
    groups = group_indices(cfg)
    dims = ["variant"] + [_dimension(cfg, g) for g in groups]
    shape = [len(cfg.variants)] + [len(cfg.axes[g[0]].values) for g in groups]
    if len(result.rows) != int(np.prod(shape)):
        raise ValueError(f"the summary has {len(result.rows)} rows, the grid "
                         f"{' x '.join(map(str, shape))} points")
    coords: dict[str, Any] = {"variant": ("variant", [v.name for v in cfg.variants])}
    for dim, group in zip(dims[1:], groups, strict=True):
        for i in group:
            axis = cfg.axes[i]
            attrs = {"long_name": axis.title}
            if axis.labels is not None:
                attrs["labels"] = ", ".join(axis.labels)
            coords[axis.key] = (dim, list(axis.values), attrs)
    info = base_signal_info(cfg)
    variables: dict[str, Any] = {}
    for metric in cfg.metrics:
        values = np.array([np.nan if r[metric.name] is None else float(r[metric.name])
                           for r in result.rows], dtype=float).reshape(shape)
        sig = info.get(metric.signal)
        unit = metric.unit if metric.unit is not None else metric_unit(
            metric.kind, sig.unit if sig is not None else "")
        label = metric_axis_label(metric, info)
        variables[metric.name] = (dims, values, {"units": unit,
                                                 "long_name": label.rsplit(" [", 1)[0]})
    for column in result.columns:
        if column.startswith("meets_"):
            variables[column] = (dims, np.array([bool(r[column]) for r in result.rows])
                                 .reshape(shape))
    for column in ("status", "reason", "key"):
        variables[column] = (dims, np.array([str(r.get(column) or "") for r in result.rows],
                                            dtype=object).reshape(shape))
    variables["diverged_time"] = (dims, np.array(
        [np.nan if r.get("diverged_time") is None else float(r["diverged_time"])
         for r in result.rows], dtype=float).reshape(shape), {"units": "s"})
    return xr.Dataset(variables, coords=coords,
                      attrs={"sweep": cfg.name, "description": cfg.description or ""})
