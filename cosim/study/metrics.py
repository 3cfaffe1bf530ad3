"""Performance metrics of sampled signals.

Every metric takes a time array ``t`` (strictly increasing, as recorded by the master
at its communication points) and a value array ``x`` of the same length, and an
optional window ``(t_a, t_b)``.  A window selects the samples with
``t_a <= t_k <= t_b`` (to within ``1e-9 * max(1, |t|)`` so that grid points computed
as ``t0 + n*H`` are not lost to rounding); ``None`` for either end means the first or
last sample.  Integrals use the trapezoidal rule over the selected samples:

.. math::  \\int_{t_a}^{t_b} f\\,dt \\approx \\sum_k \\tfrac12 (f_k + f_{k+1}) (t_{k+1} - t_k)

A window that contains fewer than two samples (one for ``max_abs`` and
``final_value``) raises :class:`MetricError`; so does a window that is not covered by
the data (``t_b`` after the last sample, e.g. a run that stopped early).

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0.0, 1.0, 11)
>>> float(iae(t, np.ones_like(t)))
1.0
>>> float(total_variation_rate(t, np.where(t < 0.5, 1.0, -1.0)))
2.0
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import CosimError

__all__ = [
    "MetricError",
    "select_window",
    "iae",
    "ise",
    "itae",
    "rms",
    "max_abs",
    "settling_time",
    "total_variation",
    "total_variation_rate",
    "final_value",
    "divergence_time",
    "quadratic_cost",
    "at_sample_instants",
    "AT",
    "METRICS",
    "METRIC_NAMES",
    "metric_unit",
]

Window = Sequence[float | None] | None


class MetricError(CosimError, ValueError):
    """A metric that cannot be computed on the data given (empty window, bad shapes)."""


def _tol(value: float) -> float:
    return 1e-9 * max(1.0, abs(value))


def select_window(t: np.ndarray, x: np.ndarray, window: Window = None,
                  min_samples: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Return the samples of ``(t, x)`` inside ``window``.

    Parameters
    ----------
    t, x : array_like
        Sample times (strictly increasing) and values, same length.
    window : (t_a, t_b) or None
        Closed interval; ``None`` (or a ``None`` end) means the whole run (that end).
    min_samples : int
        Fewest samples the caller needs.

    Returns
    -------
    t_w, x_w : ndarray
        The selected samples.

    Raises
    ------
    MetricError
        Shapes differ, ``t`` is not increasing, the window is not covered by the data
        or holds fewer than ``min_samples`` samples.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or t.shape != x.shape:
        raise MetricError(f"time and values must be 1-D of the same length, got shapes "
                          f"{t.shape} and {x.shape}")
    if t.size and np.any(np.diff(t) <= 0):
        raise MetricError("time must be strictly increasing")
    t_a, t_b = (None, None) if window is None else tuple(window)
    mask = np.ones(t.shape, dtype=bool)
    if t_a is not None:
        if t.size and t_a < t[0] - _tol(t_a):
            raise MetricError(f"window start {t_a!r} is before the first sample t = {t[0]!r}")
        mask &= t >= t_a - _tol(t_a)
    if t_b is not None:
        if t_a is not None and t_b < t_a:
            raise MetricError(f"window end {t_b!r} is before its start {t_a!r}")
        if t.size and t_b > t[-1] + _tol(t_b):
            raise MetricError(f"window end {t_b!r} is after the last sample t = {t[-1]!r} "
                              f"(data does not cover the window)")
        mask &= t <= t_b + _tol(t_b)
    if int(mask.sum()) < min_samples:
        raise MetricError(f"window {window!r} holds {int(mask.sum())} samples, "
                          f"at least {min_samples} needed")
    return t[mask], x[mask]


def _trapezoid(t: np.ndarray, f: np.ndarray) -> float:
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


def iae(t, e, window: Window = None) -> float:
    """Integral of the absolute error, :math:`\\int_{t_a}^{t_b} |e(t)|\\,dt` (trapezoidal).

    Parameters
    ----------
    t, e : array_like
        Sample times and error samples.
    window : (t_a, t_b) or None
        Integration interval (default: the whole run).

    Returns
    -------
    float
        In units of ``e`` times seconds.
    """
    tw, ew = select_window(t, e, window)
    return _trapezoid(tw, np.abs(ew))


def ise(t, e, window: Window = None) -> float:
    """Integral of the squared error, :math:`\\int_{t_a}^{t_b} e(t)^2\\,dt`.

    Trapezoidal on the samples ``e_k^2``.

    Parameters
    ----------
    t, e : array_like
        Sample times (strictly increasing) and error samples.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run).

    Returns
    -------
    float
        In units of ``e`` squared times seconds.
    """
    tw, ew = select_window(t, e, window)
    return _trapezoid(tw, ew * ew)


def itae(t, e, window: Window = None) -> float:
    """Integral of time-weighted absolute error, :math:`\\int_{t_a}^{t_b} (t - t_a)|e(t)|\\,dt`.

    Trapezoidal on ``(t_k - t_a)|e_k|`` over the selected samples, where ``t_a`` is the
    first selected sample: the window's start when that is a sample instant (as
    ``t0 + n*H`` is), the first sample after it otherwise, the first sample of the run
    when the window has no start.

    Parameters
    ----------
    t, e : array_like
        Sample times (strictly increasing) and error samples.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run).

    Returns
    -------
    float
        In units of ``e`` times seconds squared.
    """
    tw, ew = select_window(t, e, window)
    return _trapezoid(tw, (tw - tw[0]) * np.abs(ew))


def rms(t, e, window: Window = None) -> float:
    """Root mean square over time, :math:`\\sqrt{\\frac{1}{t_b - t_a}\\int_{t_a}^{t_b} e^2\\,dt}`.

    The integral is trapezoidal and ``t_b - t_a`` is the span of the selected samples,
    so a constant signal ``c`` has RMS ``|c|`` exactly.

    Parameters
    ----------
    t, e : array_like
        Sample times (strictly increasing) and signal samples.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run).

    Returns
    -------
    float
        In units of ``e``.
    """
    tw, ew = select_window(t, e, window)
    return math.sqrt(_trapezoid(tw, ew * ew) / (tw[-1] - tw[0]))


def max_abs(t, e, window: Window = None) -> float:
    """Largest absolute sample, :math:`\\max_{t_a \\le t_k \\le t_b} |e_k|`.

    Parameters
    ----------
    t, e : array_like
        Sample times (strictly increasing) and signal samples.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run).

    Returns
    -------
    float
        In units of ``e``.
    """
    _, ew = select_window(t, e, window, min_samples=1)
    return float(np.max(np.abs(ew)))


def settling_time(t, y, band: float, target: float | None = None, window: Window = None,
                  relative: bool = False) -> float:
    """Time after which ``y`` stays within ``band`` of ``target``.

    :math:`T_s = t_{k^*} - t_a` where :math:`k^*` is the first sample after the last
    sample with :math:`|y_k - y^*| > b` (:math:`k^*` is the first sample when none is
    outside the band).  Measured from the window start ``t_a`` (the first sample).

    Parameters
    ----------
    t, y : array_like
        Sample times and signal.
    band : float
        Half width ``b`` of the band (absolute, or relative to ``|target|`` when
        ``relative``); must be positive.
    target : float, optional
        The value ``y*`` to settle to (default: the last sample of the window).
    window : (t_a, t_b) or None
        Samples considered.
    relative : bool
        ``band`` is a fraction of ``|target|`` (e.g. 0.02 for a 2 % band).

    Returns
    -------
    float
        Seconds; ``nan`` when the last sample is outside the band (never settled).
    """
    if not band > 0:
        raise MetricError(f"settling band must be positive, got {band!r}")
    tw, yw = select_window(t, y, window, min_samples=1)
    y_star = float(yw[-1]) if target is None else float(target)
    b = band * abs(y_star) if relative else band
    outside = np.flatnonzero(np.abs(yw - y_star) > b)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1]) + 1
    if k >= tw.size:
        return math.nan
    return float(tw[k] - tw[0])


def total_variation(t, u, window: Window = None) -> float:
    """Total variation of the samples, :math:`\\sum_k |u_{k+1} - u_k|` (units of ``u``).

    Parameters
    ----------
    t, u : array_like
        Sample times (strictly increasing) and control samples.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run).

    Returns
    -------
    float
        In units of ``u``.
    """
    _, uw = select_window(t, u, window)
    return float(np.sum(np.abs(np.diff(uw))))


def total_variation_rate(t, u, window: Window = None) -> float:
    """Total variation per second (chattering), :math:`\\frac{1}{t_b - t_a}\\sum_k |u_{k+1} - u_k|`.

    ``t_b - t_a`` is the span of the selected samples.  A square wave of amplitude
    ``A`` and frequency ``f`` sampled finely enough gives ``4 A f``.

    Parameters
    ----------
    t, u : array_like
        Sample times (strictly increasing) and control samples.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run).

    Returns
    -------
    float
        In units of ``u`` per second.
    """
    tw, _ = select_window(t, u, window)
    return total_variation(t, u, window) / float(tw[-1] - tw[0])


def final_value(t, x, window: Window = None) -> float:
    """Last sample of the window, :math:`x(t_b)`.

    Parameters
    ----------
    t, x : array_like
        Sample times (strictly increasing) and signal samples.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run).

    Returns
    -------
    float
        In units of ``x``.
    """
    _, xw = select_window(t, x, window, min_samples=1)
    return float(xw[-1])


def divergence_time(t, x, bound: float = math.inf) -> float:
    """First time at which ``x`` is not finite or :math:`|x_k| > \\text{bound}`.

    Parameters
    ----------
    t, x : array_like
        Sample times and signal.
    bound : float
        Magnitude above which the signal counts as diverged (default: only NaN/inf).

    Returns
    -------
    float
        The time ``t_k`` of the first such sample, ``nan`` when there is none.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.shape != x.shape:
        raise MetricError(f"time and values must have the same shape, got {t.shape} and {x.shape}")
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(x) | (np.abs(x) > bound)
    idx = np.flatnonzero(bad)
    return float(t[idx[0]]) if idx.size else math.nan


def quadratic_cost(t, x, u, Q, R, window: Window = None, input_rule: str = "hold") -> float:
    """Time average of the quadratic cost, :math:`\\frac{1}{t_b - t_a}\\int_{t_a}^{t_b}
    (x'Qx + u'Ru)\\,dt`.

    ``x'Qx`` is integrated by the trapezoidal rule over the samples (``x`` is
    continuous between them); ``u'Ru`` by the left rectangle rule with
    ``input_rule = "hold"`` (the default: ``u`` recorded at ``t_k`` is the value held
    over ``[t_k, t_{k+1})``, as a sampled controller's output or a zero-order hold is,
    so the integral is exact where ``u`` changes only at samples) or by the
    trapezoidal rule with ``"trapezoid"`` (an input that varies continuously).

    Parameters
    ----------
    t : array_like, shape (T,)
        Sample times (strictly increasing).
    x : array_like, shape (T, n)
        The state samples (one column per state).
    u : array_like, shape (T, m)
        The input samples (``m = 0``: no input term).
    Q, R : array_like
        Weights, ``(n, n)`` and ``(m, m)``.
    window : (t_a, t_b) or None
        Samples considered (default: the whole run); ``t_b - t_a`` is their span.
    input_rule : {"hold", "trapezoid"}
        Quadrature of ``u'Ru``.

    Returns
    -------
    float
        In units of ``x'Qx``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 101)
    >>> x = t[:, None]          # x = t: 3 int_0^1 t^2 dt = 1 (+ 5e-5 of the trapezoid)
    >>> u = np.where(t < 0.5, 1.0, 3.0)[:, None]       # held: (1 + 9) / 2 = 5
    >>> round(quadratic_cost(t, x, u, [[3.0]], [[1.0]]), 6)
    6.00005
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float).reshape(t.size, -1)
    Qm, Rm = np.atleast_2d(np.asarray(Q, dtype=float)), np.asarray(R, dtype=float)
    if x.ndim != 2 or x.shape[0] != t.size or Qm.shape != (x.shape[1], x.shape[1]):
        raise MetricError(f"x must be (T, n) with Q (n, n), got {x.shape} and {Qm.shape}")
    if u.shape[1] and Rm.reshape(-1).size != u.shape[1] ** 2:
        raise MetricError(f"u must be (T, m) with R (m, m), got {u.shape} and {Rm.shape}")
    if input_rule not in ("hold", "trapezoid"):
        raise MetricError(f"input_rule must be 'hold' or 'trapezoid', got {input_rule!r}")
    tw, idx = select_window(t, np.arange(t.size, dtype=float), window)
    k = idx.astype(int)
    xw = x[k]
    fx = np.einsum("ti,ij,tj->t", xw, Qm, xw)
    total = _trapezoid(tw, fx)
    if u.shape[1]:
        uw = u[k]
        fu = np.einsum("ti,ij,tj->t", uw, Rm.reshape(u.shape[1], u.shape[1]), uw)
        total += (float(np.sum(fu[:-1] * np.diff(tw))) if input_rule == "hold"
                  else _trapezoid(tw, fu))
    return total / float(tw[-1] - tw[0])


#: Options of ``quadratic_cost`` in a sweep file (states and inputs: column names).
QUADRATIC_COST_OPTIONS = ("states", "inputs", "Q", "R", "input_rule")


def at_sample_instants(t, x, period: float, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The samples of ``(t, x)`` taken at the instants ``t0 + k * period``.

    A sampled controller's error is exact at its sample instants; between them the
    plant moves on under the held control.  Where the communication step is finer
    than the sample period, every other metric sees both; this selection keeps the
    sample instants only (a time counts as one when it is within ``1e-6`` of a
    period of ``t0 + k * period``, so that grid times computed as ``t0 + n*H`` are
    kept).

    Parameters
    ----------
    t, x : array_like
        Sample times and values, same length.
    period : float
        The sample period (> 0).
    t0 : float
        The first sample instant (the run's start).

    Returns
    -------
    t_s, x_s : ndarray
        The samples at the sample instants.

    Raises
    ------
    MetricError
        ``period`` is not a positive number, or the shapes differ.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(11) * 0.1
    >>> at_sample_instants(t, t ** 2, 0.5)[0]
    array([0. , 0.5, 1. ])
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.shape != x.shape:
        raise MetricError(f"time and values must have the same shape, got {t.shape} and {x.shape}")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise MetricError(f"sample period must be a positive number, got {period!r}")
    k = (t - t0) / period
    mask = np.abs(k - np.round(k)) <= 1e-6
    return t[mask], x[mask]


#: Where a metric is evaluated: every recorded point, or a sampled component's sample
#: instants only (:func:`at_sample_instants`).
AT = ("all", "samples")


#: Metric kinds a sweep file may name, with the extra options each accepts.
METRICS: dict[str, tuple[Callable[..., float], tuple[str, ...]]] = {
    "iae": (iae, ()),
    "ise": (ise, ()),
    "itae": (itae, ()),
    "rms": (rms, ()),
    "max_abs": (max_abs, ()),
    "settling_time": (settling_time, ("band", "target", "relative")),
    "total_variation": (total_variation, ()),
    "total_variation_rate": (total_variation_rate, ()),
    "final_value": (final_value, ()),
    "divergence_time": (divergence_time, ("bound",)),
    "quadratic_cost": (quadratic_cost, QUADRATIC_COST_OPTIONS),
}

#: Short name of each metric kind (figure labels: ``"IAE of q6"``).
METRIC_NAMES = {
    "iae": "IAE", "ise": "ISE", "itae": "ITAE", "rms": "RMS", "max_abs": "max |.|",
    "settling_time": "settling time", "total_variation": "total variation",
    "total_variation_rate": "total variation rate", "final_value": "final value",
    "divergence_time": "divergence time", "quadratic_cost": "quadratic cost",
}

#: Unit of each metric kind, from the unit ``{u}`` of its signal.
_UNITS = {
    "iae": "{u} s", "ise": "{u}^2 s", "itae": "{u} s^2", "rms": "{u}", "max_abs": "{u}",
    "settling_time": "s", "total_variation": "{u}", "total_variation_rate": "{u}/s",
    "final_value": "{u}", "divergence_time": "s", "quadratic_cost": "",
}


def metric_unit(kind: str, signal_unit: str) -> str:
    """The unit of a metric of a signal in ``signal_unit``.

    Parameters
    ----------
    kind : str
        A key of :data:`METRICS`.
    signal_unit : str
        The signal's unit (``""`` when unknown).

    Returns
    -------
    str
        ``""`` when the metric's unit depends on an unknown signal unit.

    Examples
    --------
    >>> metric_unit("iae", "m"), metric_unit("total_variation_rate", "N")
    ('m s', 'N/s')
    >>> metric_unit("settling_time", ""), metric_unit("rms", "")
    ('s', '')
    """
    pattern = _UNITS[kind]
    if "{u}" in pattern and not signal_unit:
        return ""
    unit = signal_unit if " " not in signal_unit else f"({signal_unit})"
    return pattern.format(u=unit)
