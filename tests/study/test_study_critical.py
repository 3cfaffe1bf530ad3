"""Critical-value search on synthetic criteria with known thresholds."""

import math

import numpy as np
import pytest

from cosim.study.critical import LogBisection, bracket_on_grid, find_critical_period

GRID = list(np.logspace(-4, -1, 13))


def _criterion(threshold):
    calls = []

    def meets(h):
        calls.append(h)
        return h <= threshold

    return meets, calls


@pytest.mark.parametrize("threshold", [1.234e-4, 4.2e-3, 0.0421, 0.0999])
@pytest.mark.parametrize("rtol", [1e-2, 1e-4])
def test_brackets_known_threshold_to_relative_tolerance(threshold, rtol):
    meets, calls = _criterion(threshold)
    r = find_critical_period(GRID, [meets(h) for h in GRID], meets, rtol=rtol)
    grid_calls = len(GRID)
    assert r.status == "bracketed" and r.converged
    assert r.lower <= threshold < r.upper
    assert (r.upper - r.lower) / r.lower <= rtol
    assert r.critical == r.lower
    # bisection in log(h) halves log(upper/lower) per run: the count is the bound
    n_max = math.ceil(math.log2(math.log(10 ** 0.25) / math.log1p(rtol)))
    assert len(r.evaluations) == len(calls) - grid_calls <= n_max
    assert [v for v, _ in r.evaluations] == calls[grid_calls:]


def test_grid_order_does_not_matter_and_failed_runs_count_as_not_met():
    threshold = 2e-3
    shuffled = GRID[::-1]
    passes = [h <= threshold for h in shuffled]
    br = bracket_on_grid(shuffled, passes)
    assert br.status == "bracketed"
    assert br.lower == max(h for h in GRID if h <= threshold)
    assert br.upper == min(h for h in GRID if h > threshold)
    # a failed run (None) at the first value above lo narrows nothing but counts as a fail
    passes_none = [None if h == br.upper else p for h, p in zip(shuffled, passes, strict=True)]
    assert bracket_on_grid(shuffled, passes_none).upper == br.upper


def test_reports_when_no_grid_value_meets_the_criterion():
    meets, calls = _criterion(5e-5)
    r = find_critical_period(GRID, [meets(h) for h in GRID], meets)
    assert r.status == "none" and r.critical is None and r.lower is None
    assert "no grid value meets the criterion" in r.message
    assert len(calls) == len(GRID)  # no further runs


def test_reports_when_every_grid_value_meets_the_criterion():
    r = find_critical_period(GRID, [True] * len(GRID), lambda h: True)
    assert r.status == "all" and r.critical == GRID[-1] and r.upper is None
    assert "every grid value meets the criterion" in r.message


def test_non_monotone_criterion_is_reported():
    passes = [h < 1e-3 or h > 0.05 for h in GRID]
    r = find_critical_period(GRID, passes)
    assert r.status == "bracketed" and "non-monotone" in r.message
    passes = [h > 1e-3 for h in GRID]
    r = find_critical_period(GRID, passes)
    assert r.status == "none" and "non-monotone" in r.message


def test_quantum_keeps_candidates_on_multiples_and_stops_at_adjacent_multiples():
    q = 1e-4
    threshold = 4.23e-3
    meets, calls = _criterion(threshold)
    r = find_critical_period(GRID, [meets(h) for h in GRID], meets, rtol=1e-9, quantum=q)
    assert r.converged and "quantum" in r.message
    for v, _ in r.evaluations:
        assert abs(v / q - round(v / q)) < 1e-9
    assert r.lower == pytest.approx(4.2e-3, rel=1e-12)
    assert r.upper == pytest.approx(4.3e-3, rel=1e-12)


def test_max_runs_limit_is_stated():
    r = find_critical_period(GRID, [h <= 3e-3 for h in GRID], lambda h: h <= 3e-3,
                             rtol=1e-12, max_runs=3)
    assert len(r.evaluations) == 3 and not r.converged
    assert "NOT reached after 3 runs" in r.message
    assert r.lower <= 3e-3 < r.upper


def test_bisection_driven_step_by_step():
    s = LogBisection(1e-3, 1e-2, rtol=0.05)
    seen = []
    while (h := s.next_value()) is not None:
        seen.append(h)
        s.update(h, h < 5e-3)
    assert seen[0] == pytest.approx(math.sqrt(1e-5), rel=1e-15)
    assert s.lower < 5e-3 <= s.upper and s.converged
    with pytest.raises(ValueError, match="lower < upper"):
        LogBisection(1e-2, 1e-3)


def test_divisor_of_keeps_candidates_dividing_the_stop_time():
    T = 25.0
    threshold = 0.0123
    meets, calls = _criterion(threshold)
    r = find_critical_period(GRID, [meets(h) for h in GRID], meets, rtol=1e-9, divisor_of=T)
    assert r.converged and "adjacent divisors" in r.message
    for v, _ in r.evaluations:
        n = T / v
        assert abs(n - round(n)) < 1e-9
    # the answer: the adjacent divisors around the threshold, T/N <= 0.0123 < T/(N-1)
    n = math.ceil(T / threshold)
    assert r.lower == pytest.approx(T / n, rel=1e-12)
    assert r.upper == pytest.approx(T / (n - 1), rel=1e-12)
    with pytest.raises(ValueError, match="not both"):
        LogBisection(1e-3, 1e-2, quantum=1e-4, divisor_of=T)
