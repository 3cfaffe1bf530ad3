"""The component protocol: every member the master uses, declared once.

:class:`ComponentProtocol` lists what the master (:mod:`cosim.master`) may use of a
component, and nothing else: the required members every component has, and the
optional ones, which :class:`cosim.components.component.Component` (the base class of
every component: FMU adapters, process isolation, sources, controllers, the mock)
gives a default that means "not offered".  The master reads no other attribute and no
private one (``tests/master/test_component_protocol.py`` checks both).

Required: the ports (``input_names``, ``output_names``, ``input_start``,
``direct_feedthrough``), ``sample_period``, and the call sequence ``setup`` /
``set_inputs`` / ``evaluate`` / ``evaluate_into`` / ``step`` / ``terminate``.

Optional, with their defaults on the base class:

===========================  ==========================================================
member                       meaning (default)
===========================  ==========================================================
``signal_info``              port -> quantity, symbol, unit of figures (``{}``)
``signal_types``             port -> FMI type name of the ports not Real/Float64 (``{}``)
``port_types``               port -> FMI type name of every port (``{}``: Float64)
``port_arrays``              FMI 3 array name -> (shape, element ports) (``{}``)
``handles_variable_steps``   ``step`` takes a varying ``h`` (jitter) (``True``)
``input_extrapolation``      inputs held (``"hold"``) or interpolated (``"linear"``)
                             over a communication step (``"hold"``)
``port_refusal(name)``       why a variable ``name`` is not a port (``None``)
``describe()``               metadata of the component for results (``{}``)
``set_time(t)``              told the exact time of each instant (not called: see
                             :func:`~cosim.components.component.offers`)
``outputs_on_grid(times)``   outputs at every time at once, for time-only components
                             (``None``; called only where ``offers`` it)
``compiled_kernel()``        the component's numba kernel (``None``)
``native_interface()``       the C functions the engine calls itself (``None``)
``compiled_refusal()``       why the engine calls the component back in Python rather
                             than through native calls (``None``; for the log only)
``get_state()`` /            rollback (raise :class:`~cosim.errors.RollbackNotSupported`)
``set_state(s)`` /
``free_state(s)``
===========================  ==========================================================

:class:`NativeInterface` is what an FMU component gives the compiled loop
(:mod:`cosim.master.compiled`) to call its C functions itself: the addresses of the
functions, of the instance and of the value-reference arrays, and three callables for
what Python does between compiled stretches (the FMU's time, the write-back of its time
and inputs, the failure the Python path would raise).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NoReturn, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from cosim.components.kernel import CompiledKernel

__all__ = ["ComponentProtocol", "NativeInterface", "REQUIRED", "OPTIONAL"]

#: The members every component has (no default).
REQUIRED = ("name", "input_names", "output_names", "input_start", "direct_feedthrough",
            "sample_period", "setup", "set_inputs", "evaluate", "evaluate_into", "step",
            "terminate")
#: The optional members, given a default by :class:`cosim.components.component.Component`.
OPTIONAL = ("signal_info", "signal_types", "port_types", "port_arrays",
            "handles_variable_steps", "input_extrapolation", "port_refusal", "describe", "set_time",
            "outputs_on_grid", "compiled_kernel", "native_interface", "compiled_refusal",
            "get_state", "set_state", "free_state")


@runtime_checkable
class ComponentProtocol(Protocol):
    """What the master uses of a component (see the module docstring)."""

    name: str
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_start: Mapping[str, float]
    direct_feedthrough: Mapping[str, frozenset[str]]
    sample_period: float | None
    signal_info: Mapping[str, object]
    input_extrapolation: str

    @property
    def signal_types(self) -> Mapping[str, str]:
        """Port -> FMI type name, for the ports of a type other than Real/Float64."""
        ...

    @property
    def port_types(self) -> Mapping[str, str]:
        """Port -> FMI type name of every port (empty: Float64 ports)."""
        ...

    @property
    def port_arrays(self) -> Mapping[str, tuple[tuple[int, ...], tuple[str, ...]]]:
        """FMI 3 array name -> (shape, element port names in row-major order)."""
        ...

    @property
    def handles_variable_steps(self) -> bool:
        """Whether ``step`` accepts a step size that varies (sample-time jitter)."""
        ...

    def setup(self, start_time: float) -> None:
        """Instantiate and initialize at ``start_time``."""
        ...

    def set_inputs(self, values: np.ndarray) -> None:
        """Set all inputs (ordered as ``input_names``)."""
        ...

    def evaluate(self) -> np.ndarray:
        """The outputs at the current instant (commits nothing)."""
        ...

    def evaluate_into(self, out: np.ndarray) -> None:
        """Write what :meth:`evaluate` returns into ``out``."""
        ...

    def step(self, time: float, step_size: float) -> None:
        """Advance from ``time`` to ``time + step_size`` with the inputs held."""
        ...

    def terminate(self) -> None:
        """Release resources (idempotent)."""
        ...

    def set_time(self, time: float) -> None:
        """The exact communication time of the instant about to be exchanged."""
        ...

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        """The outputs at every time of ``times`` at once, or ``None``."""
        ...

    def port_refusal(self, name: str) -> str | None:
        """Why the variable ``name`` is not a port (``None``: it is, or is unknown)."""
        ...

    def describe(self) -> Mapping[str, Any]:
        """Metadata of the component, recorded with the results."""
        ...

    def compiled_kernel(self) -> CompiledKernel | None:
        """The component's numba kernel for the compiled loop, or ``None``."""
        ...

    def native_interface(self) -> NativeInterface | None:
        """The C functions the compiled loop calls for this component, or ``None``."""
        ...

    def compiled_refusal(self) -> str | None:
        """Why the engine calls this component back in Python (``None``: no reason given)."""
        ...

    def get_state(self) -> object:
        """An opaque snapshot of the full state (rollback)."""
        ...

    def set_state(self, state: object) -> None:
        """Restore a snapshot from :meth:`get_state`."""
        ...

    def free_state(self, state: object) -> None:
        """Release a snapshot's resources (idempotent)."""
        ...


@dataclass(frozen=True)
class NativeInterface:
    """The C functions of an FMU component that the compiled loop calls itself.

    Attributes
    ----------
    fmi_version : int
        1 (``fmiSetReal`` / ``fmiGetReal`` / ``fmiDoStep``, the C signatures of FMI 2),
        2 (``fmi2SetReal`` / ``fmi2GetReal`` / ``fmi2DoStep``) or 3 (``fmi3SetFloat64``
        / ``fmi3GetFloat64`` / ``fmi3DoStep``).
    set_real, get_real, do_step : int
        The addresses of those three C functions.
    instance : int
        The FMU instance (the functions' first argument).
    vr_in, vr_out : int
        The addresses of the inputs' and outputs' value-reference arrays (``uint32``,
        ``len(input_names)`` and ``len(output_names)`` of them).
    time : callable
        ``time() -> float``: the FMU's current time (read when a compiled stretch
        begins).
    sync : callable
        ``sync(time, inputs)``: after a compiled stretch, the FMU's time and the inputs
        it was last given, so that the component's Python methods carry on from there.
    fail : callable
        ``fail(call, code, time, terminated_at)``: raise what the Python path raises for
        the status ``code`` of the C call ``call`` (``"set"``, ``"get"`` or ``"step"``)
        at communication time ``time``; ``terminated_at``: the time at which the FMU
        asked to end the simulation (FMI 3 early return), else ``None``.
    calls : tuple of str
        The names of the set, get and step C functions (for breadcrumbs and messages,
        e.g. ``("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")``).
    keep : tuple
        The objects the addresses point into (kept alive with the interface).
    """

    fmi_version: int
    set_real: int
    get_real: int
    do_step: int
    instance: int
    vr_in: int
    vr_out: int
    time: Callable[[], float]
    sync: Callable[[float, np.ndarray], None]
    fail: Callable[[str, int, float, float | None], NoReturn]
    calls: tuple[str, str, str] = ("set", "get", "step")
    keep: tuple[object, ...] = ()

