"""Writing a sampled controller: a control law with its ports and parameters declared once.

The short form is a function of time, inputs and parameters, decorated with
:func:`sampled_controller`; the decorated name is a component class that a scenario
names like any other (``class = "mypd:PD"``)::

    import cosim

    @cosim.sampled_controller(inputs=["x2", "v2"], outputs=["u"],
                              parameters={"kp": 40.0, "kd": 8.0, "r": 0.3},
                              units={"x2": "m", "v2": "m/s", "u": "N",
                                     "kp": "N/m", "kd": "N.s/m", "r": "m"})
    def PD(t, y, p):
        return -p.kp * (y.x2 - p.r) - p.kd * y.v2

The same as a class: subclass :class:`Controller`, declare ``inputs``, ``outputs``,
``parameters`` (and optionally ``units``, ``start``, ``state``, ``feedthrough``) as
class attributes and write ``def law(self, t, y, p)``.

Defaults: every output depends directly on every input (the law reads ``y(t_k)`` and
its output is applied from ``t_k``: no computation delay; the scenario adds one with
``computation_delay``), inputs start at 0, no state.  ``y`` and ``p`` hold the
inputs and parameters as Python floats, by attribute (``y.x2``) or by key (``y["x2"]``).
The law returns one number (one output), a sequence in the order of ``outputs``, or
a mapping output -> value.

With ``state = {"z": 0.0}`` the law is ``law(t, y, p, x, h)`` and returns
``(outputs, x_next)``: the outputs at ``t_k`` from the inputs and the state ``x_k``, and
the state at the next sample instant ``t_k + h`` (``h`` is the time to it: the sample
period; with sample-time jitter, the actual interval).  The outputs must not depend on
``h``.

For anything else (sub-stepped filters, arrays, precomputation) subclass
:class:`SampledController` (the base of the controllers of ``controllers/``) and
implement ``_configure``, ``_reset``, ``_outputs`` and ``_advance``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any, ClassVar, cast

import numpy as np

from .component import Component
from .controller_base import Parameter, SampledController

__all__ = ["Controller", "sampled_controller", "SampledController", "Parameter", "Values",
           "describe_class"]

_KINDS = (bool, int, float, str)


class Values:
    """Inputs, parameters or state handed to a law: read by attribute or by key.

    ``y.x2`` is ``y["x2"]``; an unknown name raises ``AttributeError`` (``KeyError`` by
    key) naming the valid ones.  ``dict(y)``, ``list(y)``, ``y.items()`` work as for a dict.

    Parameters
    ----------
    values : mapping or iterable of (name, value) pairs
        The values.
    """

    def __init__(self, values: Any = ()) -> None:
        self.__dict__.update(values)

    @classmethod
    def _fast(cls, pairs: Any) -> Values:
        obj = object.__new__(cls)
        obj.__dict__.update(pairs)
        return obj

    def __getattr__(self, name: str) -> Any:
        raise AttributeError(f"no {name!r}; names: {', '.join(self.__dict__) or '(none)'}")

    def __getitem__(self, name: str) -> Any:
        try:
            return self.__dict__[name]
        except KeyError:
            raise KeyError(f"no {name!r}; names: {', '.join(self.__dict__) or '(none)'}") \
                from None

    def __contains__(self, name: object) -> bool:
        return name in self.__dict__

    def __iter__(self):
        return iter(self.__dict__)

    def __len__(self) -> int:
        return len(self.__dict__)

    def keys(self):
        """The names."""
        return self.__dict__.keys()

    def items(self):
        """``(name, value)`` pairs."""
        return self.__dict__.items()

    def get(self, name: str, default: Any = None) -> Any:
        """The value ``name``, else ``default``.

        Parameters
        ----------
        name : str
            The name.
        default : object
            Returned when there is no such name.
        """
        return self.__dict__.get(name, default)

    def __repr__(self) -> str:
        return f"Values({self.__dict__!r})"


def _names(value: Any, what: str, owner: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Iterable):
        raise TypeError(f"{owner}: {what} must be a list of names, got {value!r}")
    names = tuple(value)
    for n in names:
        if not isinstance(n, str) or not n.isidentifier():
            raise TypeError(f"{owner}: {what} must be Python identifiers, got {n!r}")
    if len(set(names)) != len(names):
        raise TypeError(f"{owner}: {what} has a name twice: {names}")
    return names


def _parameter(owner: str, name: str, value: Any, unit: str) -> Parameter:
    if isinstance(value, Parameter):
        return value
    if not isinstance(value, _KINDS):
        raise TypeError(f"{owner}: parameter {name!r}: default must be a number, a bool, a "
                        f"string or a cosim.Parameter, got {value!r}")
    kind = type(value)
    check = (lambda x: math.isfinite(x)) if kind is float else None
    return Parameter(value, kind=kind, doc=f"[{unit}]" if unit else "",
                     check=check, expected="finite" if check else "")


class Controller(SampledController):
    """A sampled controller given by its control law (see :mod:`cosim.components.controller`).

    Parameters
    ----------
    name : str
        Instance name in the scenario.
    sample_period : float, optional
        Sample period [s]; ``None``: stepped at every communication point.
    **parameters
        Values of the declared parameters; the others keep their defaults.

    Raises
    ------
    TypeError
        An undeclared parameter.
    cosim.errors.ConfigError
        A parameter value of the wrong type.

    Notes
    -----
    A subclass declares the class attributes ``inputs``, ``outputs`` (lists of names),
    ``parameters`` (name -> default, or :class:`Parameter`), and optionally ``units``
    (name -> unit, for ports, parameters and state), ``start`` (input -> start value,
    default 0), ``state`` (name -> initial value; none by default) and ``feedthrough``
    (output -> inputs it depends on at the same instant; default all; ``False``: none),
    and implements ``law``.  The units of the ports become their ``signal_info``
    (axis labels, reports; :mod:`cosim.components.signals`) unless the class declares one.
    """

    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    parameters: Mapping[str, Any] = {}
    units: Mapping[str, str] = {}
    start: Mapping[str, float] = {}
    state: Mapping[str, Any] = {}
    feedthrough: Mapping[str, Iterable[str]] | bool = True
    #: ``feedthrough`` checked: output -> the inputs it depends on (set per subclass)
    _feedthrough: ClassVar[dict[str, frozenset[str]]]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        owner = cls.__name__
        cls.inputs = _names(cls.inputs, "inputs", owner)
        cls.outputs = _names(cls.outputs, "outputs", owner)
        if not cls.outputs and "law" in vars(cls):
            raise TypeError(f"{owner}: a controller needs at least one output")
        cls.units = dict(cls.units)
        cls.PARAMETERS = {n: _parameter(owner, n, v, cls.units.get(n, ""))
                          for n, v in dict(cls.parameters).items()}
        cls.start = {k: float(v) for k, v in dict(cls.start).items()}
        cls.state = dict(cls.state)
        known = set(cls.inputs) | set(cls.outputs) | set(cls.PARAMETERS) | set(cls.state)
        for what, names in (("start", cls.start), ("units", cls.units)):
            unknown = sorted(set(names) - (set(cls.inputs) if what == "start" else known))
            if unknown:
                raise TypeError(f"{owner}: {what} names {unknown[0]!r}, which is not declared")
        cls._feedthrough = _feedthrough(owner, cls.feedthrough, cls.inputs, cls.outputs)
        if "signal_info" not in vars(cls):  # units of the ports in figures and reports
            cls.signal_info = {n: {"symbol": n, "unit": cls.units[n]}
                               for n in cls.inputs + cls.outputs if n in cls.units}

    # -- the law ---------------------------------------------------------------
    def law(self, t: float, y: Values, p: Values, *state: Any) -> Any:
        """The control law: the outputs at time ``t`` (see :mod:`cosim.components.controller`).

        Parameters
        ----------
        t : float
            The sample instant [s].
        y : Values
            The inputs at ``t``.
        p : Values
            The parameters.
        *state
            With declared ``state``: ``x`` (the state at ``t``) and ``h`` (the time to
            the next sample instant); the law then returns ``(outputs, x_next)``.

        Returns
        -------
        float, sequence or mapping
            The outputs (``(outputs, x_next)`` with state).
        """
        raise NotImplementedError(f"{type(self).__name__} does not define law()")

    # -- SampledController ------------------------------------------------------
    def _configure(self) -> None:
        cls = type(self)
        self.input_names = cls.inputs
        self.output_names = cls.outputs
        self.input_start = dict(cls.start)
        self.direct_feedthrough = dict(cls._feedthrough)
        self._p = Values(self.params)
        self._time = 0.0
        self._stateful = bool(cls.state)

    def _reset(self, start_time: float) -> None:
        self._time = start_time
        self._state = {k: _state_value(v) for k, v in type(self).state.items()}

    def set_time(self, time: float) -> None:
        """Set the time of the next evaluation (the master calls it at each sample instant).

        Parameters
        ----------
        time : float
            The exact sample instant ``t_k`` [s].
        """
        self._time = float(time)

    def _call(self, inputs: np.ndarray, h: float) -> tuple[np.ndarray, Any]:
        y = Values._fast(zip(self.input_names, inputs.tolist(), strict=True))
        if not self._stateful:
            return self._vector(self.law(self._time, y, self._p)), None
        result = self.law(self._time, y, self._p, Values._fast(self._state.items()), h)
        if not (isinstance(result, tuple) and len(result) == 2):
            raise TypeError(f"{self.name}: a law with state returns (outputs, x_next), got "
                            f"{result!r}")
        return self._vector(result[0]), result[1]

    def _vector(self, out: Any) -> np.ndarray:
        names = self.output_names
        if type(out) is float and len(names) == 1:  # the common case, fast
            return np.array((out,))
        if isinstance(out, Mapping):
            missing = [n for n in names if n not in out]
            extra = sorted(set(out) - set(names))
            if missing or extra:
                raise ValueError(f"{self.name}: the law returned outputs {sorted(out)}; "
                                 f"expected {list(names)}")
            return np.array([out[n] for n in names], dtype=float)
        vec = np.array(out, dtype=float).reshape(-1)
        if vec.shape != (len(names),):
            raise ValueError(f"{self.name}: the law returned {vec.size} values; expected "
                             f"{len(names)} ({', '.join(names)})")
        return vec

    def _outputs(self, inputs: np.ndarray) -> np.ndarray:
        h = self.sample_period if self.sample_period is not None else math.nan
        return self._call(inputs, h)[0]

    def _advance(self, inputs: np.ndarray, time: float, step_size: float) -> None:
        if self._stateful:
            self._time = time
            x_next = self._call(inputs, step_size)[1]
            if not isinstance(x_next, Mapping) or set(x_next) != set(self._state):
                raise ValueError(f"{self.name}: the law returned the next state {x_next!r}; "
                                 f"expected a mapping of {sorted(self._state)}")
            self._state = {k: _state_value(v) for k, v in x_next.items()}
        self._time = time + step_size

    def get_state(self) -> dict[str, Any]:
        """Return a copy of the state, the inputs and the time (for rollback)."""
        snap = super().get_state()
        snap["time"] = self._time
        return snap

    def set_state(self, state: object) -> None:
        """Restore a snapshot of :meth:`get_state`.

        Parameters
        ----------
        state : dict
            What :meth:`get_state` returned.
        """
        super().set_state(state)
        self._time = cast(dict[str, Any], state).get("time", self._time)

    def describe(self) -> dict[str, Any]:
        """The parameters, units and source file (for the run's metadata).

        Returns
        -------
        dict
        """
        import sys

        module = sys.modules.get(type(self).__module__)
        return {"class": type(self).__name__, **self.params, "units": dict(type(self).units),
                "source": getattr(module, "__file__", None)}

    @classmethod
    def interface(cls) -> str:
        """The controller's ports, parameters and state, with units, as text.

        Returns
        -------
        str
        """
        def unit(n: str) -> str:
            return f" [{cls.units[n]}]" if n in cls.units else ""

        lines = [f"{cls.__name__}: {(cls.__doc__ or '').strip().splitlines()[0]}"
                 if cls.__doc__ else cls.__name__]
        lines += [f"  input  {n}{unit(n)} (start {cls.start.get(n, 0.0):g})" for n in cls.inputs]
        for n in cls.outputs:
            deps = ", ".join(sorted(cls._feedthrough.get(n, ()))) or "no input"
            lines.append(f"  output {n}{unit(n)} (depends on: {deps})")
        lines += [f"  parameter {n}{unit(n)} = {p.default!r}" for n, p in cls.PARAMETERS.items()]
        lines += [f"  state {n}{unit(n)} = {v!r}" for n, v in cls.state.items()]
        return "\n".join(lines)


def _state_value(v: Any) -> np.ndarray | float:
    """A state entry as the law sees it: a float, or a float array (not a scalar)."""
    scalar = np.isscalar(v)  # (kept a bool: not narrowing v to numpy's scalar types)
    return float(v) if scalar else np.array(v, dtype=float)


def _feedthrough(owner: str, spec: Any, inputs: tuple[str, ...],
                 outputs: tuple[str, ...]) -> dict[str, frozenset[str]]:
    if spec is True:
        return {o: frozenset(inputs) for o in outputs}
    if spec is False:
        return {}
    if not isinstance(spec, Mapping):
        raise TypeError(f"{owner}: feedthrough must be True, False or a mapping output -> "
                        f"inputs, got {spec!r}")
    out = {}
    for o in outputs:
        deps = frozenset(spec.get(o, inputs))
        if o not in outputs or not deps <= set(inputs):
            raise TypeError(f"{owner}: feedthrough of {o!r} names an undeclared input: "
                            f"{sorted(deps - set(inputs))}")
        out[o] = deps
    unknown = sorted(set(spec) - set(outputs))
    if unknown:
        raise TypeError(f"{owner}: feedthrough names {unknown[0]!r}, which is not an output")
    return out


def sampled_controller(inputs: Iterable[str], outputs: Iterable[str],
                       parameters: Mapping[str, Any] | None = None, *,
                       units: Mapping[str, str] | None = None,
                       start: Mapping[str, float] | None = None,
                       state: Mapping[str, Any] | None = None,
                       feedthrough: Mapping[str, Iterable[str]] | bool = True) \
        -> Callable[[Callable[..., Any]], type[Controller]]:
    """Turn a control law ``law(t, y, p)`` into a sampled controller class.

    Parameters
    ----------
    inputs, outputs : list of str
        Port names (Python identifiers), in order.
    parameters : mapping, optional
        Name -> default value (its type, ``float``, ``int``, ``bool`` or ``str``, is the
        parameter's type: write ``40.0`` for a real parameter) or :class:`Parameter`.
    units : mapping, optional
        Name -> unit of inputs, outputs, parameters and state (``{"u": "N"}``).
    start : mapping, optional
        Start values of inputs (default 0).
    state : mapping, optional
        Name -> initial value of the controller's state; the law is then
        ``law(t, y, p, x, h) -> (outputs, x_next)``.
    feedthrough : bool or mapping, optional
        Which inputs each output depends on at the same instant: ``True`` (default:
        every output on every input), ``False`` (none: outputs from the state only), or
        output -> list of inputs.

    Returns
    -------
    callable
        A decorator; applied to ``law`` it returns a :class:`Controller` subclass named
        like the function (its docstring becomes the class's).

    Examples
    --------
    >>> @sampled_controller(inputs=["e"], outputs=["u"], parameters={"k": 2.0})
    ... def P(t, y, p):
    ...     return p.k * y.e
    >>> c = P("p", sample_period=0.01)
    >>> c.setup(0.0); c.set_inputs([0.5]); float(c.evaluate()[0])
    1.0
    """
    def decorate(fn: Callable[..., Any]) -> type[Controller]:
        namespace = {
            "inputs": tuple(inputs), "outputs": tuple(outputs),
            "parameters": dict(parameters or {}), "units": dict(units or {}),
            "start": dict(start or {}), "state": dict(state or {}),
            "feedthrough": feedthrough, "law": staticmethod(fn), "__doc__": fn.__doc__,
            "__module__": fn.__module__, "__qualname__": fn.__qualname__,
        }
        return type(fn.__name__, (Controller,), namespace)

    return decorate


def describe_class(cls: type[Component]) -> str:
    """The ports and parameters of a component class, as text (``cosim info mypd:PD``).

    Parameters
    ----------
    cls : type
        A :class:`cosim.components.component.Component` subclass, constructible with its defaults.

    Returns
    -------
    str
        A :class:`Controller`'s :meth:`~Controller.interface`; for any other class, its
        ports (from an instance with default parameters), their start values and
        feedthrough, and its declared ``PARAMETERS``.
    """
    if isinstance(cls, type) and issubclass(cls, Controller):
        return cls.interface()
    construct: Callable[..., Component] = cls  # the Python components' convention
    comp = construct("c")
    doc = (cls.__doc__ or "").strip().splitlines()
    lines = [f"{cls.__name__}: {doc[0]}" if doc else cls.__name__]
    lines += [f"  input  {n} (start {comp.input_start.get(n, 0.0):g})" for n in comp.input_names]
    for n in comp.output_names:
        deps = ", ".join(sorted(comp.direct_feedthrough.get(n, ()))) or "no input"
        lines.append(f"  output {n} (depends on: {deps})")
    for n, p in getattr(cls, "PARAMETERS", {}).items():
        lines.append(f"  parameter {n} = {p.default!r}" + (f"  {p.doc}" if p.doc else ""))
    return "\n".join(lines)
