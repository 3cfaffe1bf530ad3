"""Benchmark: microseconds per communication step of this project's master against
fmpy.simulate_fmu, hand-written fmpy loops, libcosim and ecos (Python driving each step).

Run ``python bench/bench_master.py [--stop 2.0] [--step 1e-3] [--repeat 3]
[--fmi-version 2|3] [--profile]``.  Not a test: the numbers depend on the machine.

``python bench/bench_master.py --fig6-profile [--against GITREF]`` instead profiles
the stepping of the Fig. 6 scenario's base run (``scenarios/rascon2012_fig6.toml``:
plant FMU, three disturbance sources, classical SMC): µs per step unprofiled (best of
``--repeat``), then cProfile's top functions by own time in µs per step; with
``--against`` the same runs alternate with those of an older version of the code
(``git archive GITREF``, imported first), and the ratio is printed.

Cases
-----
(a) the TwoMassContact plant FMU alone, ``u_k = 3 sin(2 t_k) + 2`` set every step;
(b) a two-FMU closed loop: the plant and the PDController FMU of ``bench/models/``
    (``u = -Kp (x2 - r) - Kd v2``, direct feedthrough), signals exchanged every step,
    the reference ``r`` set every step.

Every contender records the plant's 8 outputs (and ``u`` in (b)) at every step.

Measurement
-----------
Each contender runs ``N = stop/step`` steps; the stepping loop alone is timed (not
loading, unzipping, instantiating, terminating), best of ``--repeat`` runs:

- hand-written loops, libcosim and ecos: from the end of the first step to the end of
  the last, divided by ``N - 1`` (libcosim initializes its FMUs inside its first step);
- the master: ``Master.advance()`` after ``initialize()`` (all ``N + 1`` points and
  ``N`` steps, including the master's recording), divided by ``N``;
- ``fmpy.simulate_fmu``: from its first to its last ``step_finished`` callback (the
  callback adds one Python call per step), divided by ``N - 1``.

The whole call (set-up included) is reported too.  The master's overhead per step is
its time per step minus that of the hand-written loop over fmpy's low-level API.
"""

from __future__ import annotations

import argparse
import cProfile
import ctypes
import io
import logging
import math
import os
import pathlib
import pstats
import shutil
import tempfile
import time
from collections.abc import Callable

import numpy as np

__all__ = ["CONTENDERS", "Setup", "main", "measure"]

BENCH_DIR = pathlib.Path(__file__).resolve().parent
OUTPUTS = ("x1", "x2", "v1", "v2", "Fd1", "Fd2", "f", "delta")
REFERENCE = 0.3  # r [m], position reference of mass 2 in case (b)


class _Clock:
    """Wall and CPU time since construction; ``stop() -> (wall s, cpu s)``."""

    def __init__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def stop(self) -> tuple[float, float]:
        return time.perf_counter() - self.wall, time.process_time() - self.cpu


def u_open_loop(t: float) -> float:
    """Input of case (a) [N]."""
    return 3.0 * math.sin(2.0 * t) + 2.0


class Setup:
    """FMU paths and settings shared by all contenders.

    Parameters
    ----------
    step : float
        Communication step ``H`` [s].
    fmi_version : int
        2 or 3 (libcosim runs FMI 2.0 only).
    """

    def __init__(self, step: float, fmi_version: int) -> None:
        from fmus.build import build_fmu, locate

        self.step = step
        self.fmi_version = fmi_version
        self.plant = pathlib.Path(locate("TwoMassContact", fmi_version))
        self._tmp = tempfile.mkdtemp(prefix="bench-master-")
        self.controller = pathlib.Path(build_fmu(BENCH_DIR / "models" / "PDController",
                                                 pathlib.Path(self._tmp), fmi_version))

    def close(self) -> None:
        shutil.rmtree(self._tmp, ignore_errors=True)


# --------------------------------------------------------------------------- master
def _scenario(s: Setup, n: int, closed_loop: bool, compiled: bool):
    from cosim import Scenario

    sim = {"start": 0.0, "stop": n * s.step, "step": s.step, "compiled": compiled}
    plant = {"fmu": str(s.plant), "fmi_version": s.fmi_version}
    if not closed_loop:
        comps = {"force": {"source": "sine", "amplitude": 3.0, "frequency": 1.0 / math.pi,
                           "offset": 2.0}, "plant": plant}
        conns = ["force.y -> plant.u"]
    else:
        comps = {"ref": {"source": "constant", "value": REFERENCE}, "plant": plant,
                 "ctrl": {"fmu": str(s.controller), "fmi_version": s.fmi_version}}
        conns = ["plant.x2 -> ctrl.x2", "plant.v2 -> ctrl.v2", "ref.y -> ctrl.r",
                 "ctrl.u -> plant.u"]
    return Scenario.from_dict({"simulation": sim, "components": comps, "connections": conns})


class _LoopChoice(logging.Handler):
    """Catches the master's ``master loop: ...`` INFO line (which path ran, and why)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        if text.startswith("master loop:"):
            self.lines.append(text)


def _run_master(s: Setup, n: int, closed_loop: bool, compiled: bool):
    logger = logging.getLogger("cosim.master")
    choice, level = _LoopChoice(), logger.level
    logger.addHandler(choice)
    logger.setLevel(logging.INFO)
    try:
        master = _scenario(s, n, closed_loop, compiled).build_master()
        master.initialize()
    finally:
        logger.removeHandler(choice)
        logger.setLevel(level)
    ran = "compiled" if choice.lines == ["master loop: compiled"] else "Python"
    if ran != ("compiled" if compiled else "Python"):
        raise RuntimeError(f"asked for the {'compiled' if compiled else 'Python'} loop, "
                           f"the master said {choice.lines}")
    clock = _Clock()
    master.advance()  # the stepping loop alone, set-up and termination not timed
    dt = clock.stop()
    master.terminate()
    return dt, n, float(master.result()["plant.x2"][-1])


def master_compiled_a(s: Setup, n: int) -> tuple[float, int, float]:
    """This project's master, its compiled loop (the default where it applies), (a)."""
    return _run_master(s, n, False, True)


def master_compiled_b(s: Setup, n: int) -> tuple[float, int, float]:
    """This project's master, compiled loop, case (b) (Gauss-Seidel, the default)."""
    return _run_master(s, n, True, True)


def master_python_a(s: Setup, n: int) -> tuple[float, int, float]:
    """This project's master, its interpreted engine (``simulation.compiled = false``), (a)."""
    return _run_master(s, n, False, False)


def master_python_b(s: Setup, n: int) -> tuple[float, int, float]:
    """This project's master, interpreted engine, case (b)."""
    return _run_master(s, n, True, False)


# --------------------------------------------------------------------------- fmpy
def simulate_fmu_a(s: Setup, n: int) -> tuple[float, int, float]:
    """``fmpy.simulate_fmu`` (CoSimulation, output interval H, u tabulated on the grid)."""
    import fmpy

    t = np.arange(n + 1) * s.step
    signals = np.zeros(n + 1, dtype=[(c, float) for c in ("time", "u", "w1", "w2", "w3", "w4")])
    signals["time"], signals["u"] = t, 3.0 * np.sin(2.0 * t) + 2.0
    stamps = []

    def step_finished(_time, _recorder) -> bool:
        stamps.append((time.perf_counter(), time.process_time()))
        return True

    res = fmpy.simulate_fmu(str(s.plant), stop_time=n * s.step, output_interval=s.step,
                            step_size=s.step, fmi_type="CoSimulation", input=signals,
                            output=list(OUTPUTS), step_finished=step_finished)
    dt = (stamps[-1][0] - stamps[0][0], stamps[-1][1] - stamps[0][1])
    return dt, len(stamps) - 1, float(res["x2"][-1])


class _FmpySlave:
    """An FMU opened with fmpy's low-level FMU2Slave/FMU3Slave, initialized at t = 0.

    ``set``/``get``/``step`` go through fmpy's methods; ``raw_*`` call the binary's
    functions directly with preallocated ctypes arrays (the least Python can do).
    """

    def __init__(self, path: pathlib.Path, name: str) -> None:
        import fmpy
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.v3 = md.fmiVersion.startswith("3")
        self._dir = tempfile.mkdtemp(prefix="bench-fmu-")
        fmpy.extract(str(path), self._dir)
        args = dict(guid=md.guid, unzipDirectory=self._dir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu = fmu = FMU3Slave(**args) if self.v3 else FMU2Slave(**args)
        fmu.instantiate()
        if self.v3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self.set = fmu.setFloat64 if self.v3 else fmu.setReal
        self.get = fmu.getFloat64 if self.v3 else fmu.getReal
        self.step = fmu.doStep

    def raw(self, inputs: tuple[str, ...], outputs: tuple[str, ...]):
        """``(u, set_u, y, get_y, step)``: write the ctypes array ``u``, call
        ``set_u()``; ``get_y()`` fills ``y`` (a numpy view); ``step(t, h)``."""
        dll, inst = self.fmu.dll, self.fmu.component
        vin = (ctypes.c_uint32 * len(inputs))(*[self.vr[n] for n in inputs])
        vout = (ctypes.c_uint32 * len(outputs))(*[self.vr[n] for n in outputs])
        cin = (ctypes.c_double * len(inputs))()
        cout = (ctypes.c_double * len(outputs))()
        y = np.ctypeslib.as_array(cout)
        ni, no = len(inputs), len(outputs)
        if self.v3:
            fs, fg, fd = dll.fmi3SetFloat64, dll.fmi3GetFloat64, dll.fmi3DoStep
            flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
            refs = [ctypes.byref(f) for f in flags]
            return (cin, lambda: fs(inst, vin, ni, cin, ni), y,
                    lambda: fg(inst, vout, no, cout, no),
                    lambda t, h: fd(inst, t, h, True, *refs))
        fs, fg, fd = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
        return (cin, lambda: fs(inst, vin, ni, cin), y, lambda: fg(inst, vout, no, cout),
                lambda t, h: fd(inst, t, h, 1))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)


def fmpy_api_a(s: Setup, n: int) -> tuple[float, int, float]:
    """Hand-written loop over fmpy's low-level API (setReal/doStep/getReal), case (a)."""
    p = _FmpySlave(s.plant, "plant")
    vu, vy = [p.vr["u"]], [p.vr[o] for o in OUTPUTS]
    rec = np.empty((n, len(OUTPUTS)))
    h = s.step
    for k in range(n):
        t = k * h
        p.set(vu, [u_open_loop(t)])
        p.step(t, h)
        rec[k] = p.get(vy)
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    p.close()
    return dt, n - 1, float(rec[-1, 1])


def fmpy_raw_a(s: Setup, n: int) -> tuple[float, int, float]:
    """Hand-written loop of direct ctypes calls into the binary loaded by fmpy, case (a)."""
    p = _FmpySlave(s.plant, "plant")
    u, set_u, y, get_y, step = p.raw(("u",), OUTPUTS)
    rec = np.empty((n, len(OUTPUTS)))
    h = s.step
    for k in range(n):
        t = k * h
        u[0] = u_open_loop(t)
        set_u()
        step(t, h)
        get_y()
        rec[k] = y
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    p.close()
    return dt, n - 1, float(rec[-1, 1])


def fmpy_api_b(s: Setup, n: int) -> tuple[float, int, float]:
    """Hand-written Gauss-Seidel loop over fmpy's low-level API, case (b)."""
    p, c = _FmpySlave(s.plant, "plant"), _FmpySlave(s.controller, "ctrl")
    vu, vy = [p.vr["u"]], [p.vr[o] for o in OUTPUTS]
    vc_in, vc_out = [c.vr["x2"], c.vr["v2"], c.vr["r"]], [c.vr["u"]]
    rec = np.empty((n, len(OUTPUTS) + 1))
    h = s.step
    y = p.get(vy)
    for k in range(n):
        t = k * h
        c.set(vc_in, [y[1], y[3], REFERENCE])
        u = c.get(vc_out)
        p.set(vu, u)
        p.step(t, h)
        c.step(t, h)
        y = p.get(vy)
        rec[k, :-1] = y
        rec[k, -1] = u[0]
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    p.close()
    c.close()
    return dt, n - 1, float(rec[-1, 1])


def fmpy_raw_b(s: Setup, n: int) -> tuple[float, int, float]:
    """Hand-written Gauss-Seidel loop of direct ctypes calls, case (b)."""
    p, c = _FmpySlave(s.plant, "plant"), _FmpySlave(s.controller, "ctrl")
    pu, p_set, py, p_get, p_step = p.raw(("u",), OUTPUTS)
    cu, c_set, cy, c_get, c_step = c.raw(("x2", "v2", "r"), ("u",))
    rec = np.empty((n, len(OUTPUTS) + 1))
    h = s.step
    p_get()
    for k in range(n):
        t = k * h
        cu[0], cu[1], cu[2] = py[1], py[3], REFERENCE
        c_set()
        c_get()
        pu[0] = cy[0]
        p_set()
        p_step(t, h)
        c_step(t, h)
        p_get()
        rec[k, :-1] = py
        rec[k, -1] = cy[0]
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    p.close()
    c.close()
    return dt, n - 1, float(rec[-1, 1])


# --------------------------------------------------------------------------- libcosim
def _libcosim(s: Setup, closed_loop: bool):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    # FATAL: FMI Library logs a spurious error for the independent variable "time"
    # (modelon-community/fmi-library#21, fixed upstream in PR #129)
    log_output_level(CosimLogLevel.FATAL)
    ex = CosimExecution.from_step_size(round(s.step * 1e9))
    slaves = [CosimLocalSlave(fmu_path=str(s.plant), instance_name="plant")]
    if closed_loop:
        slaves.append(CosimLocalSlave(fmu_path=str(s.controller), instance_name="ctrl"))
    if not all(sl.ptr() for sl in slaves):  # add_local_slave(NULL) would segfault
        from libcosimpy._internal import get_last_error_message

        raise RuntimeError(get_last_error_message().split(" for FMU")[0])
    idx = [ex.add_local_slave(sl) for sl in slaves]
    vr = [{v.name.decode(): v.reference for v in ex.slave_variables(i)} for i in idx]
    if closed_loop:
        p, c = idx
        for o, i in (("x2", "x2"), ("v2", "v2")):
            ex.connect_real_variables(p, vr[0][o], c, vr[1][i])
        ex.connect_real_variables(c, vr[1]["u"], p, vr[0]["u"])
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    return ex, slaves, idx, vr, obs, man


def libcosim_a(s: Setup, n: int) -> tuple[float, int, float]:
    """libcosim (libcosimpy): override u, step, read the outputs from a last-value
    observer, every step from Python; case (a)."""
    ex, _slaves, (p,), (vr,), obs, man = _libcosim(s, False)
    vu, vy = [vr["u"]], [vr[o] for o in OUTPUTS]
    rec = np.empty((n, len(OUTPUTS)))
    h = s.step
    for k in range(n):
        man.slave_real_values(p, vu, [u_open_loop(k * h)])
        ex.step()
        rec[k] = obs.last_real_values(p, vy)
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    return dt, n - 1, float(rec[-1, 1])


def libcosim_b(s: Setup, n: int) -> tuple[float, int, float]:
    """libcosim, the loop connected inside libcosim; Python overrides r, steps, reads
    the plant's outputs and u every step; case (b)."""
    ex, _slaves, (p, c), (vp, vc), obs, man = _libcosim(s, True)
    vr_r, vy, vu = [vc["r"]], [vp[o] for o in OUTPUTS], [vc["u"]]
    rec = np.empty((n, len(OUTPUTS) + 1))
    for k in range(n):
        man.slave_real_values(c, vr_r, [REFERENCE])
        ex.step()
        rec[k, :-1] = obs.last_real_values(p, vy)
        rec[k, -1] = obs.last_real_values(c, vu)[0]
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    return dt, n - 1, float(rec[-1, 1])


# --------------------------------------------------------------------------- ecos
def _ecos(s: Setup, closed_loop: bool):
    import ecospy

    ecospy.EcosLib.set_log_level("err")
    st = ecospy.EcosSimulationStructure()
    st.add_model("plant", str(s.plant))
    if closed_loop:
        st.add_model("ctrl", str(s.controller))
        st.make_real_connection("plant::x2", "ctrl::x2")
        st.make_real_connection("plant::v2", "ctrl::v2")
        st.make_real_connection("ctrl::u", "plant::u")
    sim = ecospy.EcosSimulation(structure=st, step_size=s.step)
    sim.init()
    return st, sim


def ecos_a(s: Setup, n: int) -> tuple[float, int, float]:
    """ecos (ecospy): set_real u, step, get_real of each output, every step; case (a)."""
    st, sim = _ecos(s, False)
    names = [f"plant::{o}" for o in OUTPUTS]
    rec = np.empty((n, len(OUTPUTS)))
    h, get, set_, step = s.step, sim.get_real, sim.set_real, sim.step
    for k in range(n):
        set_("plant::u", u_open_loop(k * h))
        step()
        rec[k] = [get(v) for v in names]
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    sim.terminate()
    sim.free()
    st.free()
    return dt, n - 1, float(rec[-1, 1])


def ecos_b(s: Setup, n: int) -> tuple[float, int, float]:
    """ecos, the loop connected inside ecos; Python sets r, steps, reads the plant's
    outputs and u every step; case (b)."""
    st, sim = _ecos(s, True)
    names = [f"plant::{o}" for o in OUTPUTS] + ["ctrl::u"]
    rec = np.empty((n, len(names)))
    get, set_, step = sim.get_real, sim.set_real, sim.step
    for k in range(n):
        set_("ctrl::r", REFERENCE)
        step()
        rec[k] = [get(v) for v in names]
        if k == 0:
            clock = _Clock()
    dt = clock.stop()
    sim.terminate()
    sim.free()
    st.free()
    return dt, n - 1, float(rec[-1, 1])


# --------------------------------------------------------------------------- harness
#: (label, case (a) function or None, case (b) function or None)
CONTENDERS: list[tuple[str, Callable | None, Callable | None]] = [
    ("cosim master, compiled engine", master_compiled_a, master_compiled_b),
    ("cosim master, interpreted engine", master_python_a, master_python_b),
    ("fmpy.simulate_fmu", simulate_fmu_a, None),
    ("fmpy low-level API loop", fmpy_api_a, fmpy_api_b),
    ("fmpy raw ctypes loop", fmpy_raw_a, fmpy_raw_b),
    ("libcosim, Python-driven", libcosim_a, libcosim_b),
    ("ecos, Python-driven", ecos_a, ecos_b),
]
MASTER, MASTER_PY = "cosim master, compiled engine", "cosim master, interpreted engine"
HAND, RAW = "fmpy low-level API loop", "fmpy raw ctypes loop"
PEERS = ("ecos, Python-driven", "libcosim, Python-driven")


def measure(fn: Callable, s: Setup, n: int, best: dict | None = None) -> dict[str, float]:
    """One run of ``fn(s, n) -> ((loop wall s, loop cpu s), steps timed, x2)``, merged
    into ``best`` (the minimum of each time over the runs so far).

    Returns ``{"us": wall µs/step of the stepping loop, "cpu_us": CPU µs/step,
    "run_ms": whole call, "x2": final x2 [m]}`` (``x2`` is a sanity check: the
    contenders simulate the same thing).
    """
    clock = _Clock()
    (wall, cpu), steps, x2 = fn(s, n)
    run = {"us": wall / steps * 1e6, "cpu_us": cpu / steps * 1e6,
           "run_ms": clock.stop()[0] * 1e3, "x2": x2}
    if best is None:
        return run
    return {k: min(best[k], v) if k != "x2" else v for k, v in run.items()}


def _table(title: str, rows: dict[str, dict[str, float] | str]) -> str:
    ref = rows.get(MASTER)
    lines = [title, f"  {'contender':30s} {'us/step':>9s} {'x master':>9s} "
                    f"{'cpu us':>8s} {'run ms':>8s} {'final x2':>10s}"]
    for label, r in rows.items():
        if isinstance(r, str):
            lines.append(f"  {label:30s} {r}")
            continue
        ratio = r["us"] / ref["us"] if isinstance(ref, dict) else math.nan
        lines.append(f"  {label:30s} {r['us']:9.1f} {ratio:9.2f} {r['cpu_us']:8.1f} "
                     f"{r['run_ms']:8.1f} {r['x2']:10.6f}")
    return "\n".join(lines)


def run_case(case: int, s: Setup, n: int, repeat: int) -> dict[str, dict[str, float] | str]:
    """Measure every contender of case ``case`` (0: (a), 1: (b)); the repeats go round
    robin over the contenders, so a load burst of the machine does not hit one alone."""
    rows: dict[str, dict[str, float] | str] = {}
    for _ in range(repeat):
        for label, *fns in CONTENDERS:
            fn = fns[case]
            if fn is None:
                if label == "fmpy.simulate_fmu":
                    rows[label] = "n/a (runs a single FMU only)"
            elif not isinstance(rows.get(label), str):
                try:
                    rows[label] = measure(fn, s, n, rows.get(label))
                except Exception as exc:  # noqa: BLE001 - report a tool that cannot run
                    rows[label] = f"n/a ({exc})"
    return rows


def _verdict(a: dict, b: dict) -> str:
    """Like with like, in wall and in CPU time: each master path's whole step against
    each peer's whole step (the same FMUs, the same recording), and the overheads over
    the raw ctypes floor (each contender's step minus the floor's), the master's
    against the peers'.  Target: on (b), the master's whole step no slower than
    ecos's, with either path."""
    lines = []
    for key, unit in (("us", "wall"), ("cpu_us", "cpu")):
        for name, rows in (("(a)", a), ("(b)", b)):
            floor = rows.get(RAW)
            for path in (MASTER, MASTER_PY):
                m = rows.get(path)
                if not isinstance(m, dict):
                    continue
                parts = []
                for peer in PEERS:
                    p = rows.get(peer)
                    if isinstance(p, dict):
                        parts.append(f"{peer.split(',')[0]} {p[key]:.1f} us "
                                     f"(x{p[key] / m[key]:.2f})")
                over = (f"; overhead over the raw floor {m[key] - floor[key]:.1f} us"
                        if isinstance(floor, dict) else "")
                lines.append(f"{unit} {name} {path}: {m[key]:.1f} us/step whole step vs "
                             + (", ".join(parts) or "no peer ran") + over)
            if isinstance(floor, dict):
                for peer in PEERS:
                    p = rows.get(peer)
                    if isinstance(p, dict):
                        lines.append(f"{unit} {name} {peer}: overhead over the raw floor "
                                     f"{p[key] - floor[key]:.1f} us")
        ecos = b.get(PEERS[0])
        for path in (MASTER, MASTER_PY):
            m = b.get(path)
            if isinstance(m, dict) and isinstance(ecos, dict):
                lines.append(f"{unit}: target (b) {path}, whole step {m[key]:.1f} us <= "
                             f"ecos whole step {ecos[key]:.1f} us: "
                             f"{'MET' if m[key] <= ecos[key] else 'NOT MET'}")
    return "\n".join(lines)


def profile_master(s: Setup, n: int, top: int = 15) -> str:
    """cProfile of the master on case (b): the ``top`` functions by own time."""
    prof = cProfile.Profile()
    prof.enable()
    master_python_b(s, n)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


# ------------------------------------------------------------------ Fig. 6 profile
FIG6 = BENCH_DIR.parent / "scenarios" / "rascon2012_fig6.toml"


def _advance_fig6(scenario, profile: cProfile.Profile | None = None) -> float:
    """CPU seconds of one ``advance()`` over the whole run (set-up not timed)."""
    master = scenario.build_master()
    master.initialize()
    t0 = time.process_time()
    if profile is not None:
        profile.enable()
    master.advance()
    if profile is not None:
        profile.disable()
    dt = time.process_time() - t0
    master.terminate()
    return dt


def fig6_profile(repeat: int = 3, top: int = 14) -> tuple[float, str]:
    """The Fig. 6 base run's stepping (``Master.advance`` after ``initialize``).

    Parameters
    ----------
    repeat : int
        Unprofiled runs (the best is reported).
    top : int
        Functions listed.

    Returns
    -------
    tuple
        CPU µs per step unprofiled, and the profile's text (µs per step).
    """
    import cosim

    own = pathlib.Path(cosim.__file__).resolve().parents[1] / "scenarios" / FIG6.name
    scenario = cosim.load_scenario(own if own.exists() else FIG6)  # the revision's own file
    n = scenario.build_master().options.n_steps
    best = min(_advance_fig6(scenario) for _ in range(repeat))
    prof = cProfile.Profile()
    _advance_fig6(scenario, prof)
    stats = pstats.Stats(prof)
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:top]
    total = sum(v[2] for v in stats.stats.values())
    lines = [f"cosim from {pathlib.Path(cosim.__file__).parent}",
             f"unprofiled: {best / n * 1e6:.2f} us/step (CPU, best of {repeat}); "
             f"profiled: {total / n * 1e6:.1f} us/step",
             "  own us/step  share  cum us/step  calls/step  function"]
    for (file, line, name), (_, calls, own, cum, _) in rows:
        where = file.split("site-packages/")[-1]
        for root in (str(BENCH_DIR.parent) + "/", "/cosim-old/"):
            where = where.split(root)[-1]
        lines.append(f"  {own / n * 1e6:11.2f}  {own / total:5.0%}  {cum / n * 1e6:11.2f}  "
                     f"{calls / n:10.2f}  {where}:{line}({name})")
    groups: dict[str, float] = {}
    for (file, _, _), (_, _, own, _, _) in stats.stats.items():
        group = next((g for key, g in _FIG6_GROUPS if key in file), "other")
        groups[group] = groups.get(group, 0.0) + own
    lines.append("  by part (own time): " + ", ".join(
        f"{g} {t / total:.0%}" for g, t in sorted(groups.items(), key=lambda kv: -kv[1])))
    return best / n * 1e6, "\n".join(lines)


_FIG6_GROUPS = (("cosim/master", "master loop"), ("cosim/sources", "sources"),
                ("cosim/expression", "sources"), ("cosim/recording", "recorder"),
                ("cosim/fmu_component", "FMU component"), ("controllers/", "controller"),
                ("~", "numpy and builtins"))


def _fig6_against(ref: str, repeat: int, rounds: int = 3) -> None:
    """Alternate the Fig. 6 profile of this checkout and of ``git archive ref``."""
    import subprocess
    import sys

    root = BENCH_DIR.parent
    with tempfile.TemporaryDirectory() as tmp:
        old = pathlib.Path(tmp) / "cosim-old"
        old.mkdir()
        archive = subprocess.run(["git", "-C", str(root), "archive", ref], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        code = ("import sys, runpy; sys.path.insert(0, sys.argv[1]); "
                "f = runpy.run_path(sys.argv[2])['fig6_profile']; "
                "us, text = f(int(sys.argv[3])); print(text); print('US', us)")
        best = {ref: math.inf, "this checkout": math.inf}
        last = {}
        for _ in range(rounds):
            for label, path in ((ref, old), ("this checkout", root)):
                out = subprocess.run([sys.executable, "-c", code, str(path), __file__,
                                      str(repeat)], check=True, capture_output=True,
                                     text=True, cwd=str(root)).stdout
                text, us = out.rsplit("US ", 1)
                best[label] = min(best[label], float(us))
                last[label] = text
        for label in best:
            print(f"--- {label}\n{last[label]}")
        print(f"Fig. 6 stepping, CPU us/step, best of {rounds} x {repeat} alternating runs: "
              f"{ref} {best[ref]:.2f}, this checkout {best['this checkout']:.2f}, ratio "
              f"{best['this checkout'] / best[ref]:.2f}; load average "
              f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=2)
    parser.add_argument("--profile", action="store_true",
                        help="also print a cProfile of the master on case (b)")
    parser.add_argument("--fig6-profile", action="store_true",
                        help="only profile the Fig. 6 scenario's base run (per step)")
    parser.add_argument("--against", metavar="GITREF",
                        help="with --fig6-profile: alternate with this older version")
    args = parser.parse_args(argv)
    if args.fig6_profile:
        if args.against:
            _fig6_against(args.against, args.repeat)
        else:
            print(fig6_profile(args.repeat)[1])
        return
    n = round(args.stop / args.step)
    s = Setup(args.step, args.fmi_version)
    try:
        print(f"FMI {args.fmi_version}.0, H = {args.step:g} s, {n} steps, best of "
              f"{args.repeat}; us/step (wall) and cpu us of the stepping loop; run ms = "
              f"whole call; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
        a = run_case(0, s, n, args.repeat)
        print(_table("(a) TwoMassContact alone, u set every step", a))
        b = run_case(1, s, n, args.repeat)
        print(_table("(b) TwoMassContact + PDController closed loop", b))
        print(_verdict(a, b))
        if args.profile:
            print(profile_master(s, n))
    finally:
        s.close()


if __name__ == "__main__":
    main()
