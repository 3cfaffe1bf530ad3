"""A run's result as an :class:`xarray.Dataset` (:meth:`cosim.results.run_result.RunResult.to_xarray`).

xarray is optional (the ``xarray`` extra): it is imported only when a dataset is made,
and its absence is a :class:`~cosim.errors.MissingDependency` naming the extra.

The dataset has one dimension, ``time`` (the coordinate, in s); every other column is
a variable along it, named as the column (``"plant.q6"``), with the attributes
``units``, ``long_name`` (the quantity, else the symbol) and ``symbol`` of its
:class:`~cosim.components.signals.SignalInfo` in the metadata.  The dataset's attributes are the
run's ``title``, ``label``, ``status``, ``message`` and, when it has one,
``failure_time``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["import_xarray", "run_dataset", "signal_attrs"]


def import_xarray(what: str):
    """xarray, imported when first needed.

    Parameters
    ----------
    what : str
        The method that needs it (the message names it: ``"RunResult.to_xarray()"``).

    Returns
    -------
    module

    Raises
    ------
    cosim.errors.MissingDependency
        xarray is not installed.
    """
    try:
        import xarray
    except ImportError:
        from cosim.errors import MissingDependency

        raise MissingDependency(what, "xarray") from None
    return xarray


def signal_attrs(declared: dict[str, Any] | None) -> dict[str, str]:
    """The attributes of a variable from its declared signal information.

    Parameters
    ----------
    declared : dict or None
        ``{"quantity": ..., "symbol": ..., "unit": ...}`` (any may be missing).

    Returns
    -------
    dict of str to str
        ``units`` (``""`` when undeclared), and ``long_name`` and ``symbol`` when known.
    """
    declared = declared or {}
    attrs = {"units": str(declared.get("unit") or "")}
    name = declared.get("quantity") or declared.get("symbol")
    if name:
        attrs["long_name"] = str(name)
    if declared.get("symbol"):
        attrs["symbol"] = str(declared["symbol"])
    return attrs


def run_dataset(result) -> Any:
    """The columns of a :class:`~cosim.results.run_result.RunResult` as an :class:`xarray.Dataset`.

    Parameters
    ----------
    result : cosim.results.run_result.RunResult

    Returns
    -------
    xarray.Dataset
        Dimension ``time``; one variable per column (String / Binary columns as
        object arrays), attributes as the module says.

    Raises
    ------
    cosim.errors.MissingDependency
        xarray is not installed.
    """
    xr = import_xarray("RunResult.to_xarray()")
    metadata = result.metadata if isinstance(result.metadata, dict) else {}
    declared = metadata.get("signals") or {}
    time = xr.Variable("time", np.array(result.time, dtype=float),
                       attrs={"units": "s", "long_name": "time"})
    variables = {n: xr.Variable("time", np.array(result.data[n]),
                                attrs=signal_attrs(declared.get(n)))
                 for n in result.names if n != "time"}
    attrs: dict[str, Any] = {"status": result.status, "message": result.message or ""}
    for key in ("title", "label"):
        if metadata.get(key):
            attrs[key] = str(metadata[key])
    if result.failure_time is not None:
        attrs["failure_time"] = float(result.failure_time)
    return xr.Dataset(variables, coords={"time": time}, attrs=attrs)
