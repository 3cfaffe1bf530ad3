"""The H-infinity filter over one held sample as one scalar loop, compiled by numba if installed.

:class:`controllers.smc_hinf.SMCHinfController` integrates its filter (eq. 37)

    dxi/dt = M xi + L y + n(xi),   n(xi) = (0, 0, 0, -s11 |xi3| xi4, 0, 0,
                                            k/m2 eta(xi2 - xi6), -s12 |xi7| xi8)

over every sample with the measurement ``y`` held.  Its numpy path
(:meth:`~controllers.smc_hinf.SMCHinfController.integrate_filter`) spends its time in
some twenty calls on 8-vectors per RK4 sub-step, each a few hundred nanoseconds of
interpreter and allocation.  :func:`integrate_sample` is the same computation written
as loops over floats, in a form numba compiles (flat arrays, no allocation: the caller
passes a work array), so that the whole sample is one call of compiled code.

:func:`compiled_kernel` returns the numba-compiled :func:`integrate_sample`, or ``None``
when numba is not installed (it is a dependency of the package), when the environment variable
``COSIM_NUMBA=0`` disables it (:func:`cosim.components.kernel.numba_enabled`, the one switch of
every compiled path), or when compiling it fails; the controller then uses its
numpy path.  numba is imported only by :func:`compiled_kernel`, so a controller that
does not need the filter never pays for it.

The two paths agree to rounding, not bit for bit: numpy computes ``M @ xi`` and
``L @ y`` through BLAS (whose kernels sum in their own order, with fused multiply-adds),
the loop from the first column to the last.  The interpreted :func:`integrate_sample`
and its compiled version are bit-identical (numba does not reassociate or fuse floating
point operations without ``fastmath``); tests/controllers/test_controllers_filter_kernel.py
checks both statements.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np

from cosim.components.kernel import compile_function, numba_enabled

__all__ = ["WORK_SIZE", "CONSTANTS_SIZE", "pack_constants", "integrate_sample",
           "compiled_kernel", "numba_enabled"]

#: Length of the work array of :func:`integrate_sample`: ``b``, four RK4 slopes and
#: one stage state, 8 each.
WORK_SIZE = 48
#: Length of the constants array made by :func:`pack_constants`.
CONSTANTS_SIZE = 92
_N, _DT, _EULER, _NONLINEAR, _S11, _KM2, _S12, _ETA_A, _ETA_B, _C = range(80, 90)


def pack_constants(M: np.ndarray, L: np.ndarray, n: int, dt: float, euler: bool,
                   nonlinear: bool, s11: float, k_m2: float, s12: float, eta_a: float,
                   eta_b: float, c: float) -> np.ndarray:
    """Pack the filter's numbers into the one float array :func:`integrate_sample` reads.

    Parameters
    ----------
    M : ndarray, shape (8, 8)
        The filter's linear part.
    L : ndarray, shape (8, 2)
        The filter gain ``Z C2^T``.
    n : int
        Number of sub-steps per sample.
    dt : float
        Sub-step ``h / n`` [s].
    euler : bool
        Forward Euler instead of the classical RK4.
    nonlinear : bool
        Add ``n(xi)`` (eqs. 31-32) to ``M xi``.
    s11, k_m2, s12 : float
        ``sigma11/fc1``, ``k/m2``, ``sigma12/fc2``.
    eta_a, eta_b, c : float
        ``eta(d) = eta_a tanh(eta_b d / c)`` (:func:`controllers.model.eta_coefficients`).

    Returns
    -------
    ndarray, shape (CONSTANTS_SIZE,)
        ``M`` row-major at 0, ``L`` row-major at 64, then ``n, dt, euler, nonlinear, s11,
        k_m2, s12, eta_a, eta_b, c`` at 80 .. 89 (the flags as 1.0 / 0.0).
    """
    out = np.zeros(CONSTANTS_SIZE)
    out[:64] = np.asarray(M, float).ravel()
    out[64:80] = np.asarray(L, float).ravel()
    out[80:90] = [n, dt, float(euler), float(nonlinear), s11, k_m2, s12, eta_a, eta_b, c]
    return out


def integrate_sample(k, xi, work, y1, y2):
    """Integrate the filter over one sample with the measurement held; ``xi`` in place.

    Parameters
    ----------
    k : sequence of float
        The constants of :func:`pack_constants`.
    xi : mutable sequence of float, length 8
        The filter state at the start of the sample; receives the state at its end.
    work : mutable sequence of float, length :data:`WORK_SIZE`
        Scratch space.
    y1, y2 : float
        The held measurement errors ``x1 + w5 - xd1``, ``x2 + w6 - xd2``.

    Notes
    -----
    Plain Python on lists, numpy arrays or numba arrays alike; nothing is allocated
    (five arguments: numba's call overhead grows with their number).  ``work[0:8]``
    holds ``b = L y``, ``work[8 (s + 1):8 (s + 2)]`` the slope of stage ``s``,
    ``work[40:48]`` the state at which the stage evaluates the right-hand side.
    """
    n, dt = int(k[_N]), k[_DT]
    stages = 1 if k[_EULER] != 0.0 else 4
    nonlinear = k[_NONLINEAR] != 0.0
    s11, k_m2, s12, eta_a, eta_b, c = k[_S11], k[_KM2], k[_S12], k[_ETA_A], k[_ETA_B], k[_C]
    for i in range(8):
        work[i] = k[64 + 2 * i] * y1 + k[65 + 2 * i] * y2
    half = 0.5 * dt
    for _ in range(n):
        for stage in range(stages):
            # the stage's state: x, x + dt/2 k1, x + dt/2 k2, x + dt k3
            if stage == 0:
                for i in range(8):
                    work[40 + i] = xi[i]
            else:
                a = dt if stage == 3 else half
                for i in range(8):
                    work[40 + i] = xi[i] + a * work[8 * stage + i]
            r = 8 * (stage + 1)
            for i in range(8):
                acc = 0.0
                for j in range(8):
                    acc += k[8 * i + j] * work[40 + j]
                work[r + i] = acc + work[i]
            if nonlinear:
                work[r + 3] -= s11 * abs(work[42]) * work[43]
                work[r + 6] += k_m2 * (eta_a * math.tanh(eta_b * (work[41] - work[45]) / c))
                work[r + 7] -= s12 * abs(work[46]) * work[47]
        if stages == 1:
            for i in range(8):
                xi[i] = xi[i] + dt * work[8 + i]
        else:
            sixth = dt / 6.0
            for i in range(8):
                xi[i] = xi[i] + sixth * (work[8 + i] + 2.0 * (work[16 + i] + work[24 + i])
                                         + work[32 + i])


_COMPILED: list = []  # [kernel or None] once decided, per process


def compiled_kernel() -> Callable | None:
    """Return :func:`integrate_sample` compiled by numba, or ``None`` (see the module notes).

    Returns
    -------
    callable or None
        The compiled kernel (called with float64 arrays), compiled once per process (numba
        caches the machine code on disk, so later processes load it); ``None`` when numba
        is absent or disabled, or when compiling fails (a ``RuntimeWarning`` says why).
    """
    if _COMPILED:
        return _COMPILED[0]
    kernel = None
    if numba_enabled():
        kernel = _compile()
    _COMPILED.append(kernel)
    return kernel


def _compile() -> Callable | None:
    try:
        kernel = compile_function(integrate_sample)
        k = pack_constants(np.eye(8), np.zeros((8, 2)), 1, 1e-3, False, True,
                           1.0, 1.0, 1.0, -1.0, 1.0, 1.0)
        kernel(k, np.zeros(8), np.empty(WORK_SIZE), 0.0, 0.0)  # compile (or load) now
    except Exception as exc:  # noqa: BLE001 - any numba failure means: use numpy
        warnings.warn(f"numba could not compile the H-infinity filter kernel ({exc}); "
                      "using the numpy path", RuntimeWarning, stacklevel=3)
        return None
    return kernel
