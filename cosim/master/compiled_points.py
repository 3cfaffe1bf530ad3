"""The compiled body of the master's loop: the points of one stretch in one numba function.

:func:`run_points` does at each point exactly what :meth:`cosim.master.loop.Stepper.run`
does (Gauss-Seidel), over flat arrays prepared by :mod:`cosim.master.compiled`, calling
the FMUs' C functions (``fmi2SetReal`` / ``fmi2GetReal`` / ``fmi2DoStep``, their FMI 3
counterparts) and the components' kernels (:mod:`cosim.kernel`) through their addresses
(:func:`call_c`: a C call through a pointer held in an integer array).  One compiled
function serves every plan, so numba compiles it once and caches the machine code on
disk (``cache=True``).

Algebraic loops are solved in it (:func:`_solve_loop`: the Python solver's
tolerance and iteration limit, a Jacobian kept from point to point and updated by
Broyden's secant rule, no SVD); where that does not converge the point is run in
Python, whose solver decides.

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
# columns of the loop table (int64): one row per algebraic loop (a program entry
# -1 - L solves loop L): its members and tears in the flat tables, the offset of its
# kept Jacobian in ``memory`` (``memory[off]`` 1.0 when kept, then n x n row-major)
L_MEMBERS, L_N_MEMBERS, L_TEARS, L_N_TEARS, L_MEMORY, L_N_COLS = range(6)
# columns of the tear table (int64): destination component, its input's index in U,
# the source slot in V
T_COMP, T_INPUT, T_SOURCE = range(3)
# loop_stats: loop solves, Newton steps, forward-difference Jacobians, evaluations of
# the loop's members
S_SOLVES, S_STEPS, S_JACOBIANS, S_EVALUATIONS = range(4)
#: A pivot below this times the largest entry of the Jacobian is singular.
SINGULAR = 1e-14
_SQRT_EPS = math.sqrt(np.finfo(np.float64).eps)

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
def _effect(e, n, x, effects, qsr, ebuf):
    """The value ``x`` through effect ``e`` at point ``n`` (``e < 0``: none)."""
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
    return x


@_njit()
def _gather(i, n, comps, V, U, src, effect_of, effects, qsr, ebuf):
    """Gather component ``i``'s inputs from ``V`` through the effects into ``U``."""
    off, m = comps[i, IN_OFF], comps[i, N_IN]
    for j in range(off, off + m):
        U[j] = _effect(effect_of[j], n, V[src[j]], effects, qsr, ebuf)


@_njit()
def _set(i, comps, addrs, U):
    """Set component ``i``'s inputs ``U`` (FMUs: the C call); the FMU status (0 for a
    kernel, which reads ``U`` when called)."""
    off, m = comps[i, IN_OFF], comps[i, N_IN]
    kind = comps[i, KIND]
    if m == 0 or kind == KERNEL:
        return 0
    if kind == FMU2:
        return call_c(addrs[i, F_SET], (addrs[i, INST], addrs[i, VR_IN], np.uintp(m),
                                        _address(U, off)))
    return call_c(addrs[i, F_SET], (addrs[i, INST], addrs[i, VR_IN], np.uintp(m),
                                    _address(U, off), np.uintp(m)))


@_njit()
def _deliver(i, n, comps, addrs, V, U, src, effect_of, effects, qsr, ebuf):
    """Gather component ``i``'s inputs from ``V`` through the effects into ``U`` and set
    them (FMUs: the C call); returns the FMU status (0 for a kernel)."""
    _gather(i, n, comps, V, U, src, effect_of, effects, qsr, ebuf)
    return _set(i, comps, addrs, U)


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


@_njit()
def _loop_map(L, x, out, n, t, solver, comps, addrs, V, U, src, effect_of, effects, qsr,
              ebuf, due):
    """``g(x)`` of loop ``L`` (``Stepper.solve_loop``'s ``delivered``): its due members
    get their inputs from ``V``, the tears' inputs from ``x``, and are evaluated; ``out``
    = what the tears' connections then deliver.  False if a call failed."""
    loops, members, tears, calls, stats = solver[0], solver[1], solver[2], solver[6], solver[5]
    t_off, n_t = loops[L, L_TEARS], loops[L, L_N_TEARS]
    for a in range(loops[L, L_MEMBERS], loops[L, L_MEMBERS] + loops[L, L_N_MEMBERS]):
        i = members[a]
        if not due[i]:
            continue
        _gather(i, n, comps, V, U, src, effect_of, effects, qsr, ebuf)
        for q in range(t_off, t_off + n_t):
            if tears[q, T_COMP] == i:
                U[tears[q, T_INPUT]] = x[q - t_off]
        if _set(i, comps, addrs, U) > 1:
            return False
        s = _outputs(i, t, V, comps[i, OUT_OFF], comps, addrs, U)
        calls[i] += 1
        if s > 1 or (comps[i, KIND] == KERNEL and s != 0):
            return False
    stats[S_EVALUATIONS] += 1
    for q in range(n_t):
        j = tears[t_off + q, T_INPUT]
        out[q] = _effect(effect_of[j], n, V[tears[t_off + q, T_SOURCE]], effects, qsr, ebuf)
    return True


@_njit()
def _residual(x, g, r):
    """``r = g - x``; its max norm, or -1.0 if a value is not finite."""
    res = 0.0
    for q in range(x.shape[0]):
        r[q] = g[q] - x[q]
        a = abs(r[q])
        if not math.isfinite(a):
            return -1.0
        if a > res:
            res = a
    return res


@_njit()
def _solve_linear(J, r, dx, A):
    """``dx = -J^-1 r`` by Gaussian elimination with partial pivoting (``J`` row-major,
    copied into ``A``); False when ``J`` is singular (a pivot below :data:`SINGULAR`
    times its largest entry) or not finite."""
    m = r.shape[0]
    scale = 0.0
    for k in range(m * m):
        A[k] = J[k]
        a = abs(J[k])
        if not math.isfinite(a):
            return False
        if a > scale:
            scale = a
    for q in range(m):
        dx[q] = -r[q]
    for c in range(m):
        p = c
        for q in range(c + 1, m):
            if abs(A[q * m + c]) > abs(A[p * m + c]):
                p = q
        if not abs(A[p * m + c]) > SINGULAR * scale:
            return False
        if p != c:
            for k in range(m):
                A[c * m + k], A[p * m + k] = A[p * m + k], A[c * m + k]
            dx[c], dx[p] = dx[p], dx[c]
        for q in range(c + 1, m):
            f = A[q * m + c] / A[c * m + c]
            for k in range(c, m):
                A[q * m + k] -= f * A[c * m + k]
            dx[q] -= f * dx[c]
    for c in range(m - 1, -1, -1):
        v = dx[c]
        for k in range(c + 1, m):
            v -= A[c * m + k] * dx[k]
        dx[c] = v / A[c * m + c]
    return True


@_njit()
def _solve_loop(L, n, t, solver, comps, addrs, V, U, src, effect_of, effects, qsr, ebuf,
                due):
    """Solve loop ``L`` at point ``n``: ``g(x) = x`` to ``max |g(x) - x| <= tol`` within
    ``max_iterations`` steps (the Python loop's criteria), from the tears' current
    inputs; on success the members are evaluated at the solution.  False when it does
    not converge or a call fails: the caller then has the point run in Python, whose
    solver decides (and raises its :class:`~cosim.errors.LoopNotConverged`).

    The Jacobian of ``r(x) = g(x) - x`` is kept from point to point (``memory``):
    forward differences (step ``sqrt(eps) max(1, |x_j|)``, as the Python solver) where
    none is kept, then Broyden's rank-one update after every step; a step of a kept
    Jacobian that does not halve ``max |r|`` is dropped and the Jacobian computed anew
    at the current iterate."""
    loops, tears, memory, work, stats = solver[0], solver[2], solver[3], solver[4], solver[5]
    tol, max_iterations = solver[7], solver[8]
    m = loops[L, L_N_TEARS]
    x, r, xn, rn, dx, g = (work[0:m], work[m:2 * m], work[2 * m:3 * m], work[3 * m:4 * m],
                           work[4 * m:5 * m], work[5 * m:6 * m])
    A = work[6 * m:6 * m + m * m]
    mo = loops[L, L_MEMORY]
    J = memory[mo + 1:mo + 1 + m * m]
    for q in range(m):
        x[q] = U[tears[loops[L, L_TEARS] + q, T_INPUT]]
    stats[S_SOLVES] += 1
    if not _loop_map(L, x, g, n, t, solver, comps, addrs, V, U, src, effect_of, effects,
                     qsr, ebuf, due):
        return False
    res = _residual(x, g, r)
    fresh = False
    steps = 0
    while res > tol:
        if res < 0.0 or steps == max_iterations:
            return False
        if memory[mo] == 0.0:  # forward differences at x
            for c in range(m):
                for q in range(m):
                    xn[q] = x[q]
                h = _SQRT_EPS * max(1.0, abs(x[c]))
                xn[c] += h
                if not _loop_map(L, xn, g, n, t, solver, comps, addrs, V, U, src,
                                 effect_of, effects, qsr, ebuf, due):
                    return False
                for q in range(m):
                    J[q * m + c] = ((g[q] - xn[q]) - r[q]) / h
            memory[mo] = 1.0
            stats[S_JACOBIANS] += 1
            fresh = True
        if not _solve_linear(J, r, dx, A):
            if fresh:
                return False  # singular: the Python solver says so
            memory[mo] = 0.0
            continue
        for q in range(m):
            xn[q] = x[q] + dx[q]
        if not _loop_map(L, xn, g, n, t, solver, comps, addrs, V, U, src, effect_of,
                         effects, qsr, ebuf, due):
            return False
        steps += 1
        stats[S_STEPS] += 1
        res_n = _residual(xn, g, rn)
        if not fresh and not (0.0 <= res_n and (res_n <= tol or res_n <= 0.5 * res)):
            memory[mo] = 0.0  # the kept Jacobian did not contract: anew at x
            continue
        if res_n < 0.0:
            return False
        dd = 0.0
        for q in range(m):
            dd += dx[q] * dx[q]
        if dd > 0.0:  # Broyden: J += (dr - J dx) dx^T / (dx . dx)
            for q in range(m):
                v = rn[q] - r[q]
                for k in range(m):
                    v -= J[q * m + k] * dx[k]
                v /= dd
                for k in range(m):
                    J[q * m + k] += v * dx[k]
        for q in range(m):
            x[q], r[q] = xn[q], rn[q]
        res = res_n
        fresh = False
    return True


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
               V0, U0, scratch, solver):
    """Exchange, record and step the points ``first..last`` (see the module docstring).

    The arrays are those of :class:`cosim.master.compiled.CompiledStepper` (changed in
    place: ``V``, ``U``, ``t_fmu``, ``ebuf``, ``cd_buf``, ``cd_count``, the multi-rate
    counters, ``block``; ``V0``, ``U0``, ``scratch`` are work arrays of the sizes of
    ``V``, ``U`` and the largest output count; ``solver`` is the tuple ``(loops,
    loop_members, loop_tears, memory, work, loop_stats, calls, tolerance,
    max_iterations)`` of the algebraic loops, see :func:`_solve_loop`, ``calls`` the
    evaluations per component).  Returns why it stopped (:data:`DONE`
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
            if i < 0:  # an algebraic loop: solved, or the point is run in Python
                if not _solve_loop(-1 - i, n, t, solver, comps, addrs, V, U, src, effect_of,
                                   effects, qsr, ebuf, due):
                    _copy(V0, V)
                    _copy(U0, U)
                    return _stop(status, RERUN, n, -1, -1, 0)
                continue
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
            solver[6][i] += 1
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
                solver[6][i] += 1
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
