"""2-D robustness maps: the boundary traced along rays with the exact predicate lies on
the stability boundary written out here in closed form (the 2 x 2 sampled loop with a
constant delay; the second-moment operator with dropouts); the figure draws the region
and the analytic boundary; (slow) the Monte-Carlo boundary follows the analytic one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from cosim.analysis import exact_stability, robustness_map_figure, trace_boundary

A, B, K = 0.5, 1.0, 1.5
PLANT = ([[A]], [[B]], [[1.0]], [[0.0]])
E = lambda t: math.exp(A * t)                          # noqa: E731
G = lambda t: (math.exp(A * t) - 1.0) / A * B          # noqa: E731


def delay_radius(h, fraction):
    """max |eig| of x' = (E(h) - k G(h - tau)) x + E(h - tau) G(tau) a, a' = -k x."""
    tau = fraction * h
    m = np.array([[E(h) - K * G(h - tau), E(h - tau) * G(tau)], [-K, 0.0]])
    return max(abs(np.linalg.eigvals(m)))


def dropout_radius(h, p):
    """Spectral radius of (1 - p) Mr (x) Mr + p Ml (x) Ml (received: u = -k x at t_k;
    lost: the actuator holds)."""
    mr = np.array([[E(h) - K * G(h), 0.0], [-K, 0.0]])
    ml = np.array([[E(h), G(h)], [0.0, 1.0]])
    return max(abs(np.linalg.eigvals((1 - p) * np.kron(mr, mr) + p * np.kron(ml, ml))))


@pytest.mark.parametrize("y, radius, y_range", [
    ("delay", lambda h, v: delay_radius(h, v), (0.0, 1.0)),
    ("dropout", lambda h, v: dropout_radius(h, v) ** 0.5, (0.0, 0.9)),
])
def test_exact_boundary_on_the_closed_form(y, radius, y_range):
    inside = exact_stability(PLANT, [[-K]], y=y)
    b = trace_boundary(inside, (0.05, 3.0), y_range, rays=7, rtol=1e-2)
    crossed = ~b.beyond
    assert crossed.sum() >= 4
    for pin, pout in zip(b.inside[crossed], b.outside[crossed], strict=True):
        assert radius(*pin) < 1.0 <= radius(*pout)
    for edge in b.inside[b.beyond]:           # rays stable up to the square's edge
        assert radius(*edge) < 1.0
    # along h (no delay, no dropout) the bound is e^{ah} = (a + k)/(k - a)
    assert b.inside[0][0] <= math.log((A + K) / (K - A)) / A <= b.outside[0][0]


def test_map_figure_draws_region_and_analytic_boundary():
    inside = exact_stability(PLANT, [[-K]], y="dropout")
    coarse = trace_boundary(inside, (0.05, 3.0), (0.0, 0.9), rays=4, rtol=0.05)
    fine = trace_boundary(inside, (0.05, 3.0), (0.0, 0.9), rays=5, rtol=1e-2)
    fig = robustness_map_figure({"coarse": coarse}, analytic=fine, y_label="dropout p")
    ax = fig.axes[0]
    assert len([c for c in ax.patches]) + len([c for c in ax.collections
                                               if isinstance(c, PolyCollection)]) == 1
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 1 and len(dashed[0].get_xdata()) == 5
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "analytic boundary" in labels and "coarse: inside" in labels


@pytest.mark.slow
def test_monte_carlo_boundary_follows_the_analytic_one(lti_fmu, tmp_path):
    """(h, constant delay) plane of the unstable first-order loop: inside when none of
    two 150 s co-simulations diverges (the loop of ``lti_scenario``: the StateSpace2
    FMU, the LinearController with ``timing.delay`` constant, four communication steps
    per period, the delay's instant inside a step split exactly); 5 rays, bracket 5 % of
    the ray, against the exact boundary.

    (In the (h, dropout) plane the simulated boundary lies beyond the exact one: the
    loop is mean-square unstable there, through rare long bursts of losses, while its
    typical trajectories do not diverge within the run; mean-square stability is the
    stricter notion.)"""
    from lti_scenario import Loop, monte_carlo_rows

    loop = Loop(A=((A,),), B=((B,),), K=(K,), W=(1.0,), Q=((1.0,),), R=((0.2,),))
    calls = []

    def simulated(h, fraction):
        calls.append((h, fraction))
        (row,) = monte_carlo_rows(tmp_path / str(len(calls)), lti_fmu, loop, periods=[h],
                                  ticks=4, stop=150.0, warmup=10.0, replicates=2, seed=7,
                                  confidence=0.95, delay_fraction=fraction)
        return row["status"] != "diverged"

    exact_inside = exact_stability(PLANT, [[-K]], y="delay")
    mc = trace_boundary(simulated, (0.1, 3.0), (0.0, 1.0), rays=5, rtol=0.05)
    exact = trace_boundary(exact_inside, (0.1, 3.0), (0.0, 1.0), rays=5, rtol=1e-3)

    def radius(b):   # of each ray's boundary point in the normalised square (log h, delay)
        u = np.log(b.points[:, 0] / 0.1) / np.log(3.0 / 0.1)
        return np.hypot(u, b.points[:, 1])

    assert np.all(np.abs(radius(mc) - radius(exact)) <= 0.06), (radius(mc), radius(exact))
