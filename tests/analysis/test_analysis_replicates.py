"""Sweep replicates: seeds per replicate, the summary statistics (against the same
numbers computed here from the seeds' definition), and the probabilistic critical
period found by the noise-aware bisection (against the analytic value of a point
function whose outcome is Gaussian)."""

from __future__ import annotations

import csv
import math
import textwrap

import numpy as np
import pytest
from scipy import stats

from cosim.errors import ConfigError
from cosim.study import load_sweep
from cosim.study.replicates import proportion_interval

SWEEP = """
runner = "noisy_pointfns:noisy_level"
set = {{ sigma = 0.1 }}
[[axis]]
key = "ctrl.sample_period"
values = [0.3, 0.6, 0.8, 1.0, 1.3]
[replicates]
count = {count}
seed_keys = ["seed"]
quantiles = [0.1, 0.5, 0.9]
[[metric]]
name = "y"
kind = "final_value"
signal = "plant.y"
[critical]
metric = "y"
below = 1.0
probability = 0.9
max_replicates = {max_replicates}
rtol = 0.01
[[plot]]
metric = "y"
"""


@pytest.fixture(autouse=True)
def _importable(monkeypatch):
    from pathlib import Path
    here = str(Path(__file__).resolve().parent)
    monkeypatch.syspath_prepend(here)
    monkeypatch.setenv("PYTHONPATH", here)
    monkeypatch.setenv("CI", "1")


def _draws(n):
    """g_r as the replicate seeds define them: SeedSequence(0, spawn_key=(r,))."""
    seeds = [int(np.random.SeedSequence(0, spawn_key=(r,)).generate_state(1)[0])
             for r in range(n)]
    return np.array([np.random.default_rng(s).standard_normal() for s in seeds])


def _sweep(tmp_path, values, count, max_replicates, critical=True):
    body = SWEEP.format(count=count, max_replicates=max_replicates)
    body = body.replace("[0.3, 0.6, 0.8, 1.0, 1.3]", repr(values))
    if not critical:
        body = body[:body.index("[critical]")] + body[body.index("[[plot]]"):]
    f = tmp_path / "sweep.toml"
    f.write_text(body)
    return load_sweep(f).run(tmp_path / "out")


def _check_statistics(result, count):
    g = _draws(count)
    t = stats.t.ppf(0.975, count - 1)
    for row in result.rows:
        y = row["ctrl.sample_period"] + 0.1 * g
        half = t * y.std(ddof=1) / math.sqrt(count)
        assert row["y"] == pytest.approx(y.mean(), rel=1e-12)
        assert row["y_std"] == pytest.approx(y.std(ddof=1), rel=1e-12)
        assert (row["y_ci_low"], row["y_ci_high"]) == pytest.approx(
            (y.mean() - half, y.mean() + half), rel=1e-12)
        assert row["y_q0.9"] == pytest.approx(np.quantile(y, 0.9), rel=1e-12)
        assert row["replicates_ok"] == count and row["status"] == "ok"


def test_replicates_statistics(tmp_path):
    """Two points, five replicates: summary.csv holds the mean, std, 95 % CI and
    quantiles of the replicates' values, replicates.csv every replicate."""
    result = _sweep(tmp_path, [0.5, 0.9], 5, 5, critical=False)
    _check_statistics(result, 5)
    with open(tmp_path / "out" / "summary.csv") as fh:
        header = next(csv.reader(fh))
    assert {"y", "y_ci_low", "y_ci_high", "y_std", "y_q0.1", "y_q0.5", "y_q0.9",
            "replicates_ok"} <= set(header)
    with open(tmp_path / "out" / "replicates.csv") as fh:
        reps = list(csv.DictReader(fh))
    g = _draws(5)
    assert [float(r["y"]) for r in reps] == pytest.approx(
        list(0.5 + 0.1 * g) + list(0.9 + 0.1 * g), rel=1e-12)
    assert [int(r["replicate"]) for r in reps] == [0, 1, 2, 3, 4] * 2
    # the plot draws the CI band of the mean: its vertices span ci_low .. ci_high
    from matplotlib.collections import PolyCollection

    ax = result.plot("y").axes[0]
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1
    v = bands[0].get_paths()[0].vertices
    lows = [r["y_ci_low"] for r in result.rows]
    highs = [r["y_ci_high"] for r in result.rows]
    assert v[:, 1].min() == pytest.approx(min(lows)) and v[:, 1].max() == pytest.approx(max(highs))
    assert sorted(set(np.round(v[:, 0], 12))) == [0.5, 0.9]
    assert "95 % confidence interval of the mean (5 replicates)" in [
        t.get_text() for t in ax.get_legend().get_texts()]


def test_clopper_pearson_against_scipy():
    for k, n in [(0, 10), (3, 10), (10, 10), (17, 20), (39, 40)]:
        ref = stats.binomtest(k, n).proportion_ci(0.95, method="exact")
        assert proportion_interval(k, n, 0.95) == pytest.approx((ref.low, ref.high),
                                                                 abs=1e-12)


@pytest.mark.slow
def test_probabilistic_critical_period(tmp_path):
    """The largest h at which P(h + 0.1 g < 1) >= 0.9, by the noise-aware bisection."""
    count, max_rep = 10, 40
    result = _sweep(tmp_path, [0.3, 0.6, 0.8, 1.0, 1.3], count, max_rep)
    _check_statistics(result, count)
    g = _draws(count)
    for row in result.rows:
        assert row["p_criterion"] == np.mean(row["ctrl.sample_period"] + 0.1 * g < 1.0)
    # P(h + 0.1 g < 1) >= 0.9  <=>  h <= 1 - 0.1 z_0.9
    h_star = 1.0 - 0.1 * stats.norm.ppf(0.9)
    res = result.critical[0]["result"]
    assert res.status == "bracketed"
    # with at most 40 replicates a point is decided (Clopper-Pearson, 95 %) unless its
    # probability is within about [0.78, 0.97]: the bracket lies in that band of h
    band = (1.0 - 0.1 * stats.norm.ppf(0.97), 1.0 - 0.1 * stats.norm.ppf(0.78))
    assert band[0] < h_star < band[1]
    assert band[0] <= res.lower < res.upper <= band[1]
    assert len(res.evaluations) >= 3
    more = [r for r in result.refinement if r["replicates_ok"] > count]
    assert more, "an undecided bisection point ran more replicates"
    assert "with probability >= 0.9 (95 % confidence)" in result.critical[0]["criterion"]
    with open(tmp_path / "out" / "critical.csv") as fh:
        crit = list(csv.DictReader(fh))
    assert float(crit[0]["critical"]) == res.lower
    from cosim.results.report import write_sweep_report

    html = write_sweep_report(result).read_text()
    assert "with probability &gt;= 0.9 (95 % confidence)" in html


@pytest.mark.parametrize("table, message", [
    ("[replicates]\ncount = 1\nseed_keys = ['seed']",
     "replicates.count: expected an integer >= 2"),
    ("[replicates]\ncount = 4",
     "replicates.seed_keys: missing key 'seed_keys'"),
    ("[replicates]\ncount = 4\nseed_keys = ['seed']\nquantiles = [1.5]",
     "replicates.quantiles: expected a list of numbers in (0, 1)"),
])
def test_replicates_mistakes_are_one_line(tmp_path, table, message):
    f = tmp_path / "sweep.toml"
    body = SWEEP.format(count=4, max_replicates=8)
    body = body[:body.index("[replicates]")] + table + "\n" + body[body.index("[[metric]]"):]
    f.write_text(textwrap.dedent(body))
    with pytest.raises(ConfigError) as err:
        load_sweep(f)
    assert message in str(err.value) and "\n" not in str(err.value)
