"""The exact cost of cosim.analysis against the Monte-Carlo co-simulation of the same
loop on the product path (``lti_scenario``): the StateSpace2 FMU built by the
toolchain, ``controllers.linear:LinearController`` with the delays and dropouts as
``[components.ctrl.timing]`` keys (``delay``, ``actuator_loss``), ``white_noise``
sources, and a sweep with ``[replicates]`` whose ``quadratic_cost`` metric gives the
mean and the confidence interval of the mean (Student's t over the replicates, each with
its own seeds).  The conventions of the two sides: docs/analysis.md.

Statistics.  On a stable case the check is: the exact value lies in the interval of
level ``1 - ALPHA_CI / m``, ``m`` the number of stable cases of the table (Bonferroni),
widened by twice the held noise's leading-order difference from white noise (computed
per case, asserted below 5 % of the half-width).  Power: every stable case also checks
that an exact value wrong by ``POWER`` (10 % in the slow table, 40 % in the cheap one)
would have failed, i.e. that ``(1 +- POWER) * exact`` both lie outside the interval, and
asserts that the design leaves a margin of at least ``MARGIN = 4.5`` standard errors of
the mean for it; the two cases of lost outputs (``discriminates``) check that the other
convention (``dropout_at = "sample"``, 10 % and 39 % off) fails too.  A correct
implementation therefore fails somewhere in a table (over the choice of the fixed
seeds) with a probability of at most ``ALPHA_CI = 9e-4`` through the intervals (the
replicates' costs are time averages over hundreds of seconds, close to normal, for
which the t interval is exact) plus ``m * 2 * Phi(-4.5) < 1e-4`` through the power
checks: at most ``ALPHA = 1e-3``.  The 95 % outcome of each case is printed (``pytest
-s``).  Unstable cases: the evaluator says ``inf`` and every replicate diverges (the
sweep's row is ``diverged``, ``N of N replicates``).

The default suite runs the cheap table (3 stable cases and the unstable one: about 4 s
of CPU); ``pytest -m slow`` the full table (14 stable cases, 2 unstable, about 3 minutes
of CPU).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sl
from scipy import stats

from cosim.analysis import jump_linear_cost, uniform_delay_quadrature
from lti_scenario import Loop, half_width, monte_carlo_rows

ALPHA = 1e-3        # the whole table's false-failure probability (at most): ...
ALPHA_CI = 9e-4     # ... the intervals' (Bonferroni over the stable cases) and
MARGIN = 4.5        # ... the power checks' (each >= 4.5 standard errors away: < 1e-5)

FIRST = Loop(A=((0.5,),), B=((1.0,),), K=(1.5,), W=(1.0,), Q=((1.0,),),
             R=((0.2,),))                                        # unstable open loop
FIRST_STABLE = Loop(A=((-0.5,),), B=((1.0,),), K=(1.5,), W=(1.0,), Q=((1.0,),),
                    R=((0.2,),))
PD = Loop(A=((-0.5,),), B=((1.0,),), K=(0.0,), W=(1.0,), Q=((1.0,),), R=((0.2,),),
          controller=(((0.0,),), ((1.0,),), ((2.0,),), ((-3.0,),)))
#     ^ xc = y_{k-1}, u_k = -kp y_k - kd (y_k - y_{k-1}) / h, kp = 1, kd / h = 2
SECOND = Loop(A=((0.0, 1.0), (0.0, 0.0)), B=((0.0,), (1.0,)), K=(1.0, 1.4), W=(0.0, 1.0),
              Q=((1.0, 0.0), (0.0, 0.5)), R=((0.1,),))           # double integrator


def _case(loop, h, *, ticks, replicates, stop, warmup=10.0, delay=None, dropout=0.0,
          on_loss="hold"):
    """A case: ``delay`` a constant fraction of ``h`` or ``(low, high)`` of a uniform
    delay, ``dropout`` Bernoulli lost outputs (the actuator holds, or is zeroed)."""
    return dict(loop=loop, h=h, ticks=ticks, replicates=replicates, stop=stop,
                warmup=warmup, delay=delay, dropout=dropout, on_loss=on_loss)


def _exact(case, h, dropout_at="actuator"):
    """The exact cost of the case at ``h`` (a lost output: ``dropout_at``)."""
    d = case["delay"]
    pmf = (None if d is None else uniform_delay_quadrature(*d) if isinstance(d, tuple)
           else float(d))
    loop = case["loop"]
    return jump_linear_cost(loop.plant(), loop.exact_controller(), h, Q=loop.Q, R=loop.R,
                            noise=np.diag(loop.W), delay_pmf=pmf, dropout=case["dropout"],
                            on_dropout=case["on_loss"], dropout_at=dropout_at)


def _integral_of_exp(A, t):
    """``int_0^t e^{As} ds`` (its series; ``A t`` is small here)."""
    return sum(np.linalg.matrix_power(A * t, k) / math.factorial(k + 1)
               for k in range(40)) * t


def _held_noise_bias(loop, h, ticks):
    """The relative change of the stationary state covariance at the samples of the
    delay-free loop when white noise is replaced by the ``white_noise`` source's (held
    over the step ``H = h / ticks``, variance ``W / H``): the order of that convention's
    bias of the cost."""
    A, B = (np.array(m, float) for m in (loop.A, loop.B))
    n, H = A.shape[0], h / ticks
    W = np.diag(loop.W)
    E = sl.expm(np.block([[-A, W], [np.zeros((n, n)), A.T]]) * H)      # Van Loan
    Phi = E[n:, n:].T
    white = Phi @ E[:n, n:]                                      # int_0^H Phi W Phi' ds
    G = _integral_of_exp(A, H)
    held = G @ W @ G.T / H                       # a held sample of covariance W / H
    F = sl.expm(A * h) - _integral_of_exp(A, h) @ B @ np.atleast_2d(np.array(loop.K, float))

    def per_period(Qs):
        acc = np.zeros((n, n))
        for _ in range(ticks):
            acc = Phi @ acc @ Phi.T + Qs
        return acc

    P_white = sl.solve_discrete_lyapunov(F, per_period(white))
    P_held = sl.solve_discrete_lyapunov(F, per_period(held))
    return abs(np.trace(P_held) / np.trace(P_white) - 1.0)


def _check(fmu, tmp_path, name, case, *, seed, stable_cases, power):
    level = 1.0 - ALPHA_CI / stable_cases
    rows = monte_carlo_rows(tmp_path / name, fmu, case["loop"],
                            periods=case["periods"], ticks=case["ticks"],
                            step=case.get("step"),
                            stop=case["stop"], warmup=case["warmup"],
                            replicates=case["replicates"], seed=seed, confidence=level,
                            delay_fraction=case["delay"], dropout=case["dropout"],
                            on_loss=case["on_loss"])
    out = []
    for row in rows:
        h = row["components.ctrl.sample_period"]
        exact = _exact(case, h)
        R = case["replicates"]
        if not exact.stable:
            assert exact.cost == math.inf
            assert row["status"] == "diverged", row
            assert row["reason"].startswith(f"{R} of {R} replicates diverged"), row["reason"]
            out.append((h, exact.cost, math.nan))
            continue
        assert row["status"] == "ok" and row["replicates_ok"] == R, row
        mean, low, high = row["J"], row["J_ci_low"], row["J_ci_high"]
        half95 = half_width(row, R, 0.95)
        assert (high - low) / 2 == pytest.approx(half_width(row, R, level), rel=1e-9)
        # the held noise's difference from white noise, twice its leading order
        ticks = case["ticks"] or round(h / case["step"])
        tol = 2 * _held_noise_bias(case["loop"], h, ticks) * exact.cost
        assert tol < 0.05 * (high - low) / 2, (tol, low, high)
        print(f"{name} h = {h:.4g}: exact {exact.cost:.6g}, Monte-Carlo {mean:.6g} "
              f"+- {half95:.3g} (95 %), +- {(high - low) / 2:.3g} ({level:.6f}), "
              f"+- {tol:.2g} (held noise): "
              f"{'inside' if abs(mean - exact.cost) <= half95 else 'OUTSIDE'} the 95 % "
              f"interval")
        assert low - tol <= exact.cost <= high + tol, (name, h, exact.cost, low, high, tol)
        for wrong in ((1 - power) * exact.cost, (1 + power) * exact.cost):  # power
            assert not low - tol <= wrong <= high + tol, (name, h, wrong, low, high)
        # a correct value fails the power check only if the mean strays this far
        se = row["J_std"] / math.sqrt(R)
        margin = (power * exact.cost - (high - low) / 2 - tol) / se
        assert margin >= MARGIN, (name, h, margin)
        if case.get("discriminates"):      # the other convention of a lost output fails
            other = _exact(case, h, dropout_at="sample").cost
            print(f"{name}: dropout_at = 'sample' would be {other:.6g}")
            assert not low - tol <= other <= high + tol, (name, h, other, low, high)
        out.append((h, exact.cost, mean))
    return out


def _first_order_unstable_h():
    """Beyond the bound of u = -k x_k on dx = (a x + u) dt: e^{ah} < (a + k)/(k - a)."""
    a, k = FIRST.A[0][0], FIRST.K[0]
    return 1.15 * math.log((a + k) / (k - a)) / a


CHEAP = {
    "delay-0.5h": _case(FIRST, 0.4, ticks=2, delay=0.5, replicates=10, stop=260.0),
    "uniform-delay-0..h": _case(FIRST, 0.4, ticks=2, delay=(0.0, 1.0), replicates=10,
                                stop=260.0),
    "dropout-0.3": _case(FIRST_STABLE, 0.4, ticks=2, dropout=0.3, replicates=10,
                         stop=260.0),
    "unstable-first-order": _case(FIRST, _first_order_unstable_h(), ticks=2, replicates=2,
                                  stop=80.0),
}

TABLE = {
    **{f"delay-{f}h": _case(FIRST, 0.4, ticks=4, delay=f, replicates=30, stop=810.0)
          for f in (0.0, 0.25, 0.5, 0.75)},
    "uniform-delay-0..h": _case(FIRST, 0.4, ticks=4, delay=(0.0, 1.0), replicates=30,
                                stop=810.0),
    "dropout-0.1": _case(FIRST, 0.4, ticks=4, dropout=0.1, replicates=30, stop=810.0),
    "dropout-0.3": _case(FIRST_STABLE, 0.4, ticks=4, dropout=0.3, replicates=30,
                         stop=810.0),
    "second-order-uniform-delay+dropout-0.1": _case(
        SECOND, 0.3, ticks=4, delay=(0.0, 0.8), dropout=0.1, replicates=30, stop=1410.0),
    # lost outputs as timing.actuator_loss does them (dropout_at = "actuator"): a
    # controller with a state runs on every sample; zeros act at the output's instant
    "pd-controller-actuator-loss-0.1": {**_case(
        PD, 0.4, ticks=4, delay=0.25, dropout=0.1, replicates=30, stop=810.0),
        "discriminates": True},
    "actuator-loss-0.1-zero-delay-0.5h": {**_case(
        FIRST, 0.4, ticks=4, delay=0.5, dropout=0.1, on_loss="zero", replicates=30,
        stop=1210.0), "discriminates": True},
    "unstable-first-order": _case(FIRST, _first_order_unstable_h(), ticks=4, replicates=3,
                                  stop=80.0),
}
CURVE_FRACTIONS = (0.1, 0.3, 0.5, 0.7, 1.2)      # of the stability bound; the last beyond


def _stable(table):
    return sum(_exact(c, c["h"]).stable for c in table.values())


#: stable cases: the cheap table's, the slow table's (with the curve's 4 stable periods)
CHEAP_STABLE = 3
SLOW_STABLE = 10 + 4


def test_stable_case_counts():
    """The Bonferroni levels count the stable cases of each table, and the budget of the
    module docstring adds up."""
    assert _stable(CHEAP) == CHEAP_STABLE
    assert _stable(TABLE) + sum(f < 1 for f in CURVE_FRACTIONS) == SLOW_STABLE
    assert ALPHA_CI + SLOW_STABLE * 2 * stats.norm.sf(MARGIN) <= ALPHA


@pytest.mark.parametrize("name", list(CHEAP))
def test_monte_carlo_agrees_cheap(lti_fmu, tmp_path, name):
    case = {**CHEAP[name], "periods": [CHEAP[name]["h"]]}
    _check(lti_fmu, tmp_path, name, case, seed=100 + list(CHEAP).index(name),
           stable_cases=CHEAP_STABLE, power=0.40)


@pytest.mark.slow
@pytest.mark.timeout(1800)       # a hang; each case takes 5 to 30 s of CPU
@pytest.mark.parametrize("name", list(TABLE))
def test_monte_carlo_agrees_table(lti_fmu, tmp_path, name):
    case = {**TABLE[name], "periods": [TABLE[name]["h"]]}
    _check(lti_fmu, tmp_path, name, case, seed=list(TABLE).index(name), stable_cases=SLOW_STABLE,
           power=0.10)


def _second_order_bound() -> float:
    """The period at which the double-integrator loop with a delay of h/2 loses
    mean-square stability, by bisection on the exact evaluator's flag."""
    lo, hi = 0.05, 5.0
    case = _case(SECOND, 0.0, ticks=1, replicates=1, stop=1.0, delay=0.5)
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _exact(case, mid).stable else (lo, mid)
    return lo


@pytest.mark.slow
@pytest.mark.timeout(3600)       # a hang; the sweep takes about 90 s of CPU
def test_cost_versus_period_curve_to_instability(lti_fmu, tmp_path):
    """One sweep over five periods of the double-integrator loop with a delay of h/2
    (0.1, 0.3, 0.5, 0.7 and 1.2 times the stability bound h*, one communication step
    h*/10 for all), the last beyond the bound: the Monte-Carlo estimate follows the exact
    curve within its interval at the stable ones, and both say unstable at the last."""
    H = _second_order_bound() / 10
    case = _case(SECOND, 0.0, ticks=None, delay=0.5, replicates=30, stop=H * 13000)
    case.update(step=H, periods=[H * round(10 * f) for f in CURVE_FRACTIONS])
    points = _check(lti_fmu, tmp_path, "curve", case, seed=50, stable_cases=SLOW_STABLE, power=0.10)
    exact = [c for _, c, _ in points]
    means = [m for _, _, m in points]
    assert all(np.diff(exact[:4]) > 0) and exact[-1] == math.inf    # cost grows with h
    assert all(np.diff(means[:4]) > 0)

