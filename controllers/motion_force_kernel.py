"""The compiled form of the motion/force controller (the :mod:`cosim.components.kernel` protocol).

:class:`controllers.motion_force.MotionForceSMC` offers, through ``compiled_kernel()``,
one numba ``cfunc`` that computes what its Python methods compute, for the master's
compiled loop: the :data:`~cosim.components.kernel.OUTPUTS` action is ``set_time(t);
set_inputs(inputs); evaluate()``, the :data:`~cosim.components.kernel.ADVANCE` action
``set_inputs(inputs); step(t, h)``.  This module holds what needs no numba: the layout
of the packed ``data`` array, :func:`pack` (the controller's constants and state into
``data``), :func:`store` (``data`` back into the controller) and
:func:`compiled_kernel`; the compiled code is in
:mod:`controllers.motion_force_kernel_compiled`, imported (and compiled, or loaded from
numba's cache, once per process) only when a kernel is asked for.

Every formulation and switching law is compiled.  ``compiled_kernel`` returns ``None``
(the master runs the Python methods) when numba is not installed or disabled
(``COSIM_NUMBA=0``), when compiling fails (a ``RuntimeWarning`` says why), and for a
subclass (or an instance) that replaces a method computing the outputs or the state.

The position check: where the measured position is off the circle or off the branch
``q1 > 0``, :data:`~cosim.components.kernel.OUTPUTS` returns :data:`OFF_CIRCLE` and writes nothing;
the compiled loop then runs that point in Python, whose ``evaluate`` raises the
:class:`~controllers.motion_force.ConstraintViolation` (or
:class:`~controllers.motion_force.InitialPositionInadmissible`) with its message.

Results
-------
The kernel does the floating-point operations of :meth:`MotionForceSMC._law_values`,
``_switching``, ``desired`` and ``_advance`` in their order (numba without ``fastmath``
neither reassociates nor fuses; ``math.sin``, ``math.cos``, ``math.sqrt`` and the
powers ``r ** 2``, ``q1 ** 3`` are the C library's ``sin``, ``cos``, ``sqrt`` and
``pow`` in both), so its outputs and its state ``z`` are bit-identical to the Python
path's; tests/controllers/test_controllers_motion_force_kernel.py checks it.
"""

from __future__ import annotations

import importlib
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.components.kernel import CompiledKernel, numba_enabled, overrides_any

if TYPE_CHECKING:  # pragma: no cover
    from .motion_force import MotionForceSMC

__all__ = ["pack", "store", "compiled_kernel", "describe_error", "SIZE",
           "LAW_SGN", "LAW_BOUNDARY_LAYER", "LAW_LINEAR", "OK", "WRONG_SIZES", "OFF_CIRCLE"]

#: The switching laws (``data[LAW]``).
LAW_SGN, LAW_BOUNDARY_LAYER, LAW_LINEAR = 0, 1, 2
_LAWS = {"sgn": LAW_SGN, "boundary_layer": LAW_BOUNDARY_LAYER, "linear": LAW_LINEAR}

# -- the layout of data (indices; the compiled module reads the same names) -------------
# constants
LITERAL, LAW, LAMBDA, K1, K2, KS1, KS2, RHO1, RHO2, EPS = range(10)
M1H, M2H, R, G, AMP, L0, L1, TOL = range(10, 18)
# state: z, started, the time of the last sample, the last inputs (5 slots)
Z, STARTED, TIME, INPUTS = 18, 19, 20, 21
SIZE = INPUTS + 5
N_INPUTS, N_OUTPUTS = 5, 11

#: Return codes of the kernel.
OK, WRONG_SIZES, OFF_CIRCLE = 0, 1, 2

#: Methods whose code the kernel reproduces: a subclass overriding one gets no kernel.
_METHODS = ("_configure", "_reset", "set_time", "desired", "_check_position",
            "_law_values", "_switching", "_outputs", "_output_values", "_advance",
            "setup", "set_inputs", "evaluate", "evaluate_into", "step", "get_state",
            "set_state")


def pack(ctrl: MotionForceSMC) -> np.ndarray:
    """The controller's constants, state and current inputs as the kernel's ``data``.

    Parameters
    ----------
    ctrl : MotionForceSMC
        After ``setup`` (or ``set_state``).

    Returns
    -------
    ndarray
        ``data`` (layout: the module's index constants).
    """
    p = ctrl.params
    data = np.zeros(SIZE)
    data[:TOL + 1] = [
        float(ctrl._literal), float(_LAWS[ctrl._law]), p["Lambda"], p["K1"], p["K2"],
        p["Ks1"], p["Ks2"], p["rho1"], p["rho2"], p["boundary_layer"], p["M1h"], p["m2h"],
        p["r"], p["g"], p["angle_amplitude"], p["lambda_mean"], p["lambda_amplitude"],
        p["constraint_tolerance"]]
    st = ctrl._state
    data[Z], data[STARTED], data[TIME] = st["z"], float(bool(st["started"])), ctrl._time
    data[INPUTS:INPUTS + N_INPUTS] = ctrl._inputs
    return data


def store(ctrl: MotionForceSMC, data: np.ndarray) -> None:
    """Write the kernel's state, time and last inputs back into the controller.

    Parameters
    ----------
    ctrl : MotionForceSMC
        The controller ``data`` was packed from.
    data : ndarray
        The kernel's ``data``.
    """
    d = data.tolist()
    ctrl._state.update(z=d[Z], started=d[STARTED] != 0.0)
    ctrl._time = d[TIME]
    ctrl._inputs = np.array(d[INPUTS:INPUTS + N_INPUTS])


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
        return ("the motion/force kernel was called with arrays of the wrong lengths "
                "(data, inputs or outputs)")
    return f"the motion/force kernel returned the unknown error code {code}"


_FUNCTION: list = []  # [cfunc or None] once decided, per process


def _function() -> Any:
    """The compiled kernel (compiled or loaded from numba's cache at the first call)."""
    if not _FUNCTION:
        try:
            module = importlib.import_module(f"{__package__}.motion_force_kernel_compiled")
            function = module.motion_force_kernel
        except Exception as exc:  # noqa: BLE001 - any numba failure means: use Python
            warnings.warn(f"numba could not compile the motion/force kernel ({exc}); "
                          "the controller runs its Python methods", RuntimeWarning,
                          stacklevel=3)
            function = None
        _FUNCTION.append(function)
    return _FUNCTION[0]


def compiled_kernel(ctrl: MotionForceSMC) -> CompiledKernel | None:
    """The controller's kernel, or ``None`` (see the module notes).

    Parameters
    ----------
    ctrl : MotionForceSMC
        After ``setup``.

    Returns
    -------
    cosim.components.kernel.CompiledKernel or None
        With ``data`` packed from the controller's current state and inputs.
    """
    from .motion_force import MotionForceSMC

    if overrides_any(ctrl, MotionForceSMC, _METHODS) or not numba_enabled():
        return None
    function = _function()
    if function is None:
        return None
    return CompiledKernel(function, pack(ctrl), lambda data: store(ctrl, data),
                          describe_error)

