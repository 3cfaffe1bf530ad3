"""The exchange-and-step loop: one communication point after another.

:meth:`Stepper.run` does, at each point ``n`` (``t_n = t0 + n*H``), the actions of
the exchange described in :mod:`cosim.master`, one helper each, in this order:

1. :meth:`~Stepper.due_at`: the components due at ``n`` (multi-rate, jitter);
2. :meth:`~Stepper.start_point`: tabulated time-only components (sources, see
   :mod:`cosim.master.tables`) get their row of point ``n`` copied into the values;
   other time-driven components get ``t_n`` (``set_time``); computation-delayed
   components publish what they computed ``N`` samples ago;
   :meth:`~Stepper.hold_break_loop_values`: the sources of ``break_loop`` connections
   are evaluated with their inputs as held over the previous step, and the values
   these connections deliver at this point are kept;
3. the exchange: :meth:`~Stepper.exchange_gauss_seidel` (the plan's stages in
   order: deliver inputs and evaluate, or solve a loop) or
   :meth:`~Stepper.exchange_jacobi` (deliver the previous exchange's values and
   evaluate);
4. :meth:`~Stepper.check_outputs`: non-finite values, divergence limit;
5. :meth:`~Stepper.deliver_late` (Gauss-Seidel): the *late receivers* (see
   :func:`cosim.master.plan.late_receivers`) get their final inputs of the point;
6. :meth:`~Stepper.compute_delayed`: computation-delayed components evaluate from
   this point's inputs (published ``N`` samples later);
7. :meth:`~Stepper.commit_effects`: the delay lines of the connections store this
   point's source values;
8. the recorder samples the point; under Jacobi the values become "the previous
   exchange";
9. :meth:`~Stepper.step_due`: unless ``n`` is the last point, the due components
   advance to their next instant.

Delivering inputs (:meth:`~Stepper.deliver`) is always the same action: read each
input's source in a value vector, apply the connection's effects, ``set_inputs``.

Only component calls are inside the component-failure handling: an exception from
``set_time``, ``set_inputs``, ``evaluate``, ``step`` becomes a
:class:`~cosim.errors.StepFailed` naming the component and the call (an error the
component raises as a :class:`~cosim.errors.CosimError` is kept as it is).  An
exception of the master's own code, or of the recorder, propagates as itself.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from .. import breadcrumbs
from ..breadcrumbs import TIME
from ..component import Component
from ..errors import ComponentRaised, CosimError, FMUTerminated, LoopNotConverged, SignalNotFinite
from ..loops import solve_loop
from ..time_format import format_time
from .options import MasterOptions
from .plan import Evaluate, Plan, SolveLoop
from .snapshot import RunState
from .tables import SourceTables

log = logging.getLogger(__name__)

__all__ = ["RunFailure", "RunTerminated", "Diverged", "Stepper", "component_failure"]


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
        return self.args[0]


class RunTerminated(Exception):
    """An FMU ended the run (:class:`~cosim.errors.FMUTerminated`, :attr:`error`) while
    component :attr:`index` was stepped: a normal end at the FMU's time.  Internal to
    the master."""

    def __init__(self, error: FMUTerminated, index: int) -> None:
        super().__init__(str(error))
        self.error = error
        self.index = index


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


class Stepper:
    """Exchanges and steps the points of one run (the hot loop).

    Component methods are bound and index arrays prepared once, when the stepper is
    made (after the components are set up).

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
    """

    def __init__(self, plan: Plan, components: list[Component], options: MasterOptions,
                 state: RunState) -> None:
        self.plan, self.components, self.options, self.state = plan, components, options, state
        self.jacobi = options.ordering == "jacobi"
        self.multirate = any(m != 1 for m in plan.decimation) or bool(plan.jitter)
        self.all_components = list(range(len(components)))
        self.has_inputs = [len(c.input_names) > 0 for c in components]
        self.tables = SourceTables(components, plan, options)
        tabulated = self.tables.tabulated
        self.time_driven = [(i, set_time) for i, c in enumerate(components)
                            if callable(set_time := getattr(c, "set_time", None))
                            and i not in tabulated]
        # what is evaluated and stepped: the tabulated components are copied instead
        self.program = [s for s in plan.program
                        if not (type(s) is Evaluate and s.component in tabulated)]
        self.evaluated_in_exchange = [i not in tabulated and i not in plan.computation_delay
                                      for i in self.all_components]
        self.held_sources = [i for i in plan.held_sources if i not in tabulated]
        self.stepped = [i for i in self.all_components if i not in tabulated]
        self.set_inputs = [c.set_inputs for c in components]
        self.evaluate = [c.evaluate for c in components]
        # evaluate_into(out) where a component provides it (FMUs: the C call writes into
        # the master's output vector, no copy), else outputs[slice] = evaluate()
        self.evaluate_into = [c.evaluate_into if type(c).evaluate_into
                              is not Component.evaluate_into else None for c in components]
        self.step = [c.step for c in components]
        self.check_limit = math.isfinite(options.divergence_limit)
        self.H, self.N = options.step, options.n_steps
        # the run state's vectors and lists, by name (changed in place, never replaced)
        self.inputs, self.input_effects = state.inputs, state.effects
        self.outputs, self.component_outputs = state.outputs, state.component_outputs
        self.output_slices, self.sources = state.output_slices, plan.sources

    # ------------------------------------------------------------------ the loop
    def run(self, first: int, last: int) -> None:
        """Exchange, record and step the points ``first..last`` (the last point of the
        run, ``N``, is exchanged and recorded, not stepped from).

        Parameters
        ----------
        first, last : int
            The points; ``state.n`` is ``last + 1`` on return, the failing point when
            a :class:`RunFailure` (or any other exception) is raised.
        """
        state = self.state
        t0, H, N = self.options.start, self.H, self.N
        every, sample = state.recorder.every, state.recorder.sample
        crumbs = breadcrumbs.crumbs()  # the time of the FMU calls (cosim.breadcrumbs)
        for n in range(first, last + 1):
            state.n = n
            t = t0 + n * H
            crumbs[TIME] = t
            due = self.due_at(n)
            self.start_point(due, n, t)
            if self.plan.held:
                self.hold_break_loop_values(n, t)
            if self.jacobi:
                self.exchange_jacobi(due, n, t)
            else:
                self.exchange_gauss_seidel(due, n, t)
            self.check_outputs(t)
            if not self.jacobi:
                self.deliver_late(n, t)
            if self.plan.computation_delay:
                self.compute_delayed(n, t)
            if state.all_effects:
                self.commit_effects(n)
            if n % every == 0:
                sample(n, t, state.outputs, state.inputs)
            if self.jacobi:
                state.previous[:] = state.values
            if n == N:
                break
            self.step_due(due, n, t)
        state.n = last + 1

    # ----------------------------------------------------------- the actions
    def due_at(self, n: int) -> list[int]:
        """The components due at point ``n`` (also kept in ``state.due``).

        Parameters
        ----------
        n : int
            The point.

        Returns
        -------
        list of int
        """
        if not self.multirate:
            return self.all_components
        due, next_instant = self.state.due, self.state.next_instant
        for i in self.all_components:
            due[i] = next_instant[i] == n
        return [i for i in self.all_components if due[i]]

    def start_point(self, due: list[int], n: int, t: float) -> None:
        """The due tabulated components' rows of point ``n`` into the values;
        ``set_time(t)`` of the other due time-driven components; the due
        computation-delayed components publish their delayed outputs.

        Parameters
        ----------
        due : list of int
            The due components.
        n : int
            The point.
        t : float
            ``t_n``.
        """
        state = self.state
        self.tables.write(self.outputs, state.due, n)
        for i, set_time in self.time_driven:
            if state.due[i]:
                try:
                    set_time(t)
                except Exception as exc:
                    raise component_failure(exc, self.components[i], "set_time", t) from exc
        for i, d in self.plan.computation_delay.items():
            if state.due[i]:
                state.outputs[state.output_slices[i]] = \
                    state.delay_buffers[i][state.delay_counts[i] % d]

    def hold_break_loop_values(self, n: int, t: float) -> None:
        """Keep ``y(t_n^-)`` of every ``break_loop`` connection's source in its held slot.

        A due source is evaluated before any input of the point is set, i.e. with its
        inputs as held over the previous step (at ``t0``: set to their start values
        first); a source not due holds its outputs; a computation-delayed source gives
        what it publishes at ``t_n``.

        Parameters
        ----------
        n : int
            The point.
        t : float
            ``t_n``.
        """
        state = self.state
        for i in self.held_sources:
            if state.due[i]:
                if n == 0 and self.has_inputs[i]:
                    u = state.inputs[i]
                    u[:] = self.plan.input_start[i]
                    self.set_component_inputs(i, u, t)
                self.evaluate_component(i, t)
        values, previous = state.values, state.previous
        for h in self.plan.held:
            values[h.slot] = previous[h.slot] = values[h.source]

    def deliver(self, i: int, values: np.ndarray | None, n: int, t: float) -> None:
        """Set component ``i``'s inputs: each input's source read in ``values`` (``None``:
        the inputs' start values), through its connection's effects.

        Parameters
        ----------
        i : int
            The component.
        values : numpy.ndarray or None
            A value vector (``state.values`` or, under Jacobi, ``state.previous``).
        n : int
            The point (for the effects).
        t : float
            ``t_n``.
        """
        u = self.gather_inputs(i, values, n)
        try:
            self.set_inputs[i](u)
        except Exception as exc:
            raise component_failure(exc, self.components[i], "set_inputs", t) from exc

    def gather_inputs(self, i: int, values: np.ndarray | None, n: int) -> np.ndarray:
        """Component ``i``'s input vector read from ``values`` (``None``: its inputs'
        start values) through the connection effects, not yet set.

        Parameters
        ----------
        i : int
            The component.
        values : numpy.ndarray or None
            A value vector.
        n : int
            The point.

        Returns
        -------
        numpy.ndarray
            ``state.inputs[i]``, filled in.
        """
        u = self.inputs[i]
        if values is None:  # Jacobi at t0; break_loop connections deliver y(t0^-) still
            u[:] = self.plan.input_start[i]
            for j, slot in self.plan.break_inputs[i]:
                u[j] = self.state.values[slot]
        else:
            values.take(self.sources[i], out=u)
        for e in self.input_effects[i]:
            u[e.input] = e.chain.value(n, u[e.input])
        return u

    def set_component_inputs(self, i: int, u: np.ndarray, t: float) -> None:
        """Component call ``set_inputs(u)``.

        Parameters
        ----------
        i : int
            The component.
        u : numpy.ndarray
            Its inputs.
        t : float
            ``t_n`` (for a failure).
        """
        try:
            self.set_inputs[i](u)
        except Exception as exc:
            raise component_failure(exc, self.components[i], "set_inputs", t) from exc

    def evaluate_component(self, i: int, t: float) -> None:
        """Component call ``evaluate``: its outputs into the value vector.

        Parameters
        ----------
        i : int
            The component.
        t : float
            ``t_n`` (for a failure).
        """
        into = self.evaluate_into[i]
        try:
            if into is not None:
                into(self.component_outputs[i])
                return
            y = self.evaluate[i]()
        except Exception as exc:
            raise component_failure(exc, self.components[i], "evaluate", t) from exc
        self.outputs[self.output_slices[i]] = y

    def exchange_gauss_seidel(self, due: list[int], n: int, t: float) -> None:
        """Evaluate the plan's stages in order: a due component gets its inputs from
        the current values (if its outputs depend on them directly) and is evaluated;
        a loop stage is solved.

        Parameters
        ----------
        due : list of int
            The due components.
        n : int
            The point.
        t : float
            ``t_n``.
        """
        values, is_due = self.state.values, self.state.due
        for stage in self.program:
            if isinstance(stage, SolveLoop):
                self.solve_loop(stage.stage, due, n, t)
            elif is_due[stage.component]:
                if stage.set_inputs_first:
                    self.deliver(stage.component, values, n, t)
                self.evaluate_component(stage.component, t)

    def exchange_jacobi(self, due: list[int], n: int, t: float) -> None:
        """Every due component gets the values of the previous exchange (at ``t0``: its
        inputs' start values), through the connection effects, and is evaluated
        (a computation-delayed one later, in :meth:`compute_delayed`).

        Parameters
        ----------
        due : list of int
            The due components.
        n : int
            The point.
        t : float
            ``t_n``.
        """
        previous = self.state.previous if n > 0 else None
        for i in due:
            if self.has_inputs[i]:
                self.deliver(i, previous, n, t)
            if self.evaluated_in_exchange[i]:
                self.evaluate_component(i, t)

    def check_outputs(self, t: float) -> None:
        """Raise a :class:`RunFailure` if an output is not finite or exceeds the
        divergence limit.

        Parameters
        ----------
        t : float
            ``t_n``.
        """
        Y = self.outputs
        if not math.isfinite(Y.sum()):
            bad = np.flatnonzero(~np.isfinite(Y))
            if len(bad):  # (a finite vector may still overflow in the quick sum check)
                name, output = self.plan.output_name(self.components, int(bad[0]))
                raise RunFailure(SignalNotFinite(name, output, t, float(Y[bad[0]])))
        if self.check_limit:
            if self.plan.text_outputs:  # text codes are no numbers
                Y = Y.copy()
                Y[list(self.plan.text_outputs)] = 0.0
            k = int(np.argmax(np.abs(Y)))
            limit = self.options.divergence_limit
            if abs(Y[k]) > limit:
                name, output = self.plan.output_name(self.components, k)
                raise RunFailure(Diverged(name, output, t, float(Y[k]), limit))

    def deliver_late(self, n: int, t: float) -> None:
        """The due late receivers get their final inputs of the point.

        Parameters
        ----------
        n : int
            The point.
        t : float
            ``t_n``.
        """
        values, is_due = self.state.values, self.state.due
        for i in self.plan.late_receivers:
            if is_due[i]:
                self.deliver(i, values, n, t)

    def compute_delayed(self, n: int, t: float) -> None:
        """The due computation-delayed components evaluate from this point's inputs
        into their delay buffers.

        Parameters
        ----------
        n : int
            The point.
        t : float
            ``t_n``.
        """
        state = self.state
        for i, d in self.plan.computation_delay.items():
            if state.due[i]:
                try:
                    y = self.evaluate[i]()
                except Exception as exc:
                    raise component_failure(exc, self.components[i], "evaluate", t) from exc
                state.delay_buffers[i][state.delay_counts[i] % d] = y
                state.delay_counts[i] += 1

    def commit_effects(self, n: int) -> None:
        """The connections' delay lines store this point's source values.

        Parameters
        ----------
        n : int
            The point.
        """
        values = self.state.values
        for e in self.state.all_effects:
            e.chain.commit(n, float(values[e.source]))

    def step_due(self, due: list[int], n: int, t: float) -> None:
        """The due components advance from ``t_n`` to their next instant (never past
        the stop time); a tabulated component only counts its instant.

        Parameters
        ----------
        due : list of int
            The due components.
        n : int
            The point.
        t : float
            ``t_n``.
        """
        t0, H, N = self.options.start, self.H, self.N
        # h = t_next - t_n with both points computed as t0 + n*H: the FMU is asked to
        # reach exactly the next point (fmpy's simulate_fmu does the same)
        if not self.multirate:
            h = (t0 + (n + 1) * H) - t
            step = self.step
            for i in self.stepped:
                try:
                    step[i](t, h)
                except FMUTerminated as exc:
                    raise RunTerminated(exc, i) from exc
                except Exception as exc:
                    raise component_failure(exc, self.components[i], "step", t) from exc
            return
        for i in due:
            n_next = self.next_instant(i)
            if n_next <= N and i not in self.tables.tabulated:  # never past the stop time
                self.step_component(i, t, (t0 + n_next * H) - t)

    def step_component(self, i: int, t: float, h: float) -> None:
        """Component call ``step(t, h)``; an FMU's request to end the run is
        :class:`RunTerminated`.

        Parameters
        ----------
        i : int
            The component.
        t : float
            ``t_n``.
        h : float
            The step size.
        """
        try:
            self.step[i](t, h)
        except FMUTerminated as exc:
            raise RunTerminated(exc, i) from exc
        except Exception as exc:
            raise component_failure(exc, self.components[i], "step", t) from exc

    def record_termination(self, term: RunTerminated) -> None:
        """The last row of a run an FMU ended: at the FMU's time, its outputs there,
        every other signal as exchanged at the last point.

        Parameters
        ----------
        term : RunTerminated
            The termination.
        """
        t = term.error.time
        self.evaluate_component(term.index, t)
        self.state.recorder.sample_final(t, self.state.outputs, self.state.inputs)

    def next_instant(self, i: int) -> int:
        """Count a sample of component ``i`` and return its next instant
        ``k*m (+ jitter j_k in 0..J)``.

        Parameters
        ----------
        i : int
            The component.

        Returns
        -------
        int
            The point of its next instant (also kept in ``state.next_instant``).
        """
        state = self.state
        state.sample_count[i] += 1
        n_next = state.sample_count[i] * self.plan.decimation[i]
        if i in state.jitter_rngs:
            steps, rng = state.jitter_rngs[i]
            n_next += int(rng.integers(0, steps + 1))
        state.next_instant[i] = n_next
        return n_next

    # ---------------------------------------------------------- algebraic loops
    def solve_loop(self, k: int, due: list[int], n: int, t: float) -> None:
        """Solve the algebraic loop of stage ``k`` for its due members (see
        :mod:`cosim.loops`); on return the members are evaluated at the solution.

        Parameters
        ----------
        k : int
            The stage.
        due : list of int
            The due components.
        n : int
            The point.
        t : float
            ``t_n``.
        """
        stage = self.plan.stages[k]
        members = [i for i in stage.members if i in due]
        if not members:
            return
        tears = self.plan.tears[k]
        values, effect_of = self.state.values, self.state.effect_of

        def delivered(x: np.ndarray) -> np.ndarray:
            """Evaluate the members with the loop variables ``x``; return what the
            loop's connections then deliver."""
            for i in members:
                u = self.gather_inputs(i, values, n)
                for kk, tear in enumerate(tears):
                    if tear.component == i:
                        u[tear.input] = x[kk]
                self.set_component_inputs(i, u, t)
                self.evaluate_component(i, t)
            out = np.empty(len(tears))
            for kk, tear in enumerate(tears):
                chain = effect_of.get((tear.component, tear.input))
                raw = values[tear.source]
                out[kk] = raw if chain is None else chain.value(n, raw)
            return out

        x0 = np.array([self.state.inputs[tear.component][tear.input] for tear in tears])
        try:
            solve_loop(delivered, x0, self.options.loop_solver, time=t,
                       members=list(stage.description))
        except LoopNotConverged as exc:
            raise RunFailure(exc) from exc
