"""Axis labels of sweep plots: each metric's name and unit.

A metric's label is its ``label`` from the sweep file, else what it computes: the
kind, the signal's symbol, the reference subtracted and the window, rounded to 3
digits (``"IAE of q6"``, ``"max |x - 1|, last 6.28 s"``, ``"RMS of (q2 - q2d)"``);
its unit is its ``unit``, else
derived from the kind and the signal's unit (:func:`cosim.study.metrics.metric_unit`),
the signal's unit coming from the base scenario's declarations (FMU model description,
controller ``signal_info``; :mod:`cosim.components.signals`).
"""

from __future__ import annotations

from cosim.components.signals import SignalInfo

from ..errors import CosimError
from .metrics import METRIC_NAMES, metric_unit

__all__ = ["metric_axis_label", "base_signal_info", "base_title"]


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
    from cosim.components.signals import signal_info_of

    from ..scenario import load_scenario
    from ..scenario.build import declared_components

    try:  # the components' declarations: nothing is built (cosim.scenario.check)
        components = declared_components(load_scenario(cfg.base).spec)
    except CosimError:
        return {}
    signals = [m.signal for m in cfg.metrics] + [m.reference for m in cfg.metrics
                                                 if isinstance(m.reference, str)]
    return signal_info_of(components, signals)


def base_title(cfg) -> str:
    """The title of the base scenario of ``cfg`` (``""`` without one, or when it does
    not load).

    Parameters
    ----------
    cfg : cosim.study.config.SweepConfig

    Returns
    -------
    str
    """
    if cfg.base is None:
        return ""
    from ..scenario import load_scenario

    try:
        return load_scenario(cfg.base).spec.title
    except CosimError:
        return ""


def _symbol(info: dict[str, SignalInfo], column: str) -> str:
    sig = info.get(column)
    return sig.symbol if sig is not None and sig.symbol else (column.partition(".")[2] or column)


def _describe(metric, symbol: str, info: dict[str, SignalInfo]) -> str:
    name = METRIC_NAMES[metric.kind]
    if isinstance(metric.reference, str):
        symbol = f"{symbol} - {_symbol(info, metric.reference)}"
    elif metric.reference is not None and metric.reference != 0:
        ref = float(metric.reference)
        symbol = f"{symbol} - {ref:.3g}" if ref > 0 else f"{symbol} + {-ref:.3g}"
    if metric.kind == "max_abs":
        text = f"max |{symbol}|"
    elif metric.kind == "quadratic_cost":
        text = "mean of x'Qx + u'Ru" if dict(metric.options)["inputs"] else "mean of x'Qx"
    else:
        text = f"{name} of ({symbol})" if " " in symbol else f"{name} of {symbol}"
    if metric.last is not None:
        text += f", last {metric.last:.3g} s"
    elif metric.window is not None:
        lo, hi = metric.window
        text += (f", {'' if lo is None else format(lo, '.3g')}.."
                 f"{'' if hi is None else format(hi, '.3g')} s")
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
    label = metric.label or _describe(metric, sig.symbol, info)
    unit = metric.unit if metric.unit is not None else metric_unit(metric.kind, sig.unit)
    return f"{label} [{unit}]" if unit else label
