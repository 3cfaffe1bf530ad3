"""FMU ports of every numeric type as the master's float64 signals.

The master exchanges float64 vectors.  An FMU input or output of another numeric type
is carried exactly or not at all:

* Real / Float64: as is; Float32 through ``fmi3Get/SetFloat32`` (widening is exact; a
  value set into a Float32 input is rounded to float32: the master lets only exact
  sources or ``convert = "round"`` connections reach one, :mod:`cosim.master.conversions`);
* Integer, Enumeration (FMI 2, 32 bit), Int8 .. UInt32 (FMI 3): every value is a float64
  exactly; a value set must be an integer in the type's range;
* Int64 / UInt64 (FMI 3) and Enumeration (FMI 3, Int64): exact up to 2**53 in magnitude;
  an output beyond is an error (a float64 would round it), an input likewise;
* Boolean: 0.0 / 1.0; a value set must be 0 or 1.

A value that the variable cannot hold exactly raises
:class:`~cosim.errors.SignalConversionError` naming the component, the variable, the
value and what the type holds.  FMI 3 arrays are ports element by element, named
``name[i,j]`` (1-based, row-major): of fixed size (``<Dimension start=...>``) or sized
by a structural parameter (``<Dimension valueReference=...>``: the size is that
parameter's start value, :func:`array_shape`).  String (FMI 2 and 3) and Binary (FMI 3)
scalars are ports too, carried as text codes (:mod:`cosim.components.text_signals`) and set and got
through fmpy's ``setString`` / ``getString`` / ``setBinary`` / ``getBinary``.  Clock
variables, arrays of texts and arrays whose size is not given are not ports
(:func:`port_refusal` gives the reason; :func:`left_out` lists them, for the warning at
load).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.components.text_signals import TEXT_TYPES, TEXTS
from cosim.errors import SignalConversionError

__all__ = ["PortType", "PORT_TYPES", "port_type", "element_names", "port_refusal",
           "array_shape", "size_parameters", "left_out", "TypedPorts"]

_EXACT = 2.0 ** 53


@dataclass(frozen=True)
class PortType:
    """How one FMI variable type is carried as a float64 signal.

    Attributes
    ----------
    name : str
        The type's name in the model description (``Int32``).
    ctype : type
        The ctypes type of the C arrays of the get/set functions.
    getter, setter : str
        Names of the C functions (``fmi2GetInteger``, ``fmi3SetInt32``).
    lo, hi : float
        Range of values carried exactly (integers), ``-inf``/``inf`` for floats.
    integral : bool
        Values must be integers.
    text : bool
        A String or Binary, carried as a text code; ``getter``/``setter`` name fmpy's
        methods (``getString``).
    """

    name: str
    ctype: type[ctypes._SimpleCData[Any]]
    getter: str
    setter: str
    lo: float = -np.inf
    hi: float = np.inf
    integral: bool = False
    text: bool = False

    @property
    def expected(self) -> str:
        """What a value of this type is, for messages."""
        if self.text:
            return f"a {self.name} value (connected from a {self.name} output)"
        if self.name == "Boolean":
            return "0 or 1 (a Boolean)"
        if self.integral:
            return f"an integer in [{self.lo:.0f}, {self.hi:.0f}] (an exact {self.name})"
        return f"a {self.name}"


def _int(fmi: int, name: str, ctype: type, bits: int, signed: bool, c_name: str) -> PortType:
    lo = -(2.0 ** (bits - 1)) if signed else 0.0
    hi = 2.0 ** (bits - 1) - 1 if signed else 2.0 ** bits - 1
    lo, hi = max(lo, -_EXACT), min(hi, _EXACT)
    return PortType(name, ctype, f"fmi{fmi}Get{c_name}", f"fmi{fmi}Set{c_name}", lo, hi, True)


#: The numeric types carried as signals, by FMI version and type name (FMI 1.0: the C
#: functions are prefixed by the model identifier, ``<id>_fmiGetReal``; a Boolean is a
#: char).
PORT_TYPES: dict[int, dict[str, PortType]] = {
    1: {"Real": PortType("Real", ctypes.c_double, "fmiGetReal", "fmiSetReal"),
        "Integer": PortType("Integer", ctypes.c_int32, "fmiGetInteger", "fmiSetInteger",
                            -2.0 ** 31, 2.0 ** 31 - 1, True),
        "Enumeration": PortType("Enumeration", ctypes.c_int32, "fmiGetInteger",
                                "fmiSetInteger", -2.0 ** 31, 2.0 ** 31 - 1, True),
        "Boolean": PortType("Boolean", ctypes.c_int8, "fmiGetBoolean", "fmiSetBoolean",
                            0.0, 1.0, True),
        "String": PortType("String", ctypes.c_char_p, "getString", "setString", text=True)},
    2: {"Real": PortType("Real", ctypes.c_double, "fmi2GetReal", "fmi2SetReal"),
        "Integer": _int(2, "Integer", ctypes.c_int32, 32, True, "Integer"),
        "Enumeration": _int(2, "Enumeration", ctypes.c_int32, 32, True, "Integer"),
        "Boolean": PortType("Boolean", ctypes.c_int32, "fmi2GetBoolean", "fmi2SetBoolean",
                            0.0, 1.0, True),
        "String": PortType("String", ctypes.c_char_p, "getString", "setString", text=True)},
    3: {"Float64": PortType("Float64", ctypes.c_double, "fmi3GetFloat64", "fmi3SetFloat64"),
        "Float32": PortType("Float32", ctypes.c_float, "fmi3GetFloat32", "fmi3SetFloat32"),
        "Int8": _int(3, "Int8", ctypes.c_int8, 8, True, "Int8"),
        "UInt8": _int(3, "UInt8", ctypes.c_uint8, 8, False, "UInt8"),
        "Int16": _int(3, "Int16", ctypes.c_int16, 16, True, "Int16"),
        "UInt16": _int(3, "UInt16", ctypes.c_uint16, 16, False, "UInt16"),
        "Int32": _int(3, "Int32", ctypes.c_int32, 32, True, "Int32"),
        "UInt32": _int(3, "UInt32", ctypes.c_uint32, 32, False, "UInt32"),
        "Int64": _int(3, "Int64", ctypes.c_int64, 64, True, "Int64"),
        "UInt64": _int(3, "UInt64", ctypes.c_uint64, 64, False, "UInt64"),
        "Enumeration": _int(3, "Enumeration", ctypes.c_int64, 64, True, "Int64"),
        "Boolean": PortType("Boolean", ctypes.c_bool, "fmi3GetBoolean", "fmi3SetBoolean",
                            0.0, 1.0, True),
        "String": PortType("String", ctypes.c_char_p, "getString", "setString", text=True),
        "Binary": PortType("Binary", ctypes.c_char_p, "getBinary", "setBinary", text=True)},
}


def _size_variable(dimension):
    """The variable a ``<Dimension valueReference=...>`` names (fmpy resolves it), None
    for a fixed size or an unresolved reference."""
    return None if dimension.start is not None else getattr(dimension, "variable", None)


def array_shape(variable) -> tuple[int, ...] | None:
    """The shape of an FMI 3 array variable, ``()`` for a scalar.

    A dimension is its ``start`` or, given by reference (``valueReference``), the start
    value of the structural parameter (or constant) it names: the value the FMU has
    unless it is set in Configuration Mode, which the master does not do
    (:class:`~cosim.fmi.fmu_component.FMUComponent` refuses another value for a structural
    parameter that sizes a port and checks the value after initialization).

    Parameters
    ----------
    variable : fmpy.model_description.ModelVariable
        The variable.

    Returns
    -------
    tuple of int or None
        None if a size is not given (a reference to a variable without an integer start
        value).
    """
    sizes = []
    for d in getattr(variable, "dimensions", None) or []:
        if d.start is not None:
            sizes.append(int(d.start))
            continue
        ref = _size_variable(d)
        try:
            sizes.append(int(str(ref.start)))
        except (AttributeError, TypeError, ValueError):
            return None
    return tuple(sizes)


def size_parameters(variable) -> list:
    """The variables (structural parameters) that give sizes of ``variable``'s
    dimensions by reference, in dimension order (empty for a scalar or a fixed size).

    Parameters
    ----------
    variable : fmpy.model_description.ModelVariable
        The variable.

    Returns
    -------
    list of fmpy.model_description.ModelVariable
    """
    dims = getattr(variable, "dimensions", None) or []
    return [ref for ref in (_size_variable(d) for d in dims) if ref is not None]


def port_type(fmi_version: int, variable) -> PortType | None:
    """The :class:`PortType` of an fmpy model variable, or None if it is not a port.

    Parameters
    ----------
    fmi_version : int
        1, 2 or 3.
    variable : fmpy.model_description.ModelVariable
        The variable.

    Returns
    -------
    PortType or None
        None for Clock variables, arrays of String or Binary and arrays whose size is not
        given (:func:`array_shape`).
    """
    dims = array_shape(variable)
    if dims is None or (dims and variable.type in TEXT_TYPES):
        return None
    return PORT_TYPES[fmi_version].get(variable.type)


def element_names(variable) -> list[str]:
    """The port names of a variable: its name for a scalar, ``name[i,j]`` (1-based,
    row-major, as FMI's structured naming) for each element of a fixed-size array.

    Parameters
    ----------
    variable : fmpy.model_description.ModelVariable
        A variable with a :func:`port_type`.

    Returns
    -------
    list of str
    """
    dims = array_shape(variable) or ()
    if not dims:
        return [variable.name]
    return [f"{variable.name}[{','.join(str(i + 1) for i in idx)}]"
            for idx in np.ndindex(*dims)]


def port_refusal(fmi_version: int, variable) -> str | None:
    """Why the variable cannot be an input or output of the master, or None if it can.

    Parameters
    ----------
    fmi_version : int
        2 or 3.
    variable : fmpy.model_description.ModelVariable
        The variable.

    Returns
    -------
    str or None
        One line naming the variable, its type and what is supported.
    """
    if port_type(fmi_version, variable) is not None:
        return None
    supported = ", ".join(t for t, pt in PORT_TYPES[fmi_version].items() if not pt.text)
    texts = " and ".join(t for t, pt in PORT_TYPES[fmi_version].items() if pt.text)
    dims = array_shape(variable)
    if dims and variable.type in TEXT_TYPES:
        return (f"{variable.name!r} is an array of {variable.type}; the master carries "
                f"{texts} scalars (and numeric fixed-size arrays element by element) only")
    what = ("an array whose size is not given (its dimension names a variable without "
            "an integer start value)" if dims is None else f"of type {variable.type}")
    return (f"{variable.name!r} is {what}; the master carries numeric signals ({supported}; "
            f"fixed-size arrays element by element) and {texts} scalars only")


def _function(dll, prefix: str, name: str, ctype: type) -> Callable[..., Any]:
    """The C function ``name`` of the binary; FMI 1.0 (a ``prefix``): ``prefix + name``
    as a function object of its own, typed here (fmpy types the shared attribute with
    its own Boolean type, a char)."""
    if not prefix:
        return getattr(dll, name)
    f = dll[prefix + name]
    f.argtypes = (ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32), ctypes.c_size_t,
                  ctypes.POINTER(ctype))
    f.restype = ctypes.c_int
    return f


def _text_call(fmi_version: int, direction: str, type_name: str) -> str:
    """The C function of a text port's get or set, for messages (``fmi2GetString``;
    FMI 1.0 ``fmiGetString``)."""
    return f"fmi{'' if fmi_version == 1 else fmi_version}{direction}{type_name}"


def left_out(fmi_version: int, variables) -> list[str]:
    """The inputs and outputs that are not ports (so not recorded), each as
    ``'name' (what it is)``: what the warning at load names.

    Parameters
    ----------
    fmi_version : int
        2 or 3.
    variables : iterable of fmpy.model_description.ModelVariable
        The FMU's variables.

    Returns
    -------
    list of str
    """
    out = []
    for v in variables:
        if v.causality not in ("input", "output") or port_type(fmi_version, v) is not None:
            continue
        dims = array_shape(v)
        what = ("an array whose size is not given" if dims is None
                else f"an array of {v.type}" if dims else f"a {v.type}")
        out.append(f"{v.causality} {v.name!r} ({what})")
    return out


class TypedPorts:
    """The ports of one direction (inputs or outputs) grouped by type, with the C arrays
    and functions to set or get them all (an array variable's elements in one call).

    Parameters
    ----------
    component : str
        Component name (messages).
    names : sequence of str
        The ports, in the component's order.
    ports : dict
        Port name -> (variable name, element index), see :func:`element_names`.
    variables : dict
        Variable name -> fmpy model variable.
    fmi_version : int
        1, 2 or 3.
    dll : ctypes.CDLL
        The FMU's binary.
    fmu : fmpy FMU instance, optional
        Its ``getString``/``setString``/``getBinary``/``setBinary`` carry the text ports
        (needed if there are any); FMI 1.0: its ``modelIdentifier`` prefixes the C
        functions (needed).
    """

    def __init__(self, component: str, names, ports: dict, variables: dict, fmi_version: int,
                 dll, fmu=None) -> None:
        self.component = component
        self.names = tuple(names)
        self.fmi_version = fmi_version
        prefix = f"{fmu.modelIdentifier}_" if fmi_version == 1 else ""
        # type -> variable -> [(element, position in names)]
        groups: dict[str, dict[str, list[tuple[int, int]]]] = {}
        for k, n in enumerate(self.names):
            vname, element = ports[n]
            groups.setdefault(variables[vname].type, {}).setdefault(vname, []).append(
                (element, k))
        # per type: the port type, the ports' indices, the value references (a list
        # for text), the C buffer (None for text), the get and set functions
        self.groups: list[tuple[PortType, np.ndarray, Any, Any, Callable[..., Any],
                                Callable[..., Any]]] = []
        for tname, members in groups.items():
            pt = PORT_TYPES[fmi_version][tname]
            vnames = list(members)
            vrs = (ctypes.c_uint32 * len(vnames))(*[variables[v].valueReference
                                                    for v in vnames])
            idx = []
            for v in vnames:
                elements = sorted(members[v])
                if [e for e, _ in elements] != list(range(len(elements))):
                    raise ValueError(f"{component}: every element of {v} must be a port")
                idx += [k for _, k in elements]
            if pt.text:
                self.groups.append((pt, np.array(idx, dtype=np.intp), list(vrs), None,
                                    getattr(fmu, pt.getter), getattr(fmu, pt.setter)))
                continue
            buf = (pt.ctype * len(idx))()
            self.groups.append((pt, np.array(idx, dtype=np.intp), vrs, buf,
                                _function(dll, prefix, pt.getter, pt.ctype),
                                _function(dll, prefix, pt.setter, pt.ctype)))

    def _call(self, f, instance, vrs, buf) -> int:
        if self.fmi_version != 3:
            return f(instance, vrs, len(vrs), buf)
        return f(instance, vrs, len(vrs), buf, len(buf))

    def set(self, instance, values: np.ndarray, t: float) -> tuple[int, str]:
        """Set every port from the float vector ``values``.

        Returns
        -------
        tuple of (int, str)
            The worst status and the name of the C function that returned it.

        Raises
        ------
        SignalConversionError
            A value the port's type cannot hold exactly.
        """
        worst, call = 0, ""
        for pt, idx, vrs, buf, _, setter in self.groups:
            x = values[idx]
            if pt.text:
                s = self._set_texts(pt, idx, vrs, setter, values, t)
                if s > worst:
                    worst, call = s, _text_call(self.fmi_version, "Set", pt.name)
                continue
            if pt.integral:
                bad = (x != np.round(x)) | (x < pt.lo) | (x > pt.hi) | ~np.isfinite(x)
                if bad.any():
                    k = int(idx[np.argmax(bad)])
                    raise SignalConversionError(self.component, self.names[k], t,
                                                float(values[k]), pt.expected)
            for j, xj in enumerate(x):
                buf[j] = bool(xj) if pt.ctype is ctypes.c_bool else (
                    int(xj) if pt.integral else float(xj))
            s = self._call(setter, instance, vrs, buf)
            if s > worst:
                worst, call = s, pt.setter
        return worst, call

    def get(self, instance, out: np.ndarray, t: float) -> tuple[int, str]:
        """Get every port into the float vector ``out``.

        Returns
        -------
        tuple of (int, str)
            The worst status and the name of the C function that returned it.

        Raises
        ------
        SignalConversionError
            An Int64/UInt64 value beyond 2**53 in magnitude.
        """
        worst, call = 0, ""
        for pt, idx, vrs, buf, getter, _ in self.groups:
            if pt.text:
                s = self._get_texts(idx, vrs, getter, out)
                if s > worst:
                    worst, call = s, _text_call(self.fmi_version, "Get", pt.name)
                continue
            s = self._call(getter, instance, vrs, buf)
            if s > worst:
                worst, call = s, pt.getter
            for j, k in enumerate(idx):
                x = buf[j]
                if pt.name == "Boolean":
                    x = 1 if x else 0
                elif pt.integral and not pt.lo <= x <= pt.hi:
                    raise SignalConversionError(self.component, self.names[k], t, x,
                                                pt.expected)
                out[k] = float(x)
        return worst, call

    def _set_texts(self, pt: PortType, idx, vrs: list, setter, values: np.ndarray,
                   t: float) -> int:
        """Set String/Binary ports from their codes through fmpy; the status."""
        from fmpy.fmi1 import FMICallException

        texts = []
        for k in idx:
            try:
                v = TEXTS.value(values[k])
            except ValueError:
                v = None
            if not isinstance(v, bytes if pt.name == "Binary" else str):
                raise SignalConversionError(self.component, self.names[k], t,
                                            float(values[k]), pt.expected)
            texts.append(v)
        try:
            setter(vrs, texts)
        except FMICallException as exc:
            return exc.status
        return 0

    def _get_texts(self, idx, vrs: list, getter, out: np.ndarray) -> int:
        """Get String/Binary ports through fmpy into ``out`` as codes; the status."""
        from fmpy.fmi1 import FMICallException

        try:
            texts = getter(vrs)
        except FMICallException as exc:
            return exc.status
        binary = getter.__name__ == "getBinary"
        for k, v in zip(idx, texts, strict=True):
            if v is None:
                v = b"" if binary else ""
            elif isinstance(v, bytes) and not binary:  # FMI 2: fmpy returns bytes
                v = v.decode("utf-8", "replace")
            out[k] = TEXTS.code(v)
        return 0
