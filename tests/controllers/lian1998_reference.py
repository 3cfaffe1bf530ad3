"""Independent reference of the Lian & Lin (1998) example for the tests.

Written from the general equations in matrix form (docs/lian1998.md), not from the
expanded scalar formulas of ``controllers.motion_force``:

* the plant: ``M q'' + G = tau + A^T lambda`` with the constraint differentiated
  twice, ``A q'' = -A' q'``, solved as one linear (KKT) system for ``(q'', lambda)``;
* the control law: ``T``, ``Mbar = T^T M T``, ``Cbar = T^T M T'``, ``Gbar = T^T G``,
  the regressor columns ``Y_i = Mbar(e_i) qr'' + Cbar(e_i) qr' + Gbar(e_i)`` (the
  dynamics are linear in ``theta = [m1 + m2, m2]``), ``tau = T^-T taubar``;
* the continuous-time closed loop, the force loop solved exactly at every instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

M1, M2, G = 2.0, 1.0, 9.81      # m1 + m2, m2 [kg]; gravity [m/s^2] (the example)


@dataclass(frozen=True)
class Gains:
    """The spec's defaults."""

    Lambda: float = 5.0
    K: tuple = (5.0, 5.0)
    Ks: tuple = (20.0, 20.0)
    rho: tuple = (3.0, 1.5)
    eps: float = 0.05
    theta_hat: tuple = (2.0, 1.0)
    r: float = 1.0
    g: float = G


def plant(q, dq, tau, m1=1.0, m2=1.0, g=G):
    """Return ``(q'', lambda)`` of the constrained arm (KKT system)."""
    q, dq, tau = (np.asarray(v, float) for v in (q, dq, tau))
    mass = np.diag([m1 + m2, m2])
    grav = np.array([(m1 + m2) * g, 0.0])
    a_row = 2.0 * q
    kkt = np.zeros((3, 3))
    kkt[:2, :2] = mass
    kkt[:2, 2] = -a_row
    kkt[2, :2] = a_row
    rhs = np.concatenate([tau - grav, [-2.0 * float(dq @ dq)]])
    sol = np.linalg.solve(kkt, rhs)
    return sol[:2], float(sol[2])


def desired(t, r=1.0):
    """``(q2d, q2d', q2d'', lambda_d)``: q_d = r [cos, sin](pi/4 sin t), 10 + 5 sin t."""
    amp = math.pi / 4
    ang, dang, ddang = amp * math.sin(t), amp * math.cos(t), -amp * math.sin(t)
    return (r * math.sin(ang), r * math.cos(ang) * dang,
            r * (math.cos(ang) * ddang - math.sin(ang) * dang ** 2), 10.0 + 5.0 * math.sin(t))


def _sgn(x):
    return float(np.sign(x))


def _sat(x):
    return float(np.clip(x, -1.0, 1.0))


def law(t, q, dq, lam_m, z, switching="sgn", formulation="solvable", gains=Gains()):
    """Return ``(tau, s)`` of the control law in matrix form."""
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    q1, q2 = q
    om1 = -q2 / q1
    om2 = -(q1 ** 2 + q2 ** 2) / q1 ** 3
    T = np.array([[1.0, om1], [0.0, 1.0]])
    dT = np.array([[0.0, om2 * dq[1]], [0.0, 0.0]])
    e2 = np.array([0.0, 1.0])
    a_col = 2.0 * q                          # A^T
    da_col = 2.0 * dq                        # A'^T
    q2d, dq2d, ddq2d, lam_d = desired(t, gains.r)
    ep, dep, dl = q2d - q[1], dq2d - dq[1], lam_d - lam_m
    qr_d = e2 * (dq2d + gains.Lambda * ep) + a_col * z
    qr_dd = e2 * (ddq2d + gains.Lambda * dep) + da_col * z
    if formulation == "literal":
        qr_dd = qr_dd + a_col * dl
    s = qr_d - e2 * dq[1]

    def mbar(theta):
        return T.T @ np.diag(theta) @ T

    def y_theta(theta):
        return (mbar(theta) @ qr_dd + T.T @ np.diag(theta) @ dT @ qr_d
                + T.T @ np.array([theta[0] * gains.g, 0.0]))

    Y = np.column_stack([y_theta([1.0, 0.0]), y_theta([0.0, 1.0])])
    proj = s @ Y
    K, rho = np.array(gains.K), np.array(gains.rho)
    if switching == "boundary_layer":
        w = K * np.clip(s / gains.eps, -1.0, 1.0)
        norms = np.linalg.norm(Y, axis=0)
        phi = np.array([rho[i] * _sat(proj[i] / (gains.eps * norms[i])) if norms[i] > 0
                        else 0.0 for i in range(2)])
    else:
        phi = rho * np.sign(proj)
        w = np.array(gains.Ks) * s if switching == "linear" else K * np.sign(s)
    taubar = w - T.T @ a_col * lam_m + Y @ phi
    if formulation == "solvable":
        taubar = taubar + mbar(gains.theta_hat) @ a_col * dl
    return np.linalg.solve(T.T, taubar), s


def solved_force(t, q, dq, z, switching="boundary_layer", gains=Gains()):
    """The root of the force loop of the solvable law (affine: two evaluations)."""
    def residual(lam):
        tau, _ = law(t, q, dq, lam, z, switching, "solvable", gains)
        return plant(q, dq, tau)[1] - lam

    r0, r1 = residual(0.0), residual(1.0)
    return r0 / (r0 - r1)


def closed_loop_rhs(t, x, switching="boundary_layer", gains=Gains()):
    """``x = [q2, q2', z]``, q1 = sqrt(r^2 - q2^2) > 0: the continuous-time closed loop."""
    q2, dq2, z = x
    q1 = math.sqrt(gains.r ** 2 - q2 ** 2)
    q = np.array([q1, q2])
    dq = np.array([-q2 / q1 * dq2, dq2])
    lam = solved_force(t, q, dq, z, switching, gains)
    tau, _ = law(t, q, dq, lam, z, switching, "solvable", gains)
    ddq, lam_plant = plant(q, dq, tau)
    return [dq2, ddq[1], desired(t, gains.r)[3] - lam_plant], lam_plant
