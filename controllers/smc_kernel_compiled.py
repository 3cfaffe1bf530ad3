"""The compiled sliding-mode kernel (imports numba: imported by
:func:`controllers.smc_kernel.compiled_kernel` only).

One ``cfunc`` of :func:`cosim.components.kernel.kernel_signature`, :data:`smc_kernel`, serves the
classical SMC and both attenuators (``data[MODE]``); the layout of ``data`` and what the
kernel guarantees are in :mod:`controllers.smc_kernel`.  The functions below are the
Python methods of :class:`controllers.smc.SlidingModeController` and
:class:`controllers.smc_hinf.SMCHinfController` written over the packed array, operation
for operation (the comments name the method each follows).  Importing this module
compiles them, or loads them from numba's cache.

numba keys its cache on this file alone: the compiled kernel contains
:func:`controllers.filter_kernel.integrate_sample` and the layout constants of
:mod:`controllers.smc_kernel`, and would not notice an edit of those files.  After
editing them, clear ``controllers/__pycache__/smc_kernel_compiled.*`` (or touch this
file); tests/controllers/test_controllers_kernels.py, which compares the kernel with
the Python methods, fails on a stale kernel.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cosim.components.kernel import ADVANCE, compile_function, compile_kernel

from .filter_kernel import integrate_sample
from .smc_kernel import (
    ATTENUATOR_NONE,
    ATTENUATOR_OUTPUT,
    ATTENUATOR_STATE,
    BETA,
    DELTA_OFFSET,
    ETA_A,
    ETA_B,
    FILTER,
    FILTER_EULER,
    FILTER_H,
    FILTER_RADIUS,
    FILTER_SUBSTEPS,
    GAIN,
    H_PREV,
    I1,
    I5,
    INPUTS,
    INV_PHI,
    LAM,
    LAW_Q,
    LAW_S,
    LAW_U,
    LAW_UINF,
    LAW_VALID,
    M1,
    MODE,
    N_INPUTS,
    N_OUTPUTS,
    OK,
    Q2_PREV,
    Q6_PREV,
    S0,
    SAT,
    SIGMA01,
    SIZE_NONE,
    SIZE_OUTPUT,
    SIZE_STATE,
    STARTED,
    TRAPEZOIDAL,
    WORK,
    WRONG_SIZES,
    XD1,
    XD2,
    XI,
    ZETA,
    C,
    K,
)

__all__ = ["smc_kernel"]

_integrate_sample = compile_function(integrate_sample)
_CONSTANTS_N, _CONSTANTS_DT = FILTER + 80, FILTER + 81  # n, dt in filter_kernel's constants


def _same_inputs(d, x):
    """Whether ``x`` equals, bit for bit, the inputs the kept law was computed for."""
    if d[LAW_VALID] == 0.0:
        return False
    for i in range(x.shape[0]):
        a, b = x[i], d[INPUTS + i]
        if not (a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))):
            return False
    return True


def _law(d, x):
    """``SlidingModeController._control`` (with ``_coordinates`` and ``_u_inf``): the
    law for the inputs ``x`` and the committed state, kept in ``d``."""
    x1, v1, fd1, x2, v2, fd2 = x[0], x[1], x[2], x[3], x[4], x[5]
    q2 = x1 - d[XD1]
    q6 = x2 - d[XD2]
    q1, q5 = d[I1], d[I5]
    started = d[STARTED] != 0.0
    if d[TRAPEZOIDAL] != 0.0 and started:
        hh = 0.5 * d[H_PREV]
        q1 += hh * (d[Q2_PREV] + q2)
        q5 += hh * (d[Q6_PREV] + q6)
    zeta = d[ZETA] if started else q2 + v1 + q5 + q6 - d[S0]
    s = q2 + v1 + q5 + q6 - zeta
    if d[SAT] == 0.0:
        sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    else:  # min(1.0, max(-1.0, s * (1 / phi))) as Python's min and max pick
        sw = s * d[INV_PHI]
        if not sw > -1.0:
            sw = -1.0
        if not sw < 1.0:
            sw = 1.0
    mode = int(d[MODE])
    if mode == ATTENUATOR_NONE:
        u_inf = 0.0
    elif mode == ATTENUATOR_STATE:
        g = GAIN
        u_inf = -(d[g] * q1 + d[g + 1] * q2 + d[g + 2] * v1 + d[g + 3] * fd1
                  + d[g + 4] * q5 + d[g + 5] * q6 + d[g + 6] * v2 + d[g + 7] * fd2)
    else:  # -g2^T P xi through BLAS, as numpy's gain @ xi (see smc_kernel's notes)
        u_inf = -np.dot(d[GAIN:GAIN + 8], d[XI:XI + 8])
    delta = x1 - x2 + d[DELTA_OFFSET]
    f_c = d[K] * (delta + d[ETA_A] * math.tanh(d[ETA_B] * delta / d[C]))
    u = (d[SIGMA01] * v1 + fd1 + f_c
         + d[M1] * (-v1 - q6 - v2 + u_inf - d[LAM] * s - d[BETA] * sw))
    for i in range(x.shape[0]):
        d[INPUTS + i] = x[i]
    d[LAW_Q], d[LAW_Q + 1], d[LAW_Q + 2], d[LAW_Q + 3] = q1, q2, v1, fd1
    d[LAW_Q + 4], d[LAW_Q + 5], d[LAW_Q + 6], d[LAW_Q + 7] = q5, q6, v2, fd2
    d[LAW_Q + 8] = zeta
    d[LAW_S], d[LAW_UINF], d[LAW_U] = s, u_inf, u
    d[LAW_VALID] = 1.0


def _outputs(d, x, out):
    """``SlidingModeController._output_values`` (and ``SMCHinfController._extra_values``)."""
    if not _same_inputs(d, x):
        _law(d, x)
    out[0], out[1], out[2], out[3] = d[LAW_U], d[LAW_S], d[LAW_UINF], d[LAW_Q + 8]
    out[4], out[5], out[6] = d[LAW_Q], d[LAW_Q + 1], d[LAW_Q + 4]
    out[7], out[8] = d[LAW_Q + 5], d[LAW_Q + 6]
    if int(d[MODE]) == ATTENUATOR_OUTPUT:
        for i in range(8):
            out[9 + i] = d[XI + i]


def _filter_substeps(d, h):
    """``SMCHinfController._count_substeps``."""
    n = d[FILTER_SUBSTEPS]
    if n > 0.0:
        return n
    if d[FILTER_EULER] != 0.0:
        return 1.0
    return float(max(1, math.ceil(h * d[FILTER_RADIUS] / 0.5)))


def _advance_filter(d, x, h):
    """``SMCHinfController._advance_extra``: the filter over the sample, ``y`` held."""
    y1 = x[0] + x[6] - d[XD1]
    y2 = x[3] + x[7] - d[XD2]
    if h != d[FILTER_H]:
        d[FILTER_H] = h
        n = _filter_substeps(d, h)
        d[_CONSTANTS_N] = n
        d[_CONSTANTS_DT] = h / n
    _integrate_sample(d[FILTER:WORK], d[XI:XI + 8], d[WORK:SIZE_OUTPUT], y1, y2)


def _advance(d, x, h):
    """``SlidingModeController._advance``: commit the sample ``[t, t + h]``."""
    if not _same_inputs(d, x):
        _law(d, x)
    if int(d[MODE]) == ATTENUATOR_OUTPUT:
        _advance_filter(d, x, h)
    if d[TRAPEZOIDAL] != 0.0:
        d[I1], d[I5] = d[LAW_Q], d[LAW_Q + 4]
        d[Q2_PREV], d[Q6_PREV], d[H_PREV] = d[LAW_Q + 1], d[LAW_Q + 5], h
    else:
        d[I1] = d[LAW_Q] + h * d[LAW_Q + 1]
        d[I5] = d[LAW_Q + 4] + h * d[LAW_Q + 5]
    d[ZETA] = d[LAW_Q + 8] + h * d[LAW_UINF]
    d[STARTED] = 1.0
    d[LAW_VALID] = 0.0  # the state changed


def _sizes_ok(d, n_inputs, n_outputs):
    if d.shape[0] < SIZE_NONE:
        return False
    mode = int(d[MODE])
    size = SIZE_NONE if mode == ATTENUATOR_NONE else (
        SIZE_STATE if mode == ATTENUATOR_STATE else SIZE_OUTPUT)
    return d.shape[0] >= size and n_inputs == d[N_INPUTS] and n_outputs == d[N_OUTPUTS]


def _run(d, x, out, h, action):
    if not _sizes_ok(d, x.shape[0], out.shape[0]):
        return WRONG_SIZES
    if action == ADVANCE:
        _advance(d, x, h)
    else:
        _outputs(d, x, out)
    return OK


_same_inputs = compile_function(_same_inputs)
_law = compile_function(_law)
_outputs = compile_function(_outputs)
_filter_substeps = compile_function(_filter_substeps)
_advance_filter = compile_function(_advance_filter)
_advance = compile_function(_advance)
_sizes_ok = compile_function(_sizes_ok)
_run = compile_function(_run)


def _smc_kernel(data, n_data, inputs, n_inputs, outputs, n_outputs, t, h, action):
    return _run(numba.carray(data, n_data), numba.carray(inputs, n_inputs),
                numba.carray(outputs, n_outputs), h, action)


#: The kernel (a numba ``cfunc`` of :func:`cosim.components.kernel.kernel_signature`).
smc_kernel = compile_kernel(_smc_kernel)
