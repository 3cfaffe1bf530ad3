"""Connections between ports of different FMI types, and whole-array connections.

The master carries every signal as a float64.  A value reaches an input of another
type only where the conversion is exact, or where the connection asks for rounding
(``convert = "round"``):

* **Float32 inputs** (FMI 3): the declared types decide, when the master is made.  A
  source whose every value is a float32 exactly (a Float32 output; Int8, UInt8, Int16,
  UInt16, Boolean) connects as it is; any other (Float64 / Real outputs, Python
  components and sources, 32- and 64-bit integers, Enumeration) is refused with
  :class:`~cosim.errors.ConversionError` naming the connection and both types, unless
  the connection has ``convert = "round"`` (to the nearest float32).
* **Integer, Enumeration and Boolean inputs**: every value is checked when it is set
  (:mod:`cosim.fmi.fmu_signals`): a non-integral or out-of-range value stops the run at
  that time with :class:`~cosim.errors.SignalConversionError` naming the connection,
  both types and the value.  ``convert = "round"`` rounds to the nearest integer (ties
  to even) first; a value still out of range is an error (saturate it with
  ``saturation = [lo, hi]``).
* **Float64 / Real inputs** take every value (a widening or an integer up to 2**53).

A connection between two FMI 3 arrays written with the arrays' names alone
(``a.y -> b.u``) is the element by element connection ``a.y[i,j] -> b.u[i,j]`` of
arrays of the same shape (a connection's effects apply to each element; noise draws
from ``noise_seed + k`` for the k-th element, 0-based, so that elements get
independent noise).  Shapes that differ are a one-line
:class:`~cosim.errors.ConnectionError_` naming both variables and their shapes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

from cosim.components.component import Component

from ..errors import ConnectionError_, ConversionError, CosimError, SignalConversionError
from .options import Connection

__all__ = ["expand_array_connections", "check_conversions", "conversion_context",
           "explain_conversion", "FLOAT32_EXACT_SOURCES"]

#: source types whose every value is a float32 exactly
FLOAT32_EXACT_SOURCES = frozenset({"Float32", "Int8", "UInt8", "Int16", "UInt16", "Boolean"})
_INTEGRAL = frozenset({"Integer", "Enumeration", "Boolean", "Int8", "UInt8", "Int16",
                       "UInt16", "Int32", "UInt32", "Int64", "UInt64"})


def _arrays(component: Component, ports: Sequence[str]) \
        -> Mapping[str, tuple[tuple[int, ...], tuple[str, ...]]]:
    """The component's arrays whose elements are among ``ports`` (its outputs or its
    inputs)."""
    arrays = component.port_arrays
    return {name: a for name, a in arrays.items() if a[1] and a[1][0] in ports}


def _shape_text(arrays: Mapping[str, tuple[tuple[int, ...], tuple[str, ...]]], port: str) -> str:
    if port in arrays:
        return "[" + ", ".join(str(d) for d in arrays[port][0]) + "]"
    return "a scalar"


def expand_array_connections(components: Sequence[Component], index: Mapping[str, int],
                             connections: Sequence[Connection]) -> list[Connection]:
    """Replace each connection written between array names by its element connections.

    Parameters
    ----------
    components : sequence of Component
        The master's components.
    index : mapping of str to int
        Component name -> position.
    connections : sequence of Connection
        As written.

    Returns
    -------
    list of Connection
        Element connections in row-major order in place of each array connection;
        the others unchanged.

    Raises
    ------
    ConnectionError_
        An array connected to an array of another shape or to a scalar.
    """
    out: list[Connection] = []
    for conn in connections:
        if conn.src not in index or conn.dst not in index:
            out.append(conn)  # the wiring names the unknown component
            continue
        src, dst = components[index[conn.src]], components[index[conn.dst]]
        src_arrays, dst_arrays = _arrays(src, src.output_names), _arrays(dst, dst.input_names)
        src_is_array = conn.src_port in src_arrays and conn.src_port not in src.output_names
        dst_is_array = conn.dst_port in dst_arrays and conn.dst_port not in dst.input_names
        if not (src_is_array or dst_is_array):
            out.append(conn)
            continue
        src_ok = src_is_array or conn.src_port in src.output_names
        dst_ok = dst_is_array or conn.dst_port in dst.input_names
        if not (src_ok and dst_ok):
            out.append(conn)  # an unknown port: the wiring names it
            continue
        if not (src_is_array and dst_is_array) or \
                src_arrays[conn.src_port][0] != dst_arrays[conn.dst_port][0]:
            first_src = src_arrays[conn.src_port][1][0] if src_is_array else conn.src_port
            first_dst = dst_arrays[conn.dst_port][1][0] if dst_is_array else conn.dst_port
            raise ConnectionError_(
                f"'{conn}': the shapes differ: {conn.src}.{conn.src_port} is "
                f"{_shape_text(src_arrays, conn.src_port)} and {conn.dst}.{conn.dst_port} is "
                f"{_shape_text(dst_arrays, conn.dst_port)}; connect arrays of the same shape, "
                f"or element by element ({conn.src}.{first_src} -> {conn.dst}.{first_dst}, "
                f"...)", key=conn.key, value=str(conn))
        pairs = zip(src_arrays[conn.src_port][1], dst_arrays[conn.dst_port][1], strict=True)
        for k, (s, d) in enumerate(pairs):
            effects = conn.effects
            if effects.noise_std:
                effects = dataclasses.replace(effects, noise_seed=effects.noise_seed + k)
            out.append(dataclasses.replace(conn, src_port=s, dst_port=d, effects=effects))
    return out


def _type(component: Component, port: str) -> str:
    """The FMI type of a port; Float64 for components without declared types."""
    return component.port_types.get(port, "Float64")


def _known(components: Sequence[Component], index: Mapping[str, int],
           conn: Connection) -> bool:
    return (conn.src in index and conn.dst in index
            and conn.src_port in components[index[conn.src]].output_names
            and conn.dst_port in components[index[conn.dst]].input_names)


def check_conversions(components: Sequence[Component], index: Mapping[str, int],
                      connections: Sequence[Connection]) -> list[Connection]:
    """Refuse the inexact Float32 conversions and give ``convert = "round"``
    connections into integer inputs their rounding (see the module docstring).

    Parameters
    ----------
    components : sequence of Component
        The master's components.
    index : mapping of str to int
        Component name -> position.
    connections : sequence of Connection
        Element connections (after :func:`expand_array_connections`), with known
        components and ports.

    Returns
    -------
    list of Connection
        The connections, those rounding to integers with ``effects.to_integer``.

    Raises
    ------
    ConversionError
        A source that is not exactly a float32 into a Float32 input without
        ``convert = "round"``.
    """
    out = []
    for conn in connections:
        if not _known(components, index, conn):
            out.append(conn)  # the wiring names the unknown component or port
            continue
        src_type = _type(components[index[conn.src]], conn.src_port)
        dst_type = _type(components[index[conn.dst]], conn.dst_port)
        if dst_type == "Float32" and src_type not in FLOAT32_EXACT_SOURCES \
                and conn.convert != "round":
            raise ConversionError(
                f"'{conn}': a {src_type} into a Float32 input is not exact (a float32 holds "
                f"24 bits of mantissa); set convert = \"round\" on the connection to round "
                f"each value to the nearest float32", key=conn.key, value=str(conn))
        if dst_type in _INTEGRAL and conn.convert == "round":
            conn = dataclasses.replace(conn, effects=dataclasses.replace(conn.effects,
                                                                         to_integer=True))
        out.append(conn)
    return out


def conversion_context(components: Sequence[Component], index: Mapping[str, int],
                       connections: Sequence[Connection]) -> dict[tuple[str, str], tuple[str, str]]:
    """``(component, input) -> ("'a.y -> b.u' (Float64 -> Integer)", convert)`` for every
    connection into an integer or Boolean input (the messages of
    :func:`explain_conversion`).

    Parameters
    ----------
    components : sequence of Component
        The master's components.
    index : mapping of str to int
        Component name -> position.
    connections : sequence of Connection
        The element connections, checked.

    Returns
    -------
    dict of (str, str) to (str, str)
    """
    out = {}
    for conn in connections:
        src_type = _type(components[index[conn.src]], conn.src_port)
        dst_type = _type(components[index[conn.dst]], conn.dst_port)
        if dst_type in _INTEGRAL:
            out[(conn.dst, conn.dst_port)] = (f"'{conn}' ({src_type} -> {dst_type})",
                                              conn.convert)
    return out


def explain_conversion(error: CosimError,
                       context: Mapping[tuple[str, str], tuple[str, str]]) -> CosimError:
    """``error`` with the connection named, if it is a value an input could not take
    through a connection (else ``error`` itself).

    Parameters
    ----------
    error : CosimError
        What a run failed with.
    context : mapping
        :func:`conversion_context` of the master's connections.

    Returns
    -------
    CosimError
    """
    if not isinstance(error, SignalConversionError) or error.connection:
        return error
    found = context.get((error.component, error.variable))
    if found is None:
        return error
    through, convert = found
    x = error.value
    if convert == "exact" and math.isfinite(x) and not float(x).is_integer():
        hint = 'convert = "round" on the connection rounds it'
    else:
        hint = "limit it with saturation = [lo, hi] on the connection"
    return SignalConversionError(error.component, error.variable, error.time, error.value,
                                 error.expected, connection=through, hint=hint)
