"""Base class of the stepped, sampled controllers (public as ``cosim.SampledController``).

A :class:`SampledController` is a :class:`cosim.components.component.Component` whose outputs at
a sample instant ``t_k`` are a static function of the inputs at ``t_k`` and of its
internal state (``u_k = K(x_k, y(t_k))``: no computation delay, so it declares direct
feedthrough; the master adds a computation delay separately when asked).  Between
sample instants its outputs are held by the master; :meth:`step` advances the internal
state (integrals, filters) over the held sample.

Parameters are declared once per class in ``PARAMETERS`` (name -> :class:`Parameter`),
with default, type and admissible range.  The constructor
``Cls(name, *, sample_period=None, **parameters)`` rejects an unknown parameter with
``TypeError`` (naming it and listing the valid ones) and an inadmissible value with
:class:`cosim.errors.ConfigError` (naming the parameter, the value and the range).

Call sequence (see :mod:`cosim.components.component`)::

    c = Cls("ctrl", sample_period=1e-3, beta=1.0)
    c.setup(0.0)                  # reset the internal state
    c.set_inputs(y_k)             # measured plant outputs at t_k (order: input_names)
    u_k = c.evaluate()            # outputs at t_k; commits nothing
    c.step(t_k, h)                # commit: advance the state over [t_k, t_k + h]
"""

from __future__ import annotations

import abc
import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, cast

import numpy as np

from cosim.errors import ConfigError

from .component import Component

__all__ = ["Parameter", "SampledController", "positive", "non_negative"]


def positive(value: float) -> bool:
    """Return True for a finite value ``> 0``.

    Parameters
    ----------
    value : float
        The value checked (a :class:`Parameter` ``check``).
    """
    return math.isfinite(value) and value > 0


def non_negative(value: float) -> bool:
    """Return True for a finite value ``>= 0``.

    Parameters
    ----------
    value : float
        The value checked (a :class:`Parameter` ``check``).
    """
    return math.isfinite(value) and value >= 0


@dataclass(frozen=True)
class Parameter:
    """Declaration of one controller parameter.

    Attributes
    ----------
    default : object
        Value used when the parameter is not given (``None`` allowed when ``optional``).
    kind : type
        ``float``, ``int``, ``str`` or ``bool``; an ``int`` is accepted for a ``float``.
    doc : str
        One-line description (unit in brackets).
    check : callable, optional
        Predicate on the converted value; False raises ``ConfigError``.
    expected : str
        What ``check`` requires, for the message (``"> 0"``).
    choices : tuple, optional
        Admissible values of a ``str`` parameter.
    optional : bool
        Whether ``None`` is admissible.
    """

    default: Any
    kind: type = float
    doc: str = ""
    check: Callable[[Any], bool] | None = None
    expected: str = ""
    choices: tuple | None = None
    optional: bool = False

    def convert(self, owner: str, name: str, value: Any) -> Any:
        """Return ``value`` converted to ``kind`` or raise ``ConfigError``."""
        key = f"components.{owner}.parameters.{name}"
        if value is None:
            if self.optional:
                return None
            raise ConfigError(f"parameter {name!r} needs a value ({self.doc})", key=key,
                              value=value)
        if self.kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"parameter {name!r} must be a number", key=key, value=value)
            value = float(value)
        elif self.kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"parameter {name!r} must be an integer", key=key, value=value)
        elif self.kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(f"parameter {name!r} must be true or false", key=key,
                                  value=value)
        elif self.kind is str:
            if not isinstance(value, str):
                raise ConfigError(f"parameter {name!r} must be a string", key=key, value=value)
        if self.choices is not None and value not in self.choices:
            raise ConfigError(
                f"parameter {name!r} must be one of {', '.join(map(repr, self.choices))}",
                key=key, value=value)
        if self.check is not None and not self.check(value):
            raise ConfigError(f"parameter {name!r} must be {self.expected} ({self.doc})",
                              key=key, value=value)
        return value


class SampledController(Component, abc.ABC):
    """Base of the sampled controllers (a :class:`cosim.components.component.Component`).

    Parameters
    ----------
    name : str
        Instance name in the scenario.
    sample_period : float, optional
        Sample period [s]; ``None`` means the controller is stepped at every
        communication point (the master checks that it is a multiple of the
        communication step).
    **parameters
        Values of the class's ``PARAMETERS``; the others keep their defaults.

    Raises
    ------
    TypeError
        For a parameter that the class does not declare.
    cosim.errors.ConfigError
        For a value of the wrong type or outside its admissible range.

    Notes
    -----
    Subclasses declare ``PARAMETERS`` and implement :meth:`_configure` (precompute
    from ``self.params``; sets ``input_names``, ``output_names``,
    ``direct_feedthrough``), :meth:`_reset`, :meth:`_outputs` and :meth:`_advance`.
    All mutable state lives in the dict ``self._state`` (floats and numpy arrays),
    which makes :meth:`get_state` / :meth:`set_state` generic.

    A controller without a compiled kernel runs in the master's engine through its
    Python methods, called back at its own instants (:mod:`cosim.components.callback`);
    one with a kernel is called through the kernel (by the compiled engine).
    """

    PARAMETERS: Mapping[str, Parameter] = {}
    #: Whether :meth:`evaluate_into` writes :meth:`_output_values` (set per subclass)
    _values_first: ClassVar[bool]

    def __init__(self, name: str, *, sample_period: float | None = None,
                 **parameters: Any) -> None:
        cls = type(self)
        unknown = sorted(set(parameters) - set(cls.PARAMETERS))
        if unknown:
            raise TypeError(
                f"{cls.__name__} {name!r}: unknown parameter {unknown[0]!r}; "
                f"valid parameters: {', '.join(sorted(cls.PARAMETERS))}")
        self.name = str(name)
        if sample_period is not None:
            if isinstance(sample_period, bool) or not isinstance(sample_period, (int, float)) \
                    or not positive(float(sample_period)):
                raise ConfigError("sample_period must be a finite number > 0 [s]",
                                  key=f"components.{name}.sample_period", value=sample_period)
            sample_period = float(sample_period)
        self.sample_period = sample_period
        self.params: dict[str, Any] = {
            pname: spec.convert(self.name, pname, parameters.get(pname, spec.default))
            for pname, spec in cls.PARAMETERS.items()
        }
        self._inputs = np.zeros(0)
        self._state: dict[str, Any] = {}
        self._configure()
        self._inputs = np.array([self.input_start.get(n, 0.0) for n in self.input_names], float)

    # -- to implement -------------------------------------------------------------

    @abc.abstractmethod
    def _configure(self) -> None:
        """Precompute from ``self.params``; set the port names and feedthrough."""

    @abc.abstractmethod
    def _reset(self, start_time: float) -> None:
        """Fill ``self._state`` with the initial state."""

    @abc.abstractmethod
    def _outputs(self, inputs: np.ndarray) -> np.ndarray:
        """Return the outputs for ``inputs`` and the committed state (no side effect)."""

    @abc.abstractmethod
    def _advance(self, inputs: np.ndarray, time: float, step_size: float) -> None:
        """Commit: advance ``self._state`` over ``[time, time + step_size]``."""

    # -- component protocol -------------------------------------------------------

    def setup(self, start_time: float) -> None:
        """Reset the internal state for a run starting at ``start_time``."""
        self._inputs = np.array([self.input_start.get(n, 0.0) for n in self.input_names], float)
        self._state = {}
        self._reset(float(start_time))

    def set_inputs(self, values: np.ndarray) -> None:
        """Set the inputs (float vector ordered as ``input_names``)."""
        values = np.array(values, dtype=float)  # a copy: the master reuses its vector
        if values.shape != (len(self.input_names),):
            raise ValueError(f"{self.name}: expected {len(self.input_names)} inputs "
                             f"{self.input_names}, got shape {values.shape}")
        self._inputs = values

    def evaluate(self) -> np.ndarray:
        """Outputs at the current sample instant (ordered as ``output_names``)."""
        return self._outputs(self._inputs)

    def evaluate_into(self, out: np.ndarray) -> None:
        """Write the outputs (what :meth:`evaluate` returns) into the float vector ``out``."""
        if self._values_first:
            out[:] = self._output_values(self._inputs)
        else:
            out[:] = self._outputs(self._inputs)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # _output_values stands for _outputs only where no subclass overrode _outputs
        # after it (a subclass written against _outputs alone keeps its own outputs)
        owner = {name: next(k for k in cls.__mro__ if name in vars(k))
                 for name in ("_outputs", "_output_values")}
        # (an MRO look-up: ABCMeta's issubclass is not ready inside __init_subclass__)
        cls._values_first = owner["_outputs"] in owner["_output_values"].__mro__

    def _output_values(self, inputs: np.ndarray) -> Sequence[float] | np.ndarray:
        """The outputs as a sequence of floats (default: :meth:`_outputs`); a subclass
        may return a list here and build its array in :meth:`_outputs` from it, which
        spares :meth:`evaluate_into` an array per sample."""
        return self._outputs(inputs)

    def step(self, time: float, step_size: float) -> None:
        """Advance the internal state over ``[time, time + step_size]``, inputs held."""
        self._advance(self._inputs, float(time), float(step_size))

    def get_state(self) -> dict[str, Any]:
        """Return a deep copy of the internal state and the current inputs."""
        return {"state": copy.deepcopy(self._state), "inputs": self._inputs.copy()}

    def set_state(self, state: object) -> None:
        """Restore a snapshot returned by :meth:`get_state`."""
        snapshot = cast(dict[str, Any], state)  # what get_state returns
        self._state = copy.deepcopy(snapshot["state"])
        self._inputs = np.array(snapshot["inputs"], dtype=float)

    # -- helpers --------------------------------------------------------------------

    def output(self, name: str) -> float:
        """Return one output at the current instant, by name (for tests and scripts)."""
        return float(self.evaluate()[self.output_names.index(name)])
