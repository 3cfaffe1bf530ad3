"""The sweep engine end to end on an analytic point function (tables, failures, critical)."""

import csv
import json
import math

import numpy as np
import pytest

from cosim.study import load_sweep

#: the tests here look at no figure but one (plot=True; tests/study/conftest.py)
SWEEP_PLOTS = False


def _read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_table_metrics_match_closed_forms(loop_sweep, tmp_path):
    result = load_sweep(loop_sweep()).run(tmp_path / "out", workers=1)
    rows = _read(tmp_path / "out" / "summary.csv")
    assert len(rows) == 16
    assert list(rows[0])[:4] == ["index", "variant", "ctrl.sample_period", "ctrl.gain"]
    assert [int(r["index"]) for r in rows] == list(range(16))
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) == 7
    for r in ok:
        h, k = float(r["ctrl.sample_period"]), float(r["ctrl.gain"])
        q = 1.0 - k * h
        n = round(10.0 / h)
        # trapezoid of |e_j| = |q|^j on the grid j h: (h/2)(1 + |q|) (1 - |q|^n) / (1 - |q|)
        a = abs(q)
        iae = h / 2 * (1 + a) * (1 - a ** n) / (1 - a)
        assert float(r["iae"]) == pytest.approx(iae, rel=1e-12)
        # max over the samples with t_j >= t_n - 5 is at the first of them
        j5 = math.ceil(n - 5.0 / h - 1e-9)
        assert float(r["max_e_last5"]) == pytest.approx(a ** j5, rel=1e-12)
        # TV of u_k = -k e_k per second: k |e_0| sum_j |q^{j+1} - q^j| / (n h)
        tv = k * sum(abs(q ** (j + 1) - q ** j) for j in range(n)) / (n * h)
        assert float(r["tv_u"]) == pytest.approx(tv, rel=1e-9)
        assert float(r["period"]) == h
    assert result.n_computed == 16 + len(result.refinement)


def test_failing_and_diverging_points_are_recorded_and_others_complete(loop_sweep, tmp_path):
    result = load_sweep(loop_sweep()).run(tmp_path / "out", workers=2)
    by_status = {s: [r for r in result.rows if r["status"] == s]
                 for s in ("ok", "failed", "diverged")}
    assert len(by_status["ok"]) == 7
    # every negative-gain point failed with the component's message
    assert {r["ctrl.gain"] for r in by_status["failed"]} == {-1.0}
    assert len(by_status["failed"]) == 8
    for r in by_status["failed"]:
        assert r["reason"] == "ConfigError: ctrl.gain: expected a positive gain (got -1.0)"
        assert math.isnan(r["iae"])
    # h = 1.5 > 2/k is unstable: |e_j| = 2^j passes 100 at j = 7, t = 10.5
    (div,) = by_status["diverged"]
    assert div["ctrl.sample_period"] == 1.5 and div["ctrl.gain"] == 2.0
    assert div["reason"] == "|plant.x| > 100.0 at t = 10.5"
    assert div["diverged_time"] == 10.5
    assert not div["meets_criterion"]
    stored = json.loads((tmp_path / "out" / "points" / f"{div['key']}.json").read_text())
    assert stored["status"] == "diverged"


def test_critical_period_on_known_threshold(loop_sweep, tmp_path):
    # metric "period" is h itself: the critical value is the threshold 0.05
    result = load_sweep(loop_sweep(crit_metric="period", crit_below=0.05, plot=True)).run(
        tmp_path / "out", workers=1)
    good, bad = result.critical
    assert good["variant"] == "base" and good["others"] == {"ctrl.gain": 2.0}
    r = good["result"]
    assert r.status == "bracketed" and r.converged
    assert r.lower < 0.05 <= r.upper and (r.upper - r.lower) / r.lower <= 0.01
    assert [e[0] for e in r.evaluations] == [row["ctrl.sample_period"] for row in result.refinement]
    assert bad["result"].status == "none"
    assert "no grid value meets the criterion" in bad["result"].message
    data = json.loads((tmp_path / "out" / "critical.json").read_text())
    assert data[0]["status"] == "bracketed" and data[0]["lower"] == r.lower
    assert data[1]["critical"] is None
    assert (tmp_path / "out" / "iae.png").stat().st_size > 1000


def test_duplicate_runs_share_one_record(loop_sweep, tmp_path):
    # two equal gains: the resolved runs are identical, so one run serves both rows
    result = load_sweep(loop_sweep(num=3, gains="[2.0, 2.0]")).run(tmp_path / "out", workers=1)
    assert len(result.rows) == 6
    assert len({r["key"] for r in result.rows}) == 3
    assert result.n_computed == 3 + len(result.refinement)


def test_changed_metrics_are_recomputed(loop_sweep, tmp_path):
    out = tmp_path / "out"
    first = load_sweep(loop_sweep(num=3, gains="[2.0]")).run(out, workers=1)
    again = load_sweep(loop_sweep(num=3, gains="[2.0]")).run(out, workers=1)
    assert again.n_computed == 0 and again.n_reused == first.n_computed
    changed = loop_sweep(num=3, gains="[2.0]").read_text().replace("last = 5.0", "last = 4.0")
    path = tmp_path / "changed.toml"
    path.write_text(changed)
    third = load_sweep(path).run(out, workers=1)
    assert third.n_reused == 0 and third.n_computed >= 3
    # a shorter window of a decaying error: strictly smaller maxima on the stable points
    new = np.array([r["max_e_last5"] for r in third.rows[:2]])
    old = np.array([r["max_e_last5"] for r in first.rows[:2]])
    assert np.all(new < old)


def test_plot_filters_select_lines(loop_sweep, tmp_path):
    from cosim.study.config import PlotSpec
    from cosim.study.plots import plot_metric

    result = load_sweep(loop_sweep(num=3, gains="[2.0, 1.0, -1.0]")).run(tmp_path / "o", workers=1)
    x = "ctrl.sample_period"
    assert plot_metric(result, PlotSpec("iae", x, "a.png"), tmp_path / "a.png") == [
        "base, gain=2.0", "base, gain=1.0", "base, gain=-1.0"]
    only = PlotSpec("iae", x, "b.png", where=(("ctrl.gain", 1.0),))
    assert plot_metric(result, only, tmp_path / "b.png") == ["base"]
    assert (tmp_path / "b.png").stat().st_size > 1000


def test_several_criteria(loop_sweep, tmp_path):
    text = loop_sweep(num=6, gains="[2.0]").read_text()
    text = text.replace('[critical]\nmetric = "max_e_last5"\nbelow = 0.001\nrtol = 0.01\n', '''
[[critical]]
name = "fast"
metric = "period"
below = 0.05
rtol = 0.01
[[critical]]
name = "tight"
metric = "max_e_last5"
below = 1e-3
rtol = 0.01
''')
    assert "[[critical]]" in text
    path = tmp_path / "two.toml"
    path.write_text(text)
    result = load_sweep(path).run(tmp_path / "out", workers=1)
    assert "meets_fast" in result.columns and "meets_tight" in result.columns
    for r in result.rows:
        assert r["meets_fast"] == (r["ctrl.sample_period"] < 0.05)
    fast, tight = result.critical
    assert fast["criterion_name"] == "fast" and tight["criterion_name"] == "tight"
    assert fast["result"].lower < 0.05 <= fast["result"].upper
    assert tight["result"].status == "bracketed"
    assert "[fast] base" in result.summary_line()
    rows = _read(tmp_path / "out" / "critical.csv")
    assert [r["criterion_name"] for r in rows] == ["fast", "tight"]
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('name = "fast"\n', ""))
    with pytest.raises(Exception, match=r"critical\[0\].name: several criteria"):
        load_sweep(bad)


def test_summary_line_counts_many_lines_and_explains_none(loop_sweep, tmp_path):
    result = load_sweep(loop_sweep(num=4, gains="[2.0, 1.0, 3.0, 0.5, -1.0]")).run(
        tmp_path / "o", workers=1)
    line = result.summary_line()
    assert "critical values of 5 lines:" in line and "(critical.csv)" in line
    bad = next(c for c in result.critical if c["others"]["ctrl.gain"] == -1.0)
    assert bad["result"].message.endswith("(4 failed and 0 diverged of 4 runs)")


def test_table_as_structured_array(loop_sweep, tmp_path):
    result = load_sweep(loop_sweep(num=3, gains="[2.0, -1.0]")).run(tmp_path / "o", workers=1)
    t = result.table
    assert t.dtype.names == tuple(result.columns)
    assert t["ctrl.sample_period"].dtype == float and t["meets_criterion"].dtype == bool
    assert list(t["status"]) == [r["status"] for r in result.rows]
    ok = t["status"] == "ok"
    np.testing.assert_array_equal(t["iae"][ok],
                                  [r["iae"] for r in result.rows if r["status"] == "ok"])
    assert np.all(np.isnan(t["iae"][t["status"] == "failed"]))
