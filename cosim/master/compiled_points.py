"""The compiled body of the master's loop: the points of one stretch in one numba function.

:func:`run_points` does at each point what :mod:`cosim.master.loop` describes, the
one implementation of the step (Gauss-Seidel; Jacobi, whose program evaluates every
component without setting its inputs, after the start rounds of ``t0``
(:func:`_jacobi_start`), and whose late receivers are every component with inputs),
over flat arrays prepared by :mod:`cosim.master.compiled`, calling
the FMUs' C functions (``fmi2SetReal`` / ``fmi2GetReal`` / ``fmi2DoStep``, their FMI 3
counterparts) and the components' kernels (:mod:`cosim.components.kernel`) through their addresses
(:func:`call_c`: a C call through a pointer held in an integer array).  One compiled
function serves every plan, so numba compiles it once and caches the machine code on
disk (``cache=True``).

Algebraic loops are solved in it (:func:`_solve_loop`: the Python solver's
tolerance and iteration limit, a Jacobian kept from point to point and updated by
Broyden's secant rule, no SVD); where that does not converge, Python's solver
(:func:`cosim.master.loops.solve_loop`) decides, with the same loop map
(:func:`loop_map`), and the point is run again with its solution.

It stops at the first point where Python has to act and says why in ``status``
(:data:`DONE` ... :data:`ENDED_EARLY`); see :func:`run_points`.  Importing this module
imports numba where it is enabled (:func:`cosim.components.kernel.numba_enabled`);
where it is not, and in the copy :mod:`cosim.master.interpreted_points` loads, the same
functions run as plain Python (the interpreted engine), calling the same C addresses
through ctypes (:func:`_call_c_interpreted`).
"""

from __future__ import annotations

import ctypes
import math
import weakref
from typing import Any

import numpy as np

from cosim.components.kernel import numba_enabled

#: True in the interpreted copy of this module (:mod:`cosim.master.interpreted_points`
#: loads it with ``INTERPRETED = True`` set first), and where numba is not enabled:
#: the functions stay plain Python and :func:`call_c` calls through ctypes.
INTERPRETED: bool = bool(globals().get("INTERPRETED", False)) or not numba_enabled()

__all__ = ["call_c", "run_points", "loop_map"]

# component kinds (column KIND of the component table); CALLBACK: a Python component
# called through a C callback of the kernel's signature (cosim.components.callback)
FMU2, FMU3, KERNEL, TABLE, CALLBACK = 0, 1, 2, 3, 4
#: ``action`` of a callback's set-inputs and set-time calls
#: (cosim.components.callback.SET_INPUTS, TIME)
SET_INPUTS, TIME = 2, 3
# columns of the component table (int64)
# (TIMED: the component's row in the timing table, JITTER: its row in the jitter
# draws; -1: none; SET_TIME: 1 for a callback told the time of its instants; ABORT: set
# to 1 by Python where a callback's exception was swallowed on its way out, a signal's
# or a timeout's raised as the callback was entered: its call has then failed)
KIND, IN_OFF, N_IN, OUT_OFF, N_OUT, DECIM, N_DATA, CD_D, CD_OFF, TIMED, JITTER, SET_TIME, \
    ABORT, N_COLS = range(14)
#: What a callback's call returns when the component raised (callback.FAILED)
CALLBACK_FAILED = 3
# columns of the address table (uint64): the FMU instance and value references, the
# kernel's data; the C functions (a kernel: F_GET = F_STEP = the kernel)
INST, VR_IN, VR_OUT, DATA, F_SET, F_GET, F_STEP, N_ADDRS = range(8)
# columns of the effect table (int64) and of its floats; the effects' tuple ``fx`` is
# ``(effects, qsr, ebuf, draws, noise_at, noise)``: the tables, the delay lines, the
# standard normal draws of each noisy connection in the order its generator gives them
# (row E_NOISE, drawn in Python for the stretch), per noisy connection ``[point of the
# current draw, draws used]`` and the current noise value (``EffectChain``'s state)
E_INPUT, E_DELAY, E_BUF, E_SOURCE, E_QUANT, E_SAT, E_NOISE, E_ROUND, E_N_COLS = range(9)
Q_STEP, Q_LO, Q_HI, Q_STD = range(4)
# columns of the loop table (int64): one row per algebraic loop (a program entry
# -1 - L solves loop L): its members and tears in the flat tables, the offset of its
# kept Jacobian in ``memory`` (``memory[off]`` 1.0 when kept, then n x n row-major)
L_MEMBERS, L_N_MEMBERS, L_TEARS, L_N_TEARS, L_MEMORY, L_N_COLS = range(6)
# columns of the tear table (int64): destination component, its input's index in U,
# the source slot in V
T_COMP, T_INPUT, T_SOURCE = range(3)
# The timing models' tuple ``tm`` (:mod:`cosim.timing`: the per-sample schedules drawn
# before the run, :class:`cosim.timing.SampleSchedule`) is ``(tab, samples, events,
# event_time, receivers, next_event, outputs, held, next_event0, work_time, work_event,
# reached, is_receiver, split_t, jitter_draws, jitter_used)``: per timed component a row
# of ``tab`` (columns TM_*), per sample ``samples`` (point, lost), per actuation event
# ``events`` (sample, point, split, zero) and ``event_time``, the receivers of each
# component's outputs; the state: the next event of each component, the outputs
# computed at each sample (``n_samples x n_out`` row-major per component), the inputs
# held for a lost measurement; work arrays (``next_event0``: the next events at the
# point's start, put back for a re-run; the split step's events, the receivers' times
# and marks; ``split_t[0]``: the start of the split step in progress, NaN outside one);
# the sample-time jitter draws (``Generator.integers(0, J + 1)``, drawn in Python for
# the stretch) of each jittered component and how many are used.
TM_COMP, TM_S_OFF, TM_N_S, TM_EV_OFF, TM_N_EV, TM_OUT, TM_HELD, TM_RECV, TM_N_RECV, \
    TM_ZERO, TM_N_COLS = range(11)
EV_SAMPLE, EV_POINT, EV_SPLIT, EV_ZERO = range(4)
# loop_stats: loop solves, Newton steps, forward-difference Jacobians, evaluations of
# the loop's members
S_SOLVES, S_STEPS, S_JACOBIANS, S_EVALUATIONS = range(4)
#: A pivot below this times the largest entry of the Jacobian is singular.
SINGULAR = 1e-14
_SQRT_EPS = math.sqrt(np.finfo(np.float64).eps)

# status[0]: why the stretch stopped; status[1]: the point; [2] component; [3] call;
# [4] the FMU status or kernel code; [5] rows written into the block.  [1..3] are
# written before each call too: the breadcrumb a supervisor reads after a crash
# (cosim.process.breadcrumbs; status and block are then in memory it shares)
DONE = 0          #: every point of the stretch done
LOOP_FAILED = 1   #: the loop solver did not converge for loop ``status[2]``: the values
                  #: are as the loop stage began (its tears' inputs too); Python's solver
                  #: decides (:data:`cosim.master.loops.solve_loop`, with :func:`loop_map`)
FMU_FAILED = 2    #: an FMU call returned Error/Discard/Fatal/...: Python raises
KERNEL_FAILED = 3  #: a kernel's advance returned an error code: Python raises
TERMINATED = 4    #: fmi3DoStep asked to terminate (lastSuccessfulTime in ``times[i]``)
ENDED_EARLY = 5   #: fmi3DoStep reported an event or an early return; the point is done
CHECK_FAILED = 6  #: an output is not finite or beyond the divergence limit: Python raises
KERNEL_OUTPUTS = 7  #: a kernel refused its inputs (its OUTPUTS code): the component's
                    #: own ``evaluate`` is called in Python with them (and raises)
CALL_SET, CALL_GET, CALL_STEP, CALL_TIME = range(4)


#: ctypes types of :func:`call_c`'s arguments by their Python / numpy type (the C types
#: the compiled loop passes: pointers and sizes as ``uintp``, ``int64``, ``int32``,
#: ``float64``).
_C_TYPES: dict[type, Any] = {
    np.uint64: ctypes.c_uint64, np.int64: ctypes.c_int64, int: ctypes.c_int64,
    np.int32: ctypes.c_int32, float: ctypes.c_double, np.float64: ctypes.c_double}
#: The ctypes function of each (address, argument types) called so far.
_C_FUNCTIONS: dict[tuple[Any, ...], Any] = {}


def _call_c_interpreted(address: Any, args: tuple[Any, ...]) -> int:
    """``int32 f(*args)`` for the C function at ``address``, through ctypes: the
    interpreted counterpart of the compiled intrinsic (the same C types, from the
    arguments' Python / numpy types; the function type kept per address and types)."""
    key = (address, *map(type, args))
    f = _C_FUNCTIONS.get(key)
    if f is None:
        kinds = [_C_TYPES[k] for k in key[1:]]
        f = _C_FUNCTIONS[key] = ctypes.CFUNCTYPE(ctypes.c_int32, *kinds)(int(address))
    return f(*args)


#: The base address of each array :func:`_address` was asked for (by ``id``, with a weak
#: reference that tells a live array from a new one at a freed one's ``id``).
_BASES: dict[int, tuple[Any, int]] = {}


def _address_interpreted(a: np.ndarray, k: int) -> int:
    """Address of ``a[k]`` (a float64 array): its base address kept per array
    (``a.ctypes.data`` costs a microsecond a call)."""
    kept = _BASES.get(id(a))
    if kept is None or kept[0]() is not a:
        if len(_BASES) > 4096:
            _BASES.clear()
        kept = _BASES[id(a)] = (weakref.ref(a), a.ctypes.data)
    return kept[1] + 8 * int(k)


if INTERPRETED:
    call_c: Any = _call_c_interpreted
else:
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def call_c(typingctx, address, args):
        """``int32 f(*args)`` for the C function at ``address`` (an integer): the
        arguments' numba types are the C types (``uintp`` for pointers and sizes,
        ``int32``, ``float64``)."""
        def codegen(context, builder, signature, llargs):
            argtypes = signature.args[1].types
            values = [builder.extract_value(llargs[1], k) for k in range(len(argtypes))]
            fnty = ir.FunctionType(ir.IntType(32), [context.get_value_type(t)
                                                    for t in argtypes])
            return builder.call(builder.inttoptr(llargs[0], fnty.as_pointer()), values)

        return types.int32(address, args), codegen


def _njit(*signature):
    """``numba.njit(*signature, cache=True, nogil=True)``, compiled in memory where no
    cache folder is writable (as :func:`cosim.components.kernel.compile_function`); the
    function itself where :data:`INTERPRETED`.

    ``nogil``: the stretch runs without the GIL, as the Python loop's FMU calls do
    (ctypes releases it), so that the watchdog's and the signal handler's threads run
    while an FMU call hangs (they end the process after their grace time), and an FMU's
    log callback (a ctypes callback) takes the GIL itself."""
    def decorate(fn):
        if INTERPRETED:
            return fn
        import numba

        try:
            return numba.njit(*signature, cache=True, nogil=True)(fn)
        except RuntimeError:
            return numba.njit(*signature, nogil=True)(fn)

    return decorate


if INTERPRETED:
    _address: Any = _address_interpreted
else:
    @_njit("uintp(float64[::1], int64)")
    def _address(a, k):
        """Address of ``a[k]`` (a float64 array)."""
        return a.ctypes.data + np.uintp(8 * k)


@_njit()
def _effect(e, n, x, fx):
    """The value ``x`` through effect ``e`` at point ``n`` (``e < 0``: none), in the order
    of :class:`cosim.master.effects.EffectChain`: delay, noise (one draw per point),
    quantization, saturation, rounding to an integer."""
    if e >= 0:
        effects, qsr, ebuf, draws, noise_at, noise = fx
        d = effects[e, E_DELAY]
        if d > 0:
            x = ebuf[effects[e, E_BUF] + n % d]
        z = effects[e, E_NOISE]
        if z >= 0:
            if noise_at[z, 0] != n:
                noise[z] = draws[z, noise_at[z, 1]] * qsr[e, Q_STD]
                noise_at[z, 1] += 1
                noise_at[z, 0] = n
            x = x + noise[z]
        if effects[e, E_QUANT]:
            q = qsr[e, Q_STEP]
            x = q * np.rint(x / q)
        if effects[e, E_SAT]:
            lo, hi = qsr[e, Q_LO], qsr[e, Q_HI]
            x = lo if lo > x else x          # max(x, lo), as Python's max
            x = hi if hi < x else x          # min(x, hi)
        if effects[e, E_ROUND]:
            x = np.rint(x)
    return x


@_njit()
def _gather(i, n, comps, V, U, src, effect_of, fx):
    """Gather component ``i``'s inputs from ``V`` through the effects into ``U`` (an
    input without effects copied without the call: numba does not inline
    :func:`_effect`, whose tuple argument costs a copy per call)."""
    off, m = comps[i, IN_OFF], comps[i, N_IN]
    for j in range(off, off + m):
        e = effect_of[j]
        U[j] = V[src[j]] if e < 0 else _effect(e, n, V[src[j]], fx)


@_njit()
def _set(i, comps, addrs, U):
    """Set component ``i``'s inputs ``U`` (FMUs: the C call; a callback: its
    ``set_inputs``); the FMU status or the callback's code (0 for a kernel, which reads
    ``U`` when called)."""
    off, m = comps[i, IN_OFF], comps[i, N_IN]
    kind = comps[i, KIND]
    if m == 0 or kind == KERNEL:
        return 0
    if kind == CALLBACK:
        s = call_c(addrs[i, F_SET], (addrs[i, DATA], comps[i, N_DATA], _address(U, off), m,
                                     _address(U, off), comps[i, N_OUT], 0.0, 0.0,
                                     np.int32(SET_INPUTS)))
        return CALLBACK_FAILED if comps[i, ABORT] else s
    if kind == FMU2:
        return call_c(addrs[i, F_SET], (addrs[i, INST], addrs[i, VR_IN], np.uintp(m),
                                        _address(U, off)))
    return call_c(addrs[i, F_SET], (addrs[i, INST], addrs[i, VR_IN], np.uintp(m),
                                    _address(U, off), np.uintp(m)))


@_njit()
def _deliver(i, n, comps, addrs, V, U, src, effect_of, fx):
    """Gather component ``i``'s inputs from ``V`` through the effects into ``U`` and set
    them (FMUs: the C call); returns the FMU status (0 for a kernel)."""
    _gather(i, n, comps, V, U, src, effect_of, fx)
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
    s = call_c(addrs[i, F_GET], (addrs[i, DATA], comps[i, N_DATA],
                                 _address(U, comps[i, IN_OFF]), comps[i, N_IN],
                                 _address(out, out_off), m, t, 0.0, np.int32(0)))
    return CALLBACK_FAILED if kind == CALLBACK and comps[i, ABORT] else s


@_njit()
def _evaluate(i, n, t, out, out_off, comps, addrs, U, calls, status):
    """:func:`_outputs` of component ``i`` at point ``n``, counted in ``calls[i]``: 0, or
    the reason the stretch stops (``status`` set by :func:`_stop`): a kernel that refused
    its inputs, an FMU status above Warning."""
    s = _outputs(i, t, out, out_off, comps, addrs, U)
    calls[i] += 1
    if comps[i, KIND] == KERNEL and s != 0:
        return _stop(status, KERNEL_OUTPUTS, n, i, CALL_GET, s)
    if s > 1:
        return _stop(status, FMU_FAILED, n, i, CALL_GET, s)
    return 0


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
    s = call_c(addrs[i, F_STEP], (addrs[i, DATA], comps[i, N_DATA],
                                  _address(U, comps[i, IN_OFF]), comps[i, N_IN],
                                  _address(scratch, 0), comps[i, N_OUT], t, h, np.int32(1)))
    return CALLBACK_FAILED if kind == CALLBACK and comps[i, ABORT] else s


@_njit()
def loop_map(L, x, out, n, t, solver, comps, addrs, V, U, src, effect_of, fx, due, status):
    """``g(x)`` of loop ``L``: its due members get their inputs from ``V``, the tears'
    inputs from ``x``, and are evaluated; ``out`` = what the tears' connections then
    deliver.  0, or where a call failed the reason (:data:`FMU_FAILED`,
    :data:`KERNEL_OUTPUTS`), the call in ``status`` (:func:`_stop`).  Python's solver
    calls it too (:meth:`cosim.master.compiled.CompiledStepper._solve_in_python`)."""
    loops, members, tears, calls, stats = solver[0], solver[1], solver[2], solver[6], solver[5]
    t_off, n_t = loops[L, L_TEARS], loops[L, L_N_TEARS]
    for a in range(loops[L, L_MEMBERS], loops[L, L_MEMBERS] + loops[L, L_N_MEMBERS]):
        i = members[a]
        if not due[i]:
            continue
        _gather(i, n, comps, V, U, src, effect_of, fx)
        for q in range(t_off, t_off + n_t):
            if tears[q, T_COMP] == i:
                U[tears[q, T_INPUT]] = x[q - t_off]
        status[1], status[2], status[3] = n, i, CALL_SET
        s = _set(i, comps, addrs, U)
        if s > 1:
            return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
        status[3] = CALL_GET
        r = _evaluate(i, n, t, V, comps[i, OUT_OFF], comps, addrs, U, calls, status)
        if r:
            return r
    stats[S_EVALUATIONS] += 1
    for q in range(n_t):
        j, x = tears[t_off + q, T_INPUT], V[tears[t_off + q, T_SOURCE]]
        out[q] = x if effect_of[j] < 0 else _effect(effect_of[j], n, x, fx)
    return 0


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
def _solve_loop(L, n, t, solver, comps, addrs, V, U, src, effect_of, fx, due, status):
    """Solve loop ``L`` at point ``n`` (:func:`_iterate`) from the tears' current inputs,
    or from the solution Python's solver found for this point (``solver[9]``,
    ``solver[10]``: per loop the point it applies at, -1 none); on success the members
    are evaluated at the solution.  False when it does not converge or a call fails:
    the tears' inputs are then put back as they were, and Python's solver decides
    (:data:`LOOP_FAILED`)."""
    loops, tears, work, hint, hint_at = solver[0], solver[2], solver[4], solver[9], solver[10]
    m, t_off = loops[L, L_N_TEARS], loops[L, L_TEARS]
    x0 = work[6 * m + m * m:7 * m + m * m]
    if hint_at[L] == n:
        hint_at[L] = -1
        for q in range(m):
            U[tears[t_off + q, T_INPUT]] = hint[t_off + q]
    for q in range(m):
        x0[q] = U[tears[t_off + q, T_INPUT]]
    if _iterate(L, n, t, solver, comps, addrs, V, U, src, effect_of, fx, due, status):
        return True
    for q in range(m):
        U[tears[t_off + q, T_INPUT]] = x0[q]
    return False


@_njit()
def _iterate(L, n, t, solver, comps, addrs, V, U, src, effect_of, fx, due, status):
    """Solve loop ``L`` at point ``n``: ``g(x) = x`` to ``max |g(x) - x| <= tol`` within
    ``max_iterations`` steps (the Python solver's criteria), from the tears' current
    inputs; on success the members are evaluated at the solution.  False when it does
    not converge or a call fails.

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
    if loop_map(L, x, g, n, t, solver, comps, addrs, V, U, src, effect_of, fx, due, status):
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
                if loop_map(L, xn, g, n, t, solver, comps, addrs, V, U, src,
                             effect_of, fx, due, status):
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
        if loop_map(L, xn, g, n, t, solver, comps, addrs, V, U, src, effect_of,
                     fx, due, status):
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
def _split_step(j, n, t, h, comps, addrs, U, scratch, flags, times, status, split_t, t_fmu):
    """Step component ``j`` over ``[t, t + h]`` inside the step from point ``n``: -1
    (done), -2 (done, an FMI 3 early return), else why the stretch stops (the
    step's start in ``split_t[0]`` for the failure's time)."""
    status[1], status[2], status[3] = n, j, CALL_STEP
    split_t[0] = t
    s = _advance(j, t, h, comps, addrs, U, scratch, flags, times)
    kind = comps[j, KIND]
    if kind == KERNEL:
        if s != 0:
            return _stop(status, KERNEL_FAILED, n, j, CALL_STEP, s)
        split_t[0] = np.nan
        return -1
    if s > 1:
        return _stop(status, FMU_FAILED, n, j, CALL_STEP, s)
    early = False
    if kind == FMU3:
        if flags[4 * j + 1]:
            return _stop(status, TERMINATED, n, j, CALL_STEP, s)
        early = flags[4 * j] != 0 or flags[4 * j + 2] != 0
    t_fmu[j] = t + h
    split_t[0] = np.nan
    return -2 if early else -1


@_njit()
def _jacobi_start(n, t, program, comps, addrs, V, U, src, effect_of, fx, due, u_start,
                  start, status, calls):
    """The start rounds of Jacobi at ``t0`` (the values libcosim's initialization
    propagates): every due component of ``program`` with inputs gets their start values
    and every one is evaluated; then, as many times as there are components, every one
    with inputs gets its inputs from the values of the round before (``start[1:]``,
    through the connections' effects) and every one is evaluated.  -1, or why the
    stretch stops."""
    K = comps.shape[0]
    before = start[1:]
    for k in range(program.shape[0]):
        i = program[k, 0]
        if due[i] and comps[i, N_IN] > 0:
            off = comps[i, IN_OFF]
            for j in range(off, off + comps[i, N_IN]):
                U[j] = u_start[j]
            status[1], status[2], status[3] = n, i, CALL_SET
            s = _set(i, comps, addrs, U)
            if s > 1:
                return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
    for round in range(K + 1):
        if round > 0:
            _copy(V, before)
            for k in range(program.shape[0]):
                i = program[k, 0]
                if due[i] and comps[i, N_IN] > 0:
                    status[1], status[2], status[3] = n, i, CALL_SET
                    s = _deliver(i, n, comps, addrs, before, U, src, effect_of, fx)
                    if s > 1:
                        return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
        for k in range(program.shape[0]):
            i = program[k, 0]
            if not due[i]:
                continue
            status[1], status[2], status[3] = n, i, CALL_GET
            r = _evaluate(i, n, t, V, comps[i, OUT_OFF], comps, addrs, U, calls, status)
            if r:
                return r
    return -1


@_njit()
def _actuate(z, e, tm, V, comps):
    """Timed component ``z``'s actuation event ``e``: its outputs become those computed
    at the event's sample (zeros for a lost output with ``on_loss = "zero"``)."""
    tab, events, outputs = tm[0], tm[2], tm[6]
    i = tab[z, TM_COMP]
    m, o = comps[i, N_OUT], comps[i, OUT_OFF]
    q = tab[z, TM_EV_OFF] + e
    if events[q, EV_ZERO]:
        for k in range(m):
            V[o + k] = 0.0
    else:
        row = tab[z, TM_OUT] + events[q, EV_SAMPLE] * m
        for k in range(m):
            V[o + k] = outputs[row + k]


@_njit()
def _split_events(n, tm, comps):
    """The actuation events inside the step from point ``n`` into the work arrays, in
    the order (time, component, event); their receivers marked.  Their number."""
    tab, events, event_time, receivers, next_event = tm[0], tm[2], tm[3], tm[4], tm[5]
    work_time, work_event, is_receiver = tm[9], tm[10], tm[12]
    count = 0
    for z in range(tab.shape[0]):
        e, off = next_event[z], tab[z, TM_EV_OFF]
        while e < tab[z, TM_N_EV] and events[off + e, EV_POINT] == n:
            time, i = event_time[off + e], tab[z, TM_COMP]
            a = count   # insertion by (time, component, event)
            while a > 0 and (work_time[a - 1] > time or (
                    work_time[a - 1] == time and tab[work_event[a - 1, 0], TM_COMP] > i)):
                work_time[a] = work_time[a - 1]
                work_event[a, 0], work_event[a, 1] = work_event[a - 1, 0], work_event[a - 1, 1]
                a -= 1
            work_time[a] = time
            work_event[a, 0], work_event[a, 1] = z, e
            count += 1
            for r in range(tab[z, TM_RECV], tab[z, TM_RECV] + tab[z, TM_N_RECV]):
                is_receiver[receivers[r]] = 1
            e += 1
    return count


@_njit()
def run_points(first, last, N, t0, H, every, multirate, limit,
               comps, addrs, V, U, t_fmu, src, effect_of, fx,
               program, late, delayed, cd_buf, cd_count, table, tab_slot, tab_owner,
               next_instant, sample_count, due, rec_out, rec_in, block, status, flags, times,
               V0, U0, scratch, solver, held, tm, text,
               callbacks):
    """Exchange, record and step the points ``first..last`` (see the module docstring).

    The arrays are those of :class:`cosim.master.compiled.CompiledStepper` (changed in
    place: ``V``, ``U``, ``t_fmu``, ``ebuf``, ``cd_buf``, ``cd_count``, the multi-rate
    counters, ``block``; ``V0``, ``U0``, ``scratch`` are work arrays of the sizes of
    ``V``, ``U`` and the largest output count; ``solver`` is the tuple ``(loops,
    loop_members, loop_tears, memory, work, loop_stats, calls, tolerance,
    max_iterations)`` of the algebraic loops, see :func:`_solve_loop`, ``calls`` the
    evaluations per component; ``held`` is the tuple ``(slots, sources, u_start)`` of the
    ``break_loop`` connections: rows ``(held slot, source slot)``, the components
    evaluated for them at the start of a point, the inputs' start values laid out as
    ``U``); ``tm`` the timing models' tuple (see :data:`TM_COMP`); ``text`` per output
    slot 1 for a String or Binary port (text codes: left out of the divergence check);
    ``callbacks`` the components called through a C callback.  Returns why it
    stopped (:data:`DONE`
    ...); ``status`` holds ``[reason, point, component, call, FMU status or kernel code,
    rows in block]`` (``times[i]``: the lastSuccessfulTime of FMI 3 FMU ``i``).
    """
    K = comps.shape[0]
    n_out = comps[K - 1, OUT_OFF] + comps[K - 1, N_OUT]
    rows = 0
    status[5] = 0
    tm_tab, tm_samples, tm_events, tm_next, tm_out, tm_held = tm[0], tm[1], tm[2], tm[5], \
        tm[6], tm[7]
    tm_next0, reached, is_receiver, split_t = tm[8], tm[11], tm[12], tm[13]
    jitter_draws, jitter_used = tm[14], tm[15]
    n_timed = tm_tab.shape[0]
    for n in range(first, last + 1):
        t = t0 + n * H
        _copy(V, V0)
        _copy(U, U0)
        for z in range(n_timed):
            tm_next0[z] = tm_next[z]
        if multirate:
            for i in range(K):
                due[i] = next_instant[i] == n
        # start_point: tabulated rows, computation-delayed components publish
        for c in range(tab_slot.shape[0]):
            if due[tab_owner[c]]:
                V[tab_slot[c]] = table[n, c]
        for i in callbacks:   # set_time(t) of the due callbacks that take it
            if due[i] and comps[i, SET_TIME]:
                status[1], status[2], status[3] = n, i, CALL_TIME
                s = call_c(addrs[i, F_SET], (addrs[i, DATA], comps[i, N_DATA],
                                             _address(U, comps[i, IN_OFF]), comps[i, N_IN],
                                             _address(U, comps[i, IN_OFF]), comps[i, N_OUT],
                                             t, 0.0, np.int32(TIME)))
                if s != 0 or comps[i, ABORT]:
                    return _stop(status, FMU_FAILED, n, i, CALL_TIME, s)
        for i in delayed:
            if due[i]:
                at = comps[i, CD_OFF] + (cd_count[i] % comps[i, CD_D]) * comps[i, N_OUT]
                for k in range(comps[i, N_OUT]):
                    V[comps[i, OUT_OFF] + k] = cd_buf[at + k]
        # timed components: the outputs whose actuation instant is t_n
        for z in range(n_timed):
            e, off = tm_next[z], tm_tab[z, TM_EV_OFF]
            while (e < tm_tab[z, TM_N_EV] and tm_events[off + e, EV_POINT] == n
                   and not tm_events[off + e, EV_SPLIT]):
                _actuate(z, e, tm, V, comps)
                e += 1
            tm_next[z] = e
        # hold_break_loop_values: y(t_n^-) of the break_loop sources, their inputs as
        # held over the previous step (at t0: their start values)
        held_slots, held_sources, u_start, jacobi_start = held
        if held_slots.shape[0]:
            for i in held_sources:
                if not due[i]:
                    continue
                status[1], status[2] = n, i
                if n == 0 and comps[i, N_IN] > 0:
                    off = comps[i, IN_OFF]
                    for j in range(off, off + comps[i, N_IN]):
                        U[j] = u_start[j]
                    status[3] = CALL_SET
                    s = _set(i, comps, addrs, U)
                    if s > 1:
                        return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
                status[3] = CALL_GET
                r = _evaluate(i, n, t, V, comps[i, OUT_OFF], comps, addrs, U, solver[6], status)
                if r:
                    return r
            for h in range(held_slots.shape[0]):
                V[held_slots[h, 0]] = V[held_slots[h, 1]]
        # exchange: the Gauss-Seidel program (Jacobi: every due component evaluated with
        # the inputs it holds; at t0 the start rounds instead)
        if n == 0 and jacobi_start[0]:
            s = _jacobi_start(n, t, program, comps, addrs, V, U, src, effect_of, fx, due,
                              u_start, jacobi_start, status, solver[6])
            if s >= 0:
                return s
        for k in range(program.shape[0] if n > 0 or not jacobi_start[0] else 0):
            i = program[k, 0]
            if i < 0:  # an algebraic loop: solved, or Python's solver decides
                if not _solve_loop(-1 - i, n, t, solver, comps, addrs, V, U, src, effect_of,
                                   fx, due, status):
                    return _stop(status, LOOP_FAILED, n, -1 - i, -1, 0)
                continue
            if not due[i]:
                continue
            status[1], status[2] = n, i  # the breadcrumb (cosim.process.breadcrumbs)
            if program[k, 1]:
                status[3] = CALL_SET
                s = _deliver(i, n, comps, addrs, V, U, src, effect_of, fx)
                if s > 1:
                    return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
            status[3] = CALL_GET
            r = _evaluate(i, n, t, V, comps[i, OUT_OFF], comps, addrs, U, solver[6], status)
            if r:
                return r
        # the outputs' checks: Python raises the error (from V)
        for k in range(n_out):
            x = V[k]
            if not math.isfinite(x) or (abs(x) > limit and not text[k]):
                return _stop(status, CHECK_FAILED, n, -1, -1, 0)
        # late delivery
        for i in late:
            if due[i]:
                status[1], status[2], status[3] = n, i, CALL_SET
                s = _deliver(i, n, comps, addrs, V, U, src, effect_of, fx)
                if s > 1:
                    return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
        # compute_delayed: into the ring buffers (all evaluated before any is kept)
        for i in delayed:
            if due[i]:
                at = comps[i, CD_OFF] + (cd_count[i] % comps[i, CD_D]) * comps[i, N_OUT]
                status[1], status[2], status[3] = n, i, CALL_GET
                r = _evaluate(i, n, t, scratch, np.int64(0), comps, addrs, U, solver[6], status)
                if r:
                    return r
                for k in range(comps[i, N_OUT]):
                    cd_buf[at + k] = scratch[k]
                cd_count[i] += 1
        # compute_timed: the due timed components receive this point's inputs (a lost
        # measurement: the held ones, or zeros) and evaluate into their sample's row
        for z in range(n_timed):
            i = tm_tab[z, TM_COMP]
            if not due[i]:
                continue
            k = sample_count[i]
            _gather(i, n, comps, V, U, src, effect_of, fx)
            off, ho = comps[i, IN_OFF], tm_tab[z, TM_HELD]
            if tm_samples[tm_tab[z, TM_S_OFF] + k, 1]:
                for j in range(comps[i, N_IN]):
                    U[off + j] = 0.0 if tm_tab[z, TM_ZERO] else tm_held[ho + j]
            else:
                for j in range(comps[i, N_IN]):
                    tm_held[ho + j] = U[off + j]
            status[1], status[2], status[3] = n, i, CALL_SET
            s = _set(i, comps, addrs, U)
            if s > 1:
                return _stop(status, FMU_FAILED, n, i, CALL_SET, s)
            status[3] = CALL_GET
            r = _evaluate(i, n, t, tm_out, tm_tab[z, TM_OUT] + k * comps[i, N_OUT], comps, addrs, U,
                          solver[6], status)
            if r:
                return r
        # commit_effects: the delay lines
        effects, ebuf = fx[0], fx[2]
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
        # step_due (an actuation instant inside the step splits its receivers' steps)
        n_split = _split_events(n, tm, comps) if n_timed else 0
        early = False
        for i in range(K):
            if multirate:
                if not due[i]:
                    continue
                sample_count[i] += 1
                z = comps[i, TIMED]
                if z >= 0:   # the timing models' sampling instants
                    k = sample_count[i]
                    n_next = (tm_samples[tm_tab[z, TM_S_OFF] + k, 0]
                              if k < tm_tab[z, TM_N_S] else N + 1)
                else:
                    n_next = sample_count[i] * comps[i, DECIM]
                    jz = comps[i, JITTER]
                    if jz >= 0:
                        n_next += jitter_draws[jz, jitter_used[jz]]
                        jitter_used[jz] += 1
                next_instant[i] = n_next
                if n_split and is_receiver[i]:
                    continue            # stepped in pieces below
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
        if n_split:
            # step_split: each receiver to the event's instant, the event acts, its
            # component's receivers get their inputs again; then on to t_{n+1}
            for j in range(K):
                if is_receiver[j]:
                    reached[j] = t
            work_time, work_event, receivers = tm[9], tm[10], tm[4]
            for a in range(n_split):
                time, z, e = work_time[a], work_event[a, 0], work_event[a, 1]
                for r in range(tm_tab[z, TM_RECV], tm_tab[z, TM_RECV] + tm_tab[z, TM_N_RECV]):
                    j = receivers[r]
                    if time > reached[j]:
                        s = _split_step(j, n, reached[j], time - reached[j], comps, addrs, U,
                                        scratch, flags, times, status, split_t, t_fmu)
                        if s >= 0:
                            return s
                        early = early or s == -2
                        reached[j] = time
                _actuate(z, e, tm, V, comps)
                tm_next[z] = e + 1
                for r in range(tm_tab[z, TM_RECV], tm_tab[z, TM_RECV] + tm_tab[z, TM_N_RECV]):
                    j = receivers[r]
                    status[1], status[2], status[3] = n, j, CALL_SET
                    s = _deliver(j, n, comps, addrs, V, U, src, effect_of, fx)
                    if s > 1:
                        return _stop(status, FMU_FAILED, n, j, CALL_SET, s)
            t_next = t0 + (n + 1) * H
            for j in range(K):
                if is_receiver[j]:
                    is_receiver[j] = 0
                    s = _split_step(j, n, reached[j], t_next - reached[j], comps, addrs, U,
                                    scratch, flags, times, status, split_t, t_fmu)
                    if s >= 0:
                        return s
                    early = early or s == -2
        if early:
            return _stop(status, ENDED_EARLY, n, -1, -1, 0)
    return _stop(status, DONE, last, -1, -1, 0)
