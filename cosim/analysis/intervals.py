"""The integrals of one interval with the actuator held (Van Loan, 1978).

The plant ``dx = (A x + B u) dt + dw`` (``w`` a Wiener process of intensity ``W``:
``E dw dw' = W dt``) with the actuator ``u`` held constant is the autonomous system
``d xi = F xi dt + dw_xi`` of ``xi = [x; u]``, ``F = [[A, B], [0, 0]]``.  Over a
duration ``s``:

* ``Phi(s) = exp(F s)``: ``xi(t + s) = Phi(s) xi(t) + noise``;
* ``Wd(s) = int_0^s Phi(r) W_xi Phi(r)' dr``: the covariance of the noise term;
* ``Qd(s) = int_0^s Phi(r)' Q_xi Phi(r) dr``: ``E int_t^{t+s} xi'Q_xi xi`` is
  ``E xi(t)' Qd(s) xi(t)`` plus
* ``jn(s) = int_0^s trace(Q_xi Wd(r)) dr``: the cost of the noise injected during the
  interval, with ``Q_xi = blkdiag(Q, R)``.

``Phi``, ``Wd`` and ``Qd`` come from the exponentials of block-triangular matrices
(Van Loan), ``jn`` from the exponential of the linear ODE of ``vec(Wd)`` augmented with
its integral; all are exact up to the rounding of ``scipy.linalg.expm``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

__all__ = ["HoldInterval", "hold_interval"]


@dataclass(frozen=True)
class HoldInterval:
    """The transition, noise and cost of an interval of length ``duration`` with the
    actuator held (see the module docstring).

    Attributes
    ----------
    duration : float
        ``s`` [s].
    transition : ndarray, shape (n + m, n + m)
        ``Phi(s)``.
    noise : ndarray, shape (n + m, n + m)
        ``Wd(s)``.
    cost : ndarray, shape (n + m, n + m)
        ``Qd(s)``.
    noise_cost : float
        ``jn(s)``.
    """

    duration: float
    transition: np.ndarray
    noise: np.ndarray
    cost: np.ndarray
    noise_cost: float


def hold_interval(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                  W: np.ndarray, duration: float) -> HoldInterval:
    """The Van Loan integrals of the plant over ``duration`` with the input held.

    Parameters
    ----------
    A, B : ndarray
        Plant matrices, ``(n, n)`` and ``(n, m)``.
    Q, R : ndarray
        Cost weights of the state ``(n, n)`` and of the actuator ``(m, m)``.
    W : ndarray
        Intensity of the process noise ``(n, n)``.
    duration : float
        ``s >= 0`` [s].

    Returns
    -------
    HoldInterval

    Examples
    --------
    A scalar integrator ``dx = u dt``, ``u`` held over 2 s, cost ``x^2``:

    >>> import numpy as np
    >>> z = np.zeros((1, 1)); one = np.ones((1, 1))
    >>> iv = hold_interval(z, one, one, z, z, 2.0)
    >>> iv.transition.round(12).tolist()   # x(2) = x(0) + 2 u
    [[1.0, 2.0], [0.0, 1.0]]
    >>> iv.cost.round(12).tolist()         # int_0^2 (x + t u)^2 dt
    [[2.0, 2.0], [2.0, 2.666666666667]]
    """
    n, m = B.shape
    k = n + m
    F = np.zeros((k, k))
    F[:n, :n], F[:n, n:] = A, B
    Qx = np.zeros((k, k))
    Qx[:n, :n], Qx[n:, n:] = Q, R
    Wx = np.zeros((k, k))
    Wx[:n, :n] = W
    s = float(duration)
    if s == 0.0:
        z = np.zeros((k, k))
        return HoldInterval(0.0, np.eye(k), z, z.copy(), 0.0)
    # Qd: expm([[-F', Qx], [0, F]] s) = [[., Phi^{-T} Qd], [0, Phi]]
    big = np.zeros((2 * k, 2 * k))
    big[:k, :k], big[:k, k:], big[k:, k:] = -F.T, Qx, F
    e = expm(big * s)
    phi = e[k:, k:]
    qd = phi.T @ e[:k, k:]
    # Wd: expm([[-F, Wx], [0, F']] s) = [[., Phi^{-1} Wd], [0, Phi']]
    big[:k, :k], big[:k, k:], big[k:, k:] = -F, Wx, F.T
    e = expm(big * s)
    wd = phi @ e[:k, k:]
    # jn: d vec(Wd)/dt = (I x F + F x I) vec(Wd) + vec(Wx), d jn/dt = vec(Qx)' vec(Wd)
    kk = k * k
    lin = np.zeros((kk + 2, kk + 2))
    lin[:kk, :kk] = np.kron(np.eye(k), F) + np.kron(F, np.eye(k))
    lin[:kk, kk] = Wx.reshape(-1, order="F")
    lin[kk + 1, :kk] = Qx.reshape(-1, order="F")
    jn = float(expm(lin * s)[kk + 1, kk])
    return HoldInterval(s, phi, 0.5 * (wd + wd.T), 0.5 * (qd + qd.T), jn)
