"""The compiled motion/force kernel (imports numba: imported by
:func:`controllers.motion_force_kernel.compiled_kernel` only).

One ``cfunc`` of :func:`cosim.components.kernel.kernel_signature`, :data:`motion_force_kernel`,
serves every formulation and switching law of
:class:`controllers.motion_force.MotionForceSMC`; the layout of ``data`` and what the
kernel guarantees are in :mod:`controllers.motion_force_kernel`.  The functions below are
the Python methods written over the packed array, operation for operation (the
comments name the method each follows).  Importing this module compiles them, or loads
them from numba's cache.

numba keys its cache on this file alone: the compiled kernel contains the layout
constants of :mod:`controllers.motion_force_kernel` and would not notice an edit of
that file.  After editing it, clear ``controllers/__pycache__/motion_force_kernel_compiled.*``
(or touch this file); tests/controllers/test_controllers_motion_force_kernel.py, which
compares the kernel with the Python methods, fails on a stale kernel.
"""

from __future__ import annotations

import math

import numba

from cosim.components.kernel import ADVANCE, compile_function, compile_kernel

from .motion_force_kernel import (
    AMP,
    EPS,
    INPUTS,
    K1,
    K2,
    KS1,
    KS2,
    L0,
    L1,
    LAMBDA,
    LAW,
    LAW_BOUNDARY_LAYER,
    LAW_LINEAR,
    LITERAL,
    M1H,
    M2H,
    N_INPUTS,
    N_OUTPUTS,
    OFF_CIRCLE,
    OK,
    RHO1,
    RHO2,
    SIZE,
    STARTED,
    TIME,
    TOL,
    WRONG_SIZES,
    G,
    R,
    Z,
)

__all__ = ["motion_force_kernel"]

# the position check is left to Python within this margin of the tolerance: numba's
# math.hypot is the C library's, Python's its own (both within 1 ulp)
_HYPOT_MARGIN = 8.9e-16


def _sat(x):
    """``motion_force._sat``."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


def _sgn(x):
    """``motion_force._sgn``."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _off_circle(d, q1, q2):
    """``MotionForceSMC._check_position`` (or within the margin of its tolerance)."""
    if not q1 > 0.0:
        return True
    r = d[R]
    return abs(math.hypot(q1, q2) - r) > d[TOL] - _HYPOT_MARGIN * r


def _outputs(d, x, out, t):
    """``MotionForceSMC._law_values`` with ``desired`` and ``_switching``."""
    q1, q2, dq1, dq2, lam = x[0], x[1], x[2], x[3], x[4]
    if _off_circle(d, q1, q2):
        return OFF_CIRCLE
    z = d[Z]
    # desired(t)
    r, amp = d[R], d[AMP]
    st, ct = math.sin(t), math.cos(t)
    ang = amp * st
    dang = amp * ct
    q2d = r * math.sin(ang)
    dq2d = r * math.cos(ang) * dang
    ddq2d = -r * math.sin(ang) * dang * dang - r * math.cos(ang) * amp * st
    lam_d = d[L0] + d[L1] * st
    # _law_values
    om1 = -q2 / q1
    om2 = -(r ** 2.0) / q1 ** 3.0
    ep, dep, dl = q2d - q2, dq2d - dq2, lam_d - lam
    lam_gain = d[LAMBDA]
    s1 = 2.0 * q1 * z
    s2 = lam_gain * ep + dep + 2.0 * q2 * z
    qr2_d = dq2d + lam_gain * ep + 2.0 * q2 * z
    qr1_dd = 2.0 * dq1 * z
    qr2_dd = ddq2d + lam_gain * dep + 2.0 * dq2 * z
    literal = d[LITERAL] != 0.0
    if literal:
        qr1_dd += 2.0 * q1 * dl
        qr2_dd += 2.0 * q2 * dl
    a = qr1_dd + om1 * qr2_dd + om2 * dq2 * qr2_d + d[G]
    # _switching
    proj1, proj2 = a * (s1 + om1 * s2), qr2_dd * s2
    law = int(d[LAW])
    if law == LAW_BOUNDARY_LAYER:
        eps = d[EPS]
        n1, n2 = abs(a) * math.sqrt(1.0 + om1 * om1), abs(qr2_dd)
        phi1 = d[RHO1] * _sat(proj1 / (eps * n1)) if n1 > 0.0 else 0.0
        phi2 = d[RHO2] * _sat(proj2 / (eps * n2)) if n2 > 0.0 else 0.0
        w1, w2 = d[K1] * _sat(s1 / eps), d[K2] * _sat(s2 / eps)
    else:
        phi1, phi2 = d[RHO1] * _sgn(proj1), d[RHO2] * _sgn(proj2)
        if law == LAW_LINEAR:
            w1, w2 = d[KS1] * s1, d[KS2] * s2
        else:
            w1, w2 = d[K1] * _sgn(s1), d[K2] * _sgn(s2)
    tb1 = w1 - 2.0 * q1 * lam + a * phi1
    tb2 = w2 + om1 * a * phi1 + qr2_dd * phi2
    if not literal:
        kappa = 2.0 * (q1 * q1 - q2 * q2) / q1
        tb1 += d[M1H] * kappa * dl
        tb2 += (om1 * d[M1H] * kappa + 2.0 * d[M2H] * q2) * dl
    out[0], out[1], out[2], out[3], out[4] = tb1, tb2 - om1 * tb1, ep, dep, dl
    out[5], out[6], out[7], out[8], out[9], out[10] = s1, s2, q2d, dq2d, lam_d, z
    for i in range(N_INPUTS):
        d[INPUTS + i] = x[i]
    d[TIME] = t
    return OK


def _advance(d, x, t, h):
    """``MotionForceSMC._advance``: ``z`` by the rectangle rule, ``lambda_m`` held."""
    e_lambda = (d[L0] + d[L1] * math.sin(t)) - x[4]
    d[Z] = d[Z] + h * e_lambda
    d[STARTED] = 1.0
    d[TIME] = t + h
    for i in range(N_INPUTS):
        d[INPUTS + i] = x[i]


def _run(d, x, out, t, h, action):
    if d.shape[0] < SIZE or x.shape[0] != N_INPUTS:
        return WRONG_SIZES
    if action == ADVANCE:
        _advance(d, x, t, h)
        return OK
    if out.shape[0] != N_OUTPUTS:
        return WRONG_SIZES
    return _outputs(d, x, out, t)


_sat = compile_function(_sat)
_sgn = compile_function(_sgn)
_off_circle = compile_function(_off_circle)
_outputs = compile_function(_outputs)
_advance = compile_function(_advance)
_run = compile_function(_run)


def _motion_force_kernel(data, n_data, inputs, n_inputs, outputs, n_outputs, t, h, action):
    return _run(numba.carray(data, n_data), numba.carray(inputs, n_inputs),
                numba.carray(outputs, n_outputs), t, h, action)


#: The kernel (a numba ``cfunc`` of :func:`cosim.components.kernel.kernel_signature`).
motion_force_kernel = compile_kernel(_motion_force_kernel)
