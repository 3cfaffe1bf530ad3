"""The engine: the master's points run by one function, compiled by numba or interpreted.

:func:`make_stepper` gives every run a :class:`CompiledStepper`: the engine
(:func:`cosim.master.compiled_points.run_points`) compiled by numba where numba is
enabled (:func:`cosim.components.kernel.numba_enabled`) and ``simulation.compiled`` is
not false, else the same source run interpreted (:mod:`cosim.master.interpreted_points`,
C calls through ctypes).  The logger ``cosim.master.compiled`` says at INFO level
(``cosim -v run``) which engine runs and why (:func:`engine_reason`), and which
components it calls back in Python and why (:func:`callback_reason`).

Every component reaches the engine in one of four ways: a tabulated source
(:mod:`cosim.master.tables`); an FMU's native interface (in-process FMI 1 / FMI 2 /
FMI 3 Co-Simulation :class:`~cosim.fmi.fmu_component.FMUComponent` with Real/Float64
ports and zero-order hold:
:meth:`~cosim.fmi.fmu_component.FMUComponent.native_interface`), whose C functions the
engine calls itself; a compiled kernel
(:meth:`~cosim.components.component.Component.compiled_kernel`, compiled engine only);
or else a C callback to the component's own Python methods (:mod:`cosim.components.callback`),
called where and with what the exchange calls them: Model Exchange, FMI 1.0 and
isolated FMUs, typed ports, linear input extrapolation, FMI 3 Event Mode, Python
controllers and user components all run their own code this way.  No component and no
feature of the plan refuses the engine.  Every field of the plan is consumed by the
set-up or declared not needed, with the reason, in :data:`PLAN_FIELDS`: connection delays,
noise, quantization, saturation and rounding to integers, computation delays,
multi-rate components, sample-time jitter, the timing models (the per-sample schedules
of :mod:`cosim.timing` as arrays: sampling instants, lost measurements held or zeroed,
actuation events on the grid and inside a step, the receivers' steps split there),
``break_loop`` connections, algebraic loops (the loop solver,
:func:`cosim.master.compiled_points._solve_loop`) and the Jacobi ordering after ``t0``
(its start rounds at ``t0`` included).  The random draws (a connection's noise, a
component's sample-time jitter) are taken ahead for a stretch from the run's own
generators, in the order the Python loop takes them, and the generators are then
advanced past the draws the stretch used.

:meth:`CompiledStepper.run` has the contract of :meth:`Stepper.run`: it runs stretches
of about :data:`STRETCH_SECONDS` (at most :data:`MAX_STRETCH` points) in
:func:`cosim.master.compiled_points.run_points`, each
followed by a sync of the Python side (the recorder gets the stretch's rows as one
block; the run state's vectors, the FMU components' time and inputs, the kernels'
``store``), so that streaming, progress, SIGINT and the watchdog act between
stretches and snapshots see the state they expect.  Where the engine stops because
Python must act, Python raises the failure: a failing check from the values
(:func:`~cosim.master.loop.output_failure`); a kernel refusing its inputs: the
component's own ``evaluate`` with them (which raises); an FMU's failing status through
:class:`~cosim.fmi.fmu_component.FMUComponent`'s own status handling; a kernel's step
error code as its ``describe_error`` message; a callback's exception as the
component's; a loop the engine's solver does not solve: Python's solver decides
(:meth:`CompiledStepper._solve_in_python`).

Results: with FMUs and tabulated sources only, bit for bit those of the former Python
loop (the same C calls with the same arguments in the same order, the same
floating-point operations, the same random draws; its recorded runs:
``tests/python_loop_reference.py``); with kernels, what the kernels state
(:mod:`cosim.components.kernel`).
"""

from __future__ import annotations

import logging
import pathlib
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from cosim.components.callback import Callback
from cosim.components.component import Component, offers
from cosim.components.kernel import CompiledKernel, KernelError, numba_enabled
from cosim.components.protocol import NativeInterface
from cosim.master.effects import EffectChain
from cosim.process import breadcrumbs

from ..errors import FMUTerminated, LoopNotConverged
from .loop import ExchangeSetup, RunFailure, RunTerminated, component_failure, output_failure
from .loops import solve_loop
from .options import MasterOptions
from .plan import Plan, SolveLoop
from .snapshot import RunState

__all__ = ["make_stepper", "engine_reason", "callback_reason", "CompiledStepper",
           "STRETCH_SECONDS", "MAX_STRETCH", "PLAN_FIELDS"]

log = logging.getLogger(__name__)
#: The first-use notice of the engine's compilation (printed by the ``cosim`` command at
#: every verbosity, as the FMU builds': :data:`cosim.cli.NOTICE_LOGGERS`).
notice = logging.getLogger("cosim.master.notice")
_NOTICED: list[bool] = []


def notice_first_compile(run_points: Any) -> bool:
    """Say once per process that numba compiles the engine now, where its machine code
    is not cached on disk yet (the first run after installing or updating: tens of
    seconds of CPU, the controllers' kernels included; later runs load it).

    Parameters
    ----------
    run_points : numba dispatcher
        :func:`cosim.master.compiled_points.run_points`, compiled.

    Returns
    -------
    bool
        Whether the notice was given.
    """
    if _NOTICED:
        return False
    try:  # the dispatcher's cache folder (``stats``) and numba's name of its index file
        func = run_points.py_func
        folder = pathlib.Path(run_points.stats.cache_path)
        index = (f"{func.__module__.rpartition('.')[2]}.{func.__qualname__}-"
                 f"{func.__code__.co_firstlineno}.py{sys.version_info[0]}{sys.version_info[1]}.nbi")
    except (AttributeError, TypeError):
        return False
    if (folder / index).exists():
        return False
    _NOTICED.append(True)
    notice.info("compiling the master's engine for this machine (first run after "
                "installing or updating: up to a minute of CPU, cached for later runs) ...")
    return True


#: The C calls of the compiled loop by component kind (FMU2, FMU3, KERNEL), for the
#: breadcrumb (cosim.process.breadcrumbs).
_CALLS = {0: ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"),
          1: ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep"),
          2: ("kernel", "kernel", "kernel"),
          4: ("set_inputs", "evaluate", "step")}

#: Wall time of a compiled stretch: the next stretch's length is the points done in
#: this much time by the last one (the first has 256 points), so that SIGINT, the
#: watchdog, streaming and the progress bar act within about this delay.
STRETCH_SECONDS = 0.02
#: The longest stretch, in points (its rows are kept in one block).
MAX_STRETCH = 16384


#: Every field of :class:`~cosim.master.plan.Plan`: ``None`` where the engine's set-up
#: (:class:`CompiledStepper`, with the :class:`~cosim.master.loop.ExchangeSetup` it
#: reads) consumes it, else why the engine needs it not.  The one place a new plan
#: field is declared for the engine: ``tests/master/test_compiled_plan.py``
#: fails for a field of ``Plan`` not listed here, and for a field listed as consumed
#: that the set-up does not read.
PLAN_FIELDS: dict[str, str | None] = {
    "decimation": None, "computation_delay": None, "jitter": None, "output_offsets": None,
    "held": None, "held_sources": None, "sources": None, "input_start": None,
    "stages": None, "program": None, "tears": None,
    "late_receivers": None, "text_outputs": None, "timing": None, "timing_receivers": None,
    "effects": "read as the run state's effect chains (RunState.effects, made from it), "
               "their configurations and states",
    "names": "labels: messages and the breadcrumb name the components themselves",
    "index": "name -> index, for configuring; the loop works on indices",
    "n_outputs": "the value vector's layout, made by RunState, whose vector the loop uses",
    "constants": "the start values of unconnected inputs: slots of RunState's value vector",
    "break_inputs": "the held slots, read through sources like every input",
    "feedthrough": "turned into the program's set-inputs-first flags and the late receivers",
    "conversion_context": "the Master's message for a value an integer input cannot take, "
                          "after either loop",
    "timing_notes": "the load-time lines of announce_timing",
    "ports": "the components' port names the plan was made from, checked by "
             "check_plan_fits when a master is made",
}


def make_stepper(plan: Plan, components: list[Component], options: MasterOptions,
                 state: RunState) -> CompiledStepper:
    """The stepper of a run: the engine, compiled by numba where numba is enabled and
    ``simulation.compiled`` is not false, else interpreted
    (:mod:`cosim.master.interpreted_points`).

    Every component reaches the engine: tabulated, through its native interface, its
    compiled kernel, or else through a C callback to its own Python methods
    (:mod:`cosim.components.callback`).  The logger ``cosim.master.compiled`` says at
    INFO level (``cosim -v run``) which engine runs and why, and which components it
    calls back in Python and why (:func:`engine_reason`, :func:`callback_reason`).

    Parameters
    ----------
    plan : Plan
        The master's plan.
    components : list of Component
        The master's components, set up.
    options : MasterOptions
        Simulation settings.
    state : RunState
        The run's state.

    Returns
    -------
    CompiledStepper
    """
    stepper = ExchangeSetup(plan, components, options, state)
    reason = engine_reason(options)
    engine = CompiledStepper(stepper, interpreted=reason is not None)
    called_back = "; ".join(f"{components[i].name!r} ({r})"
                            for i, r in sorted(engine.callback_reasons.items()))
    log.info("master loop: %s%s%s", "compiled" if reason is None else "interpreted",
             "" if reason is None else f" ({reason})",
             f"; called back in Python: {called_back}" if called_back else "")
    return engine


#: The reason :func:`engine_reason` gives where only numba is missing.
NO_NUMBA = "numba is not installed, or COSIM_NUMBA=0"


def engine_reason(options: MasterOptions) -> str | None:
    """Why the engine runs interpreted, or None (compiled by numba).

    Parameters
    ----------
    options : MasterOptions
        Simulation settings (``simulation.compiled = false`` asks for the interpreted
        engine).

    Returns
    -------
    str or None
    """
    if options.compiled is False:
        return "simulation.compiled = false"
    if not numba_enabled():
        return NO_NUMBA
    return None


def callback_reason(c: Component, interpreted: bool) -> str:
    """Why the engine calls component ``c`` (not tabulated, without a native interface)
    through a C callback to its Python methods rather than through a kernel.

    Parameters
    ----------
    c : Component
        The component.
    interpreted : bool
        Whether the engine runs interpreted (no kernels then).

    Returns
    -------
    str
    """
    refusal = c.compiled_refusal()
    if refusal:
        return refusal
    if interpreted and offers(c, "compiled_kernel"):
        return "the interpreted engine calls no kernel"
    tabulable = offers(c, "outputs_on_grid")
    return "no compiled kernel" + (" and not tabulated" if tabulable else "")


class CompiledStepper:
    """Runs the points of a run in compiled stretches (see the module docstring).

    Parameters
    ----------
    python : ExchangeSetup
        The run's set-up: its plan, components, state and tables.

    Attributes
    ----------
    calls : numpy.ndarray
        Per component, its evaluations in the compiled loop (FMU ``GetReal`` calls,
        kernel :data:`~cosim.components.kernel.OUTPUTS` calls; counted as the run goes).
    loop_stats : numpy.ndarray
        The algebraic loops' solves, quasi-Newton steps, forward-difference Jacobians and
        evaluations of the loop map (:data:`~cosim.master.compiled_points.S_SOLVES` ...).
    """

    def __init__(self, python: ExchangeSetup, interpreted: bool = False) -> None:
        if interpreted:
            from .interpreted_points import load

            cp = load()
        else:
            from . import compiled_points as cp

            if not cp.INTERPRETED:
                notice_first_compile(cp.run_points)
        self.cp = cp
        #: whether the engine runs interpreted (also where compiled_points was first
        #: imported with numba disabled)
        self.interpreted = bool(cp.INTERPRETED)
        self.python = python
        self.tables = python.tables
        plan, comps, state = python.plan, python.components, python.state
        self.plan, self.components, self.state = plan, comps, state
        K = len(comps)
        n_in = [len(c.input_names) for c in comps]
        self.in_off = np.concatenate([[0], np.cumsum(n_in)]).astype(np.int64)
        table = np.zeros((K, cp.N_COLS), dtype=np.int64)
        self.addrs = np.zeros((K, cp.N_ADDRS), dtype=np.uint64)
        self.kernel_of: list[int] = []
        #: the FMUs the compiled loop calls itself, by component index
        self.natives: dict[int, NativeInterface] = {}
        #: the Python components it calls through a C callback, by component index
        self.callbacks: dict[int, Callback] = {}
        self._no_data = np.zeros(1)
        #: why each component called through a callback is (for the log)
        self.callback_reasons: dict[int, str] = {}
        self.comps = table
        for i, c in enumerate(comps):
            row = table[i]
            row[cp.IN_OFF], row[cp.N_IN] = self.in_off[i], n_in[i]
            row[cp.OUT_OFF] = plan.output_offsets[i]
            row[cp.N_OUT] = len(c.output_names)
            row[cp.DECIM] = plan.decimation[i]
            native = None if i in python.tables.tabulated else c.native_interface()
            if i in python.tables.tabulated:
                row[cp.KIND] = cp.TABLE
            elif native is not None:
                self.natives[i] = native
                # FMI 1.0 has the C signatures of FMI 2.0 (set, get, doStep)
                row[cp.KIND] = cp.FMU3 if native.fmi_version == 3 else cp.FMU2
                self.addrs[i, cp.F_SET] = native.set_real
                self.addrs[i, cp.F_GET] = native.get_real
                self.addrs[i, cp.F_STEP] = native.do_step
                self.addrs[i, cp.INST] = native.instance
                self.addrs[i, cp.VR_IN] = native.vr_in
                self.addrs[i, cp.VR_OUT] = native.vr_out
            elif (not interpreted and offers(c, "compiled_kernel")
                  and isinstance(c.compiled_kernel(), CompiledKernel)):
                row[cp.KIND] = cp.KERNEL
                self.kernel_of.append(i)
            else:
                self._call_back(i, callback_reason(c, interpreted))
        for i, d in plan.computation_delay.items():
            table[i, cp.CD_D] = d
        self.comps = table
        self.cd_index = list(plan.computation_delay)
        offs = np.cumsum([0] + [plan.computation_delay[i] * len(comps[i].output_names)
                                for i in self.cd_index])
        for k, i in enumerate(self.cd_index):
            table[i, cp.CD_OFF] = offs[k]
        self.cd_buf = np.zeros(int(offs[-1]))
        self.delayed = np.array(self.cd_index, dtype=np.int64)
        self.cd_count = np.zeros(K, dtype=np.int64)
        self._effects(plan, state)
        self._loops(python)
        if python.jacobi:
            # Jacobi after t0 (t0 runs in Python): every component evaluated with the
            # inputs it holds, then every one with inputs receives them ("late")
            self.program = np.array([(i, 0) for i in range(K) if python.evaluated_in_exchange[i]],
                                    dtype=np.int64).reshape(-1, 2)
            self.late = np.array([i for i in range(K) if python.has_inputs[i]], dtype=np.int64)
        else:
            self.program = np.array([(-1 - self.loop_of[s.stage], 0)
                                     if isinstance(s, SolveLoop)
                                     else (s.component, int(s.set_inputs_first))
                                     for s in python.program], dtype=np.int64).reshape(-1, 2)
            # the late receivers but the timed components (their inputs: compute_timed)
            self.late = np.array(python.late, dtype=np.int64)
        u_start = np.zeros(int(self.in_off[-1]))
        for i, start in enumerate(plan.input_start):
            u_start[self.in_off[i]:self.in_off[i + 1]] = start
        # [1 under Jacobi: the start rounds at t0, then the values of the round before]
        jacobi_start = np.zeros(1 + len(state.values))
        jacobi_start[0] = float(python.jacobi)
        self.held = (np.array([(h.slot, h.source) for h in plan.held],
                              dtype=np.int64).reshape(-1, 2),
                     np.array(python.held_sources, dtype=np.int64), u_start, jacobi_start)
        self._tables(python)
        self._timing(python)
        self._recording(state)
        self.U = np.zeros(int(self.in_off[-1]))
        self.t_fmu = np.zeros(K)
        self.next_instant = np.zeros(K, dtype=np.int64)
        self.sample_count = np.zeros(K, dtype=np.int64)
        self.due = np.ones(K, dtype=np.bool_)
        self.status = breadcrumbs.compiled_status()
        self.flags = np.zeros(4 * K, dtype=np.uint8)
        self.times = np.zeros(K)
        self.kernels: dict[int, CompiledKernel] = {}
        self.V0, self.U0 = np.zeros_like(state.values), np.zeros_like(self.U)
        self.scratch = np.zeros(max([1] + [len(c.output_names) for c in comps]))
        self.callback_index = np.array(sorted(self.callbacks), dtype=np.int64)
        self.text = np.zeros(max(1, plan.n_outputs), dtype=np.uint8)
        self.text[list(plan.text_outputs)] = 1

    # ------------------------------------------------------------ set-up pieces
    def _call_back(self, i: int, reason: str) -> None:
        """Component ``i`` called through a C callback to its Python methods
        (:mod:`cosim.components.callback`), for ``reason``."""
        cp, c = self.cp, self.components[i]
        self.comps[i, cp.KIND] = cp.CALLBACK
        cb = self.callbacks[i] = Callback(c, self.state.inputs[i])
        self.addrs[i, cp.F_SET] = self.addrs[i, cp.F_GET] = cb.address
        self.addrs[i, cp.F_STEP] = cb.address
        self.addrs[i, cp.DATA] = self._no_data.ctypes.data
        self.comps[i, cp.N_DATA] = 0
        self.comps[i, cp.SET_TIME] = int(offers(c, "set_time"))
        self.callback_reasons[i] = reason

    def _effects(self, plan: Plan, state: RunState) -> None:
        """The connections' effects (:data:`compiled_points.E_INPUT` ...): the tables,
        the delay lines, the noise draws (:meth:`_draw_noise`)."""
        cp = self.cp
        self.src = np.concatenate([np.asarray(s, dtype=np.int64) for s in plan.sources]
                                  + [np.zeros(0, dtype=np.int64)])
        self.effect_of = np.full(len(self.src), -1, dtype=np.int64)
        rows: list[tuple[int, ...]] = []
        floats: list[tuple[float, ...]] = []
        self.chains: list[EffectChain] = []
        #: the chains with noise, in the order of their rows in the draws
        self.noisy: list[EffectChain] = []
        buf = 0
        for i, effects in enumerate(state.effects):
            for e in effects:
                c = e.chain.config
                self.effect_of[self.in_off[i] + e.input] = len(rows)
                noise = -1
                if c.noise_std:
                    noise = len(self.noisy)
                    self.noisy.append(e.chain)
                rows.append((e.input, c.delay_steps, buf, e.source,
                             int(c.quantization is not None), int(c.saturation is not None),
                             noise, int(c.to_integer)))
                floats.append((c.quantization or 1.0, *(c.saturation or (0.0, 0.0)),
                               c.noise_std))
                self.chains.append(e.chain)
                buf += c.delay_steps
        Z = len(self.noisy)
        self.fx = (np.array(rows, dtype=np.int64).reshape(-1, cp.E_N_COLS),
                   np.array(floats, dtype=np.float64).reshape(-1, 4), np.zeros(buf),
                   np.zeros((Z, MAX_STRETCH + 1 if Z else 1)),
                   np.zeros((Z, 2), dtype=np.int64), np.zeros(Z))
        self.effects = self.fx[0]
        self.ebuf = self.fx[2]
        assert cp.E_ROUND == 7 and cp.Q_STD == 3

    def _draw_noise(self, points: int) -> None:
        """The standard normal draws a stretch of ``points`` points may use (one per
        point at most), from each noisy connection's generator in its order; the
        generators are left as they were (:meth:`_used_noise` advances them)."""
        draws, noise_at = self.fx[3], self.fx[4]
        for z, chain in enumerate(self.noisy):
            rng = chain.rng
            assert rng is not None
            saved = rng.bit_generator.state
            draws[z, :points] = rng.standard_normal(points)
            rng.bit_generator.state = saved
            noise_at[z, 1] = 0

    def _used_noise(self) -> None:
        """Advance each noisy connection's generator past the draws the stretch used."""
        noise_at = self.fx[4]
        for z, chain in enumerate(self.noisy):
            rng = chain.rng
            assert rng is not None
            used = int(noise_at[z, 1])
            if used:
                rng.standard_normal(used)
            noise_at[z, 1] = 0

    def _loops(self, python: ExchangeSetup) -> None:
        """The algebraic loops' tables (:func:`compiled_points._solve_loop`), in stage
        order, their kept Jacobians in ``state.loop_memory``."""
        cp, plan = self.cp, python.plan
        loops: list[tuple[int, int, int, int, int]] = []
        members: list[int] = []
        tears: list[tuple[int, int, int]] = []
        self.loop_of: dict[int, int] = {}
        #: the point and loop of the last solution Python's solver handed over
        self._solved: tuple[int, int] | None = None
        #: the plan's stage of each loop
        self.loop_stage: list[int] = []
        memory = 0
        for k in sorted(plan.tears):
            self.loop_of[k] = len(loops)
            self.loop_stage.append(k)
            ts = plan.tears[k]
            loops.append((len(members), len(plan.stages[k].members), len(tears), len(ts),
                          memory))
            members.extend(plan.stages[k].members)
            tears.extend((t.component, int(self.in_off[t.component]) + t.input, t.source)
                         for t in ts)
            memory += 1 + len(ts) ** 2
        assert memory == len(python.state.loop_memory)
        m = max([0] + [len(ts) for ts in plan.tears.values()])
        options = python.options.loop_solver
        self.loop_stats = np.zeros(4, dtype=np.int64)
        self.calls = np.zeros(len(self.components), dtype=np.int64)
        self.solver = (np.array(loops, dtype=np.int64).reshape(-1, cp.L_N_COLS),
                       np.array(members, dtype=np.int64),
                       np.array(tears, dtype=np.int64).reshape(-1, 3),
                       python.state.loop_memory, np.zeros(7 * m + m * m), self.loop_stats,
                       self.calls, float(options.tolerance), int(options.max_iterations),
                       np.zeros(len(tears)), np.full(len(loops), -1, dtype=np.int64))

    def _tables(self, python: ExchangeSetup) -> None:
        plan = python.plan
        tables: list[np.ndarray] = []
        slots: list[int] = []
        owners: list[int] = []
        for i in sorted(python.tables.tabulated):
            table = python.tables.table_of(i)
            tables.append(table)
            slots.extend(range(int(plan.output_offsets[i]), int(plan.output_offsets[i + 1])))
            owners.extend([i] * table.shape[1])
        self.table = (np.ascontiguousarray(np.hstack(tables)) if tables
                      else np.zeros((1, 0)))
        self.tab_slot = np.array(slots, dtype=np.int64)
        self.tab_owner = np.array(owners, dtype=np.int64)

    def _timing(self, python: ExchangeSetup) -> None:
        """The timing models' tuple (:data:`compiled_points.TM_COMP` ...) from the plan's
        per-sample schedules, and the sample-time jitter's draws.  The run state's
        timing outputs and held inputs become views of the tuple's flat arrays."""
        cp, plan, state = self.cp, python.plan, python.state
        comps = self.comps
        comps[:, cp.TIMED] = -1
        comps[:, cp.JITTER] = -1
        tab: list[tuple[int, ...]] = []
        samples: list[np.ndarray] = []
        events: list[np.ndarray] = []
        event_time: list[np.ndarray] = []
        receivers: list[int] = []
        s_off = ev_off = out_off = held_off = 0
        capacity = 1
        self.timed = list(plan.timing)
        for z, (i, sched) in enumerate(plan.timing.items()):
            comps[i, cp.TIMED] = z
            n_s, n_ev = sched.n_samples, len(sched.events)
            n_out, n_in = len(self.components[i].output_names), int(comps[i, cp.N_IN])
            recv = plan.timing_receivers.get(i, ())
            tab.append((i, s_off, n_s, ev_off, n_ev, out_off, held_off, len(receivers),
                        len(recv), int(sched.sensor_zero)))
            samples.append(np.stack([sched.sample_point, sched.sample_lost]).T)
            events.append(np.stack([sched.events, sched.event_point, sched.event_split,
                                    sched.event_zero]).T)
            event_time.append(sched.event_time)
            receivers.extend(recv)
            if n_ev:
                capacity += int(np.bincount(sched.event_point).max())
            s_off, ev_off = s_off + n_s, ev_off + n_ev
            out_off, held_off = out_off + n_s * n_out, held_off + n_in
        outputs, held = np.zeros(max(out_off, 1)), np.zeros(max(held_off, 1))
        for row in tab:   # the state's arrays: views of the flat ones, contents kept
            i, n_s, o, h = row[0], row[2], row[5], row[6]
            n_out, n_in = len(self.components[i].output_names), int(comps[i, cp.N_IN])
            view = outputs[o:o + n_s * n_out].reshape(n_s, n_out)
            view[:] = state.timing_outputs[i]
            state.timing_outputs[i] = view
            held[h:h + n_in] = state.timing_held[i]
            state.timing_held[i] = held[h:h + n_in]
        Z, K = len(tab), len(self.components)
        self.jittered = list(plan.jitter)
        for jz, i in enumerate(self.jittered):
            comps[i, cp.JITTER] = jz

        def ints(parts: list[np.ndarray], cols: int) -> np.ndarray:
            # C order whatever the parts' (they are transposed stacks): a Fortran-ordered
            # table is another array type to numba, another compilation of the engine
            return np.ascontiguousarray((np.concatenate(parts).astype(np.int64) if parts
                                         else np.zeros((0, cols), dtype=np.int64))
                                        .reshape(-1, cols))

        J = len(self.jittered)
        self.tm = (np.array(tab, dtype=np.int64).reshape(-1, cp.TM_N_COLS), ints(samples, 2),
                   ints(events, 4),
                   np.concatenate(event_time) if event_time else np.zeros(0),
                   np.array(receivers, dtype=np.int64), np.zeros(Z, dtype=np.int64),
                   outputs, held, np.zeros(Z, dtype=np.int64), np.zeros(capacity),
                   np.zeros((capacity, 2), dtype=np.int64), np.zeros(K),
                   np.zeros(K, dtype=np.int64), np.full(1, np.nan),
                   np.zeros((J, MAX_STRETCH + 1 if J else 1), dtype=np.int64),
                   np.zeros(J, dtype=np.int64))

    def _draw_jitter(self, points: int) -> None:
        """The sample-time jitter offsets a stretch of ``points`` points may use (at most
        one per point), from each jittered component's generator in its order; the
        generators are left as they were (:meth:`_used_jitter` advances them)."""
        draws, used = self.tm[14], self.tm[15]
        for jz, i in enumerate(self.jittered):
            steps, rng = self.state.jitter_rngs[i]
            saved = rng.bit_generator.state
            draws[jz, :points] = rng.integers(0, steps + 1, size=points)
            rng.bit_generator.state = saved
            used[jz] = 0

    def _used_jitter(self) -> None:
        """Advance each jittered component's generator past the offsets the stretch used."""
        used = self.tm[15]
        for jz, i in enumerate(self.jittered):
            steps, rng = self.state.jitter_rngs[i]
            if used[jz]:
                rng.integers(0, steps + 1, size=int(used[jz]))
            used[jz] = 0

    def _recording(self, state: RunState) -> None:
        out_index, in_refs = state.recorder.column_sources()
        self.rec_out = np.asarray(out_index, dtype=np.int64)
        self.rec_in = np.full(len(out_index), -1, dtype=np.int64)
        for col, i, j in in_refs:
            self.rec_in[col] = self.in_off[i] + j
        every = state.recorder.every
        shape = ((MAX_STRETCH - 1) // every + 1, 1 + len(out_index))
        self.block, shared = breadcrumbs.row_buffer(
            shape, state.recorder.stream, kind="block", text=bool(state.recorder.text_columns))
        if not shared:
            self.block[:] = 0.0
        breadcrumbs.register_compiled(self.python.options.start, self.python.H, [
            (c.name, *self._call_names(i, c)) for i, c in enumerate(self.components)])
        self.stretch = 256

    def _call_names(self, i: int, c: Component) -> tuple[str, str, str]:
        """Component ``i``'s calls (set, get, step) for the breadcrumb: an FMU's own C
        functions (FMI 1.0, 2.0 or 3.0), else those of its kind."""
        native = self.natives.get(i)
        if native is not None:
            return native.calls
        return _CALLS.get(int(self.comps[i, self.cp.KIND]), ("set", "get", "step"))

    # ------------------------------------------------------------------ the loop
    def run(self, first: int, last: int) -> None:
        """Exchange, record and step the points ``first..last`` (as :meth:`cosim.master.master.Master.advance` asks).

        Parameters
        ----------
        first, last : int
            The points; ``state.n`` is ``last + 1`` on return, the failing point when
            a :class:`~cosim.master.loop.RunFailure` (or another exception) is raised.
        """
        cp, state = self.cp, self.state
        n = first
        self._load()
        while n <= last:
            stop = min(last, n + self.stretch - 1)
            wall = time.perf_counter()
            reason = self._stretch(n, stop)
            wall = time.perf_counter() - wall
            self.stretch = int(min(MAX_STRETCH, max(16, (stop - n + 1) * STRETCH_SECONDS
                                                    / max(wall, 1e-6))))
            point = int(self.status[1])
            if reason == cp.DONE:
                n = stop + 1
            elif reason == cp.ENDED_EARLY:
                log.debug("fmi3DoStep reported an event or an early return at t = %r; "
                          "the master goes on (as its Python loop does)",
                          self.python.options.start + point * self.python.H)
                n = point + 1
            elif reason == cp.LOOP_FAILED:
                loop = int(self.status[2])
                if self._solved == (point, loop):
                    raise RuntimeError(
                        f"the solution of the algebraic loop {loop} that Python's solver "
                        f"found at point {point} did not solve it again: a member's "
                        f"outputs changed between two evaluations with the same inputs")
                self._solve_in_python(point, loop)  # raises, or solved: the point again
                self._solved = (point, loop)
                self._sync(point)
                self._load()
                n = point
            else:
                self._sync(point)
                self._raise(reason, point)
        state.n = last + 1

    def record_termination(self, term: RunTerminated) -> None:
        """The last row of a run an FMU ended: at the FMU's time, its outputs there
        (its ``evaluate``), every other signal as exchanged at the last point.

        Parameters
        ----------
        term : RunTerminated
            The termination.
        """
        t, i = term.error.time, term.index
        self._evaluate_in_python(i, t)
        self.state.recorder.sample_final(t, self.state.outputs, self.state.inputs)

    def _evaluate_in_python(self, i: int, t: float) -> None:
        """Component ``i``'s own ``evaluate`` (its outputs into the value vector); what
        it raises as the failure of its ``evaluate`` at ``t``."""
        c, out = self.components[i], self.state.component_outputs[i]
        try:
            if type(c).evaluate_into is not Component.evaluate_into:
                c.evaluate_into(out)
            else:
                out[:] = c.evaluate()
        except Exception as exc:
            raise component_failure(exc, c, "evaluate", t) from exc

    def _solve_in_python(self, n: int, L: int) -> None:
        """Loop ``L`` at point ``n``, where the engine's solver did not converge (the
        values as the loop stage began): Python's solver decides
        (:func:`cosim.master.loops.solve_loop`, its method, tolerance and iteration
        limit, the engine's loop map).  Raises its
        :class:`~cosim.errors.LoopNotConverged` (or a call's failure); else the solution
        is handed to the engine, which runs the point again from its start and takes it
        (``solver[9]``, ``solver[10]``)."""
        cp, plan, options = self.cp, self.plan, self.python.options
        k = self.loop_stage[L]
        loops, tears = self.solver[0], self.solver[2]
        off, m = int(loops[L, cp.L_TEARS]), int(loops[L, cp.L_N_TEARS])
        slots = tears[off:off + m, cp.T_INPUT]
        t = options.start + n * self.python.H
        out = np.empty(m)

        def delivered(x: np.ndarray) -> np.ndarray:
            code = cp.loop_map(L, np.ascontiguousarray(x, dtype=np.float64), out, n, t,
                                self.solver, self.comps, self.addrs, self.state.values,
                                self.U, self.src, self.effect_of, self.fx, self.due,
                                self.status)
            if code:
                self._sync(n)
                self._raise(int(code), n)
            return out.copy()

        try:
            x, _ = solve_loop(delivered, self.U[slots].copy(), options.loop_solver, time=t,
                              members=list(plan.stages[k].description))
        except LoopNotConverged as exc:
            self._sync(n)
            raise RunFailure(exc) from exc
        self.solver[9][off:off + m] = x
        self.solver[10][L] = n
        self.state.values[:] = self.V0        # the point from its start
        self.U[:] = self.U0
        self.tm[5][:] = self.tm[8]

    def _stretch(self, first: int, last: int) -> int:
        """Run ``first..last`` compiled; hand the rows to the recorder, sync."""
        py = self.python
        o = py.options
        breadcrumbs.compiled_mode(True)
        breadcrumbs.set_in_flight(self._hand_over)
        self._draw_noise(last - first + 1)
        self._draw_jitter(last - first + 1)
        self.comps[:, self.cp.ABORT] = 0
        unraisable = sys.unraisablehook
        sys.unraisablehook = self._swallowed(unraisable)
        try:
            reason = self.cp.run_points(
                first, last, py.N, o.start, py.H, self.state.recorder.every, py.multirate,
                o.divergence_limit if py.check_limit else np.inf,
                self.comps, self.addrs, self.state.values, self.U, self.t_fmu, self.src,
                self.effect_of, self.fx, self.program, self.late,
                self.delayed, self.cd_buf, self.cd_count, self.table, self.tab_slot,
                self.tab_owner, self.next_instant, self.sample_count, self.due, self.rec_out,
                self.rec_in, self.block, self.status, self.flags, self.times,
                self.V0, self.U0, self.scratch, self.solver, self.held, self.tm, self.text,
                self.callback_index)
        except BaseException:  # the interpreted engine: SIGINT, the watchdog's timeout
            sys.unraisablehook = unraisable
            breadcrumbs.set_in_flight(None)
            breadcrumbs.compiled_mode(False)
            self.state.recorder.sample_block(self.block[:int(self.status[5])])
            self._sync(int(self.status[1]))
            raise
        sys.unraisablehook = unraisable
        self._used_noise()
        self._used_jitter()
        breadcrumbs.set_in_flight(None)
        breadcrumbs.compiled_mode(False)
        self.state.recorder.sample_block(self.block[:int(self.status[5])])
        if reason in (self.cp.DONE, self.cp.ENDED_EARLY):
            self._sync(last + 1 if reason == self.cp.DONE else int(self.status[1]) + 1)
        return int(reason)

    def _swallowed(self, previous: Callable[[Any], None]) -> Callable[[Any], None]:
        """A :data:`sys.unraisablehook` for a stretch: an exception of a callback's
        Python function that ctypes would report and drop (a signal's
        :class:`~cosim.runtime.watchdog.RunInterrupted` or the watchdog's timeout raised
        as the function is entered, before its ``try``) becomes the callback's failure
        (:data:`compiled_points.ABORT`): the engine stops after that call, and the
        master raises it as for any exception of the component's call."""
        of = {id(cb.function): (i, cb) for i, cb in self.callbacks.items()}

        def hook(report: Any) -> None:
            found = of.get(id(report.object))
            if found is None or report.exc_value is None:
                previous(report)
                return
            i, cb = found
            cb.error = report.exc_value
            self.comps[i, self.cp.ABORT] = 1

        return hook

    def _hand_over(self) -> None:
        """The stretch's rows so far to the recorder: called by the watchdog's thread
        while the stretch is stuck in an FMU call (:func:`cosim.runtime.watchdog.exit_process`)."""
        self.state.recorder.sample_block(self.block[:int(self.status[5])])

    # ------------------------------------------------------------- state in / out
    def _load(self) -> None:
        """Copy the run's state into the arrays, ask the kernels again (they pack the
        state of their components now; a component that offers none any more is called
        back from now on)."""
        cp, state = self.cp, self.state
        for i in list(self.kernel_of):
            k = self.components[i].compiled_kernel()
            if not isinstance(k, CompiledKernel):
                log.debug("master loop: component %r called back in Python from point %d "
                          "(it offers no kernel any more)", self.components[i].name, state.n)
                self.kernel_of.remove(i)
                self.kernels.pop(i, None)
                self._call_back(i, "no compiled kernel any more")
                self.callback_index = np.array(sorted(self.callbacks), dtype=np.int64)
                continue
            self.kernels[i] = k
            self.addrs[i, cp.DATA] = k.data.ctypes.data
            self.addrs[i, cp.F_GET] = self.addrs[i, cp.F_STEP] = k.address
            self.comps[i, cp.N_DATA] = len(k.data)
        for i, u in enumerate(state.inputs):
            self.U[self.in_off[i]:self.in_off[i + 1]] = u
        for i, native in self.natives.items():
            self.t_fmu[i] = native.time()
        at = 0
        for e, chain in zip(self.effects, self.chains, strict=True):
            d, z = int(e[cp.E_DELAY]), int(e[cp.E_NOISE])
            buffer, _, noise_n, noise = chain.get_state()
            if d:
                self.ebuf[at:at + d] = buffer
                at += d
            if z >= 0:
                self.fx[4][z, 0], self.fx[5][z] = noise_n, noise
        for i in self.cd_index:
            off, size = int(self.comps[i, cp.CD_OFF]), state.delay_buffers[i].size
            self.cd_buf[off:off + size] = state.delay_buffers[i].ravel()
            self.cd_count[i] = state.delay_counts[i]
        for z, i in enumerate(self.timed):
            self.tm[5][z] = state.timing_events[i]
        self.next_instant[:] = state.next_instant
        self.sample_count[:] = state.sample_count
        self.due[:] = state.due

    def _sync(self, n: int) -> None:
        """Write the arrays back into the run's state and the components (at point n)."""
        cp, state = self.cp, self.state
        for i, u in enumerate(state.inputs):
            u[:] = self.U[self.in_off[i]:self.in_off[i + 1]]
        for i, native in self.natives.items():
            native.sync(float(self.t_fmu[i]), state.inputs[i])
        for i, k in self.kernels.items():
            k.store(k.data)
            if len(state.inputs[i]):
                self.components[i].set_inputs(state.inputs[i])
        at = 0
        for e, chain in zip(self.effects, self.chains, strict=True):
            d, z = int(e[cp.E_DELAY]), int(e[cp.E_NOISE])
            if d or z >= 0:
                buffer, rng, noise_n, noise = chain.get_state()
                if d:
                    buffer = self.ebuf[at:at + d].copy()
                    at += d
                if z >= 0:
                    noise_n, noise = int(self.fx[4][z, 0]), float(self.fx[5][z])
                chain.set_state((buffer, rng, noise_n, noise))
        for i in self.cd_index:
            off, size = int(self.comps[i, cp.CD_OFF]), state.delay_buffers[i].size
            state.delay_buffers[i].ravel()[:] = self.cd_buf[off:off + size]
            state.delay_counts[i] = int(self.cd_count[i])
        for z, i in enumerate(self.timed):
            state.timing_events[i] = int(self.tm[5][z])
        state.next_instant[:] = self.next_instant.tolist()
        state.sample_count[:] = self.sample_count.tolist()
        state.due[:] = self.due.tolist()
        state.n = n

    def _raise(self, reason: int, n: int) -> None:
        """Raise, for a stop at point ``n``, what the Python loop raises there."""
        cp = self.cp
        _, _, i, call, code, _ = (int(x) for x in self.status)
        c = self.components[i]
        t = self.python.options.start + n * self.python.H
        split_t = float(self.tm[13][0])
        if not np.isnan(split_t):   # a step split at an actuation instant: from there
            t = split_t
            self.tm[13][0] = np.nan
        if reason == cp.CHECK_FAILED:
            failure = output_failure(self.plan, self.components, self.state.outputs, t,
                                     self.python.options.divergence_limit)
            assert failure is not None, "the engine's checks and output_failure differ"
            raise failure
        if reason == cp.KERNEL_OUTPUTS:  # the component's own evaluate raises
            self._evaluate_in_python(i, t)
            exc = self.kernels[i].describe_error(code)
            exc = exc if isinstance(exc, Exception) else KernelError(str(exc))
            raise component_failure(exc, c, "evaluate", t) from exc
        if reason == cp.KERNEL_FAILED:
            exc = self.kernels[i].describe_error(code)
            if not isinstance(exc, Exception):
                exc = KernelError(str(exc))
            raise component_failure(exc, c, "step", t) from exc
        names = {cp.CALL_SET: "set_inputs", cp.CALL_GET: "evaluate", cp.CALL_STEP: "step",
                 cp.CALL_TIME: "set_time"}
        if i in self.callbacks:  # what the Python component raised, as the Python loop
            error = self.callbacks[i].take_error()
            if isinstance(error, FMUTerminated):
                raise RunTerminated(error, i) from error
            if not isinstance(error, Exception):
                raise error          # KeyboardInterrupt (RunInterrupted, RunTimeout), ...
            raise component_failure(error, c, names[call], t) from error
        native = self.natives[i]  # the other stops are at an FMU's calls
        try:
            native.fail({cp.CALL_SET: "set", cp.CALL_GET: "get", cp.CALL_STEP: "step"}[call],
                        code, t, float(self.times[i]) if reason == cp.TERMINATED else None)
        except FMUTerminated as exc:
            raise RunTerminated(exc, i) from exc
        except Exception as exc:
            raise component_failure(exc, c, names[call], t) from exc
