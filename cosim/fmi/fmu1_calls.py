"""The C calls of FMI 1.0 FMUs that fmpy's ``FMU1Slave`` / ``FMU1Model`` do not make
right (the logger callbacks: :mod:`cosim.fmi.fmu_logging`).

FMI 1.0 names an FMU's functions ``<modelIdentifier>_fmi...`` (``TwoMassContact_fmiDoStep``)
and its Boolean is a ``char``.  fmpy 0.3 declares several FMI 1.0 Co-Simulation functions
(``fmiInitializeSlave``, ``fmiDoStep``, ``fmiGetRealStatus`` among them) as returning a
string, so their status is lost, and it types the shared attribute of the binary (``dll.X``)
as it declares it.  The functions here are function objects of their own
(``dll[name]``), typed here, whose status is checked.
"""

from __future__ import annotations

import ctypes
from typing import Any

__all__ = ["hot_path_functions", "call", "last_successful_time"]

_VR = ctypes.POINTER(ctypes.c_uint32)
_REAL = ctypes.POINTER(ctypes.c_double)


def _function(dll, name: str, argtypes: tuple) -> Any:
    f = dll[name]  # a new function object: fmpy's typing of dll.<name> does not reach it
    f.argtypes, f.restype = argtypes, ctypes.c_int
    return f


def hot_path_functions(dll, ident: str, with_step: bool, with_inputs: bool) -> tuple:
    """The hot path's C functions ``<ident>_fmiSetReal``, ``_fmiGetReal`` and, with
    ``with_step`` (Co-Simulation), ``_fmiDoStep`` and, with ``with_inputs`` too,
    ``_fmiSetRealInputDerivatives`` (else None): the signatures of FMI 2.0's, with a
    ``char`` Boolean.

    Parameters
    ----------
    dll : ctypes.CDLL
        The FMU's binary.
    ident : str
        Its model identifier.
    with_step, with_inputs : bool
        Whether the step and the input-derivative functions are wanted.

    Returns
    -------
    tuple
        ``(set, get, step, derivatives)``.
    """
    rw = (ctypes.c_void_p, _VR, ctypes.c_size_t, _REAL)
    f_set = _function(dll, f"{ident}_fmiSetReal", rw)
    f_get = _function(dll, f"{ident}_fmiGetReal", rw)
    f_step = f_deriv = None
    if with_step:
        f_step = _function(dll, f"{ident}_fmiDoStep",
                           (ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_char))
    if with_step and with_inputs:
        f_deriv = _function(dll, f"{ident}_fmiSetRealInputDerivatives",
                            (ctypes.c_void_p, _VR, ctypes.c_size_t,
                             ctypes.POINTER(ctypes.c_int), _REAL))
    return f_set, f_get, f_step, f_deriv


def call(fmu, name: str, argtypes: tuple, *args: Any) -> int:
    """Call ``<modelIdentifier>_<name>`` of an fmpy FMU1 instance's binary.

    Parameters
    ----------
    fmu : fmpy.fmi1.FMU1Slave or fmpy.fmi1.FMU1Model
        The FMU (its ``dll`` and ``modelIdentifier``).
    name : str
        The FMI 1.0 function, e.g. ``"fmiInitializeSlave"``.
    argtypes : tuple
        Its ctypes argument types.
    *args
        The arguments.

    Returns
    -------
    int
        The status (OK or Warning).

    Raises
    ------
    fmpy.fmi1.FMICallException
        A status above Warning (as fmpy raises for the functions it types right).
    """
    from fmpy.fmi1 import FMICallException

    status = _function(fmu.dll, f"{fmu.modelIdentifier}_{name}", argtypes)(*args)
    if status > 1:
        raise FMICallException(name, status)
    return status


def last_successful_time(fmu) -> float | None:
    """``fmiGetRealStatus(fmiLastSuccessfulTime)`` of a Co-Simulation instance, or None
    if the FMU does not give it.

    Parameters
    ----------
    fmu : fmpy.fmi1.FMU1Slave
        The instantiated FMU.

    Returns
    -------
    float or None
    """
    from fmpy.fmi1 import fmi1LastSuccessfulTime

    last = ctypes.c_double()
    try:
        call(fmu, "fmiGetRealStatus", (ctypes.c_void_p, ctypes.c_int, _REAL),
             fmu.component, fmi1LastSuccessfulTime, ctypes.byref(last))
    except Exception:  # noqa: BLE001 - not given (or not available): a plain Discard
        return None
    return last.value
