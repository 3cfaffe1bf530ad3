"""Independent scipy references of the ConstrainedArm plant, written from the equations
of motion (not from the C source), for its accuracy tests.

    M q'' + G = tau + A^T lambda,  M = diag(m1 + m2, m2),  G = [(m1 + m2) g, 0],
    h(q) = q1^2 + q2^2 - r^2 = 0,  A = [2 q1, 2 q2]

Two formulations, each integrated by ``solve_ivp`` (DOP853):

- :func:`reduced_rhs`: the reduced dynamics in q2 on the branch q1 = +sqrt(r^2 - q2^2)
  (the controller's model, ``fmus/ConstrainedArm/readme.md``), with the multiplier from
  :func:`reduced_lambda`;
- :func:`cartesian_rhs`: the index-3 DAE reduced to index 1 by differentiating the
  constraint twice (A q'' + 2 |q'|^2 = 0), solved with the equation of motion for q''
  and lambda at each evaluation, in Cartesian coordinates (q1, q2, dq1, dq2).

The FMU holds its inputs over a communication step, so :func:`simulate_zoh` integrates
piece by piece on the same grid with the torques sampled at the start of each piece.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

#: outputs of the plant, in this order in every array of the tests
OUTPUTS = ("q1", "q2", "dq1", "dq2", "lambda")


@dataclasses.dataclass(frozen=True)
class ArmParams:
    """Plant parameters (SI units) and the initial position/velocity along q2."""

    m1: float = 1.0
    m2: float = 1.0
    g: float = 9.81
    r: float = 1.0
    q2_0: float = 0.1
    dq2_0: float = 0.0

    @property
    def M1(self) -> float:
        return self.m1 + self.m2

    def start_values(self) -> dict[str, float]:
        return dataclasses.asdict(self)


PAPER = ArmParams()
#: a non-unit radius and unequal masses: exercises Omega'' = -r^2 / q1^3
GENERAL = ArmParams(m1=0.6, m2=1.4, g=9.81, r=1.7, q2_0=0.5, dq2_0=-0.3)


def tau_smooth(t: float) -> tuple[float, float]:
    """The test torques [N]: tau1 = 25 + 3 sin 2t (above the weight 19.62 N, so the arm
    stays on the branch q1 > 0 over 5 s), tau2 = 2 cos t."""
    return 25.0 + 3.0 * math.sin(2.0 * t), 2.0 * math.cos(t)


def tau_zero(t: float) -> tuple[float, float]:
    return 0.0, 0.0


# ---- reduced dynamics in q2 (branch q1 > 0)

def _omega_derivatives(q2: float, p: ArmParams) -> tuple[float, float, float]:
    q1 = math.sqrt(p.r ** 2 - q2 ** 2)
    return q1, -q2 / q1, -p.r ** 2 / q1 ** 3


def reduced_q2dd(q2: float, dq2: float, tau: tuple[float, float], p: ArmParams) -> float:
    """(M1 W'^2 + m2) q2'' + M1 W' (W'' q2'^2 + g) = W' tau1 + tau2, W = Omega."""
    _, w1, w2 = _omega_derivatives(q2, p)
    return (w1 * tau[0] + tau[1] - p.M1 * w1 * (w2 * dq2 ** 2 + p.g)) / (p.M1 * w1 ** 2 + p.m2)


def reduced_lambda(q2: float, dq2: float, tau: tuple[float, float], p: ArmParams) -> float:
    """lambda = [M1 (W' q2'' + W'' q2'^2 + g) - tau1] / (2 q1)."""
    q1, w1, w2 = _omega_derivatives(q2, p)
    q2dd = reduced_q2dd(q2, dq2, tau, p)
    return (p.M1 * (w1 * q2dd + w2 * dq2 ** 2 + p.g) - tau[0]) / (2.0 * q1)


def reduced_rhs(t, y, tau, p: ArmParams):
    return [y[1], reduced_q2dd(y[0], y[1], tau, p)]


def reduced_initial(p: ArmParams) -> list[float]:
    return [p.q2_0, p.dq2_0]


def reduced_outputs(y: np.ndarray, tau: tuple[float, float], p: ArmParams) -> np.ndarray:
    """The OUTPUTS of the reduced state y = (q2, dq2) with torques tau."""
    q2, dq2 = y
    q1, w1, _ = _omega_derivatives(q2, p)
    return np.array([q1, q2, w1 * dq2, dq2, reduced_lambda(q2, dq2, tau, p)])


# ---- Cartesian index-1 form

def cartesian_solve(y, tau, p: ArmParams) -> tuple[np.ndarray, float]:
    """q'' and lambda from [[M, -A^T], [A, 0]] [q''; lambda] = [tau - G; -2 |q'|^2]."""
    q1, q2, dq1, dq2 = y
    a = np.array([[p.M1, 0.0, -2.0 * q1],
                  [0.0, p.m2, -2.0 * q2],
                  [2.0 * q1, 2.0 * q2, 0.0]])
    b = np.array([tau[0] - p.M1 * p.g, tau[1], -2.0 * (dq1 ** 2 + dq2 ** 2)])
    x = np.linalg.solve(a, b)
    return x[:2], float(x[2])


def cartesian_rhs(t, y, tau, p: ArmParams):
    qdd, _ = cartesian_solve(y, tau, p)
    return [y[2], y[3], qdd[0], qdd[1]]


def cartesian_initial(p: ArmParams) -> list[float]:
    q1 = math.sqrt(p.r ** 2 - p.q2_0 ** 2)
    return [q1, p.q2_0, -p.q2_0 * p.dq2_0 / q1, p.dq2_0]


def cartesian_outputs(y: np.ndarray, tau: tuple[float, float], p: ArmParams) -> np.ndarray:
    return np.append(y, cartesian_solve(y, tau, p)[1])


# ---- sample and hold

@dataclasses.dataclass(frozen=True)
class Formulation:
    """A reference formulation: right-hand side, initial state, outputs of a state."""

    rhs: Callable
    initial: Callable
    outputs: Callable


REDUCED = Formulation(reduced_rhs, reduced_initial, reduced_outputs)
CARTESIAN = Formulation(cartesian_rhs, cartesian_initial, cartesian_outputs)


def simulate_zoh(form: Formulation, p: ArmParams, h: float, n: int,
                 tau: Callable = tau_smooth, rtol: float = 1e-12,
                 atol: float = 1e-14) -> tuple[np.ndarray, np.ndarray]:
    """n pieces of length h, torques held at tau(t_k) over piece k.

    Returns
    -------
    t : numpy.ndarray
        The grid t_k = k h, k = 0..n.
    out : numpy.ndarray
        (len(OUTPUTS), n + 1): the outputs at t_k; lambda at t_0 with tau(t_0), at
        t_{k+1} with the torques held over piece k (what the FMU reports after a step).
    """
    t = np.arange(n + 1) * h
    y = np.array(form.initial(p), dtype=float)
    out = np.empty((len(OUTPUTS), n + 1))
    out[:, 0] = form.outputs(y, tau(t[0]), p)
    for k in range(n):
        tk = tau(t[k])
        sol = solve_ivp(form.rhs, (t[k], t[k + 1]), y, method="DOP853", rtol=rtol,
                        atol=atol, args=(tk, p))
        if sol.status != 0:
            raise RuntimeError(sol.message)
        y = sol.y[:, -1]
        out[:, k + 1] = form.outputs(y, tk, p)
    return t, out


def energy(out: np.ndarray, p: ArmParams) -> tuple[np.ndarray, np.ndarray]:
    """Kinetic energy (M1 dq1^2 + m2 dq2^2)/2 and total energy T + M1 g q1 of outputs."""
    kinetic = 0.5 * (p.M1 * out[2] ** 2 + p.m2 * out[3] ** 2)
    return kinetic, kinetic + p.M1 * p.g * out[0]
