"""An independent scipy implementation of the TwoMassContact plant, written from
``docs/rascon2012.md`` (the paper's equations) (not from the C source), for the accuracy tests.

The FMU holds its inputs constant over a communication step, so the reference
integrates piece by piece on the same grid with the inputs sampled at the start of
each piece (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

#: Section VII of the paper, SI units (spec table).
PAPER = dict(m1=1.06238, m2=1.111, sigma01=7.695, sigma02=2.1141, sigma11=1.0, sigma12=1.0,
             fc1=1.0, fc2=1.0, k=375.42, a=0.14647, b=0.05151, c=0.0126)
XD2 = 0.2269
XD1 = XD2 - PAPER["a"] - PAPER["b"] - PAPER["c"] / 2
#: Initial state x1, x2, v1, v2, Fd1, Fd2 (q2(0) = -0.015, q6(0) = -0.005).
Y0 = (XD1 - 0.015, XD2 - 0.005, 0.0, 0.0, 0.0, 0.0)
STATES = ("x1", "x2", "v1", "v2", "Fd1", "Fd2")
OUTPUTS = STATES + ("f", "delta")


def u_signal(t: float) -> float:
    """The test input u(t) = 3 sin(2t) + 2 [N]."""
    return 3.0 * math.sin(2.0 * t) + 2.0


def w_disturbed(t: float) -> tuple[float, float, float, float]:
    """Eq. 39, disturbed case: w1, w2 [N], w3, w4 [N/s]."""
    return (1.5 * math.cos(0.5 * t), 0.2 * math.sin(3.0 * t),
            0.4 * math.sin(t) * math.exp(-0.2 * t), 0.0)


def deflection(x1, x2, p=PAPER):
    return x1 + p["a"] - x2 + p["b"] + p["c"] / 2


def contact_force(delta, model, p=PAPER):
    k, c = p["k"], p["c"]
    if model == 1:
        if delta >= c / 2:
            return k * (delta - c / 2)
        if delta <= -c / 2:
            return k * (delta + c / 2)
        return 0.0
    if model == 2:  # eta = -c (1 - exp(-Delta/(c/2))) / (1 + exp(-Delta/(c/2)))
        e = math.exp(-delta / (0.5 * c))
        return k * (delta - c * (1 - e) / (1 + e))
    return k * (delta - (c / 2) * math.tanh(2 * delta / c))


def rhs(t, y, u, w, model, p=PAPER):
    x1, x2, v1, v2, fd1, fd2 = y
    f = contact_force(deflection(x1, x2, p), model, p)
    return [v1, v2,
            (u + w[0] - p["sigma01"] * v1 - fd1 - f) / p["m1"],
            (w[1] - p["sigma02"] * v2 - fd2 + f) / p["m2"],
            p["sigma11"] * v1 - p["sigma11"] * abs(v1) * fd1 / p["fc1"] + w[2],
            p["sigma12"] * v2 - p["sigma12"] * abs(v2) * fd2 / p["fc2"] + w[3]]


def outputs(y, model, p=PAPER) -> np.ndarray:
    """The 8 outputs (OUTPUTS order) of states y (6 x n)."""
    y = np.asarray(y)
    delta = deflection(y[0], y[1], p)
    f = np.array([contact_force(d, model, p) for d in np.atleast_1d(delta)])
    return np.vstack([y, f, delta])


def simulate_zoh(h: float, n: int, model: int, u=u_signal, w=w_disturbed, y0=Y0,
                 rtol=1e-12, atol=1e-14):
    """Integrate n pieces of length h with inputs held at u(t_k), w(t_k).

    Returns (t, Y, events): t the grid t_k = k h (k = 0..n), Y the 8 outputs on it
    (8 x (n+1)), events the sorted times where Delta = +-c/2 (exact model switching).
    """
    c = PAPER["c"]

    def ev_pos(t, y, *args):
        return deflection(y[0], y[1]) - c / 2

    def ev_neg(t, y, *args):
        return deflection(y[0], y[1]) + c / 2

    t = np.arange(n + 1) * h
    ys = np.empty((6, n + 1))
    ys[:, 0] = y0
    y = np.array(y0, dtype=float)
    events = []
    for k in range(n):
        sol = solve_ivp(rhs, (t[k], t[k + 1]), y, method="DOP853", rtol=rtol, atol=atol,
                        args=(u(t[k]), w(t[k]), model), events=(ev_pos, ev_neg))
        if sol.status != 0:
            raise RuntimeError(sol.message)
        y = sol.y[:, -1]
        ys[:, k + 1] = y
        for te in sol.t_events:
            events.extend(te.tolist())
    return t, outputs(ys, model), np.array(sorted(events))
