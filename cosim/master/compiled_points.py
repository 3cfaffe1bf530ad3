"""The compiled body of the master's loop: the points of one stretch in one numba function.

:func:`run_points` does at each point exactly what :meth:`cosim.master.loop.Stepper.run`
does (Gauss-Seidel), over flat arrays prepared by :mod:`cosim.master.compiled`, calling
the FMUs' C functions (``fmi2SetReal`` / ``fmi2GetReal`` / ``fmi2DoStep``, their FMI 3
counterparts) and the components' kernels (:mod:`cosim.kernel`) through their addresses
(:func:`call_c`: a C call through a pointer held in an integer array).  One compiled
function serves every plan, so numba compiles it once and caches the machine code on
disk (``cache=True``).

It stops at the first point where Python has to act and says why in ``status``
(:data:`DONE` ... :data:`ENDED_EARLY`); see :func:`run_points`.  Importing this module
imports numba.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["call_c", "run_points"]

# component kinds (column KIND of the component table)
FMU2, FMU3, KERNEL, TABLE = 0, 1, 2, 3
# columns of the component table (int64)
KIND, IN_OFF, N_IN, OUT_OFF, N_OUT, DECIM, N_DATA, CD_D, CD_OFF, N_COLS = range(10)
# columns of the address table (uint64): the FMU instance and value references, the
# kernel's data; the C functions (a kernel: F_GET = F_STEP = the kernel)
INST, VR_IN, VR_OUT, DATA, F_SET, F_GET, F_STEP, N_ADDRS = range(8)
# columns of the effect table (int64) and of its floats
E_INPUT, E_DELAY, E_BUF, E_SOURCE, E_QUANT, E_SAT = range(6)
Q_STEP, Q_LO, Q_HI = range(3)

# status[0]: why the stretch stopped; status[1]: the point; [2] component; [3] call;
# [4] the FMU status or kernel code; [5] rows written into the block.  [1..3] are
# written before each call too: the breadcrumb a supervisor reads after a crash
# (cosim.breadcrumbs; status and block are then in memory it shares)
DONE = 0          #: every point of the stretch done
RERUN = 1         #: a check or a kernel's outputs failed at the point: values and inputs
                  #: are as at its start; Python runs the point (and raises)
FMU_FAILED = 2    #: an FMU call returned Error/Discard/Fatal/...: Python raises
KERNEL_FAILED = 3  #: a kernel's advance returned an error code: Python raises
TERMINATED = 4    #: fmi3DoStep asked to terminate (lastSuccessfulTime in ``times[i]``)
ENDED_EARLY = 5   #: fmi3DoStep reported an event or an early return; the point is done
CALL_SET, CALL_GET, CALL_STEP = range(3)


@intrinsic
def call_c(typingctx, address, args):
    """``int32 f(*args)`` for the C function at ``address`` (an integer): the arguments'
    numba types are the C types (``uintp`` for pointers and sizes, ``int32``, ``float64``).
    """
    def codegen(context, builder, signature, llargs):
        argtypes = signature.args[1].types
        values = [builder.extract_value(llargs[1], k) for k in range(len(argtypes))]
        fnty = ir.FunctionType(ir.IntType(32), [context.get_value_type(t) for t in argtypes])
        return builder.call(builder.inttoptr(llargs[0], fnty.as_pointer()), values)

    return types.int32(address, args), codegen


def _njit(*signature):
    """``numba.njit(*signature, cache=True, nogil=True)``, compiled in memory where no
    cache folder is writable (as :func:`cosim.kernel.compile_function`).

    ``nogil``: the stretch runs without the GIL, as the Python loop's FMU calls do
    (ctypes releases it), so that the watchdog's and the signal handler's threads run
    while an FMU call hangs (they end the process after their grace time), and an FMU's
    log callback (a ctypes callback) takes the GIL itself."""
    def decorate(fn):
        try:
            return numba.njit(*signature, cache=True, nogil=True)(fn)
        except RuntimeError:
            return numba.njit(*signature, nogil=True)(fn)

    return decorate


@_njit("uintp(float64[::1], int64)")
def _address(a, k):
    """Address of ``a[k]`` (a float64 array)."""
    return a.ctypes.data + np.uintp(8 * k)


@_njit()
def _deliver(i, n, comps, addrs, V, U, src, effect_of, effects, qsr, ebuf):
    """Gather component ``i``'s inputs from ``V`` through the effects into ``U`` and set
    them (FMUs: the C call); returns the FMU status (0 for a kernel)."""
    off, m = comps[i, IN_OFF], comps[i, N_IN]
    for j in range(off, off + m):
        x = V[src[j]]
        e = effect_of[j]
        if e >= 0:
            d = effects[e, E_DELAY]
            if d > 0:
                x = ebuf[effects[e, E_BUF] + n % d]
            if effects[e, E_QUANT]:
                q = qsr[e, Q_STEP]
                x = q * np.rint(x / q)
            if effects[e, E_SAT]:
                lo, hi = qsr[e, Q_LO], qsr[e, Q_HI]
                x = lo if lo > x else x          # max(x, lo), as Python's max
                x = hi if hi < x else x          # min(x, hi)
        U[j] = x
    kind = comps[i, KIND]
    if m == 0 or kind == KERNEL:
        return 0
    if kind == FMU2:
        return call_c(addrs[i, F_SET], (addrs[i, INST], addrs[i, VR_IN], np.uintp(m),
                                        _address(U, off)))
    return call_c(addrs[i, F_SET], (addrs[i, INST], addrs[i, VR_IN], np.uintp(m),
                                    _address(U, off), np.uintp(m)))


@_njit()
def _outputs(i, t, out, out_off, comps, addrs, U):
    """Component ``i``'s outputs at ``t`` into ``out[out_off:]``: the FMU status or the
    kernel's code."""
    kind, m = comps[i, KIND], comps[i, N_OUT]
    if kind == FMU2:
        return call_c(addrs[i, F_GET], (addrs[i, INST], addrs[i, VR_OUT], np.uintp(m),
                                        _address(out, out_off)))
    if kind == FMU3:
        return call_c(addrs[i, F_GET], (addrs[i, INST], addrs[i, VR_OUT], np.uintp(m),
                                        _address(out, out_off), np.uintp(m)))
    return call_c(addrs[i, F_GET], (addrs[i, DATA], comps[i, N_DATA],
                                    _address(U, comps[i, IN_OFF]), comps[i, N_IN],
                                    _address(out, out_off), m, t, 0.0, np.int32(0)))


@_njit()
def _advance(i, t, h, comps, addrs, U, scratch, flags, times):
    """Step component ``i`` over ``[t, t + h]``: the FMU status or the kernel's code."""
    kind = comps[i, KIND]
    if kind == FMU2:
        return call_c(addrs[i, F_STEP], (addrs[i, INST], t, h, np.int32(1)))
    if kind == FMU3:
        f = flags.ctypes.data + np.uintp(4 * i)
        return call_c(addrs[i, F_STEP], (addrs[i, INST], t, h, np.int32(1), f,
                                         f + np.uintp(1), f + np.uintp(2), _address(times, i)))
    return call_c(addrs[i, F_STEP], (addrs[i, DATA], comps[i, N_DATA],
                                     _address(U, comps[i, IN_OFF]), comps[i, N_IN],
                                     _address(scratch, 0), comps[i, N_OUT], t, h, np.int32(1)))


@_njit("void(float64[::1], float64[::1])")
def _copy(a, b):
    """``b[:] = a`` (a loop: cheaper to compile than numba's slice assignment)."""
    for k in range(a.shape[0]):
        b[k] = a[k]


@_njit("int64(int64[::1], int64, int64, int64, int64, int64)")
def _stop(status, reason, n, i, call, code):
    status[0], status[1], status[2], status[3], status[4] = reason, n, i, call, code
    return reason


@_njit()
def run_points(first, last, N, t0, H, every, multirate, limit,
               comps, addrs, V, U, t_fmu, src, effect_of, effects, qsr, ebuf,
               program, late, delayed, cd_buf, cd_count, table, tab_slot, tab_owner,
               next_instant, sample_count, due, rec_out, rec_in, block, status, flags, times,
               V0, U0, scratch):
    """Exchange, record and step the points ``first..last`` (see the module docstring).

    The arrays are those of :class:`cosim.master.compiled.CompiledStepper` (changed in
    place: ``V``, ``U``, ``t_fmu``, ``ebuf``, ``cd_buf``, ``cd_count``, the multi-rate
    counters, ``block``; ``V0``, ``U0``, ``scratch`` are work arrays of the sizes of
    ``V``, ``U`` and the largest output count).  Returns why it stopped (:data:`DONE`
    ...); ``status`` holds ``[reason, point, component, call, FMU status or kernel code,
    rows in block]`` (``times[i]``: the lastSuccessfulTime of FMI 3 FMU ``i``).
    """
    K = comps.shape[0]
    n_out = comps[K - 1, OUT_OFF] + comps[K - 1, N_OUT]
    rows = 0
    status[5] = 0
    for n in range(first, last + 1):
        t = t0 + n * H
        _copy(V, V0)
        _copy(U, U0)
        if multirate:
            for i in range(K):
                due[i] = next_instant[i] == n
        # start_point: tabulated rows, computation-delayed components publish
        for c in range(tab_slot.shape[0]):
            if due[tab_owner[c]]:
                V[tab_slot[c]] = table[n, c]
        for i in delayed:
            if due[i]:
                at = comps[i, CD_OFF] + (cd_count[i] % comps[i, CD_D]) * comps[i, N_OUT]
                for k in range(comps[i, N_OUT]):
                    V[comps[i, OUT_OFF] + k] = cd_buf[at + k]
        # exchange: the Gauss-Seidel program
        for k in range(program.shape[0]):
            i = program[k, 0]
            if not due[i]:
                continue
            status[1], status[2] = n, i  # the breadcrumb (cosim.breadcrumbs)
            if program[k, 1]:
                status[3] = CALL_SET
                s = _deliver(i, n, comps, addrs, V, U, src, effect_of, effects, qsr, ebuf)
                if s > 1:
                    return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
            status[3] = CALL_GET
            s = _outputs(i, t, V, comps[i, OUT_OFF], comps, addrs, U)
            if comps[i, KIND] == KERNEL and s != 0:
                _copy(V0, V)
                _copy(U0, U)
                return _stop(status, RERUN, n, i, CALL_GET, s)
            if s > 1:
                return _stop(status, FMU_FAILED, n, i, CALL_GET, s)
        # check_outputs: Python raises the error when it runs the point
        for k in range(n_out):
            x = V[k]
            if not math.isfinite(x) or abs(x) > limit:
                _copy(V0, V)
                _copy(U0, U)
                return _stop(status, RERUN, n, -1, -1, 0)
        # late delivery
        for i in late:
            if due[i]:
                status[1], status[2], status[3] = n, i, CALL_SET
                s = _deliver(i, n, comps, addrs, V, U, src, effect_of, effects, qsr, ebuf)
                if s > 1:
                    return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
        # compute_delayed: into the ring buffers (all evaluated before any is kept)
        for i in delayed:
            if due[i]:
                at = comps[i, CD_OFF] + (cd_count[i] % comps[i, CD_D]) * comps[i, N_OUT]
                status[1], status[2], status[3] = n, i, CALL_GET
                s = _outputs(i, t, scratch, np.int64(0), comps, addrs, U)
                if comps[i, KIND] == KERNEL and s != 0:
                    _copy(V0, V)
                    _copy(U0, U)
                    return _stop(status, RERUN, n, i, CALL_GET, s)
                if s > 1:
                    return _stop(status, FMU_FAILED, n, i, CALL_GET, s)
                for k in range(comps[i, N_OUT]):
                    cd_buf[at + k] = scratch[k]
                cd_count[i] += 1
        # commit_effects: the delay lines
        for e in range(effects.shape[0]):
            d = effects[e, E_DELAY]
            if d > 0:
                ebuf[effects[e, E_BUF] + n % d] = V[effects[e, E_SOURCE]]
        # record
        if n % every == 0:
            block[rows, 0] = t
            for c in range(rec_out.shape[0]):
                block[rows, c + 1] = V[rec_out[c]] if rec_out[c] >= 0 else U[rec_in[c]]
            rows += 1
            status[5] = rows
        if n == N:
            break
        # step_due
        early = False
        for i in range(K):
            if multirate:
                if not due[i]:
                    continue
                sample_count[i] += 1
                n_next = sample_count[i] * comps[i, DECIM]
                next_instant[i] = n_next
                if n_next > N or comps[i, KIND] == TABLE:
                    continue
                h = (t0 + n_next * H) - t
            elif comps[i, KIND] == TABLE:
                continue
            else:
                h = (t0 + (n + 1) * H) - t
            status[1], status[2], status[3] = n, i, CALL_STEP
            s = _advance(i, t, h, comps, addrs, U, scratch, flags, times)
            kind = comps[i, KIND]
            if kind == KERNEL:
                if s != 0:
                    return _stop(status, KERNEL_FAILED, n, i, CALL_STEP, s)
                continue
            if s > 1:
                return _stop(status, FMU_FAILED, n, i, CALL_STEP, s)
            if kind == FMU3:
                if flags[4 * i + 1]:
                    return _stop(status, TERMINATED, n, i, CALL_STEP, s)
                early = early or flags[4 * i] != 0 or flags[4 * i + 2] != 0
            t_fmu[i] = t + h
        if early:
            return _stop(status, ENDED_EARLY, n, -1, -1, 0)
    return _stop(status, DONE, last, -1, -1, 0)
