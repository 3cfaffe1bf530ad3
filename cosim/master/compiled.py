"""The compiled loop: the master's points run by one numba function, where it applies.

:func:`make_stepper` gives the run its stepper: a :class:`CompiledStepper` when every
component can be called from compiled code and the plan needs nothing the compiled
loop does not do (:func:`python_loop_reason`), else the Python
:class:`~cosim.master.loop.Stepper`, unchanged.  The logger ``cosim.master.compiled``
says at INFO level (``cosim -v run``) which loop runs and, for the Python one, the
first reason.

The compiled loop applies when numba is enabled (:func:`cosim.kernel.numba_enabled`),
``simulation.compiled`` is not false, the ordering is Gauss-Seidel, no ``break_loop``
connection, no sample-time jitter, no connection noise,
and every component is an in-process FMI 2 / FMI 3 Co-Simulation
:class:`~cosim.fmu_component.FMUComponent` with Real/Float64 ports and zero-order hold,
a tabulated source (:mod:`cosim.master.tables`), or a component with a kernel
(:meth:`~cosim.component.Component.compiled_kernel`).  Connection delays, quantization
and saturation, computation delays, multi-rate components and algebraic loops (the
loop solver, :func:`cosim.master.compiled_points._solve_loop`) are compiled.

:meth:`CompiledStepper.run` has the contract of :meth:`Stepper.run`: it runs stretches
of about :data:`STRETCH_SECONDS` (at most :data:`MAX_STRETCH` points) in
:func:`cosim.master.compiled_points.run_points`, each
followed by a sync of the Python side (the recorder gets the stretch's rows as one
block; the run state's vectors, the FMU components' time and inputs, the kernels'
``store``), so that streaming, progress, SIGINT and the watchdog act between
stretches and snapshots see the state Python would have.  Where the compiled code
stops because Python must act, the same error is raised as by the Python loop: a
failing check or kernel output re-runs the point in Python (which raises), an FMU's
failing status goes through :class:`~cosim.fmu_component.FMUComponent`'s own status
handling, a kernel's error code becomes its ``describe_error`` message.

Results: with FMUs and tabulated sources only, bit for bit those of the Python loop
(the same C calls with the same arguments in the same order, the same floating-point
operations); with kernels, what the kernels state (:mod:`cosim.kernel`).
"""

from __future__ import annotations

import ctypes
import logging
import time

import numpy as np

from .. import breadcrumbs
from ..component import Component
from ..effects import EffectChain
from ..errors import FMUTerminated
from ..fmu_component import FMUComponent
from ..kernel import CompiledKernel, KernelError, numba_enabled
from .loop import RunTerminated, Stepper, component_failure
from .options import MasterOptions
from .plan import Plan, SolveLoop
from .snapshot import RunState

__all__ = ["make_stepper", "python_loop_reason", "CompiledStepper", "STRETCH_SECONDS",
           "MAX_STRETCH"]

log = logging.getLogger(__name__)

#: The C calls of the compiled loop by component kind (FMU2, FMU3, KERNEL), for the
#: breadcrumb (cosim.breadcrumbs).
_CALLS = {0: ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"),
          1: ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep"),
          2: ("kernel", "kernel", "kernel")}

#: Wall time of a compiled stretch: the next stretch's length is the points done in
#: this much time by the last one (the first has 256 points), so that SIGINT, the
#: watchdog, streaming and the progress bar act within about this delay.
STRETCH_SECONDS = 0.02
#: The longest stretch, in points (its rows are kept in one block).
MAX_STRETCH = 16384


def make_stepper(plan: Plan, components: list[Component], options: MasterOptions,
                 state: RunState) -> Stepper | CompiledStepper:
    """The stepper of a run: compiled where it applies, else the Python one.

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
    Stepper or CompiledStepper
    """
    stepper = Stepper(plan, components, options, state)
    reason = python_loop_reason(stepper)
    if reason is not None:
        log.info("master loop: Python (%s)", reason)
        return stepper
    log.info("master loop: compiled")
    return CompiledStepper(stepper)


def _fmu_refusal(c: FMUComponent) -> str | None:
    cls = type(c)
    if any(getattr(cls, m) is not getattr(FMUComponent, m)
           for m in ("set_inputs", "evaluate", "evaluate_into", "step", "setup")):
        return (f"component {c.name!r} ({cls.__name__}) is not a plain Co-Simulation FMU "
                f"component (its calls differ)")
    if c._fmu is None or c._f_step is None:
        return f"component {c.name!r} is not set up for co-simulation"
    if c._typed_in is not None or c._typed_out is not None:
        return f"component {c.name!r} has ports of a type other than Real/Float64"
    if c.input_extrapolation != "hold":
        return f"component {c.name!r} extrapolates its inputs linearly"
    if getattr(c, "event_mode_used", False) or getattr(c, "_disc_idx", None) is not None:
        return f"component {c.name!r} uses FMI 3 Event Mode"
    return None


def python_loop_reason(stepper: Stepper) -> str | None:
    """Why ``stepper``'s run cannot use the compiled loop (the first reason), or None.

    Parameters
    ----------
    stepper : Stepper
        The Python stepper of the run (components set up).

    Returns
    -------
    str or None
    """
    plan, options = stepper.plan, stepper.options
    if options.compiled is False:
        return "simulation.compiled = false"
    if stepper.jacobi:
        return "Jacobi ordering"
    if plan.held:
        return "break_loop connections"
    if plan.jitter:
        return "sample-time jitter"
    if plan.text_outputs:
        return "String or Binary ports"
    if any(e.config.noise_std for effects in plan.effects for e in effects):
        return "connection noise"
    if any(e.config.to_integer for effects in plan.effects for e in effects):
        return "a connection rounding to an integer (convert = \"round\")"
    others = []
    for i, c in enumerate(stepper.components):
        if i in stepper.tables.tabulated:
            continue
        if isinstance(c, FMUComponent):
            refusal = _fmu_refusal(c)
            if refusal:
                return refusal
        elif type(c).compiled_kernel is Component.compiled_kernel:
            return _no_kernel(c)
        else:
            others.append(c)
    if not numba_enabled():  # (imports numba: after the checks that do not)
        return "numba is not installed, or COSIM_NUMBA=0"
    for c in others:  # (a component's kernel may import and compile with numba)
        if not isinstance(c.compiled_kernel(), CompiledKernel):
            return _no_kernel(c)
    return None


def _no_kernel(c: Component) -> str:
    tabulable = callable(getattr(c, "outputs_on_grid", None))
    return (f"component {c.name!r} ({type(c).__name__}) has no compiled kernel"
            + (" and is not tabulated" if tabulable else ""))


def _address(fn) -> int:
    """The address of a ctypes function or pointer (an int already: itself)."""
    if isinstance(fn, int):
        return fn
    address = ctypes.cast(fn, ctypes.c_void_p).value
    if address is None:  # NULL (a None stored in the address table raised TypeError too)
        raise TypeError(f"{fn!r} is a NULL pointer: the compiled loop cannot call it")
    return address


class CompiledStepper:
    """Runs the points of a run in compiled stretches (see the module docstring).

    Parameters
    ----------
    python : Stepper
        The run's Python stepper: its plan, components, state and tables are used, and
        it runs the points where Python must act.

    Attributes
    ----------
    calls : numpy.ndarray
        Per component, its evaluations in the compiled loop (FMU ``GetReal`` calls,
        kernel :data:`~cosim.kernel.OUTPUTS` calls; counted as the run goes).
    loop_stats : numpy.ndarray
        The algebraic loops' solves, quasi-Newton steps, forward-difference Jacobians and
        evaluations of the loop map (:data:`~cosim.master.compiled_points.S_SOLVES` ...).
    """

    def __init__(self, python: Stepper) -> None:
        from . import compiled_points as cp

        self.cp = cp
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
        for i, c in enumerate(comps):
            row = table[i]
            row[cp.IN_OFF], row[cp.N_IN] = self.in_off[i], n_in[i]
            row[cp.OUT_OFF] = plan.output_offsets[i]
            row[cp.N_OUT] = len(c.output_names)
            row[cp.DECIM] = plan.decimation[i]
            if i in python.tables.tabulated:
                row[cp.KIND] = cp.TABLE
            elif isinstance(c, FMUComponent):
                row[cp.KIND] = cp.FMU2 if c._fmi == 2 else cp.FMU3
                for col, fn in ((cp.F_SET, c._f_set), (cp.F_GET, c._f_get),
                                (cp.F_STEP, c._f_step)):
                    self.addrs[i, col] = _address(fn)
                self.addrs[i, cp.INST] = _address(c._instance)
                self.addrs[i, cp.VR_IN] = ctypes.addressof(c._vr_in)
                self.addrs[i, cp.VR_OUT] = ctypes.addressof(c._vr_out)
            else:
                row[cp.KIND] = cp.KERNEL
                self.kernel_of.append(i)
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
        self.program = np.array([(-1 - self.loop_of[s.stage], 0) if isinstance(s, SolveLoop)
                                 else (s.component, int(s.set_inputs_first))
                                 for s in python.program], dtype=np.int64).reshape(-1, 2)
        self.late = np.array(plan.late_receivers, dtype=np.int64)
        self._tables(python)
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

    # ------------------------------------------------------------ set-up pieces
    def _effects(self, plan: Plan, state: RunState) -> None:
        cp = self.cp
        self.src = np.concatenate([np.asarray(s, dtype=np.int64) for s in plan.sources]
                                  + [np.zeros(0, dtype=np.int64)])
        self.effect_of = np.full(len(self.src), -1, dtype=np.int64)
        rows: list[tuple[int, ...]] = []
        floats: list[tuple[float, ...]] = []
        self.chains: list[EffectChain] = []
        buf = 0
        for i, effects in enumerate(state.effects):
            for e in effects:
                c = e.chain.config
                self.effect_of[self.in_off[i] + e.input] = len(rows)
                rows.append((e.input, c.delay_steps, buf, e.source,
                             int(c.quantization is not None), int(c.saturation is not None)))
                floats.append((c.quantization or 1.0, *(c.saturation or (0.0, 0.0))))
                self.chains.append(e.chain)
                buf += c.delay_steps
        self.effects = np.array(rows, dtype=np.int64).reshape(-1, 6)
        self.qsr = np.array(floats, dtype=np.float64).reshape(-1, 3)
        self.ebuf = np.zeros(buf)
        assert cp.E_SAT == 5

    def _loops(self, python: Stepper) -> None:
        """The algebraic loops' tables (:func:`compiled_points._solve_loop`), in stage
        order, their kept Jacobians in ``state.loop_memory``."""
        cp, plan = self.cp, python.plan
        loops: list[tuple[int, int, int, int, int]] = []
        members: list[int] = []
        tears: list[tuple[int, int, int]] = []
        self.loop_of: dict[int, int] = {}
        memory = 0
        for k in sorted(plan.tears):
            self.loop_of[k] = len(loops)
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
                       python.state.loop_memory, np.zeros(6 * m + m * m), self.loop_stats,
                       self.calls, float(options.tolerance), int(options.max_iterations))

    def _tables(self, python: Stepper) -> None:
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
            (c.name, *_CALLS.get(int(self.comps[i, self.cp.KIND]), ("set", "get", "step")))
            for i, c in enumerate(self.components)])
        self.stretch = 256

    # ------------------------------------------------------------------ the loop
    def run(self, first: int, last: int) -> None:
        """Exchange, record and step the points ``first..last`` (as :meth:`Stepper.run`).

        Parameters
        ----------
        first, last : int
            The points; ``state.n`` is ``last + 1`` on return, the failing point when
            a :class:`~cosim.master.loop.RunFailure` (or another exception) is raised.
        """
        cp, state = self.cp, self.state
        n = first
        if not self._load():
            self.python.run(first, last)
            return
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
            elif reason == cp.RERUN:
                self._sync(point)
                self.python.run(point, point)  # raises what the Python loop raises
                n = point + 1
                if not self._load():
                    self.python.run(n, last)
                    return
            else:
                self._sync(point)
                self._raise(reason, point)
        state.n = last + 1

    def record_termination(self, term: RunTerminated) -> None:
        """As :meth:`Stepper.record_termination`.

        Parameters
        ----------
        term : RunTerminated
            The termination.
        """
        self.python.record_termination(term)

    def _stretch(self, first: int, last: int) -> int:
        """Run ``first..last`` compiled; hand the rows to the recorder, sync."""
        py = self.python
        o = py.options
        breadcrumbs.compiled_mode(True)
        breadcrumbs.set_in_flight(self._hand_over)
        reason = self.cp.run_points(
            first, last, py.N, o.start, py.H, self.state.recorder.every, py.multirate,
            o.divergence_limit if py.check_limit else np.inf,
            self.comps, self.addrs, self.state.values, self.U, self.t_fmu, self.src,
            self.effect_of, self.effects, self.qsr, self.ebuf, self.program, self.late,
            self.delayed, self.cd_buf, self.cd_count, self.table, self.tab_slot,
            self.tab_owner, self.next_instant, self.sample_count, self.due, self.rec_out,
            self.rec_in, self.block, self.status, self.flags, self.times,
            self.V0, self.U0, self.scratch, self.solver)
        breadcrumbs.set_in_flight(None)
        breadcrumbs.compiled_mode(False)
        self.state.recorder.sample_block(self.block[:int(self.status[5])])
        if reason in (self.cp.DONE, self.cp.ENDED_EARLY):
            self._sync(last + 1 if reason == self.cp.DONE else int(self.status[1]) + 1)
        return reason

    def _hand_over(self) -> None:
        """The stretch's rows so far to the recorder: called by the watchdog's thread
        while the stretch is stuck in an FMU call (:func:`cosim.watchdog.exit_process`)."""
        self.state.recorder.sample_block(self.block[:int(self.status[5])])

    # ------------------------------------------------------------- state in / out
    def _load(self) -> bool:
        """Copy the run's state into the arrays, ask the kernels again (they pack the
        state of their components now); False if a kernel is no longer offered."""
        cp, state = self.cp, self.state
        for i in self.kernel_of:
            k = self.components[i].compiled_kernel()
            if not isinstance(k, CompiledKernel):
                log.debug("master loop: Python from point %d (component %r offers no "
                          "kernel any more)", state.n, self.components[i].name)
                return False
            self.kernels[i] = k
            self.addrs[i, cp.DATA] = k.data.ctypes.data
            self.addrs[i, cp.F_GET] = self.addrs[i, cp.F_STEP] = k.address
            self.comps[i, cp.N_DATA] = len(k.data)
        for i, u in enumerate(state.inputs):
            self.U[self.in_off[i]:self.in_off[i + 1]] = u
        for i, c in enumerate(self.components):
            if isinstance(c, FMUComponent):
                self.t_fmu[i] = c._t
        at = 0
        for e, chain in zip(self.effects, self.chains, strict=True):
            d = int(e[cp.E_DELAY])
            if d:
                self.ebuf[at:at + d] = chain.get_state()[0]
                at += d
        for i in self.cd_index:
            off, size = int(self.comps[i, cp.CD_OFF]), state.delay_buffers[i].size
            self.cd_buf[off:off + size] = state.delay_buffers[i].ravel()
            self.cd_count[i] = state.delay_counts[i]
        self.next_instant[:] = state.next_instant
        self.sample_count[:] = state.sample_count
        self.due[:] = state.due
        return True

    def _sync(self, n: int) -> None:
        """Write the arrays back into the run's state and the components (at point n)."""
        cp, state = self.cp, self.state
        for i, u in enumerate(state.inputs):
            u[:] = self.U[self.in_off[i]:self.in_off[i + 1]]
        for i, c in enumerate(self.components):
            if isinstance(c, FMUComponent) and self.comps[i, cp.KIND] != cp.TABLE:
                if c._n_in:
                    c._in_view[:] = state.inputs[i]
                c._t = float(self.t_fmu[i])
        for i, k in self.kernels.items():
            k.store(k.data)
            if len(state.inputs[i]):
                self.components[i].set_inputs(state.inputs[i])
        at = 0
        for e, chain in zip(self.effects, self.chains, strict=True):
            d = int(e[cp.E_DELAY])
            if d:
                _, rng, noise_n, noise = chain.get_state()
                chain.set_state((self.ebuf[at:at + d].copy(), rng, noise_n, noise))
                at += d
        for i in self.cd_index:
            off, size = int(self.comps[i, cp.CD_OFF]), state.delay_buffers[i].size
            state.delay_buffers[i].ravel()[:] = self.cd_buf[off:off + size]
            state.delay_counts[i] = int(self.cd_count[i])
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
        if reason == cp.KERNEL_FAILED:
            exc = self.kernels[i].describe_error(code)
            if not isinstance(exc, Exception):
                exc = KernelError(str(exc))
            raise component_failure(exc, c, "step", t) from exc
        assert isinstance(c, FMUComponent)  # the other stops are at an FMU's calls
        try:
            if reason == cp.TERMINATED:
                c._terminated(float(self.times[i]), "fmi3DoStep")
            if call == cp.CALL_STEP:
                c._check_step(code, t)
            setter = "fmi2SetReal" if c._fmi == 2 else "fmi3SetFloat64"
            getter = "fmi2GetReal" if c._fmi == 2 else "fmi3GetFloat64"
            raise c._fail(setter if call == cp.CALL_SET else getter, code, c._t)
        except FMUTerminated as exc:
            raise RunTerminated(exc, i) from exc
        except Exception as exc:
            raise component_failure(exc, c, {cp.CALL_SET: "set_inputs", cp.CALL_GET: "evaluate",
                                             cp.CALL_STEP: "step"}[call], t) from exc
