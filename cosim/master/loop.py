"""What happens at a communication point, and the set-up of a run for the engine.

The point itself is written once, in the engine (:mod:`cosim.master.compiled_points`,
run compiled or interpreted by :mod:`cosim.master.compiled`): at each point ``n``
(``t_n = t0 + n*H``), in this order,

1. the components due at ``n`` (multi-rate, jitter, the timing models' sampling
   instants);
2. tabulated time-only components (sources, see :mod:`cosim.master.tables`) get their
   row of point ``n`` copied into the values; other time-driven components get
   ``t_n`` (``set_time``); computation-delayed components publish what they computed
   ``N`` samples ago; timed components (:mod:`cosim.timing`) publish the outputs whose
   actuation instant is ``t_n``; the sources of ``break_loop`` connections are
   evaluated with their inputs as held over the previous step, and the values these
   connections deliver at this point are kept;
3. the exchange: Gauss-Seidel (the plan's stages in order: deliver inputs and
   evaluate, or solve a loop) or Jacobi (evaluate every due component with its inputs
   as held over the previous step; at ``t0`` the start values propagated as libcosim
   does);
4. the outputs' checks (:func:`output_failure`): non-finite values, divergence limit;
5. the *late receivers* (see :func:`cosim.master.plan.late_receivers`; under Jacobi
   every due component with inputs) get their final inputs of the point;
6. computation-delayed components evaluate from this point's inputs (published ``N``
   samples later); the due timed components receive this point's inputs (or, for a
   lost measurement, the held or zero ones) and evaluate (published at their
   actuation instants);
7. the delay lines of the connections store this point's source values;
8. the recorder samples the point;
9. unless ``n`` is the last point, the due components advance to their next instant;
   a timed component's actuation instant inside the step splits its receivers' steps
   there.

Delivering inputs is always the same action: read each input's source in the value
vector, apply the connection's effects, ``set_inputs``.

:class:`ExchangeSetup` prepares, once per run, what the engine needs of the plan and
the components.  Only component calls are inside the component-failure handling
(:func:`component_failure`): an exception from ``set_time``, ``set_inputs``,
``evaluate``, ``step`` becomes a :class:`~cosim.errors.StepFailed` naming the component
and the call (an error the component raises as a :class:`~cosim.errors.CosimError` is
kept as it is).  An exception of the master's own code, or of the recorder, propagates
as itself.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from cosim.components.component import Component

from ..errors import ComponentRaised, ConfigError, CosimError, FMUTerminated, SignalNotFinite
from ..time_format import format_time
from .options import MasterOptions
from .plan import Evaluate, Plan
from .snapshot import RunState
from .tables import SourceTables

log = logging.getLogger(__name__)

__all__ = ["RunFailure", "RunTerminated", "Diverged", "ExchangeSetup", "component_failure",
           "output_failure"]


class RunFailure(Exception):
    """A failure of the run at a point, carrying the typed error (:attr:`error`):
    a component call failed, a signal is not finite or diverged, a loop did not
    converge.  Internal to the master, which records and raises :attr:`error`."""

    def __init__(self, error: CosimError) -> None:
        super().__init__(str(error))
        self.error = error


class Diverged(SignalNotFinite):
    """A signal exceeded the divergence limit."""

    def __init__(self, component: str, variable: str, time: float, value: float,
                 limit: float) -> None:
        super().__init__(component, variable, time, value)
        self.limit = limit
        self.args = (f"{component}.{variable} = {value:.6g} at t = {format_time(time)} exceeds the "
                     f"divergence limit {limit:g}",)

    def __str__(self) -> str:
        return str(self.args[0])


class RunTerminated(Exception):
    """An FMU ended the run (:class:`~cosim.errors.FMUTerminated`, :attr:`error`) while
    component :attr:`index` was stepped: a normal end at the FMU's time.  Internal to
    the master."""

    def __init__(self, error: FMUTerminated, index: int) -> None:
        super().__init__(str(error))
        self.error = error
        self.index = index


def output_failure(plan: Plan, components: list[Component], outputs: np.ndarray, t: float,
                   limit: float) -> RunFailure | None:
    """The failure of the outputs' checks at ``t``, or None: the first output that is
    not finite (:class:`~cosim.errors.SignalNotFinite`), else the largest beyond the
    divergence limit (:class:`Diverged`; text codes are no numbers).

    Parameters
    ----------
    plan : Plan
        The master's plan (the outputs' names, the text outputs).
    components : list of Component
        The master's components.
    outputs : numpy.ndarray
        The outputs of the point (the run state's ``outputs``).
    t : float
        ``t_n``.
    limit : float
        The divergence limit (``inf``: none).

    Returns
    -------
    RunFailure or None
    """
    Y = outputs
    if not math.isfinite(Y.sum()):
        bad = np.flatnonzero(~np.isfinite(Y))
        if len(bad):  # (a finite vector may still overflow in the quick sum check)
            name, output = plan.output_name(components, int(bad[0]))
            return RunFailure(SignalNotFinite(name, output, t, float(Y[bad[0]])))
    if math.isfinite(limit):
        if plan.text_outputs:  # text codes are no numbers
            Y = Y.copy()
            Y[list(plan.text_outputs)] = 0.0
        k = int(np.argmax(np.abs(Y)))
        if abs(Y[k]) > limit:
            name, output = plan.output_name(components, k)
            return RunFailure(Diverged(name, output, t, float(Y[k]), limit))
    return None


def component_failure(exc: Exception, component: Component, call: str,
                      time: float) -> RunFailure:
    """The :class:`RunFailure` for an exception raised by a component call.

    Parameters
    ----------
    exc : Exception
        What the component raised.
    component : Component
        The component called.
    call : str
        The call (``"set_inputs"``, ``"evaluate"``, ``"step"``, ``"set_time"``).
    time : float
        The communication point's time.

    Returns
    -------
    RunFailure
        Carrying ``exc`` itself if it is a :class:`~cosim.errors.CosimError` (an FMU's
        :class:`~cosim.errors.StepFailed` names its call and status), else a
        :class:`~cosim.errors.ComponentRaised` (a ``StepFailed`` with the exception's
        type as status), whose message and traceback are logged at INFO
        (``cosim -v``).
    """
    if isinstance(exc, CosimError):
        return RunFailure(exc)
    error = ComponentRaised(component.name, time, exc, call)
    log.info("%s", error, exc_info=exc)            # the traceback, shown with cosim -v
    return RunFailure(error)


class ExchangeSetup:
    """What the engine needs of a run's plan and components, prepared once when the
    components are set up (:class:`cosim.master.compiled.CompiledStepper`).

    Parameters
    ----------
    plan : Plan
        The master's plan.
    components : list of Component
        The master's components.
    options : MasterOptions
        Simulation settings.
    state : RunState
        The run's state (changed in place).

    Attributes
    ----------
    tables : SourceTables
        The tabulated sources.
    program : list of Evaluate or SolveLoop
        The plan's stages without the tabulated components (copied instead).
    evaluated_in_exchange, has_inputs : list of bool
        Per component: evaluated in the exchange (not tabulated, not deferred); has
        inputs.
    late : tuple of int
        The late receivers but the timed components (their inputs are delivered where
        they evaluate).
    held_sources : list of int
        The ``break_loop`` sources evaluated at the start of a point (not tabulated).
    """

    def __init__(self, plan: Plan, components: list[Component], options: MasterOptions,
                 state: RunState) -> None:
        self.plan, self.components, self.options, self.state = plan, components, options, state
        self.jacobi = options.ordering == "jacobi"
        self.multirate = any(m != 1 for m in plan.decimation) or bool(plan.jitter) \
            or bool(plan.timing)
        self.has_inputs = [len(c.input_names) > 0 for c in components]
        self.tables = SourceTables(components, plan, options)
        tabulated = self.tables.tabulated
        # what is evaluated and stepped: the tabulated components are copied instead
        self.program = [s for s in plan.program
                        if not (type(s) is Evaluate and s.component in tabulated)]
        deferred = plan.deferred
        self.evaluated_in_exchange = [i not in tabulated and i not in deferred
                                      for i in range(len(components))]
        for i in plan.timing:
            if i in tabulated:
                raise ConfigError("timing models apply to components with inputs evaluated "
                                  "at their samples, not to a source",
                                  key=f"components.{plan.names[i]}.timing", value=plan.names[i])
        self.late = tuple(i for i in plan.late_receivers if i not in plan.timing)
        self.held_sources = [i for i in plan.held_sources if i not in tabulated]
        self.check_limit = math.isfinite(options.divergence_limit)
        self.H, self.N = options.step, options.n_steps
