"""The summary row of a point's replicates (cosim.study.replicate_rows), as
docs/study.md describes it: statistics only when every replicate is ok, the status and
reason of the others, criteria on the mean or with a probability."""

from __future__ import annotations

import math

import pytest

from cosim.study.config import Criterion, MetricSpec, Replicates, SweepConfig
from cosim.study.replicate_rows import aggregate_row


def _config(criteria):
    return SweepConfig(name="s", file=__file__, base=None, axes=(),
                       metrics=(MetricSpec("J", "final_value", "p.x"),), criteria=criteria,
                       replicates=Replicates(3, ("seed",), quantiles=(0.5,)))


def _rep(value, status="ok", reason="", crit="meets_c"):
    return {"index": 0, "variant": "base", "J": value, crit: status == "ok" and value < 2.0,
            "status": status, "reason": reason, "diverged_time": 4.5 if status != "ok"
            else math.nan, "key": f"k{value}"}


def test_a_diverged_replicate_makes_the_point_diverged_without_statistics():
    cfg = _config((Criterion("h", "J", below=2.0, name="c"),))
    reps = [_rep(1.0), _rep(math.nan, "diverged", "|x| > 1000 at t = 4.5"), _rep(3.0)]
    row = aggregate_row(cfg, dict(reps[0]), reps)
    assert row["status"] == "diverged"
    assert row["reason"] == "1 of 3 replicates diverged: |x| > 1000 at t = 4.5"
    assert math.isnan(row["J"]) and math.isnan(row["J_ci_low"]) and row["replicates_ok"] == 2
    assert row["diverged_time"] == 4.5 and row["meets_c"] is False


def test_criterion_on_the_mean_and_with_a_probability():
    reps = [_rep(1.0), _rep(1.5), _rep(3.2)]
    on_mean = aggregate_row(_config((Criterion("h", "J", below=2.0, name="c"),)),
                            dict(reps[0]), reps)
    assert on_mean["J"] == pytest.approx(1.9) and on_mean["meets_c"] is True
    assert on_mean["J_q0.5"] == 1.5 and on_mean["status"] == "ok"
    prob = aggregate_row(_config((Criterion("h", "J", below=2.0, name="c",
                                            probability=0.5),)), dict(reps[0]), reps)
    # 2 of 3: Clopper-Pearson [0.094, 0.992] holds 0.5: undecided, the fraction decides
    assert prob["p_c"] == pytest.approx(2 / 3) and prob["decided_c"] is False
    assert prob["meets_c"] is True
    assert prob["p_c_low"] == pytest.approx(0.0943, abs=1e-4)
