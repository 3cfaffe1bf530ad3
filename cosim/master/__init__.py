"""The co-simulation master: fixed communication steps, exchange, stepping.

Time
----
Time is an integer count ``n`` of communication steps: ``t_n = t0 + n*H``, computed
from ``n``, never accumulated.  A component with sample period ``T`` steps at the
points ``n = 0, m, 2m, ...`` with ``m = T/H`` (which must be a whole number, else
:class:`~cosim.errors.ConfigError`), with step size ``t_{n+m} - t_n`` (``m*H`` up to
rounding; what fmpy's ``simulate_fmu`` passes on the same grid); between its instants its
outputs are held (zero-order hold) and its inputs are not set.  A component is
not stepped past the stop time (a last partial period is not simulated).  With
sample-time jitter the instants are ``n_k = k*m + j_k`` (see :class:`Master`).  With
timing models (:mod:`cosim.timing`, ``docs/master.md`` "Timing models") the instants,
lost measurements and outputs and the actuation instants are drawn per sample when the
master is made; an actuation instant between points splits its receivers' step there
when they take variable steps, else it is rounded to a point.

Exchange at a communication point ``t_n``
----------------------------------------
*Gauss-Seidel* (default): outputs are evaluated in dependency order (a component
whose outputs depend directly on an input is evaluated after the component feeding
that input), each component receiving the outputs of the current point; algebraic
loops are solved by :mod:`cosim.master.loops` if enabled.  Then every due component gets
its final inputs of this point, and the due components advance over
``[t_n, t_n + m*H]`` with these inputs held.  So a sampled controller without
computation delay applies ``u_k = K(y(t_k))`` over ``[t_k, t_{k+1})``.

Who receives the final inputs after the evaluation (*late delivery*,
:func:`cosim.master.plan.late_receivers`): a component whose outputs depend directly
on its inputs got them set before its last evaluation; if every source feeding it
was final by then, they are its final inputs already.  Every other component with
inputs receives them after all evaluations: one without direct feedthrough, one
with a computation delay, a loop member, or one fed by an output that becomes final
only in or after its last evaluation.

A connection with ``break_loop`` delivers ``y(t_n^-)``: its source's output at
``t_n`` with the source's inputs still as held over the previous step (evaluated
before any input of the point is set; at ``t0`` with its inputs' start values),
through the connection's effects.  It is no same-instant dependency, so it breaks
algebraic loops through it (under both orderings).

*Jacobi* (libcosim's fixed-step algorithm): every due component is evaluated with
its inputs as held over the previous step (``y(t_n^-)``: for a Co-Simulation FMU its
outputs after its ``doStep``), then every due component gets these values as its
inputs (through the connections' effects) and advances.  The inputs over
``[t_n, t_{n+1}]`` are thus the outputs at ``t_n`` for every component alike; an
output with direct feedthrough reflects the inputs of the step before, so no
algebraic loop can arise.  At ``t0`` the start values are propagated as libcosim's
initialization does: an evaluation with the inputs' start values, then as many
rounds as there are components in which every one gets the values of the round
before and is evaluated.

The recorded values at ``t_n`` are the outputs of that exchange.  The last point
``t_N`` is evaluated and recorded but not stepped from.

A component with ``computation_delay = N`` (samples) publishes at its instant
``t_k`` the outputs it computed at ``t_{k-N}`` (zeros before ``t_N``); it is
evaluated after all other components of the point, from that point's inputs.

Stepping and rollback
---------------------
::

    master.initialize()            # components set up; at point n = 0
    master.advance(k)              # exchange, record, step points n..n+k-1 (the last
                                   # point N is exchanged and recorded when reached)
    snap = master.snapshot()       # the run's complete state at point n
    master.restore(snap)           # back to it; recording continues from there
    master.terminate(); master.result()

:meth:`Master.run` is ``initialize(); advance(); terminate(); result()``.

Modules
-------
:mod:`~cosim.master.options`
    :class:`Connection`, :class:`MasterOptions`, :func:`decimation_factor`: the settings.
:mod:`~cosim.master.plan`
    :func:`~cosim.master.plan.make_plan`: the configuration checked and turned into the
    value-vector layout, the effects, the evaluation program and the late-delivery rule.
:mod:`~cosim.master.snapshot`
    The run's mutable state, its saved copies, :class:`MasterSnapshot`.
:mod:`~cosim.master.tables`
    The sources tabulated on the communication grid when a run starts.
:mod:`~cosim.master.loop`
    What happens at a point, in the order above; the run's set-up for the engine
    (:class:`~cosim.master.loop.ExchangeSetup`); the failures of a point.
:mod:`~cosim.master.compiled`, :mod:`~cosim.master.compiled_points`, :mod:`~cosim.master.interpreted_points`
    The engine: the points of a run in one function, compiled by numba or
    interpreted, calling the components' C functions, kernels or Python callbacks.
:mod:`~cosim.master.master`
    :class:`Master`: set-up, :meth:`~Master.advance`, rollback, results.
"""

from .master import Master
from .options import FAILURE_MODES, ORDERINGS, Connection, MasterOptions, decimation_factor
from .snapshot import MasterSnapshot

__all__ = ["Connection", "MasterOptions", "Master", "MasterSnapshot", "decimation_factor",
           "ORDERINGS", "FAILURE_MODES"]
