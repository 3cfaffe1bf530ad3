"""The summary row of a point from the rows of its replicates (``[replicates]``).

Metrics: the mean in the metric's column, with ``_std``, ``_ci_low``, ``_ci_high`` and
the quantiles (:func:`cosim.study.replicates.summarize`), when every replicate is ok
(else ``nan``, as for a single diverged or failed run; ``replicates_ok`` counts them and
``replicates.csv`` has each).  Criteria: with ``probability``, ``p_<name>`` (the
fraction of replicates meeting it), ``p_<name>_low`` / ``_high`` (its Clopper-Pearson
interval), ``decided_<name>`` and ``meets_<name>`` (the decision of
:func:`cosim.study.replicates.decide`; undecided: the fraction against the
probability); without, ``meets_<name>`` is the criterion on the mean.  Status ``ok``
when every replicate is ok, else ``failed`` if one failed, else ``diverged``, with the
reason ``k of N replicates diverged: <the first one's reason>``.
"""

from __future__ import annotations

import math
from typing import Any

from .config import Criterion, SweepConfig
from .replicates import decide, proportion_interval, quantile_name, summarize

__all__ = ["aggregate_row", "probability_columns", "with_seeds", "replicate_columns"]


def replicate_columns(config: SweepConfig) -> list[str]:
    """Columns of ``replicates.csv``: a grid point's columns and its replicate number.

    Parameters
    ----------
    config : SweepConfig

    Returns
    -------
    list of str
    """
    cols = ["index", "replicate", "variant", *config.axis_keys,
            *(m.name for m in config.metrics)]
    cols += [crit.column for crit in config.criteria]
    return cols + ["status", "reason", "diverged_time", "key"]


def with_seeds(overrides: tuple, seeds: tuple) -> tuple[tuple[str, Any], ...]:
    """A point's overrides with a replicate's seeds (sorted by key, as points are).

    Parameters
    ----------
    overrides, seeds : tuple of (str, object)

    Returns
    -------
    tuple of (str, object)
    """
    return tuple(sorted({**dict(overrides), **dict(seeds)}.items()))


def probability_columns(crit: Criterion) -> list[str]:
    """The summary columns of a criterion with a probability.

    Parameters
    ----------
    crit : Criterion

    Returns
    -------
    list of str
    """
    return [f"p_{crit.name}", f"p_{crit.name}_low", f"p_{crit.name}_high",
            f"decided_{crit.name}"]


def aggregate_row(config: SweepConfig, row: dict, reps: list[dict]) -> dict:
    """The summary row of one point: ``row`` (the first replicate's, its index, variant
    and axes kept) with the statistics of ``reps`` (one row per replicate).

    Parameters
    ----------
    config : SweepConfig
        With ``replicates``.
    row : dict
        A row of the point (copied).
    reps : list of dict
        The replicates' rows.

    Returns
    -------
    dict
    """
    rep = config.replicates
    assert rep is not None  # only sweeps with replicates aggregate
    out = dict(row)
    out.pop("replicate", None)
    ok = [r for r in reps if r["status"] == "ok"]
    all_ok = len(ok) == len(reps)
    for m in config.metrics:
        stats = summarize([r[m.name] for r in ok] if all_ok else [],
                          quantiles=rep.quantiles, confidence=rep.confidence)
        out[m.name] = stats["mean"]
        out[f"{m.name}_std"] = stats["std"]
        out[f"{m.name}_ci_low"] = stats["ci_low"]
        out[f"{m.name}_ci_high"] = stats["ci_high"]
        for q in rep.quantiles:
            out[f"{m.name}_{quantile_name(q)}"] = stats[quantile_name(q)]
    for crit in config.criteria:
        if crit.probability is None:
            out[crit.column] = all_ok and crit.passes(out[crit.metric])
            continue
        k, n = sum(bool(r[crit.column]) for r in reps), len(reps)
        lo, hi = proportion_interval(k, n, crit.confidence)
        decision = decide(k, n, crit.probability, crit.confidence)
        out[f"p_{crit.name}"] = k / n
        out[f"p_{crit.name}_low"], out[f"p_{crit.name}_high"] = lo, hi
        out[f"decided_{crit.name}"] = decision is not None
        out[crit.column] = decision if decision is not None else k / n >= crit.probability
    out["replicates_ok"] = len(ok)
    bad = [r for r in reps if r["status"] != "ok"]
    if bad:
        status = "failed" if any(r["status"] == "failed" for r in bad) else "diverged"
        first = next(r for r in bad if r["status"] == status)
        out["status"] = status
        out["reason"] = f"{len(bad)} of {len(reps)} replicates {status}: {first['reason']}"
        times = [r["diverged_time"] for r in bad
                 if isinstance(r["diverged_time"], float) and math.isfinite(r["diverged_time"])]
        out["diverged_time"] = min(times) if times else math.nan
    else:
        out["status"], out["reason"], out["diverged_time"] = "ok", "", math.nan
    out["key"] = f"{reps[0]['key']}+{len(reps) - 1}"
    return out
