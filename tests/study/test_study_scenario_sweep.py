"""Sweeps of a real scenario (master + Python components) against the exact recurrence.

The loop x' = u, u_k = -2 (x_{k-d} - 1) held over [t_k, t_k + h) (d = computation
delay in samples, u = 0 before t_d) has the exact discretisation
e_{k+1} = e_k + h u_k, which the tests iterate independently of the master.
"""

import math

import pytest

from cosim.study import load_sweep

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False

LIMIT = 10.0  # divergence_limit of loop_scenario.toml


def recurrence(h, d, k=2.0, stop=10.0):
    """Samples (t, e, u) of the exact discretisation, and the divergence time (or None)."""
    n = round(stop / h)
    e, u = [-1.0], []
    for j in range(n + 1):
        u.append(-k * e[j - d] if j >= d else 0.0)
        if j < n:
            e.append(e[j] + h * u[j])
    t = [j * h for j in range(n + 1)]
    for j in range(n + 1):
        if abs(1.0 + e[j]) > LIMIT or abs(u[j]) > LIMIT:
            return t, e, u, t[j]
    return t, e, u, None


def expected_metrics(h, d):
    t, e, u, _ = recurrence(h, d)
    n = len(t) - 1
    iae = sum(h / 2 * (abs(e[j]) + abs(e[j + 1])) for j in range(n))
    last = [abs(e[j]) for j in range(n + 1) if t[j] >= t[-1] - 5.0 - 1e-9]
    tv = sum(abs(u[j + 1] - u[j]) for j in range(n)) / t[-1]
    return iae, max(last), tv


def test_table_matches_exact_recurrence_with_and_without_delay(scenario_sweep, tmp_path):
    result = load_sweep(scenario_sweep()).run(tmp_path / "out", workers=1)
    assert len(result.rows) == 2 * 7 * 2
    k2 = [r for r in result.rows if r["variant"] == "k2"]
    for r in k2:
        h, d = r["components.ctrl.sample_period"], r["components.ctrl.computation_delay"]
        _, _, _, t_div = recurrence(h, d)
        if t_div is not None:
            assert r["status"] == "diverged", r
            assert r["diverged_time"] == pytest.approx(t_div, abs=1e-12)
            assert "exceeds the divergence limit" in r["reason"]
            continue
        assert r["status"] == "ok", r
        iae, emax, tv = expected_metrics(h, d)
        assert r["iae"] == pytest.approx(iae, rel=1e-9)
        assert r["max_e_last5"] == pytest.approx(emax, rel=1e-9, abs=1e-15)
        assert r["tv_u"] == pytest.approx(tv, rel=1e-9)
    statuses = {(r["components.ctrl.sample_period"], r["components.ctrl.computation_delay"]):
                r["status"] for r in k2}
    assert statuses[(1.25, 0)] == statuses[(1.25, 1)] == "diverged"
    assert statuses[(0.5, 0)] == "ok"  # deadbeat without delay (1 - 2h = 0)
    # with the delay, kh = 1 is marginal: a sustained oscillation of amplitude 1
    marginal = next(r for r in k2 if r["components.ctrl.sample_period"] == 0.5
                    and r["components.ctrl.computation_delay"] == 1)
    assert marginal["status"] == "ok" and marginal["max_e_last5"] == pytest.approx(1.0, abs=1e-12)


def test_invalid_parameter_variant_fails_with_reason_others_complete(scenario_sweep, tmp_path):
    result = load_sweep(scenario_sweep()).run(tmp_path / "out", workers=1)
    bad = [r for r in result.rows if r["variant"] == "bad"]
    assert len(bad) == 14 and all(r["status"] == "failed" for r in bad)
    for r in bad:
        assert r["reason"].startswith("ConfigError: ")
        assert "components.ctrl.gain: gain must be a positive number (got -1.0)" in r["reason"]
        assert math.isnan(r["iae"])
    n_div = sum(recurrence(h, d)[3] is not None
                for h in (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.25) for d in (0, 1))
    assert n_div == 2
    assert sum(r["status"] == "ok" for r in result.rows) == 14 - n_div
    assert sum(r["status"] == "diverged" for r in result.rows) == n_div
    crit_bad = [c for c in result.critical if c["variant"] == "bad"]
    assert all(c["result"].status == "none" for c in crit_bad)


def test_critical_sample_period_brackets_the_exact_threshold(scenario_sweep, tmp_path):
    result = load_sweep(scenario_sweep(bad=False)).run(tmp_path / "out", workers=1)
    assert len(result.critical) == 2
    for c in result.critical:
        d = c["others"]["components.ctrl.computation_delay"]
        r = c["result"]
        assert r.status == "bracketed" and r.converged, r.message
        for v in (r.lower, r.upper):  # candidates divide the stop time (step = period)
            assert abs(10.0 / v - round(10.0 / v)) < 1e-9
        assert r.relative_width <= 0.01 or "adjacent divisors" in r.message
        # independent check of both ends with the recurrence
        assert recurrence(r.lower, d)[3] is None
        assert expected_metrics(r.lower, d)[1] < 1e-3
        t_div = recurrence(r.upper, d)[3]
        assert t_div is not None or expected_metrics(r.upper, d)[1] >= 1e-3
    by_delay = {c["others"]["components.ctrl.computation_delay"]: c["result"].critical
                for c in result.critical}
    assert by_delay[1] < by_delay[0]  # a one-sample delay lowers the critical period
    assert by_delay[1] < 0.5  # kh < 1 is necessary for stability with the delay


def test_save_runs_writes_full_results_readable_by_fmpy(scenario_sweep, tmp_path):
    from fmpy.util import read_csv

    from test_study_cli import _main

    path = scenario_sweep(periods="[0.05, 1.25]", bad=False)
    out = tmp_path / "out"
    first = load_sweep(path).run(out, workers=1)  # without full results
    assert not (out / "runs").exists()
    assert _main(["sweep", str(path), "--out", str(out), "--workers", "1", "--save-runs"]) == 0
    for r in first.rows:  # recomputed because their full results were asked for
        data = read_csv(str(out / "runs" / r["key"] / "result.csv"))
        h, d = r["components.ctrl.sample_period"], r["components.ctrl.computation_delay"]
        t, e, u, t_div = recurrence(h, d)
        n = len(data)
        assert list(data["time"]) == pytest.approx(t[:n], abs=1e-12)
        assert list(data["plant.x"] - 1.0) == pytest.approx(e[:n], rel=1e-12, abs=1e-12)
        assert (n == len(t)) == (t_div is None)
