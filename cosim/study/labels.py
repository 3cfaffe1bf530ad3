"""Axis labels of sweep plots: each metric's name and unit.

A metric's label is its ``label`` from the sweep file, else the kind and the signal's
symbol (``"IAE of q6"``, ``"max |q6|, last 5 s"``); its unit is its ``unit``, else
derived from the kind and the signal's unit (:func:`cosim.study.metrics.metric_unit`),
the signal's unit coming from the base scenario's declarations (FMU model description,
controller ``signal_info``; :mod:`cosim.signals`).
"""

from __future__ import annotations

from ..errors import CosimError
from ..signals import SignalInfo
from .metrics import METRIC_NAMES, metric_unit

__all__ = ["metric_axis_label", "base_signal_info"]


def base_signal_info(cfg) -> dict[str, SignalInfo]:
    """The :class:`SignalInfo` of the metrics' signals in the base scenario of ``cfg``.

    Parameters
    ----------
    cfg : cosim.study.config.SweepConfig
        The sweep configuration.

    Returns
    -------
    dict of str to SignalInfo
        Empty for a sweep with a ``runner`` (no scenario) or a base that does not load.
    """
    if cfg.base is None:
        return {}
    from ..scenario import load_scenario
    from ..signals import signal_info_of

    try:
        master = load_scenario(cfg.base).build_master()
    except CosimError:
        return {}
    return signal_info_of(master.components, [m.signal for m in cfg.metrics])


def _describe(metric, symbol: str) -> str:
    name = METRIC_NAMES[metric.kind]
    text = f"max |{symbol}|" if metric.kind == "max_abs" else f"{name} of {symbol}"
    if metric.last is not None:
        text += f", last {metric.last:g} s"
    elif metric.window is not None:
        text += f", {metric.window[0]:g}..{metric.window[1]:g} s"
    return text


def metric_axis_label(metric, info: dict[str, SignalInfo]) -> str:
    """``"label [unit]"`` of a metric (``"IAE of q6 [m s]"``).

    Parameters
    ----------
    metric : cosim.study.config.MetricSpec
        The metric.
    info : dict of str to SignalInfo
        Signal information (:func:`base_signal_info`).

    Returns
    -------
    str
    """
    sig = info.get(metric.signal, SignalInfo(symbol=metric.signal.partition(".")[2]
                                             or metric.signal))
    label = metric.label or _describe(metric, sig.symbol)
    unit = metric.unit if metric.unit is not None else metric_unit(metric.kind, sig.unit)
    return f"{label} [{unit}]" if unit else label
