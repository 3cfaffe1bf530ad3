"""FMI 1.0 / 2.0 / 3.0 Co-Simulation FMUs as components (through fmpy's low-level classes).

The hot calls (set inputs, get outputs, do step) go straight to the FMU's C
functions with preallocated ctypes arrays and a status check, bypassing fmpy's
per-call Python wrappers.

* Parameters and start values are set by name before initialization, with checks of
  the variable's existence, causality (parameter, or input for start values) and
  type (Real/Float64 take numbers, Integer/Int32 and Enumeration integers, Boolean
  ``true``/``false``, String strings); a wrong one is a ConfigError naming the key.
* Direct feedthrough comes from the ModelStructure (see :mod:`cosim.fmi.fmu_description`).
* The FMU's log messages go to the Python logger ``cosim.fmu.<component>`` (OK ->
  DEBUG, Warning -> WARNING, Discard/Error/Fatal -> ERROR); the last messages are
  attached to :class:`~cosim.errors.StepFailed`.  Debug logging inside the FMU is
  switched on by the ``logging`` option or when that logger is at DEBUG level.
* Input extrapolation: ``"hold"`` (zero-order hold, default) or ``"linear"``: before
  each ``doStep`` the input slopes ``(u_k - u_{k-1})/(t_k - t_{k-1})`` (0 at the first
  step) are passed with ``fmi2SetRealInputDerivatives`` (FMI 2.0, only if the FMU
  declares ``canInterpolateInputs``; FMI 3.0 Co-Simulation has no such call, so
  ``"linear"`` is refused there).
* Rollback: :meth:`FMUComponent.get_state` / :meth:`FMUComponent.set_state` use
  ``getFMUstate``/``setFMUstate`` when ``canGetAndSetFMUstate`` is declared.
* Model Exchange FMUs: see :mod:`cosim.fmi.fmu_me` (CVode or a scipy integrator, with events).
* Ports of every numeric type, FMI 3 arrays element by element: :mod:`cosim.fmi.fmu_signals`.
* An FMU that asks to end the simulation raises :class:`~cosim.errors.FMUTerminated` at
  the time it chose (the master ends the run there, status ``"terminated"``).
* FMI 1.0 (``fmpy.fmi1.FMU1Slave``; the C functions ``<modelIdentifier>_fmiDoStep``
  ...): parameters and start values are set before ``fmiInitializeSlave``; a
  ``fmiDoStep`` returning Discard ends the simulation at ``fmiLastSuccessfulTime`` (FMI
  1.0 has no terminate flag and no FMU state to retry from); rollback is refused (no
  FMU state in FMI 1.0).
* FMI 3.0 event mode: an FMU declaring ``hasEventMode`` is instantiated with
  ``eventModeUsed`` (and ``earlyReturnAllowed`` if it declares
  ``mightReturnEarlyFromDoStep``) unless ``event_mode=False``.  A ``doStep`` that
  returns ``eventHandlingNeeded`` is followed, at ``lastSuccessfulTime`` (an early
  return) or at the end of the step, by Event Mode (``fmi3EnterEventMode``,
  ``fmi3UpdateDiscreteStates`` while ``discreteStatesNeedUpdate``,
  ``fmi3EnterStepMode``) and a ``doStep`` over the rest of the communication step;
  discrete inputs (Integer, Boolean, Enumeration, discrete Real) that change at a
  communication point are set in Event Mode.  The master's grid does not change.
"""

from __future__ import annotations

import collections
import ctypes
import functools
import logging
import math
import os
from collections.abc import Mapping
from typing import Any, NoReturn, cast

import numpy as np

from cosim.components.component import Component
from cosim.components.protocol import NativeInterface
from cosim.components.text_signals import TEXT_TYPES, TEXTS
from cosim.errors import (
    ConfigError,
    FMULoadError,
    FMUTerminated,
    InitializationRejected,
    RollbackNotSupported,
    StepFailed,
)
from cosim.fmi import fmu1_calls, fmu_logging
from cosim.process import breadcrumbs
from cosim.process.breadcrumbs import CODE, TIME

from .fmu_description import REAL_TYPES, FMUInfo, load_fmu_info
from .fmu_signals import TypedPorts, array_shape, port_refusal, size_parameters

__all__ = ["FMUComponent", "describe_fmu"]

_log = logging.getLogger(__name__)

from .fmu_description import describe_fmu  # noqa: E402  (re-export)

#: fmpy setter of each settable variable type, by FMI version
_SETTERS = {
    1: {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger",
        "Boolean": "setBoolean", "String": "setString"},
    2: {"Real": "setReal", "Integer": "setInteger", "Enumeration": "setInteger",
        "Boolean": "setBoolean", "String": "setString"},
    3: {"Float64": "setFloat64", "Float32": "setFloat32", "Int8": "setInt8",
        "UInt8": "setUInt8", "Int16": "setInt16", "UInt16": "setUInt16", "Int32": "setInt32",
        "UInt32": "setUInt32", "Int64": "setInt64", "UInt64": "setUInt64",
        "Enumeration": "setInt64", "Boolean": "setBoolean", "String": "setString",
        "Binary": "setBinary"},
}
#: integer types: a start or parameter value must be an integer (an integral float too)
_INTEGER_TYPES = ("Integer", "Enumeration", "Int8", "UInt8", "Int16", "UInt16", "Int32",
                  "UInt32", "Int64", "UInt64")


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _value_of_type(t: str, value: Any) -> Any:
    """``value`` converted to what the fmpy setter of type ``t`` takes, or raise
    ValueError with what the type expects."""
    if t in REAL_TYPES:
        if _is_number(value):
            return float(value)
        raise ValueError("expected a number")
    if t in _INTEGER_TYPES:
        if _is_number(value) and float(value).is_integer():
            return int(value)
        raise ValueError("expected an integer")
    if t == "Boolean":
        if isinstance(value, bool) or (_is_number(value) and value in (0, 1)):
            return bool(value)
        raise ValueError("expected true or false")
    if t == "String":
        if isinstance(value, str):
            return value
        raise ValueError("expected a string")
    if t == "Binary":
        if isinstance(value, str):
            try:
                return bytes.fromhex(value)
            except ValueError:
                pass
        raise ValueError("expected hexadecimal digits (a string)")
    raise ValueError(f"setting a {t} variable is not supported")


def _address(fn) -> int:
    """The address of a ctypes function or pointer (an int already: itself)."""
    if isinstance(fn, int):
        return fn
    address = ctypes.cast(fn, ctypes.c_void_p).value
    if address is None:  # NULL (a None stored in the address table raised TypeError too)
        raise TypeError(f"{fn!r} is a NULL pointer: the compiled loop cannot call it")
    return address


def _start_numbers(var) -> list[float] | None:
    """The start value(s) of a variable as floats, one per element (a String or
    Binary: its text code, :mod:`cosim.components.text_signals`; None: no start, or not numeric)."""
    start = var.start
    if var.type in TEXT_TYPES:
        text = "" if start is None else str(start)
        if var.type == "Binary":
            try:
                return [TEXTS.code(bytes.fromhex(text))]
            except ValueError:
                return None
        return [TEXTS.code(text)]
    if start is None:
        return None
    items = str(start).split()
    if var.type == "Boolean":
        return [1.0 if x.lower() in ("true", "1") else 0.0 for x in items]
    try:
        return [float(x) for x in items]
    except ValueError:
        return None


#: event times listed in ``describe()`` (the count covers all)
_EVENT_TIMES_KEPT = 1000

_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_LEVEL = (logging.DEBUG, logging.WARNING, logging.ERROR, logging.ERROR, logging.ERROR,
          logging.INFO)


def _refused_instantiation() -> None:
    """fmpy's FMI 1.0 ``instantiate`` returns a NULL instance without raising."""
    raise RuntimeError("the FMU returned no instance")


class _State:
    """An FMU state snapshot (freed when the component terminates)."""

    __slots__ = ("handle", "owner")

    def __init__(self, handle: Any, owner: FMUComponent) -> None:
        self.handle = handle
        self.owner = owner


#: What :meth:`FMUComponent.get_state` returns: the FMU state, the time, the previous
#: inputs and time (linear extrapolation), the discrete inputs set (event mode).
_Snapshot = tuple[_State, float, "np.ndarray | None", "float | None", "np.ndarray | None"]


class FMUComponent(Component):
    """A Co-Simulation FMU as a component.

    Parameters
    ----------
    name : str
        Instance name.
    path : path
        The ``.fmu`` file.
    fmi_version : int, optional
        Expected FMI version (1, 2 or 3); checked against the file.
    parameters : mapping, optional
        Values of parameters by variable name.
    start : mapping, optional
        Start values of inputs by name.
    sample_period : float, optional
        Own communication period (multiple of the master's step).
    input_extrapolation : {"hold", "linear"}
        See the module docstring.
    logging_on : bool
        Switch on the FMU's debug logging.
    feedthrough : mapping of str to sequence of str, optional
        Direct feedthrough of the listed outputs (output -> inputs it depends on),
        replacing what the ModelStructure says (for FMUs whose model description does
        not declare dependencies).
    event_mode : bool or None
        FMI 3.0 Co-Simulation: use the FMU's Event Mode (and early return) where it
        declares ``hasEventMode`` (``mightReturnEarlyFromDoStep``).  None (default): an
        FMU that declares it but refuses to be instantiated with ``eventModeUsed`` is
        instantiated again without it, with one WARNING (logger
        ``cosim.fmi.fmu_component``) naming the FMU.  True: that refusal is a
        :class:`~cosim.errors.StepFailed` instead.  False: ``eventModeUsed = false``,
        the FMU handles its events inside ``doStep``.
    build : bool
        An FMU that ships C sources and no binary for this platform: build the binary
        (True, the default) or read its model description only (False: a component a
        configuration is checked against, which :meth:`setup` refuses;
        :func:`~cosim.fmi.fmu_description.load_fmu_info`).

    Raises
    ------
    FMULoadError
        Corrupt file, no binary for this platform, Model Exchange only.
    ConfigError
        Unknown variable, wrong causality or type, unsupported extrapolation.
    """

    # the breadcrumb words and call codes (set in setup; cosim.process.breadcrumbs)
    _crumbs = breadcrumbs.crumbs()
    _cc_set = _cc_get = _cc_step = -1.0

    def __init__(self, name: str, path: str | os.PathLike, *, fmi_version: int | None = None,
                 parameters: Mapping[str, Any] | None = None,
                 start: Mapping[str, float] | None = None, sample_period: float | None = None,
                 input_extrapolation: str = "hold", logging_on: bool = False,
                 feedthrough: Mapping[str, Any] | None = None,
                 event_mode: bool | None = None, build: bool = True) -> None:
        self.name = name
        self.sample_period = sample_period
        self.info: FMUInfo = load_fmu_info(path, build=build)
        key = f"components.{name}"
        self._check_interface()
        clocks = [v.name for v in self.info.md.modelVariables if v.type == "Clock"]
        if clocks:
            raise FMULoadError(f"{self.info.path}: the FMU has clocks ({', '.join(clocks)}); "
                               f"FMI 3 clocks are not supported (FMUs without clocks are)")
        if fmi_version is not None and fmi_version != self.info.fmi_version:
            raise ConfigError(f"the FMU {self.info.path.name} is FMI "
                              f"{self.info.md.fmiVersion}", key=f"{key}.fmi_version",
                              value=fmi_version)
        self.input_names = self.info.inputs
        self.output_names = self.info.outputs
        self.direct_feedthrough = dict(self.info.feedthrough)
        for out, deps in (feedthrough or {}).items():
            fkey = f"{key}.feedthrough.{out}"
            if out not in self.output_names:
                raise ConfigError(f"the FMU {self.info.path.name} has no output {out!r}; "
                                  f"outputs: {', '.join(self.output_names)}", key=fkey,
                                  value=list(deps))
            bad = [d for d in deps if d not in self.input_names]
            if bad:
                raise ConfigError(f"the FMU {self.info.path.name} has no input {bad[0]!r}; "
                                  f"inputs: {', '.join(self.input_names)}", key=fkey,
                                  value=list(deps))
            if deps:
                self.direct_feedthrough[out] = frozenset(deps)
            else:
                self.direct_feedthrough.pop(out, None)
        variables = self.info.variables
        self._values: list[tuple[Any, Any]] = []  # (variable, value) set before init
        for pname, value in (parameters or {}).items():
            pkey = f"{key}.parameters.{pname}"
            if getattr(variables.get(pname), "causality", None) == "structuralParameter":
                self._check_structural(variables[pname], value, pkey)
                continue  # its start value: nothing to set
            self._values.append((self._check(variables, pname, value, ("parameter",), pkey),
                                 value))
        ports = self.info.ports
        starts = {}
        for n in self.input_names:
            vname, element = ports[n]
            x = _start_numbers(variables[vname])
            if x and len(x) == 1:  # FMI 3: one start value for every element of an array
                x = x * (element + 1)
            starts[n] = x[element] if x and element < len(x) else 0.0
        for iname, value in (start or {}).items():
            var = self._check(variables, iname, value, ("input",), f"{key}.start.{iname}")
            self._values.append((var, value))
            if getattr(var, "dimensions", None):
                for n, x in zip((p for p in self.input_names if ports[p][0] == iname),
                                self._array_value(var, value), strict=True):
                    starts[n] = float(x)
            elif iname in starts and var.type in TEXT_TYPES:
                starts[iname] = TEXTS.code(_value_of_type(var.type, value))
            elif iname in starts:
                starts[iname] = float(_value_of_type(var.type, value))
        self.input_start = starts
        if input_extrapolation not in ("hold", "linear"):
            raise ConfigError('expected "hold" or "linear"', key=f"{key}.input_extrapolation",
                              value=input_extrapolation)
        if input_extrapolation == "linear":
            if self.info.fmi_version == 3:
                raise ConfigError("linear input extrapolation is not supported for FMI 3.0 "
                                  "Co-Simulation FMUs (no SetRealInputDerivatives); use "
                                  '"hold"', key=f"{key}.input_extrapolation",
                                  value=input_extrapolation)
            if not self.info.md.coSimulation.canInterpolateInputs:
                raise ConfigError(f"the FMU {self.info.path.name} cannot interpolate inputs "
                                  f"(canInterpolateInputs is false); use \"hold\"",
                                  key=f"{key}.input_extrapolation", value=input_extrapolation)
        self.input_extrapolation = input_extrapolation
        cs = self.info.md.coSimulation
        #: FMI 3.0 Co-Simulation instantiated with eventModeUsed / earlyReturnAllowed
        self.event_mode_used = bool(event_mode is not False and self.info.fmi_version == 3
                                    and getattr(cs, "hasEventMode", False))
        #: event_mode=True: an FMU refusing eventModeUsed is an error, not a fallback
        self.event_mode_required = event_mode is True
        self.early_return_allowed = bool(self.event_mode_used
                                         and getattr(cs, "mightReturnEarlyFromDoStep", False))
        self.logging_on = bool(logging_on)
        self._fmu: Any = None  # fmpy's FMU2Slave / FMU3Slave (an untyped library)
        self._failed: int | None = None  # the status of the call that failed
        #: event mode: the times at which the FMU's Event Mode was entered during steps
        #: and input changes (in call order, also of steps later rolled back)
        self.event_times: list[float] = []
        self._states: set[_State] = set()  # saved, not yet freed
        self._log = logging.getLogger(f"cosim.fmu.{name}")
        self._recent: collections.deque[str] = collections.deque(maxlen=20)

    # -------------------------------------------------------------- checks
    def _check_instantiable(self) -> None:
        """Refuse to set up a component made from a model description only."""
        if self.info.description_only:
            raise FMULoadError(f"{self.info.path}: {self.name} was made from the model "
                               f"description only (build=False): it cannot be set up")

    def _capabilities(self):
        """The model description's element of the interface used (its flags)."""
        return self.info.md.coSimulation

    def _check_interface(self) -> None:
        md = self.info.md
        if md.coSimulation is None:
            raise FMULoadError(
                f"{self.info.path}: {md.modelName} is a Model Exchange FMU only; run it with "
                f"interface = \"model-exchange\" (cosim.fmi.fmu_me: integrated with scipy, with "
                f"events), or export it with Co-Simulation support")

    def _check(self, variables: dict, vname: str, value: Any, causalities: tuple[str, ...],
               key: str):
        var = variables.get(vname)
        if var is None:
            raise ConfigError(f"the FMU {self.info.path.name} has no variable {vname!r}",
                              key=key, value=value)
        if var.causality not in causalities:
            raise ConfigError(f"{vname!r} has causality {var.causality!r}; expected "
                              f"{' or '.join(causalities)}", key=key, value=value)
        if var.variability == "constant":
            raise ConfigError(f"{vname!r} is a constant", key=key, value=value)
        t = var.type
        if t not in _SETTERS[self.info.fmi_version]:
            raise ConfigError(f"{vname!r} is of type {t}; setting a {t} variable is not "
                              f"supported", key=key, value=value)
        dims = getattr(var, "dimensions", None)
        try:
            if dims:
                self._array_value(var, value)
            else:
                _value_of_type(t, value)
        except ValueError as exc:
            raise ConfigError(f"{vname!r} is of type {t}{' (an array)' if dims else ''}: "
                              f"{exc}", key=key, value=value) from None
        return var

    def _sized_by(self) -> dict:
        """The structural parameters that size ports: name -> (variable, the arrays)."""
        out: dict[str, tuple[Any, list[str]]] = {}
        variables = self.info.variables
        for vname in dict.fromkeys(v for v, _ in self.info.ports.values()):
            for ref in size_parameters(variables[vname]):
                out.setdefault(ref.name, (ref, []))[1].append(vname)
        return out

    def _check_structural(self, var, value: Any, key: str) -> None:
        """A structural parameter given a value: its start value only (the ports are
        sized by it; the master does not use Configuration Mode)."""
        start = int(var.start)
        if _is_number(value) and value == start:
            return
        arrays = self._sized_by().get(var.name, (None, []))[1]
        sizes = f" (the size of {', '.join(arrays)})" if arrays else ""
        raise ConfigError(f"{var.name!r} is a structural parameter{sizes}: only its start "
                          f"value {start} is supported (the ports are sized by it; "
                          f"structural parameters are not set in Configuration Mode)",
                          key=key, value=value)

    def _check_sizes(self, t: float) -> None:
        """After initialization: each structural parameter sizing a port has the value
        the ports were sized by (its start); otherwise a one-line FMULoadError."""
        for name, (var, arrays) in self._sized_by().items():
            setter = _SETTERS[3].get(var.type)
            if setter is None:  # not a type a size can be read as: nothing to check
                continue
            getter = getattr(self._fmu, setter.replace("set", "get", 1))
            value = self._guard(f"get {name}", t,
                                lambda g=getter, v=var: g([v.valueReference]))[0]
            if int(value) != int(var.start):
                raise FMULoadError(f"{self.info.path}: the structural parameter {name!r} is "
                                   f"{value} after initialization, not its start value "
                                   f"{var.start} by which {', '.join(arrays)} were sized")

    @property
    def handles_variable_steps(self) -> bool:
        """Can the communication step vary from step to step (sample-time jitter)?
        Co-Simulation: the FMU's ``canHandleVariableCommunicationStepSize``."""
        return bool(getattr(self.info.md.coSimulation,
                            "canHandleVariableCommunicationStepSize", False))

    def _array_value(self, var, value: Any) -> list:
        """The flat list of element values of an FMI 3 array variable (a list of the
        variable's size, or a single value for every element)."""
        shape = array_shape(var)
        if shape is None:
            raise ValueError("its size is not given (its dimension names a variable without "
                             "an integer start value)")
        size = math.prod(shape)
        items = value if isinstance(value, list) else None
        if items is None or len(items) != size:
            raise ValueError(f"expected a list of {size} values")
        return [_value_of_type(var.type, x) for x in items]

    def port_refusal(self, name: str) -> str | None:
        """Why the FMU variable ``name`` is not a port (None if it is one or there is no
        such variable): one line naming the FMU, the variable and what is supported.

        Parameters
        ----------
        name : str
            A variable name.

        Returns
        -------
        str or None
        """
        var = self.info.variables.get(name)
        reason = None if var is None else port_refusal(self.info.fmi_version, var)
        return f"the FMU {self.info.path.name}: {reason}" if reason else None

    @property
    def signal_types(self) -> dict[str, str]:
        """The ports of a type other than Real/Float64, port -> FMI type name (the
        master records them in ``metadata["signal_types"]``; plots draw integer and
        boolean ones as steps; String and Binary ones carry text codes,
        :mod:`cosim.components.text_signals`)."""
        variables, ports = self.info.variables, self.info.ports
        return {n: variables[ports[n][0]].type for n in self.input_names + self.output_names
                if variables[ports[n][0]].type not in ("Real", "Float64", "Float32")}

    @property
    def port_types(self) -> dict[str, str]:
        """Every port's FMI type name (``Real``, ``Float64``, ``Float32``, ``Int8``,
        ``Enumeration``, ...): the declared types that decide which connections convert
        exactly (:mod:`cosim.master.conversions`)."""
        variables, ports = self.info.variables, self.info.ports
        return {n: variables[ports[n][0]].type for n in self.input_names + self.output_names}

    @property
    def port_arrays(self) -> dict[str, tuple[tuple[int, ...], tuple[str, ...]]]:
        """The FMI 3 array variables among the ports: name -> (shape, element port names
        in row-major order), for connections written with the array's name alone."""
        arrays: dict[str, list[str]] = {}
        for n in self.input_names + self.output_names:
            vname, _ = self.info.ports[n]
            if getattr(self.info.variables[vname], "dimensions", None):
                arrays.setdefault(vname, []).append(n)
        return {v: (cast(tuple, array_shape(self.info.variables[v])), tuple(names))
                for v, names in arrays.items()}

    def describe(self) -> dict:
        """Metadata about the FMU (for results)."""
        md = self.info.md
        return {"fmu": str(self.info.path), "model_name": md.modelName,
                "fmi_version": md.fmiVersion, "guid": md.guid,
                "generation_tool": md.generationTool,
                "input_extrapolation": self.input_extrapolation,
                "event_mode": self.event_mode_used,
                **({"events": len(self.event_times),
                    "event_times": self.event_times[:_EVENT_TIMES_KEPT]}
                   if self.event_mode_used else {}),
                "parameters": {v.name: val for v, val in self._values}}

    # ---------------------------------------------------------- compiled loop
    def compiled_refusal(self) -> str | None:
        """Why the master's engine cannot call this FMU's C functions itself and calls
        its Python methods back instead (``None``: it can, :meth:`native_interface`).

        Returns
        -------
        str or None
        """
        cls = type(self)
        calls = ("set_inputs", "evaluate", "evaluate_into", "step", "setup")
        if any(getattr(cls, m) is not getattr(FMUComponent, m) or m in vars(self)
               for m in calls):
            return (f"component {self.name!r} ({cls.__name__}) is not a plain Co-Simulation "
                    f"FMU component (its calls differ)")
        if self._fmu is None or self._f_step is None:
            return f"component {self.name!r} is not set up for co-simulation"
        if self._typed_in is not None or self._typed_out is not None:
            return f"component {self.name!r} has ports of a type other than Real/Float64"
        if self.input_extrapolation != "hold":
            return f"component {self.name!r} extrapolates its inputs linearly"
        if self.event_mode_used or getattr(self, "_disc_idx", None) is not None:
            return f"component {self.name!r} uses FMI 3 Event Mode"
        return None

    def native_interface(self) -> NativeInterface | None:
        """The C functions, instance and value references the compiled loop calls
        (:mod:`cosim.master.compiled`), or ``None`` when it cannot
        (:meth:`compiled_refusal`; before :meth:`setup` and after :meth:`terminate`).

        Returns
        -------
        cosim.components.protocol.NativeInterface or None
        """
        if self.compiled_refusal() is not None:
            return None
        return NativeInterface(
            fmi_version=self._fmi, set_real=_address(self._f_set),
            get_real=_address(self._f_get), do_step=_address(self._f_step),
            instance=_address(self._instance), vr_in=ctypes.addressof(self._vr_in),
            vr_out=ctypes.addressof(self._vr_out), time=self._native_time,
            sync=self._native_sync, fail=self._native_fail, calls=self._calls,
            keep=(self._vr_in, self._vr_out, self._f_set, self._f_get, self._f_step))

    def _native_time(self) -> float:
        return self._t

    def _native_sync(self, time: float, inputs: np.ndarray) -> None:
        """After compiled steps: the FMU's time and the inputs last set."""
        if self._n_in:
            self._in_view[:] = inputs
        self._t = float(time)

    def _native_fail(self, call: str, code: int, time: float,
                     terminated_at: float | None) -> NoReturn:
        """Raise what :meth:`set_inputs` / :meth:`evaluate` / :meth:`step` raise for the
        status ``code`` of the C call ``call`` (``set``, ``get``, ``step``)."""
        if terminated_at is not None:
            self._terminated(terminated_at, "fmi3DoStep")
        if call == "step":
            self._check_step(code, time)
        setter, getter, _ = self._calls
        raise self._fail(setter if call == "set" else getter, code, self._t)

    # -------------------------------------------------------------- logging
    def _log_message(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = (message or b"").decode("utf-8", "replace")
        cat = (category or b"").decode("utf-8", "replace")
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self._recent.append(f"[{label}] {text}")
        self._log.log(_LEVEL[status] if 0 <= status < len(_LEVEL) else logging.ERROR,
                      "[%s%s] %s", label, f" {cat}" if cat else "", text)

    def recent_log(self) -> str:
        """The FMU's recent log messages, one string."""
        return " | ".join(self._recent)

    # -------------------------------------------------------------- lifecycle
    def setup(self, start_time: float) -> None:
        # breadcrumbs (cosim.process.breadcrumbs): the call in progress, for a supervisor to
        # name after the process died in it: one store before each call of the hot
        # path (the master's loop stores the time once per point), two in _guard
        self._crumbs = breadcrumbs.crumbs()
        self._check_instantiable()
        info = self.info
        md = info.md
        self._failed = None
        self._recent.clear()
        self.event_times = []
        self._t_prev: float | None = None
        self._u_prev: np.ndarray | None = None
        logging_on = self.logging_on or self._log.isEnabledFor(logging.DEBUG)
        unzip = info.unzip_dir()
        try:
            if info.fmi_version == 1:
                self._setup1(unzip, md, start_time, logging_on)
            elif info.fmi_version == 2:
                self._setup2(unzip, md, start_time, logging_on)
            else:
                self._setup3(unzip, md, start_time, logging_on)
        except StepFailed:
            raise
        except OSError as exc:
            raise FMULoadError(f"{info.path}: cannot load the FMU's binary ({exc})") from None
        self._prepare_fast_calls()
        self._t = start_time   # failures before the first step name the start time
        self._cc_set, self._cc_get, self._cc_step = (
            breadcrumbs.call_code(self.name, c) for c in self._calls)

    def _setup1(self, unzip: str, md, start_time: float, logging_on: bool) -> None:
        from fmpy.fmi1 import FMU1Slave

        self._fmu = self._load_binary(FMU1Slave, md, unzip, md.coSimulation.modelIdentifier)
        self._instantiate1("fmiInstantiateSlave", start_time, logging_on)
        self._guard("fmiInitializeSlave", start_time,
                    lambda: fmu1_calls.call(self._fmu, "fmiInitializeSlave",
                                            (ctypes.c_void_p, ctypes.c_double, ctypes.c_char,
                                             ctypes.c_double),
                                            self._fmu.component, start_time, b"\0", 0.0),
                    error=InitializationRejected)

    def _instantiate1(self, call: str, start_time: float, logging_on: bool) -> None:
        """Instantiate ``self._fmu`` (FMI 1.0, CS or ME; ``call`` names the function)
        with the logger callback and set the parameters and start values (FMI 1.0 sets
        both before initializing)."""
        fmu = self._fmu
        self._log_key: int | None = fmu_logging.register(self.name, self._log_message)
        cb = fmu_logging.callbacks1()
        self._callbacks: tuple[Any, ...] = (cb,)  # kept alive while the FMU lives
        self._guard(call, start_time,
                    lambda: fmu.instantiate(functions=cb, loggingOn=logging_on))
        if fmu.component is None:  # fmpy's FMU1Slave does not check
            self._guard(call, start_time, _refused_instantiation)
        fmu_logging.alias(self._log_key, fmu.component)
        self._apply_values(start_time, phase="instantiated")
        self._apply_values(start_time, phase="initialization")

    def _setup2(self, unzip: str, md, start_time: float, logging_on: bool) -> None:
        from fmpy.fmi2 import FMU2Slave

        self._fmu = self._load_binary(FMU2Slave, md, unzip, md.coSimulation.modelIdentifier)
        self._instantiate2(start_time, logging_on)

    def _load_binary(self, cls, md, unzip: str, ident: str):
        """``cls(...)`` (an fmpy FMU class): loads the shared library.  fmpy raises a
        bare ``Exception`` when it is missing or does not load: an FMULoadError."""
        try:
            return cls(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident,
                       instanceName=self.name)
        except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exceptions here
            msg = " ".join(str(exc).split())
            raise FMULoadError(f"{self.info.path}: cannot load the FMU's binary "
                               f"({msg})") from None

    def _instantiate2(self, start_time: float, logging_on: bool) -> None:
        """Instantiate ``self._fmu`` (FMI 2.0, CS or ME) with the logger callback, set
        up the experiment and initialize, applying parameters and start values."""
        fmu = self._fmu
        key = self._log_key = fmu_logging.register(self.name, self._log_message)
        cb = fmu_logging.callbacks2(key)
        self._callbacks = (cb,)  # kept alive while the FMU lives
        self._guard("fmi2Instantiate", start_time,
                    lambda: fmu.instantiate(callbacks=cb, loggingOn=logging_on))
        self._guard("fmi2SetupExperiment", start_time,
                    lambda: fmu.setupExperiment(startTime=start_time))
        self._apply_values(start_time, phase="instantiated")
        self._guard("fmi2EnterInitializationMode", start_time, fmu.enterInitializationMode,
                    error=InitializationRejected)
        self._apply_values(start_time, phase="initialization")
        self._guard("fmi2ExitInitializationMode", start_time, fmu.exitInitializationMode,
                    error=InitializationRejected)

    def _setup3(self, unzip: str, md, start_time: float, logging_on: bool) -> None:
        from fmpy.fmi3 import FMU3Slave

        self._fmu = self._load_binary(FMU3Slave, md, unzip, md.coSimulation.modelIdentifier)
        try:
            self._instantiate3("fmi3InstantiateCoSimulation", start_time, logging_on,
                               eventModeUsed=self.event_mode_used,
                               earlyReturnAllowed=self.early_return_allowed)
        except StepFailed as exc:
            if not (self.event_mode_used and exc.call == "fmi3InstantiateCoSimulation"):
                raise
            self._without_event_mode(exc)
            self._instantiate3("fmi3InstantiateCoSimulation", start_time, logging_on)
        if self.event_mode_used:  # initialization ends in Event Mode
            self._event_update(start_time)

    def _without_event_mode(self, refusal: StepFailed) -> None:
        """The FMU declares ``hasEventMode`` but refused ``eventModeUsed`` (its
        instantiation returned NULL): go on without Event Mode (events inside
        ``fmi3DoStep``, as with ``event_mode=False``) with one WARNING, or, where Event
        Mode was asked for (``event_mode=True``), a StepFailed."""
        why = (f"the FMU {self.info.path.name} declares hasEventMode but refused to be "
               f"instantiated with eventModeUsed")
        if self.event_mode_required:
            raise StepFailed(self.name, refusal.time, refusal.status, call=refusal.call,
                             log=f"{why}, and event_mode = true asks for it (without "
                                 f"event_mode it runs without Event Mode); {refusal.log}"
                                 .strip("; "))
        _log.warning("%s: %s; instantiated again without it (events handled inside "
                     "fmi3DoStep, as with event_mode = false)", self.name, why)
        self.event_mode_used = self.early_return_allowed = False
        self._failed = None
        self._recent.clear()

    def _instantiate3(self, call: str, start_time: float, logging_on: bool,
                      **flags: bool) -> None:
        """Instantiate ``self._fmu`` (FMI 3.0, CS or ME; ``call`` names the function in
        messages; ``flags``: eventModeUsed, earlyReturnAllowed of Co-Simulation) with the
        log callback and initialize, applying parameters and start values."""
        fmu = self._fmu

        def log_message(env, status, category, message):
            self._log_message(status, category, message)

        self._callbacks = (log_message,)
        self._guard(call, start_time,
                    lambda: fmu.instantiate(loggingOn=logging_on, logMessage=log_message,
                                            **flags))
        self._apply_values(start_time, phase="instantiated")
        self._guard("fmi3EnterInitializationMode", start_time,
                    lambda: fmu.enterInitializationMode(startTime=start_time),
                    error=InitializationRejected)
        self._apply_values(start_time, phase="initialization")
        self._guard("fmi3ExitInitializationMode", start_time, fmu.exitInitializationMode,
                    error=InitializationRejected)
        self._check_sizes(start_time)

    def _event_update(self, t: float) -> None:
        """FMI 3.0 Co-Simulation in Event Mode at ``t``: ``fmi3UpdateDiscreteStates``
        until no further update is needed (at most 100 times), then ``fmi3EnterStepMode``.
        An FMU asking to terminate raises FMUTerminated at ``t``."""
        fmu = self._fmu
        for _ in range(100):
            needed, terminate, *_ = self._guard("fmi3UpdateDiscreteStates", t,
                                                fmu.updateDiscreteStates)
            if terminate:
                self._terminated(t, "fmi3UpdateDiscreteStates")
            if not needed:
                break
        else:
            raise StepFailed(self.name, t, "discrete states never settled",
                             call="fmi3UpdateDiscreteStates",
                             log="discreteStatesNeedUpdate after 100 updates; "
                                 + self.recent_log())
        self._guard("fmi3EnterStepMode", t, fmu.enterStepMode)

    def _event(self, t: float) -> None:
        """Event Mode at ``t`` (Co-Simulation event mode): enter it and update."""
        self._guard("fmi3EnterEventMode", t, self._fmu.enterEventMode)
        self.event_times.append(t)
        self._event_update(t)

    def _apply_values(self, t: float, phase: str) -> None:
        """Parameters in the instantiated state, input start values in initialization."""
        fmu = self._fmu
        for var, value in self._values:
            if (var.causality == "parameter") != (phase == "instantiated"):
                continue
            vr = [var.valueReference]
            t_ = var.type
            setter = getattr(fmu, _SETTERS[self.info.fmi_version][t_])  # checked in _check
            # fmpy's setters encode strings themselves
            vals = (self._array_value(var, value) if getattr(var, "dimensions", None)
                    else [_value_of_type(t_, value)])
            self._guard(f"set {var.name}", t, functools.partial(setter, vr, vals),
                        error=InitializationRejected)

    @property
    def _calls(self) -> tuple[str, str, str]:
        """The C functions of the hot path (set, get, step), for breadcrumbs and
        messages."""
        return {1: ("fmiSetReal", "fmiGetReal", "fmiDoStep"),
                2: ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")}.get(
            self.info.fmi_version, ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep"))

    def _guard(self, call: str, t: float, fn, error: type[StepFailed] = StepFailed):
        """Call ``fn``; a failing status raises ``error`` (a :class:`StepFailed`) naming
        the call, the time, the status and the FMU's recent log."""
        from fmpy.fmi1 import FMICallException

        crumbs = self._crumbs
        crumbs[CODE], crumbs[TIME] = breadcrumbs.call_code(self.name, call), t
        try:
            return fn()
        except FMICallException as exc:
            status = _STATUS[exc.status] if 0 <= exc.status < len(_STATUS) else str(exc.status)
            self._failed = exc.status
            raise error(self.name, t, status, call=call, log=self.recent_log()) from None
        except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exception on instantiate
            self._failed = 3
            raise error(self.name, t, "Error", call=call,
                        log=f"{exc}; {self.recent_log()}".strip("; ")) from None

    def _prepare_fast_calls(self, with_step: bool = True) -> None:
        fmu = self._fmu
        n_in, n_out = len(self.input_names), len(self.output_names)
        variables = self.info.variables
        v = self.info.fmi_version
        vr_t = ctypes.c_uint32
        ports = self.info.ports
        self._vr_in = (vr_t * n_in)(*[variables[ports[n][0]].valueReference
                                      for n in self.input_names])
        self._vr_out = (vr_t * n_out)(*[variables[ports[n][0]].valueReference
                                        for n in self.output_names])
        self._c_in = (ctypes.c_double * n_in)()
        self._c_out = (ctypes.c_double * n_out)()
        self._in_view = np.ctypeslib.as_array(self._c_in) if n_in else np.zeros(0)
        self._out_view = np.ctypeslib.as_array(self._c_out) if n_out else np.zeros(0)
        self._n_in, self._n_out = n_in, n_out
        self._instance = fmu.component
        dll = fmu.dll
        self._typed_in = self._typed_ports(self.input_names, dll)
        self._typed_out = self._typed_ports(self.output_names, dll)
        # the FMU's C functions (ctypes, untyped); no step function without a step (Model
        # Exchange, where this class only reads and writes the ports)
        self._f_step: Any
        self._f_deriv: Any
        if v == 1:  # the C signatures of FMI 2.0, prefixed by the model identifier
            self._f_set, self._f_get, self._f_step, self._f_deriv = (
                fmu1_calls.hot_path_functions(dll, fmu.modelIdentifier, with_step, n_in > 0))
        if v == 2:
            self._f_set = dll.fmi2SetReal
            self._f_get = dll.fmi2GetReal
            self._f_step = dll.fmi2DoStep if with_step else None
            self._f_deriv = dll.fmi2SetRealInputDerivatives if n_in and with_step else None
        if v in (1, 2):
            self._c_order = (ctypes.c_int * n_in)(*([1] * n_in))
            self._c_slope = (ctypes.c_double * n_in)()
            self._slope_view = np.ctypeslib.as_array(self._c_slope) if n_in else np.zeros(0)
        else:
            self._f_set = dll.fmi3SetFloat64
            self._f_get = dll.fmi3GetFloat64
            self._f_step = dll.fmi3DoStep if with_step else None
            self._b_event = ctypes.c_bool()
            self._b_term = ctypes.c_bool()
            self._b_early = ctypes.c_bool()
            self._d_last = ctypes.c_double()
            self._step_refs = (ctypes.byref(self._b_event), ctypes.byref(self._b_term),
                               ctypes.byref(self._b_early), ctypes.byref(self._d_last))
        self._fmi = v
        self._t = 0.0
        self._disc_idx: np.ndarray | None = None  # event mode: the discrete inputs, set in
        #                                             Event Mode
        if with_step and self.event_mode_used:
            self._split_discrete_inputs(dll)
        self._into: np.ndarray | None = None  # the vector evaluate_into writes into
        self._into_ptr: Any = None
        self._into_copy = True

    def _split_discrete_inputs(self, dll) -> None:
        """Event mode: the inputs in two groups, continuous (set in Step Mode) and
        discrete (set in Event Mode when they change); none discrete: one group."""
        variables, ports = self.info.variables, self.info.ports
        disc = tuple(n for n in self.input_names
                     if variables[ports[n][0]].variability != "continuous")
        if not disc:
            return
        cont = tuple(n for n in self.input_names if n not in disc)
        args = (ports, variables, self.info.fmi_version, dll)
        self._ports_cont = TypedPorts(self.name, cont, *args, fmu=self._fmu)
        self._ports_disc = TypedPorts(self.name, disc, *args, fmu=self._fmu)
        self._cont_idx = np.array([self.input_names.index(n) for n in cont], dtype=np.intp)
        self._disc_idx = np.array([self.input_names.index(n) for n in disc], dtype=np.intp)
        self._disc_set = np.array([self.input_start[n] for n in disc], dtype=float)

    def _set_inputs_event_mode(self, values: np.ndarray) -> None:
        """Event mode: continuous inputs in Step Mode; discrete ones, if any changed, in
        Event Mode at the current time (then the discrete-state update)."""
        t = self._t
        self._in_view[:] = values
        if len(self._cont_idx):
            s, call = self._ports_cont.set(self._instance, self._in_view[self._cont_idx], t)
            if s > 1:
                raise self._fail(call, s, t)
        u = self._in_view[self._disc_idx]
        if np.array_equal(u, self._disc_set):
            return
        self._guard("fmi3EnterEventMode", t, self._fmu.enterEventMode)
        self.event_times.append(t)
        s, call = self._ports_disc.set(self._instance, u, t)
        if s > 1:
            raise self._fail(call, s, t)
        self._disc_set = u.copy()
        self._event_update(t)

    def _typed_ports(self, names: tuple[str, ...], dll) -> TypedPorts | None:
        """The ports grouped by type if any is not a Float64/Real (else None: the fast
        path of one float64 array)."""
        variables, ports = self.info.variables, self.info.ports
        if all(ports[n] == (n, 0) and variables[n].type in ("Real", "Float64")
               and not getattr(variables[n], "dimensions", None) for n in names):
            return None
        return TypedPorts(self.name, names, ports, variables, self.info.fmi_version, dll,
                          fmu=self._fmu)

    def _fail(self, call: str, status: int, t: float) -> StepFailed:
        self._failed = status
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        return StepFailed(self.name, t, label, call=call, log=self.recent_log())

    # -------------------------------------------------------------- hot path
    def set_inputs(self, values: np.ndarray) -> None:
        self._crumbs[CODE] = self._cc_set
        if self._disc_idx is not None:
            self._set_inputs_event_mode(values)
        elif self._typed_in is not None:
            self._in_view[:] = values
            s, call = self._typed_in.set(self._instance, self._in_view, self._t)
            if s > 1:
                raise self._fail(call, s, self._t)
        elif self._n_in:
            self._in_view[:] = values
            if self._fmi != 3:
                s = self._f_set(self._instance, self._vr_in, self._n_in, self._c_in)
            else:
                s = self._f_set(self._instance, self._vr_in, self._n_in, self._c_in, self._n_in)
            if s > 1:
                raise self._fail(self._calls[0], s, self._t)

    def evaluate(self) -> np.ndarray:
        self._crumbs[CODE] = self._cc_get
        if self._typed_out is not None:
            s, call = self._typed_out.get(self._instance, self._out_view, self._t)
            if s > 1:
                raise self._fail(call, s, self._t)
            return self._out_view.copy()
        if self._fmi != 3:
            s = self._f_get(self._instance, self._vr_out, self._n_out, self._c_out)
        else:
            s = self._f_get(self._instance, self._vr_out, self._n_out, self._c_out,
                            self._n_out)
        if s > 1:
            raise self._fail(self._calls[1], s, self._t)
        return self._out_view.copy()

    def evaluate_into(self, out: np.ndarray) -> None:
        """Like :meth:`evaluate`, the C call writing straight into ``out`` (a contiguous
        float64 vector; its address is taken once, when ``out`` is first seen)."""
        if self._typed_out is not None:
            out[:] = self.evaluate()
            return
        self._crumbs[CODE] = self._cc_get
        if out is not self._into:
            self._bind_into(out)
        if self._fmi != 3:
            s = self._f_get(self._instance, self._vr_out, self._n_out, self._into_ptr)
        else:
            s = self._f_get(self._instance, self._vr_out, self._n_out, self._into_ptr,
                            self._n_out)
        if s > 1:
            raise self._fail(self._calls[1], s, self._t)
        if self._into_copy:
            out[:] = self._out_view

    def _bind_into(self, out: np.ndarray) -> None:
        direct = (isinstance(out, np.ndarray) and out.dtype == np.float64
                  and out.flags.c_contiguous and out.flags.writeable
                  and out.shape == (self._n_out,) and self._n_out > 0)
        self._into = out
        self._into_copy = not direct
        self._into_ptr = (out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) if direct
                          else self._c_out)

    def step(self, time: float, step_size: float) -> None:
        self._crumbs[CODE] = self._cc_step
        if self._fmi != 3:
            if self.input_extrapolation == "linear" and self._n_in:
                u, u_prev, t_prev = self._in_view, self._u_prev, self._t_prev
                if u_prev is not None and t_prev is not None and time > t_prev:
                    self._slope_view[:] = (u - u_prev) / (time - t_prev)
                else:
                    self._slope_view[:] = 0.0
                s = self._f_deriv(self._instance, self._vr_in, self._n_in, self._c_order,
                                  self._c_slope)
                if s > 1:
                    raise self._fail("fmi2SetRealInputDerivatives" if self._fmi == 2
                                     else "fmiSetRealInputDerivatives", s, time)
                self._u_prev = u.copy()
                self._t_prev = time
            s = self._f_step(self._instance, time, step_size, 1)
            if s > 1:
                self._check_step(s, time)
        elif self.event_mode_used:
            self._step_event_mode(time, step_size)
        else:
            s = self._f_step(self._instance, time, step_size, True, *self._step_refs)
            if s > 1:
                self._check_step(s, time)
            if self._b_term.value:
                self._terminated(self._d_last.value, "fmi3DoStep")
        self._t = time + step_size

    def _check_step(self, status: int, time: float) -> None:
        """Raise for a ``doStep`` status above Warning: :class:`FMUTerminated` if an FMI 2
        FMU returned Discard and ended the simulation, else :class:`StepFailed` (also
        used by the compiled loop, :mod:`cosim.master.compiled`)."""
        if self._fmi == 2 and status == 2:
            self._check_terminated2(time)
        if self._fmi == 1 and status == 2:
            self._check_terminated1(time)
        raise self._fail(self._calls[2], status, time)

    def _step_event_mode(self, time: float, step_size: float) -> None:
        """FMI 3.0 event mode: ``doStep`` to the end of the communication step, with
        Event Mode at each event it returns for (at ``lastSuccessfulTime`` after an early
        return, else at the end of the step) and a ``doStep`` over the rest."""
        t_end = time + step_size
        t, h = time, step_size
        for _ in range(100000):
            s = self._f_step(self._instance, t, h, True, *self._step_refs)
            if s > 1:
                raise self._fail("fmi3DoStep", s, t)
            if self._b_term.value:
                self._terminated(self._d_last.value, "fmi3DoStep")
            if not self._b_event.value:
                return
            early = self._b_early.value and self._d_last.value < t_end
            if self._b_early.value and not self.early_return_allowed:
                raise StepFailed(self.name, t, "Error", call="fmi3DoStep",
                                 log="the FMU returned early, which it was not allowed to; "
                                     + self.recent_log())
            t = self._d_last.value if early else t_end
            self._t = t
            self._event(t)
            if not early:
                return
            h = t_end - t
        raise StepFailed(self.name, t, "events never stop", call="fmi3DoStep",
                         log="100000 events in one communication step; " + self.recent_log())

    def _terminated(self, t: float, call: str) -> None:
        """The FMU asked to end the simulation at ``t``: raise FMUTerminated (the FMU
        may still be terminated normally and its outputs read)."""
        self._failed = 0
        self._t = t = float(t)
        raise FMUTerminated(self.name, t, call=call, log=self.recent_log())

    def _check_terminated2(self, time: float) -> None:
        """After fmi2DoStep returned Discard: if fmi2Terminated is true, the FMU ended
        the simulation at fmi2LastSuccessfulTime."""
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

        try:
            terminated = self._fmu.getBooleanStatus(fmi2Terminated)
            t_last = self._fmu.getRealStatus(fmi2LastSuccessfulTime) if terminated else time
        except Exception:  # noqa: BLE001 - the status is optional: a plain Discard
            return
        if terminated:
            self._terminated(t_last, "fmi2DoStep")

    def _check_terminated1(self, time: float) -> None:
        """After fmiDoStep (FMI 1.0) returned Discard: the FMU computed the step up to
        fmiLastSuccessfulTime only.  FMI 1.0 has no terminate flag and no FMU state to
        retry from, so the simulation ends there (as the project's FMUs mean it: their
        model asked to terminate)."""
        t_last = fmu1_calls.last_successful_time(self._fmu)
        if t_last is not None:
            self._terminated(t_last, "fmiDoStep")

    # -------------------------------------------------------------- rollback
    def get_state(self) -> object:
        if self.info.fmi_version == 1:
            raise RollbackNotSupported(f"{self.name}: the FMU {self.info.path.name} is FMI "
                                       f"1.0, which cannot get and set its state (FMI 2.0 "
                                       f"canGetAndSetFMUstate, FMI 3.0 canGetAndSetFMUState)")
        if not getattr(self._capabilities(), "canGetAndSetFMUstate", False):
            raise RollbackNotSupported(f"{self.name}: the FMU cannot get/set its state "
                                       f"(canGetAndSetFMUstate is false)")
        st = _State(self._guard("getFMUstate", self._t, self._fmu.getFMUState), self)
        self._states.add(st)
        return (st, self._t, None if self._u_prev is None else self._u_prev.copy(),
                self._t_prev, None if self._disc_idx is None else self._disc_set.copy())

    def set_state(self, state: object) -> None:
        st, t, u_prev, t_prev, disc_set = cast(_Snapshot, state)  # what get_state returns
        if st.owner is not self:
            raise RollbackNotSupported(f"{self.name}: state belongs to another component")
        if st not in self._states:
            raise RollbackNotSupported(f"{self.name}: the FMU state has been freed")
        if self._failed == 4:
            raise RollbackNotSupported(f"{self.name}: the FMU returned Fatal; it cannot be "
                                       f"restored")
        self._guard("setFMUstate", self._t, lambda: self._fmu.setFMUState(st.handle))
        self._failed = None
        self._t, self._u_prev, self._t_prev = t, u_prev, t_prev
        if disc_set is not None:
            self._disc_set = disc_set.copy()

    def free_state(self, state: object) -> None:
        """Free the FMU state of a snapshot (idempotent; after terminate, a no-op)."""
        st = state[0]  # type: ignore[index]
        if st not in self._states:
            return
        self._states.discard(st)
        if self._fmu is not None and self._failed != 4:
            self._guard("freeFMUstate", self._t, lambda: self._fmu.freeFMUState(st.handle))

    def terminate(self) -> None:
        fmu = self._fmu
        if fmu is None:
            return
        crumbs = self._crumbs
        crumbs[CODE] = breadcrumbs.call_code(self.name, self._terminate_call)
        self._fmu = None
        failed = self._failed
        try:
            if failed != 4:  # Fatal: no further call allowed
                self._free_instance(fmu, failed)
        finally:
            key = getattr(self, "_log_key", None)
            if key is not None:
                fmu_logging.unregister(key, fmu.component)
                self._log_key = None

    def _free_instance(self, fmu, failed: int | None) -> None:
        """Free the FMU states, terminate (unless a call failed) and free the instance."""
        try:
            for st in self._states:
                try:
                    fmu.freeFMUState(st.handle)
                except Exception:  # noqa: BLE001
                    pass
            self._states.clear()
            if failed is None or failed == 0:
                try:
                    fmu.terminate()
                except Exception as exc:  # noqa: BLE001
                    self._log.warning("terminate failed: %s", exc)
            fmu.freeInstance()
        except Exception as exc:  # noqa: BLE001
            self._log.warning("freeing the instance failed: %s", exc)

    @property
    def _terminate_call(self) -> str:
        """The C function that ends the simulation of the interface used."""
        return {1: "fmiTerminateSlave", 2: "fmi2Terminate"}.get(self.info.fmi_version,
                                                                "fmi3Terminate")

    def __getstate__(self) -> dict:
        if self._fmu is not None:
            raise TypeError(f"{self.name}: an instantiated FMU component cannot be pickled")
        d = self.__dict__.copy()
        d.pop("_log", None)
        d.pop("_crumbs", None)
        return d

    def __setstate__(self, d: dict) -> None:
        self.__dict__.update(d)
        self._log = logging.getLogger(f"cosim.fmu.{self.name}")
