"""Replicates of a sweep point: their seeds, the statistics of their metrics, and the
decision whether a criterion holds with a given probability.

Replicate ``r`` of every point sets each seed key ``j`` to the ``j``-th word of
``numpy.random.SeedSequence(seed, spawn_key=(r,)).generate_state(n_keys)`` (what
``SeedSequence(seed).spawn(...)[r]`` gives): independent streams between replicates and
keys, the same at every grid point (common random numbers, so that the differences
between points are not blurred by different noise).

Per metric and point (``summarize``): the mean (the metric's column), ``_std`` (the
sample standard deviation), ``_ci_low`` / ``_ci_high`` (the ``confidence`` interval of
the mean, Student's t with ``n - 1`` degrees of freedom) and ``_q<q>`` (the empirical
quantiles, linear interpolation).

A criterion with ``probability = p``: each replicate meets it or not (a diverged or
failed replicate does not); ``k`` of ``n`` give the Clopper-Pearson (exact binomial)
interval ``[lo, hi]`` of the probability at ``confidence``.  The point meets it when
``lo >= p``, fails it when ``hi < p``, and is undecided otherwise (:func:`decide`):
the bisection of the critical value then runs more replicates there.

Examples
--------
>>> s = summarize([1.0, 2.0, 3.0, 4.0], quantiles=(0.5,), confidence=0.95)
>>> s["mean"], round(s["std"], 6), round(s["ci_low"], 4), round(s["ci_high"], 4), s["q0.5"]
(2.5, 1.290994, 0.4457, 4.5543, 2.5)
>>> decide(20, 20, 0.8, 0.95), decide(2, 20, 0.8, 0.95), decide(17, 20, 0.8, 0.95)
(True, False, None)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .config import Replicates

__all__ = ["replicate_seeds", "summarize", "stat_columns", "proportion_interval",
           "decide", "quantile_name"]


def replicate_seeds(rep: Replicates, r: int) -> tuple[tuple[str, int], ...]:
    """The overrides that give replicate ``r`` its seeds.

    Parameters
    ----------
    rep : Replicates
    r : int
        Replicate number (0-based; beyond ``rep.count`` for the extra replicates of an
        undecided bisection point).

    Returns
    -------
    tuple of (str, int)
    """
    words = np.random.SeedSequence(rep.seed, spawn_key=(r,)).generate_state(len(rep.seed_keys))
    return tuple((k, int(w)) for k, w in zip(rep.seed_keys, words, strict=True))


def quantile_name(q: float) -> str:
    """Column suffix of a quantile: ``q0.05``.

    Parameters
    ----------
    q : float

    Returns
    -------
    str
    """
    return f"q{q:g}"


def stat_columns(metric: str, rep: Replicates) -> list[str]:
    """The summary columns of ``metric`` besides its mean (the metric's own column).

    Parameters
    ----------
    metric : str
    rep : Replicates

    Returns
    -------
    list of str
    """
    return ([f"{metric}_std", f"{metric}_ci_low", f"{metric}_ci_high"]
            + [f"{metric}_{quantile_name(q)}" for q in rep.quantiles])


def summarize(values: Sequence[float], *, quantiles: Sequence[float],
              confidence: float) -> dict[str, float]:
    """Mean, standard deviation, confidence interval of the mean and quantiles.

    Parameters
    ----------
    values : sequence of float
        One value per replicate (all finite).
    quantiles : sequence of float
        In ``(0, 1)``.
    confidence : float
        Of the interval (two-sided).

    Returns
    -------
    dict
        ``mean, std, ci_low, ci_high`` and ``q<q>`` per quantile (``nan`` without values;
        ``std`` and the interval ``nan`` for a single value).
    """
    x = np.asarray(values, dtype=float)
    out: dict[str, float] = {}
    if x.size == 0:
        return dict.fromkeys(["mean", "std", "ci_low", "ci_high"]
                             + [quantile_name(q) for q in quantiles], math.nan)
    from scipy import stats  # on first use: ~0.5 s of start-up for every sweep otherwise

    mean = float(x.mean())
    std = float(x.std(ddof=1)) if x.size > 1 else math.nan
    half = (float(stats.t.ppf(0.5 + confidence / 2, x.size - 1)) * std / math.sqrt(x.size)
            if x.size > 1 else math.nan)
    out.update(mean=mean, std=std, ci_low=mean - half, ci_high=mean + half)
    for q in quantiles:
        out[quantile_name(q)] = float(np.quantile(x, q))
    return out


def proportion_interval(k: int, n: int, confidence: float) -> tuple[float, float]:
    """Clopper-Pearson interval of a probability from ``k`` successes in ``n`` trials.

    Parameters
    ----------
    k, n : int
    confidence : float

    Returns
    -------
    (float, float)
    """
    if n == 0:
        return 0.0, 1.0
    from scipy import stats  # on first use, as in summarize()

    alpha = 1.0 - confidence
    lo = 0.0 if k == 0 else float(stats.beta.ppf(alpha / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - alpha / 2, k + 1, n - k))
    return lo, hi


def decide(k: int, n: int, probability: float, confidence: float) -> bool | None:
    """Whether the criterion holds with probability >= ``probability``: ``True`` when
    the interval's lower end is at least it, ``False`` when its upper end is below,
    ``None`` (undecided) otherwise.

    Parameters
    ----------
    k, n : int
        Replicates meeting the criterion, replicates run.
    probability, confidence : float

    Returns
    -------
    bool or None
    """
    lo, hi = proportion_interval(k, n, confidence)
    if lo >= probability:
        return True
    if hi < probability:
        return False
    return None
