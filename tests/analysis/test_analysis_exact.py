"""cosim.analysis.jump_linear_cost against independent references: a closed form of
the scalar loop with a constant delay, the continuous-time Lyapunov cost as h -> 0, and
a brute-force Monte-Carlo written here in numpy (random delays, Bernoulli and
Gilbert-Elliott dropouts); instability against the analytic bound."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

import cosim.analysis.intervals
import cosim.analysis.loop
from cosim.analysis import jump_linear_cost, uniform_delay_pmf
from cosim.errors import ConfigError


@pytest.mark.parametrize("module", [cosim.analysis.intervals, cosim.analysis.loop])
def test_doctests(module):
    assert doctest.testmod(module).failed == 0


def _closed_form_scalar(a, b, k, w, q, r, h, tau):
    """J of dx = (a x + b u) dt + dw, u_k = -k x_k applied at t_k + tau (scalar
    exponentials only; derived in the module docstring of this test)."""
    E = lambda t: math.exp(a * t)                                     # noqa: E731
    G = lambda t: (math.exp(a * t) - 1.0) / a * b                     # noqa: E731
    iee = lambda t: (math.exp(2 * a * t) - 1.0) / (2 * a)            # noqa: E731
    ie = lambda t: (math.exp(a * t) - 1.0) / a                       # noqa: E731
    ieg = lambda t: b / a * (iee(t) - ie(t))                          # noqa: E731
    igg = lambda t: b * b / (a * a) * (iee(t) - 2 * ie(t) + t)        # noqa: E731
    nv = lambda t: w * iee(t)                                         # noqa: E731
    inv = lambda t: w / (2 * a) * (iee(t) - t)                        # noqa: E731
    f11, f12 = E(h) - k * G(h - tau), E(h - tau) * G(tau)
    sigma2 = nv(h)
    pxx = sigma2 / (1 - f11 ** 2 + 2 * k * f11 ** 2 * f12 / (1 + k * f12) - k ** 2 * f12 ** 2)
    pxa = -k * f11 * pxx / (1 + k * f12)
    paa = k * k * pxx
    part1 = iee(tau) * pxx + 2 * ieg(tau) * pxa + igg(tau) * paa + inv(tau)
    x2 = E(tau) ** 2 * pxx + 2 * E(tau) * G(tau) * pxa + G(tau) ** 2 * paa + nv(tau)
    xu = -k * (E(tau) * pxx + G(tau) * pxa)
    uu = k * k * pxx
    s = h - tau
    part2 = iee(s) * x2 + 2 * ieg(s) * xu + igg(s) * uu + inv(s)
    return (q * (part1 + part2) + r * (tau * paa + s * uu)) / h


# x_{k+1} = f11 x_k + f12 a_k + noise, a_{k+1} = -k x_k; stationary Pxx, Pxa, Paa by
# substitution; the cost integrates E x(t)^2 over [0, tau) (actuator a_k) and [tau, h)
# (actuator u_k) with the integrals of e^{at}, e^{2at} written out.
@pytest.mark.parametrize("a", [-1.0, 0.5])
@pytest.mark.parametrize("fraction", [0.0, 0.25, 0.5, 0.75, 1.0])
def test_scalar_constant_delay_closed_form(a, fraction):
    b, k, w, q, r, h = 2.0, 1.2, 0.7, 1.5, 0.3, 0.2
    exact = jump_linear_cost(([[a]], [[b]], [[1.0]], [[0.0]]), [[-k]], h, Q=q, R=r, noise=w,
                             delay_pmf=fraction)
    assert exact.stable
    ref = _closed_form_scalar(a, b, k, w, q, r, h, fraction * h)
    assert exact.cost == pytest.approx(ref, rel=1e-10)


def test_continuous_limit_second_order():
    """h -> 0: the cost of the continuous loop u = -K x, tr((Q + K'RK) X) with
    (A - BK) X + X (A - BK)' + W = 0; the difference is first order in h."""
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    K = np.array([[1.5, 0.8]])
    Q, R, W = np.diag([2.0, 0.5]), np.array([[0.1]]), np.diag([0.0, 0.4])
    Acl = A - B @ K
    X = solve_continuous_lyapunov(Acl, -W)
    jc = float(np.trace((Q + K.T @ R @ K) @ X))
    errors = []
    for h in (1e-2, 1e-3, 1e-4):
        res = jump_linear_cost((A, B, np.eye(2), np.zeros((2, 1))), -K, h, Q=Q, R=R, noise=W)
        errors.append(abs(res.cost - jc) / jc)
    assert errors[-1] < 2e-4
    assert 5 < errors[0] / errors[1] < 20 and 5 < errors[1] / errors[2] < 20  # O(h)


def _brute_force(a, b, k, w, q, r, h, ticks, delay_ticks, probs, chain, rng,
                 chains=400, periods=400, warmup=40, zero=False, at="sample"):
    """Monte-Carlo of the scalar loop on a sub-grid of `ticks` steps per period (exact
    sub-step transition and noise; x^2 by the trapezoid rule, the held actuator
    exactly); lost samples by the 2-state chain (received, lost); `at = "actuator"`: a
    lost output with `zero` zeroes the actuator at its delay. Returns (mean, s.e.)."""
    H = h / ticks
    e = math.exp(a * H)
    g = (e - 1.0) / a * b
    sd = math.sqrt(w * (math.exp(2 * a * H) - 1.0) / (2 * a))
    x = np.zeros(chains)
    act = np.zeros(chains)
    lost = np.zeros(chains, dtype=bool)
    totals = np.zeros(chains)
    for period in range(periods + warmup):
        lost = rng.random(chains) < np.where(lost, chain[1][1], chain[0][1])
        delay = rng.choice(delay_ticks, size=chains, p=probs)
        u = -k * x
        if zero and at == "sample":             # a lost sample zeroes the actuator
            act = np.where(lost, 0.0, act)
        acc = np.zeros(chains)
        for j in range(ticks):
            switch = (~lost) & (delay == j)
            act = np.where(switch, u, act)
            if zero and at == "actuator":       # ... at the instant the output is due
                act = np.where(lost & (delay == j), 0.0, act)
            x_next = e * x + g * act + sd * rng.standard_normal(chains)
            acc += 0.5 * q * (x * x + x_next * x_next) * H + r * act * act * H
            x = x_next
        switch = (~lost) & (delay == ticks)     # a delay of a whole period
        act = np.where(switch, u, act)
        if period >= warmup:
            totals += acc
    means = totals / (periods * h)
    return float(means.mean()), float(means.std(ddof=1) / math.sqrt(chains))


@pytest.mark.parametrize("case", [
    # open-loop pole a, delay ticks (of 10 per period), their probabilities, dropout chain
    (0.5, [0, 5], [0.5, 0.5], [[1.0, 0.0], [1.0, 0.0]]),
    (0.5, list(range(0, 10)), [0.1] * 10, [[0.9, 0.1], [0.9, 0.1]]),
    (-0.5, [3], [1.0], [[0.7, 0.3], [0.7, 0.3]]),
    (-0.5, [2, 10], [0.6, 0.4], [[0.9, 0.1], [0.5, 0.5]]),          # Gilbert-Elliott
    (0.5, [4], [1.0], [[0.7, 0.3], [0.7, 0.3]], "zero"),           # lost: actuator 0
    (0.5, [0, 6], [0.5, 0.5], [[0.8, 0.2], [0.8, 0.2]], "zero", "actuator"),
], ids=["two-delays", "uniform+dropout0.1", "dropout0.3", "gilbert-elliott", "zero-0.3",
        "zero-at-the-actuator-0.2"])
def test_brute_force_monte_carlo(case):
    a, ticks_, probs, chain = case[:4]
    policy = case[4] if len(case) > 4 else "hold"
    at = case[5] if len(case) > 5 else "sample"
    b, k, w, q, r, h, ticks = 1.0, 1.5, 1.0, 1.0, 0.2, 0.4, 10
    dropout = chain[0][1] if chain[0] == chain[1] else chain
    exact = jump_linear_cost(([[a]], [[b]], [[1.0]], [[0.0]]), [[-k]], h, Q=q, R=r, noise=w,
                             delay_pmf=({t / ticks: p for t, p in zip(ticks_, probs, strict=True)}),
                             dropout=dropout, on_dropout=policy, dropout_at=at)
    assert exact.stable
    mean, se = _brute_force(a, b, k, w, q, r, h, ticks, np.array(ticks_), probs, chain,
                            np.random.default_rng(1), zero=policy == "zero", at=at)
    assert se < 0.03 * mean                                   # a test that can fail
    assert abs(mean - exact.cost) < 4 * se + 2e-3 * exact.cost   # + trapezoid bias O(H^2)


def test_instability_at_the_analytic_bound():
    """Without delay the scalar loop x_{k+1} = (e^{ah} - k b (e^{ah} - 1)/a) x_k is stable
    iff |.| < 1: for a = 1, b = k = 2 the pole is 4 - 3 e^h, the bound h* = ln(5/3)."""
    a, b, k = 1.0, 2.0, 2.0
    h_star = math.log(5.0 / 3.0)
    plant = ([[a]], [[b]], [[1.0]], [[0.0]])
    below = jump_linear_cost(plant, [[-k]], h_star * 0.999, Q=1.0, R=0.0, noise=1.0)
    above = jump_linear_cost(plant, [[-k]], h_star * 1.001, Q=1.0, R=0.0, noise=1.0)
    assert below.stable and math.isfinite(below.cost)
    assert not above.stable and above.cost == math.inf and above.spectral_radius >= 1.0
    # the spectral radius of the second-moment operator is the closed loop's pole squared
    pole = math.exp(a * h_star * 0.999) - k * b * (math.exp(a * h_star * 0.999) - 1) / a
    assert below.spectral_radius == pytest.approx(pole ** 2, rel=1e-9)


def test_dropout_stability_bound():
    """The mean-square stability bound in the dropout probability p of a deadbeat loop
    of an unstable plant, from the second-moment operator written out here:
    z = (x, a); received: x' = e^{ah} x - k g x (= 0: deadbeat), a' = -k x; lost (the
    actuator holds): x' = e^{ah} x + g a, a' = a; operator (1-p) Mr (x) Mr + p Ml (x) Ml."""
    a, h = 1.0, 0.5
    e, g = math.exp(a * h), (math.exp(a * h) - 1) / a
    k = e / g
    Mr, Ml = np.array([[e - k * g, 0.0], [-k, 0.0]]), np.array([[e, g], [0.0, 1.0]])
    radius = lambda p: max(abs(np.linalg.eigvals(                           # noqa: E731
        (1 - p) * np.kron(Mr, Mr) + p * np.kron(Ml, Ml))))
    lo, hi = 0.0, 0.99
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) < 1 else (lo, mid)
    p_star = lo
    assert 0.05 < p_star < 0.9
    plant = ([[a]], [[1.0]], [[1.0]], [[0.0]])
    for p in (0.5 * p_star, 0.99 * p_star, 1.01 * p_star):
        res = jump_linear_cost(plant, [[-k]], h, Q=1.0, R=0.0, noise=1.0, dropout=p)
        assert res.spectral_radius == pytest.approx(radius(p), rel=1e-9)
        assert res.stable == (p < p_star) and math.isinf(res.cost) == (p > p_star)


def test_dynamic_controller_matches_the_static_one_it_equals():
    """A controller with a state that does nothing (Ac = 0, Bc = 0) gives the static cost;
    a Markov chain with identical rows gives the Bernoulli cost."""
    plant = ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    kw = dict(Q=np.eye(2), R=0.1, noise=[0.0, 1.0], measurement_noise=0.01,
              delay_pmf=uniform_delay_pmf(0.0, 0.5, 4))
    # a PD on the position alone needs the state: xc = y_{k-1}, u = -kp y - kd (y - xc)/h
    h, kp, kd = 0.1, 1.0, 1.5
    pd = ([[0.0]], [[1.0]], [[kd / h]], [[-kp - kd / h]])
    r1 = jump_linear_cost(plant, pd, h, **kw, dropout=0.2)
    r2 = jump_linear_cost(plant, pd, h, **kw, dropout=[[0.8, 0.2], [0.8, 0.2]])
    assert r1.stable and r1.cost == pytest.approx(r2.cost, rel=1e-9)
    static = jump_linear_cost(plant, [[-kp]], h, **kw)
    inert = jump_linear_cost(plant, ([[0.0]], [[0.0]], [[0.0]], [[-kp]]), h, **kw)
    assert static.cost == pytest.approx(inert.cost, rel=1e-10)


def test_lost_output_and_lost_sample():
    """dropout_at = "actuator" (the controller runs, its output is lost) is the lost
    sample for a static gain that holds, and for zeros without a delay; with zeros and a
    delay, or a controller with a state, it differs."""
    plant = ([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    kw = dict(Q=1.0, R=0.2, noise=1.0)
    for pmf in (None, 0.5, uniform_delay_pmf(0.0, 1.0, 5)):
        for drop in (0.1, [[0.9, 0.1], [0.5, 0.5]]):
            both = [jump_linear_cost(plant, [[-1.5]], 0.4, **kw, delay_pmf=pmf, dropout=drop,
                                     dropout_at=at).cost for at in ("sample", "actuator")]
            assert both[0] == pytest.approx(both[1], rel=1e-10)
    zero = [jump_linear_cost(plant, [[-1.5]], 0.4, **kw, dropout=0.2, on_dropout="zero",
                             delay_pmf=pmf, dropout_at=at).cost
            for pmf in (None, 0.5) for at in ("sample", "actuator")]
    assert zero[0] == pytest.approx(zero[1], rel=1e-10) and zero[2] > 1.05 * zero[3]
    pd = ([[0.0]], [[1.0]], [[2.0]], [[-3.0]])     # u = -y_k - 2 (y_k - y_{k-1})
    stable = ([[-0.5]], [[1.0]], [[1.0]], [[0.0]])
    sample, actuator = (jump_linear_cost(stable, pd, 0.4, **kw, dropout=0.1, delay_pmf=0.25,
                                         dropout_at=at).cost for at in ("sample", "actuator"))
    assert sample > 1.2 * actuator


@pytest.mark.parametrize("kwargs, message", [
    (dict(dropout_at="network"), "dropout_at: expected 'sample' or 'actuator'"),
    (dict(Q=np.eye(3)), "Q: expected a 1 x 1 matrix, got shape (3, 3)"),
    (dict(delay_pmf=1.5), "delay_pmf: delays must be fractions of the period in [0, 1]"),
    (dict(delay_pmf={0.1: 0.5}), "delay_pmf: probabilities must be >= 0 and sum to 1"),
    (dict(dropout=1.0), "dropout: expected a probability in [0, 1)"),
    (dict(noise=-1.0), "noise: expected a positive semi-definite matrix"),
])
def test_bad_input_names_the_argument(kwargs, message):
    args = dict(Q=1.0, R=0.0, noise=1.0) | kwargs
    with pytest.raises(ConfigError) as err:
        jump_linear_cost(([[0.0]], [[1.0]], [[1.0]], [[0.0]]), [[-1.0]], 0.1, **args)
    assert message in str(err.value)


def test_state_space_objects_and_a_continuous_controller():
    """Objects with A, B, C, D (python-control's StateSpace) give the tuples' cost; a
    controller with dt = 0 (continuous time) is refused, naming it."""
    from types import SimpleNamespace

    plant = SimpleNamespace(A=[[0.5]], B=[[1.0]], C=[[1.0]], D=[[0.0]], dt=0)
    ctrl = SimpleNamespace(A=[[0.2]], B=[[1.0]], C=[[-0.3]], D=[[-1.2]], dt=0.2)
    kw = dict(Q=1.0, R=0.1, noise=1.0, delay_pmf=0.5)
    by_object = jump_linear_cost(plant, ctrl, 0.2, **kw)
    by_tuple = jump_linear_cost(([[0.5]], [[1.0]], [[1.0]], [[0.0]]),
                                ([[0.2]], [[1.0]], [[-0.3]], [[-1.2]]), 0.2, **kw)
    assert by_object.cost == by_tuple.cost and by_object.stable
    with pytest.raises(ConfigError, match="controller: expected a discrete-time controller"):
        jump_linear_cost(plant, SimpleNamespace(A=[[0.0]], B=[[1.0]], C=[[1.0]],
                                                D=[[0.0]], dt=0), 0.2, **kw)


def test_continuous_uniform_delay_by_quadrature():
    """uniform_delay_quadrature is the limit of the discrete uniform pmf: N + 1 equally
    spaced values converge as 1/N (N = 10 and 40: their Richardson extrapolation to
    1e-4; the next term is O(1/N^2)), and 8 Gauss nodes are converged (16 give the same
    cost)."""
    plant = ([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    kw = dict(Q=1.0, R=0.2, noise=1.0, dropout=0.1)

    def cost(pmf):
        return jump_linear_cost(plant, [[-1.5]], 0.4, delay_pmf=pmf, **kw).cost

    from cosim.analysis import uniform_delay_quadrature
    gauss = cost(uniform_delay_quadrature(0.1, 0.9))
    assert gauss == pytest.approx(cost(uniform_delay_quadrature(0.1, 0.9, 16)), rel=1e-12)
    coarse, fine = cost(uniform_delay_pmf(0.1, 0.9, 11)), cost(uniform_delay_pmf(0.1, 0.9, 41))
    assert abs(fine - gauss) < abs(coarse - gauss) / 3                 # converging as 1/N
    assert (4 * fine - coarse) / 3 == pytest.approx(gauss, rel=1e-4)
    f, p = uniform_delay_quadrature(0.1, 0.9, 5)
    assert min(f) > 0.1 and max(f) < 0.9 and sum(p) == pytest.approx(1.0, abs=1e-14)
    with pytest.raises(ConfigError, match="nodes: expected an integer >= 1"):
        uniform_delay_quadrature(0.0, 1.0, 0)
