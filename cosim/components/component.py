"""The component protocol of the co-simulation master.

Everything the master steps (FMUs, sources, controllers, mocks) implements
:class:`Component`.  The protocol is array based: a component has an ordered tuple of
input names and output names, and exchanges ``numpy`` float vectors in that order,
so that the master's inner loop does no name look-ups.

Call sequence
-------------
::

    c = SomeComponent(name, ...)         # state: CREATED   (cheap, picklable config only)
    c.setup(start_time)                   # state: READY     (instantiate, parameters, initialize)
    repeat at each of the component's sample instants t_k:
        c.set_inputs(u)                   #   any number of times at one instant
        y = c.evaluate()                  #   outputs at t_k for the inputs set; commits nothing
        c.step(t_k, h)                    #   advance over [t_k, t_k + h] with the inputs held;
                                          #   after it, evaluate() describes t_k + h
    c.terminate()                         # state: TERMINATED (free resources; idempotent)

``evaluate`` may be called several times at one instant (the loop solver does) and
must not change the component's state.  Only ``step`` commits.  A sampled component
(``sample_period`` not ``None``) is stepped by the master only at its own sample
instants, with ``h`` equal to its period (with sample-time jitter: the time to its
next instant); between them its outputs are held.

After an exception from ``setup``, ``step`` or ``evaluate`` the component may only be
terminated, or returned to a saved state with ``set_state`` (rollback) if it supports
that (an FMU not after the status Fatal).

The master reuses the vector it passes to ``set_inputs``: copy it if you keep it.
A time-driven component may implement ``set_time(t)``: the master then calls it at
each of the component's instants, before ``set_inputs``/``evaluate``, with the exact
communication time ``t_n = t0 + n*H`` (sources use it; it is optional).

Optional: ``evaluate_into(out)`` writes the outputs into the float vector ``out``
(the master's own output vector) instead of returning a new array; the master uses
it when a class overrides it (FMU components do: the C call writes straight into
``out``).  It must give exactly what ``evaluate`` returns.

Optional, for a component without inputs whose outputs depend on time alone (every
:class:`~cosim.components.sources.Source`): ``outputs_on_grid(times)`` returns its outputs at all
communication times at once (shape ``(len(times), n_outputs)``, exactly what
``set_time(t); evaluate()`` gives at each), or ``None``.  The master calls it when a
run starts and then copies row ``n`` at each due point instead of calling
``set_time``, ``evaluate`` and ``step`` (see :mod:`cosim.master.tables`).

Optional: ``get_state``/``set_state`` save and restore the full state (rollback);
components that cannot do it raise :class:`~cosim.errors.RollbackNotSupported`.
``free_state(state)`` releases a saved state's resources (FMU states; idempotent);
the master calls it when a :class:`~cosim.master.MasterSnapshot` is released.

Every member the master uses is declared in :mod:`cosim.components.protocol`
(:class:`~cosim.components.protocol.ComponentProtocol`); :class:`Component` gives each
optional one its default ("not offered"), and :func:`offers` says whether a class
overrides an optional method (the master calls ``set_time`` and ``outputs_on_grid``
only where offered).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import RollbackNotSupported

from .protocol import OPTIONAL

if TYPE_CHECKING:
    from .kernel import CompiledKernel
    from .protocol import NativeInterface

__all__ = ["Component", "offers"]


class Component(abc.ABC):
    """Base class of everything the master steps.

    Attributes
    ----------
    name : str
        Instance name in the scenario (``plant``, ``controller``).
    input_names, output_names : tuple of str
        Ordered port names; vectors passed to ``set_inputs`` and returned by
        ``evaluate`` follow this order.
    input_start : dict of str to float
        Start values of inputs (used for unconnected inputs).
    direct_feedthrough : dict of str to frozenset of str
        For each output, the inputs it depends on at the same instant.  An output
        absent from the mapping has no direct feedthrough.
    sample_period : float or None
        The component's own period; ``None`` means it steps at every communication
        point.  It must be an integer multiple of the communication step.
    path_parameters : tuple of str
        Class attribute: the constructor parameters that are file paths.  A scenario
        resolves a relative path given for one of them (a non-empty string) against
        the scenario file's folder, as it does ``fmu`` paths.
    matched_parameters : tuple of str
        Class attribute: parameters (values in ``self.params``) that must equal the
        parameter of the same name of every FMU connected to the component; a
        scenario that sets different values is rejected when it is loaded
        (:mod:`cosim.scenario.matching`).  Empty by default.
    signal_info : dict of str to SignalInfo or dict
        Optional: the quantity, symbol and unit of ports (``{"u": SignalInfo("control
        force", "u", "N")}``, or dicts with those keys), used for axis labels and
        legends (:mod:`cosim.components.signals`).  Undeclared ports are labelled by
        their name, without a unit.  FMU components take them from the model
        description.
    signal_types : dict of str to str
        Optional: port -> FMI type name of the ports of a type other than Real/Float64
        (recorded in ``metadata["signal_types"]``; String and Binary ports carry text
        codes, :mod:`cosim.components.text_signals`).  Empty by default.
    port_types : dict of str to str
        Optional: port -> FMI type name of every port (the declared types that decide
        which connections convert exactly); empty by default: Float64 ports.
    port_arrays : dict of str to (shape, names)
        Optional: FMI 3 array name -> (shape, element port names in row-major order),
        for connections written with the array's name alone.  Empty by default.
    handles_variable_steps : bool
        Optional: ``step`` accepts a step size that varies from step to step
        (sample-time jitter).  True by default.
    input_extrapolation : str
        Optional: how the component's inputs are carried over a communication step:
        ``"hold"`` (the default) or, for an FMU that interpolates them, ``"linear"``.
    """

    name: str
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    input_start: Mapping[str, float] = {}
    direct_feedthrough: Mapping[str, frozenset[str]] = {}
    sample_period: float | None = None
    path_parameters: tuple[str, ...] = ()
    matched_parameters: tuple[str, ...] = ()
    signal_info: Mapping[str, object] = {}
    input_extrapolation: str = "hold"

    @property
    def signal_types(self) -> Mapping[str, str]:
        """Port -> FMI type name of the ports not Real/Float64 (none by default)."""
        return {}

    @property
    def port_types(self) -> Mapping[str, str]:
        """Port -> FMI type name of every port (none by default: Float64 ports)."""
        return {}

    @property
    def port_arrays(self) -> Mapping[str, tuple[tuple[int, ...], tuple[str, ...]]]:
        """FMI 3 array name -> (shape, element ports) (none by default)."""
        return {}

    @property
    def handles_variable_steps(self) -> bool:
        """Whether ``step`` accepts a step size that varies (True by default)."""
        return True

    @abc.abstractmethod
    def setup(self, start_time: float) -> None:
        """Instantiate and initialize at ``start_time`` (inputs at their start values)."""

    @abc.abstractmethod
    def set_inputs(self, values: np.ndarray) -> None:
        """Set all inputs (a float vector ordered as ``input_names``)."""

    @abc.abstractmethod
    def evaluate(self) -> np.ndarray:
        """Return the outputs at the current instant, ordered as ``output_names``.

        Commits nothing: two calls with the same inputs return the same values.
        """

    def evaluate_into(self, out: np.ndarray) -> None:
        """Write the outputs (what :meth:`evaluate` returns) into ``out``.

        The default copies the result of :meth:`evaluate`; override it to skip the
        intermediate array.
        """
        out[:] = self.evaluate()

    @abc.abstractmethod
    def step(self, time: float, step_size: float) -> None:
        """Advance from ``time`` to ``time + step_size`` with the inputs held."""

    def compiled_kernel(self) -> CompiledKernel | None:
        """The component's compiled form for the master's compiled loop, or ``None``
        (the default: the master calls the Python methods).

        Asked for after :meth:`setup`; see :mod:`cosim.components.kernel` for the protocol.

        Returns
        -------
        cosim.components.kernel.CompiledKernel or None
        """
        return None

    def set_time(self, time: float) -> None:  # noqa: B027 (optional: called where offered)
        """Be told the exact communication time ``t_n = t0 + n*H`` of the instant about
        to be exchanged (before ``set_inputs`` / ``evaluate``).

        The master calls it only on a class that overrides it (:func:`offers`); the
        default does nothing.

        Parameters
        ----------
        time : float
            The communication time.
        """

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        """The outputs at every time of ``times`` at once, shape ``(len(times),
        n_outputs)``, exactly what ``set_time(t); evaluate()`` gives at each; or
        ``None`` (the default: not offered).

        For a component without inputs whose outputs depend on time alone (the
        sources); the master calls it only on a class that overrides it.

        Parameters
        ----------
        times : numpy.ndarray
            The communication times.

        Returns
        -------
        numpy.ndarray or None
        """
        return None

    def port_refusal(self, name: str) -> str | None:
        """Why the variable ``name`` is not a port: one line for the error of a
        connection to it (``None``, the default: it is a port, or there is no such
        variable).

        Parameters
        ----------
        name : str
            The name a connection gives.

        Returns
        -------
        str or None
        """
        return None

    def describe(self) -> dict[str, Any]:
        """Metadata of the component recorded with the results (``metadata
        ["components"][name]``); empty by default.

        Returns
        -------
        dict
        """
        return {}

    def native_interface(self) -> NativeInterface | None:
        """The C functions the master's engine calls itself for this component, or
        ``None`` (the default: the engine calls its kernel, or calls its Python methods
        back, :mod:`cosim.components.callback`).  FMU components give theirs after
        :meth:`setup`.

        Returns
        -------
        cosim.components.protocol.NativeInterface or None
        """
        return None

    def compiled_refusal(self) -> str | None:
        """Why the master's engine calls this component's Python methods back rather
        than native calls (one line, logged at INFO, ``cosim -v run``), or ``None``
        (the default: no particular reason; without a kernel or a native interface the
        component is called back, the log says so).

        Returns
        -------
        str or None
        """
        return None

    def terminate(self) -> None:  # noqa: B027 (optional: nothing to release by default)
        """Release resources.  Idempotent."""

    def get_state(self) -> object:
        """Return an opaque snapshot of the full state (for rollback)."""
        raise RollbackNotSupported(f"{self.name}: {type(self).__name__} cannot save its state")

    def set_state(self, state: object) -> None:
        """Restore a snapshot returned by :meth:`get_state`."""
        raise RollbackNotSupported(f"{self.name}: {type(self).__name__} cannot restore its state")

    def free_state(self, state: object) -> None:  # noqa: B027 (optional, like terminate)
        """Release the resources of a snapshot from :meth:`get_state` (idempotent; the
        default has nothing to release)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={getattr(self, 'name', '?')!r})"


def offers(component: object, member: str) -> bool:
    """Whether ``component``'s class overrides the optional method ``member`` of
    :class:`Component` (``set_time``, ``outputs_on_grid``, ``compiled_kernel``, ...).

    Parameters
    ----------
    component : object
        A component.
    member : str
        One of :data:`cosim.components.protocol.OPTIONAL`.

    Returns
    -------
    bool

    Raises
    ------
    ValueError
        ``member`` is not an optional member of the protocol.
    """
    if member not in OPTIONAL:
        raise ValueError(f"{member!r} is not an optional member of the component protocol")
    return getattr(type(component), member, None) is not getattr(Component, member, None)
