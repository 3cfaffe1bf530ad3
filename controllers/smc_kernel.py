"""The compiled form of the sliding-mode controllers (the :mod:`cosim.components.kernel` protocol).

:class:`controllers.smc.SlidingModeController` (classical SMC) and
:class:`controllers.smc_hinf.SMCHinfController` (state feedback and output feedback, the
filter integrated by RK4 or Euler) offer, through ``compiled_kernel()``, one numba
``cfunc`` that computes what their Python methods compute, for the master's compiled
loop: the :data:`~cosim.components.kernel.OUTPUTS` action is ``set_inputs(inputs); evaluate()``,
the :data:`~cosim.components.kernel.ADVANCE` action ``set_inputs(inputs); step(t, h)``.  This module
holds what needs no numba: the layout of the packed ``data`` array, :func:`pack` (the
controller's constants and state into ``data``), :func:`store` (``data`` back into the
controller's ``_state``), and :func:`compiled_kernel`; the compiled code is in
:mod:`controllers.smc_kernel_compiled`, imported (and compiled, once per process) only
when a kernel is asked for.

Every parameter and mode of the two classes is compiled (contact model, ``sign`` or
``sat`` switching, trapezoidal or rectangle integrals, state or output feedback, RK4 or
Euler filter, nonlinear or linear filter model, fixed or automatic sub-steps, any sample
period, jitter included).  ``compiled_kernel`` returns ``None`` (the master runs the
Python methods) when numba is not installed or disabled (``COSIM_NUMBA=0``), when
compiling fails (a ``RuntimeWarning`` says why), and for a subclass (or an instance)
that replaces any of the methods that compute the outputs or the state: the kernel
would not know its changes.

The law once per sample: as ``evaluate`` and ``step`` share one evaluation of the law
for one set of inputs, :data:`~cosim.components.kernel.OUTPUTS` keeps its law in ``data`` with the
inputs it was computed for, and :data:`~cosim.components.kernel.ADVANCE` reuses it when called with
the same inputs (bit for bit), else computes it anew.  ``data`` also keeps the last
inputs the kernel saw, which :func:`store` hands back as the controller's inputs, so
that ``get_state()`` after ``store`` is what the Python path's ``get_state()`` gives.

Results
-------
The kernel does the floating-point operations of the Python methods in their order
(numba without ``fastmath`` neither reassociates nor fuses; ``math.tanh`` is the C
library's in both), so its outputs and state are bit-identical to the Python path's.
One operation depends on a library: with output feedback, ``u_inf = -g2^T P xi`` is an
8-term BLAS dot product on both paths, numpy's BLAS in Python and scipy's in the kernel
(numba calls scipy's).  Where the two libraries sum alike (the same OpenBLAS kernels, as
in the pip wheels of numpy and scipy) the kernel is bit-identical here too; where they
do not, ``u_inf`` agrees to ``|difference| <= 2e-15 sum_i |g_i xi_i|`` (the error
bound of two 8-term sums, ``2 * 8 * 2**-53``), and ``u`` and ``zeta``, which add
``u_inf`` in, to that error carried through their formulas.  The filter state ``xi`` is
integrated by :func:`controllers.filter_kernel.integrate_sample` on both paths when
numba is installed, hence bit-identical.  tests/controllers/test_controllers_kernels.py
checks these statements.
"""

from __future__ import annotations

import importlib
import math
import warnings
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from cosim.components.kernel import CompiledKernel, numba_enabled, overrides_any

from .filter_kernel import CONSTANTS_SIZE, WORK_SIZE, pack_constants

if TYPE_CHECKING:  # pragma: no cover
    from .smc import SlidingModeController
    from .smc_hinf import SMCHinfController

__all__ = ["pack", "store", "compiled_kernel", "describe_error", "data_size",
           "ATTENUATOR_NONE", "ATTENUATOR_STATE", "ATTENUATOR_OUTPUT"]

#: The attenuator of a kernel (``data[MODE]``): none (classical SMC), state feedback
#: ``u_inf = -g2^T P q``, output feedback ``u_inf = -g2^T P xi`` with the filter.
ATTENUATOR_NONE, ATTENUATOR_STATE, ATTENUATOR_OUTPUT = 0, 1, 2

# -- the layout of data (indices; the compiled module reads the same names) -------------
# constants
XD1, XD2, DELTA_OFFSET, LAM, BETA, SAT, INV_PHI, TRAPEZOIDAL = range(8)
M1, SIGMA01, S0, K, C, ETA_A, ETA_B, MODE, N_INPUTS, N_OUTPUTS = range(8, 18)
# state (the controller's _state)
I1, I5, Q2_PREV, Q6_PREV, H_PREV, STARTED, ZETA = range(18, 25)
# the law of the last inputs: valid flag, those inputs, q1..q8 and zeta, s, u_inf, u
LAW_VALID = 25
INPUTS = 26                      # 8 slots (6 used by the classical SMC)
LAW_Q = 34                       # 9 slots: q1..q8, zeta
LAW_S, LAW_UINF, LAW_U = 43, 44, 45
SIZE_NONE = 46
GAIN = 46                        # 8 slots: g2^T P (the attenuators)
SIZE_STATE = 54
# output feedback: the filter
FILTER_H = 54                    # the sample length the filter constants are set for
FILTER_SUBSTEPS = 55             # the parameter filter_substeps (0: automatic)
FILTER_RADIUS = 56               # rho(M) of the automatic sub-step count
FILTER_EULER = 57
XI = 58                          # 8 slots: the filter state
FILTER = 66                      # CONSTANTS_SIZE slots: controllers.filter_kernel's constants
WORK = FILTER + CONSTANTS_SIZE   # WORK_SIZE slots: its work array
SIZE_OUTPUT = WORK + WORK_SIZE

#: Return codes of the kernel.
OK, WRONG_SIZES = 0, 1

#: Methods whose code the kernel reproduces: a subclass overriding one gets no kernel.
_SMC_METHODS = ("_configure", "_reset", "_coordinates", "_control", "_output_values",
                "_outputs", "_advance", "_u_inf", "_extra_values", "_advance_extra",
                "_extra_outputs", "_uinf_inputs", "setup", "set_inputs", "evaluate",
                "evaluate_into", "step", "get_state", "set_state")
_HINF_METHODS = _SMC_METHODS + ("substeps", "_count_substeps", "filter_rhs",
                                "integrate_filter")


def data_size(mode: int) -> int:
    """Length of ``data`` for an attenuator ``mode``.

    Parameters
    ----------
    mode : int
        :data:`ATTENUATOR_NONE`, :data:`ATTENUATOR_STATE` or :data:`ATTENUATOR_OUTPUT`.

    Returns
    -------
    int
    """
    return (SIZE_NONE, SIZE_STATE, SIZE_OUTPUT)[mode]


def _mode(ctrl: SlidingModeController) -> int:
    if not ctrl._has_attenuator:
        return ATTENUATOR_NONE
    hinf = cast("SMCHinfController", ctrl)  # the controllers with an attenuator
    return ATTENUATOR_OUTPUT if hinf._output_feedback else ATTENUATOR_STATE


def pack(ctrl: SlidingModeController) -> np.ndarray:
    """The controller's constants, state and current inputs as the kernel's ``data``.

    Parameters
    ----------
    ctrl : SlidingModeController or SMCHinfController
        After ``setup`` (or ``set_state``).

    Returns
    -------
    ndarray
        ``data`` (layout: the module's index constants), the law not yet computed.
    """
    mode = _mode(ctrl)
    data = np.zeros(data_size(mode))
    sat = ctrl._inv_phi is not None
    data[:N_OUTPUTS + 1] = [
        ctrl.xd1, ctrl.xd2, ctrl._delta_offset, ctrl._lam, ctrl._beta, float(sat),
        ctrl._inv_phi if sat else 0.0, float(ctrl._trapezoidal), ctrl._m1, ctrl._sigma01,
        ctrl._s0, ctrl._k, ctrl._c, ctrl._eta_a, ctrl._eta_b, float(mode),
        len(ctrl.input_names), len(ctrl.output_names)]
    st = ctrl._state
    data[I1:ZETA + 1] = [st["I1"], st["I5"], st["q2_prev"], st["q6_prev"], st["h_prev"],
                         float(bool(st["started"])), st["zeta"]]
    data[INPUTS:INPUTS + len(ctrl.input_names)] = ctrl._inputs
    if mode == ATTENUATOR_NONE:
        return data
    hinf = cast("SMCHinfController", ctrl)  # the controllers with an attenuator
    data[GAIN:GAIN + 8] = hinf._gain_list
    if mode == ATTENUATOR_OUTPUT:
        data[FILTER_H] = math.nan            # the filter constants: set at the first sample
        data[FILTER_SUBSTEPS] = ctrl.params["filter_substeps"]
        data[FILTER_RADIUS] = hinf._filter_radius
        data[FILTER_EULER] = float(hinf._euler)
        data[XI:XI + 8] = st["xi"]
        m = ctrl.model
        data[FILTER:FILTER + CONSTANTS_SIZE] = pack_constants(
            hinf._M, hinf._L, 1, math.nan, hinf._euler, hinf._nonlinear, hinf._s11,
            hinf._k_m2, hinf._s12, *hinf._eta_ab, m.c)
    return data


def store(ctrl: SlidingModeController, data: np.ndarray) -> None:
    """Write the kernel's state and last inputs back into the controller.

    Parameters
    ----------
    ctrl : SlidingModeController or SMCHinfController
        The controller ``data`` was packed from.
    data : ndarray
        The kernel's ``data``.

    Notes
    -----
    Afterwards ``get_state``, ``evaluate`` and ``step`` continue where the kernel left
    off; the controller's kept law is dropped (it recomputes it, to the same bits).
    """
    d = data.tolist()
    ctrl._state.update(I1=d[I1], I5=d[I5], q2_prev=d[Q2_PREV], q6_prev=d[Q6_PREV],
                       h_prev=d[H_PREV], started=d[STARTED] != 0.0, zeta=d[ZETA])
    if int(d[MODE]) == ATTENUATOR_OUTPUT:
        ctrl._state["xi"] = np.array(d[XI:XI + 8])
    ctrl._inputs = np.array(d[INPUTS:INPUTS + len(ctrl.input_names)])
    ctrl._memo = None


def describe_error(code: int) -> str:
    """The message of a kernel's nonzero return code.

    Parameters
    ----------
    code : int
        The return code.

    Returns
    -------
    str
    """
    if code == WRONG_SIZES:
        return ("the sliding-mode kernel was called with arrays of the wrong lengths "
                "(data, inputs or outputs)")
    return f"the sliding-mode kernel returned the unknown error code {code}"


_FUNCTION: list = []  # [cfunc or None] once decided, per process


def _function() -> Any:
    """The compiled kernel (compiled or loaded from numba's cache at the first call)."""
    if not _FUNCTION:
        try:
            module = importlib.import_module(f"{__package__}.smc_kernel_compiled")
            function = module.smc_kernel
        except Exception as exc:  # noqa: BLE001 - any numba failure means: use Python
            warnings.warn(f"numba could not compile the sliding-mode kernel ({exc}); "
                          "the controller runs its Python methods", RuntimeWarning,
                          stacklevel=3)
            function = None
        _FUNCTION.append(function)
    return _FUNCTION[0]


def compiled_kernel(ctrl: SlidingModeController) -> CompiledKernel | None:
    """The controller's kernel, or ``None`` (see the module notes).

    Parameters
    ----------
    ctrl : SlidingModeController or SMCHinfController
        After ``setup``.

    Returns
    -------
    cosim.components.kernel.CompiledKernel or None
        With ``data`` packed from the controller's current state and inputs.
    """
    from .smc import SlidingModeController
    from .smc_hinf import SMCHinfController

    if isinstance(ctrl, SMCHinfController):
        if overrides_any(ctrl, SMCHinfController, _HINF_METHODS):
            return None
    elif overrides_any(ctrl, SlidingModeController, _SMC_METHODS):
        return None
    if not numba_enabled():
        return None
    function = _function()
    if function is None:
        return None
    return CompiledKernel(function, pack(ctrl), lambda data: store(ctrl, data),
                          describe_error)
