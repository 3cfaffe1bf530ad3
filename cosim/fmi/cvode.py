"""CVode (SUNDIALS, as fmpy ships it in :mod:`fmpy.sundials`): a variable-order BDF
integrator with Newton iteration and a dense linear solver, for stiff Model Exchange
FMUs.

:class:`CVodeIntegrator` integrates ``dx/dt = f(t, x)`` from one stop to the next and
keeps its history (order, step size, Nordsieck array) from one call to the next, so a
run cut into communication steps costs what one long integration costs.
:meth:`CVodeIntegrator.reinit` starts afresh from given states (after an event, or when
the right-hand side jumps because an input changed).  Every call to
:meth:`CVodeIntegrator.advance` stops exactly at its stop time (``CVodeSetStopTime``:
nothing is evaluated past it) or at a root of the root functions (CVode's root
finding, returned on the far side of the sign change).  The Jacobian is the caller's
``jacobian(t, x, out)`` when given (the FMU's directional derivatives), else CVode's
internal difference quotients.

The callbacks receive ctypes pointers to the states and write derivatives, root
functions and Jacobian columns in place (no copies).  An exception inside a callback
stops CVode (unrecoverable error) and is raised again by :meth:`advance`; a callback
returning :data:`RECOVERABLE` asks CVode for a smaller step.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["CVodeIntegrator", "CVodeError", "RECOVERABLE", "available"]

#: what a right-hand side returns for a point it cannot evaluate (CVode retries smaller)
RECOVERABLE = 1

CV_TSTOP_RETURN = 1
CV_ROOT_RETURN = 2

_DoublePtr = ctypes.POINTER(ctypes.c_double)


class CVodeError(RuntimeError):
    """CVode returned an error flag: :attr:`flag` and its name (:attr:`name`), the
    message of SUNDIALS' error handler (:attr:`detail`)."""

    def __init__(self, flag: int, name: str, detail: str, time: float) -> None:
        super().__init__(f"CVode failed ({name}, flag {flag}) at t = {time:g}"
                         + (f": {detail}" if detail else ""))
        self.flag, self.name, self.detail, self.time = flag, name, detail, time


@functools.cache
def available() -> bool:
    """Whether fmpy's SUNDIALS libraries load on this machine (asked once)."""
    try:
        _sundials()
    except Exception:  # noqa: BLE001 - ImportError, OSError, fmpy's bare version Exception
        return False
    return True


def _sundials() -> Any:
    """fmpy's SUNDIALS bindings, with the few functions fmpy does not declare."""
    import fmpy.sundials as sd
    from fmpy.sundials.libraries import sundials_cvode, sundials_sunmatrixdense

    if not hasattr(sd, "_cosim_declared"):
        def declare(lib, name, argtypes, restype=ctypes.c_int):
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = argtypes, restype
            setattr(sd, name, fn)

        real = sd.sunrealtype
        declare(sundials_cvode, "CVodeSetStopTime", [ctypes.c_void_p, real])
        declare(sundials_cvode, "CVodeSetJacFn", [ctypes.c_void_p, ctypes.c_void_p])
        declare(sundials_cvode, "CVodeGetReturnFlagName", [ctypes.c_long], ctypes.c_char_p)
        declare(sundials_cvode, "CVodeGetNumSteps",
                [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)])
        declare(sundials_sunmatrixdense, "SUNDenseMatrix_Data", [sd.SUNMatrix],
                ctypes.POINTER(real))
        sd.CVLsJacFn = ctypes.CFUNCTYPE(ctypes.c_int, real, sd.N_Vector, sd.N_Vector,
                                        sd.SUNMatrix, ctypes.c_void_p, sd.N_Vector,
                                        sd.N_Vector, sd.N_Vector)
        sd._cosim_declared = True
    return sd


class CVodeIntegrator:
    """CVode BDF on ``nx`` states with ``nz`` root functions.

    Parameters
    ----------
    nx, nz : int
        Numbers of states (>= 1) and of root functions (>= 0).
    rhs : callable
        ``rhs(t, x, dx) -> int``: ``x`` and ``dx`` are ctypes pointers to ``nx``
        doubles; returns 0, or :data:`RECOVERABLE` for a point it cannot evaluate.
    roots : callable or None
        ``roots(t, x, z) -> None``: the ``nz`` root functions into ``z``.
    jacobian : callable or None
        ``jacobian(t, x, out) -> None``: ``d f / d x`` into ``out``, an ``(nx, nx)``
        numpy view of CVode's column-major matrix (``out[i, j] = df_i/dx_j``); None:
        CVode's difference quotients.
    t0 : float
        Start time.
    x0 : numpy.ndarray
        Start states.
    rtol : float
        Relative tolerance.
    atol : numpy.ndarray
        Absolute tolerance of each state.
    max_step : float
        Largest step (``inf``: none).
    max_steps : int
        Most internal steps in one call of :meth:`advance`.
    """

    def __init__(self, nx: int, nz: int, rhs: Callable[[float, Any, Any], int],
                 roots: Callable[[float, Any, Any], None] | None,
                 jacobian: Callable[[float, np.ndarray, np.ndarray], object] | None,
                 t0: float, x0: np.ndarray, rtol: float, atol: np.ndarray,
                 max_step: float = np.inf, max_steps: int = 5000) -> None:
        sd = self._sd = _sundials()
        self.nx, self.nz = nx, nz
        self._rhs, self._roots, self._jacobian = rhs, roots, jacobian
        self.error: BaseException | None = None
        self._detail = ""
        self._mem = None
        self._ctx = sd.SUNContext()
        self._check(sd.SUNContext_Create(sd.SUN_COMM_NULL, ctypes.byref(self._ctx)), "SUNContext")
        self._y = sd.N_VNew_Serial(nx, self._ctx)
        self._abstol = sd.N_VNew_Serial(nx, self._ctx)
        self.x = np.ctypeslib.as_array(sd.NV_DATA_S(self._y), (nx,))
        np.ctypeslib.as_array(sd.NV_DATA_S(self._abstol), (nx,))[:] = atol
        self.x[:] = x0
        self._mem = sd.CVodeCreate(sd.CV_BDF, self._ctx)
        # the callbacks are kept as attributes: ctypes must not free them
        self._f = sd.CVRhsFn(self._call_rhs)
        self._g = sd.CVRootFn(self._call_roots)
        self._eh = sd.SUNErrHandlerFn(self._error_handler)
        self._check(sd.SUNContext_PushErrHandler(self._ctx, self._eh, None), "error handler")
        self._check(sd.CVodeInit(self._mem, self._f, t0, self._y), "CVodeInit")
        self._check(sd.CVodeSVtolerances(self._mem, rtol, self._abstol), "tolerances")
        if nz:
            self._check(sd.CVodeRootInit(self._mem, nz, self._g), "CVodeRootInit")
            self._check(sd.CVodeSetNoInactiveRootWarn(self._mem), "root warning")
        self._A = sd.SUNDenseMatrix(nx, nx, self._ctx)
        self._LS = sd.SUNLinSol_Dense(self._y, self._A, self._ctx)
        self._check(sd.CVodeSetLinearSolver(self._mem, self._LS, self._A), "linear solver")
        if jacobian is not None:
            self._jac = sd.CVLsJacFn(self._call_jacobian)
            self._check(sd.CVodeSetJacFn(self._mem, ctypes.cast(self._jac, ctypes.c_void_p)),
                        "CVodeSetJacFn")
        if np.isfinite(max_step):
            self._check(sd.CVodeSetMaxStep(self._mem, max_step), "max step")
        self._check(sd.CVodeSetMaxNumSteps(self._mem, max_steps), "max steps")
        self._roots_found = np.zeros(max(nz, 1), dtype=np.int32)
        self._tret = sd.realtype(t0)

    # ----------------------------------------------------------------- calls
    def reinit(self, t: float, x: np.ndarray) -> None:
        """Start afresh at ``t`` from the states ``x`` (order 1, a new first step)."""
        self.x[:] = x
        self._check(self._sd.CVodeReInit(self._mem, t, self._y), "CVodeReInit")

    def advance(self, t_stop: float) -> tuple[float, np.ndarray, bool]:
        """Integrate to ``t_stop`` or to the first root before it.

        Returns
        -------
        t : float
            The time reached (``t_stop``, or the root).
        x : numpy.ndarray
            The states there (a copy).
        root : bool
            Whether the integration stopped at a root (:attr:`roots_found` says which).

        Raises
        ------
        CVodeError
            CVode failed (the message of SUNDIALS' error handler in :attr:`~CVodeError.detail`).
        BaseException
            What a callback raised.
        """
        sd = self._sd
        self._check(sd.CVodeSetStopTime(self._mem, t_stop), "CVodeSetStopTime")
        self.error, self._detail = None, ""
        flag = sd.CVode(self._mem, t_stop, self._y, ctypes.byref(self._tret), sd.CV_NORMAL)
        if self.error is not None:
            raise self.error
        if flag < 0:
            name = sd.CVodeGetReturnFlagName(flag)
            raise CVodeError(flag, name.decode() if name else "?", self._detail,
                             float(self._tret.value))
        if flag == CV_ROOT_RETURN:
            self._check(sd.CVodeGetRootInfo(
                self._mem, self._roots_found.ctypes.data_as(ctypes.POINTER(ctypes.c_int))),
                "CVodeGetRootInfo")
            return float(self._tret.value), self.x.copy(), True
        return t_stop, self.x.copy(), False

    @property
    def roots_found(self) -> np.ndarray:
        """After a root: per root function, +1 / -1 (the direction) where it crossed."""
        return self._roots_found[:self.nz]

    @property
    def steps(self) -> int:
        """Internal steps taken since the start (every :meth:`reinit` resets it)."""
        n = ctypes.c_long()
        self._sd.CVodeGetNumSteps(self._mem, ctypes.byref(n))
        return int(n.value)

    def free(self) -> None:
        """Free CVode's memory (the object is unusable afterwards)."""
        if self._mem is not None:
            self._sd.CVodeFree(ctypes.byref(ctypes.c_void_p(self._mem)))
            self._mem = None

    def __del__(self) -> None:
        try:
            self.free()
        except Exception:  # noqa: BLE001 - interpreter shutdown: nothing left to do
            pass

    # ------------------------------------------------------------- callbacks
    def _call_rhs(self, t, y, ydot, _user_data) -> int:
        try:
            return self._rhs(t, self._sd.NV_DATA_S(y), self._sd.NV_DATA_S(ydot))
        except BaseException as exc:  # noqa: BLE001 - raised again by advance
            self.error = exc
            return -1

    def _call_roots(self, t, y, gout, _user_data) -> int:
        try:
            assert self._roots is not None  # only registered with root functions
            self._roots(t, self._sd.NV_DATA_S(y), gout)
            return 0
        except BaseException as exc:  # noqa: BLE001 - raised again by advance
            self.error = exc
            return -1

    def _call_jacobian(self, t, y, _fy, J, _user_data, _t1, _t2, _t3) -> int:
        try:
            assert self._jacobian is not None
            nx = self.nx
            x = np.ctypeslib.as_array(self._sd.NV_DATA_S(y), (nx,))
            # column-major data: the transposed view is J[i, j] = df_i/dx_j
            out = np.ctypeslib.as_array(self._sd.SUNDenseMatrix_Data(J), (nx, nx)).T
            self._jacobian(t, x, out)
            return 0
        except BaseException as exc:  # noqa: BLE001 - raised again by advance
            self.error = exc
            return -1

    def _error_handler(self, line, func, file, msg, err_code, user_data, ctx) -> None:
        self._detail = (msg or b"").decode(errors="replace")

    def _check(self, status: int, what: str) -> None:
        if status != 0:
            raise CVodeError(status, what, self._detail, float("nan"))
