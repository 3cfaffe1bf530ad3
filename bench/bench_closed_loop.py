"""Benchmark: the master's closed loop against its compiled limit and the FMU's own work.

Run ``python bench/bench_closed_loop.py [--repeat 5] [--plant-substeps 2,10] [--against REV]
[--profile]`` (needs numba, a dependency of the package).  Not a test: the numbers depend
on the machine.

For the Fig. 6 scenario (``scenarios/rascon2012_fig6.toml``, base variant: classical
SMC, disturbed, H = 1e-3 s, 25 s) and the Fig. 4 scenario (``rascon2012_fig4.toml``:
SMC + H-infinity output feedback, the filter integrated over every sample), in one
process, the repetitions going round robin over the contenders:

- **master** (the compiled loop, ``simulation.compiled = true``: the FMU's C functions
  and the controller's kernel called from one numba function, :mod:`cosim.master.compiled`)
  and **master, interpreted engine** (``simulation.compiled = false``):
  ``cosim.load_scenario(...).build_master()`` then ``Master.run()`` (timed:
  initialization, the 25,000 steps with recording, termination; building the components,
  e.g. the H-infinity design, is printed apart as ``build ms``);
- **compiled**: :func:`closed_loop_reference.simulate`, the same loop in one numba
  function, with each of ``--plant-substeps`` RK4 sub-steps of the plant per step
  (default 2: within 1e-8 m of the master's q6 (the FMU integrates to rel_tol 1e-8), and
  10, finer than the FMU needs); the disturbances tabulated beforehand, untimed;
- **master, old controllers** (with ``--against REV``): the same master with the
  ``controllers`` package of git revision ``REV`` (``bench/old_code.py``);
- **floor**: the plant FMU alone driven by a raw ctypes loop (set the inputs the master
  sets, ``doStep``, read the 8 outputs), fed the master's recorded ``u`` and the
  disturbances, so that its solver does the work it did in the closed loop: what any
  Python driver of this FMU must spend; **floor, compiled**: the same calls from a numba
  loop through the functions' C pointers (as the compiled master loop): the FMU's own
  work.

Printed per figure: median (and best) µs per step of each, the ratio master / compiled,
master minus floor, and the largest difference between the master's ``ctrl.q6`` and the
compiled loop's (and between the compiled loop with ``n`` and ``4n`` plant sub-steps: the
reference's own error).  CPU times are printed too (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys

import numpy as np

BENCH_DIR = pathlib.Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))
sys.path.insert(0, str(ROOT))

import closed_loop_reference as ref  # noqa: E402
from bench_master import OUTPUTS, _Clock, _FmpySlave  # noqa: E402

FIGURES = {"6": ("rascon2012_fig6.toml", "Fig. 6 (SMC, disturbed)"),
           "4": ("rascon2012_fig4.toml", "Fig. 4 (SMC + H-inf output feedback)")}


class _Plant(_FmpySlave):
    """The plant FMU through fmpy's low-level API, with parameters set at initialization
    (``_FmpySlave`` of bench_master.py initializes with the defaults)."""

    def __init__(self, path: pathlib.Path, parameters: dict) -> None:  # noqa: D107
        import tempfile

        import fmpy
        from fmpy.fmi2 import FMU2Slave

        md = fmpy.read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        self.v3 = False
        self._dir = tempfile.mkdtemp(prefix="bench-loop-")
        fmpy.extract(str(path), self._dir)
        self.fmu = fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                                   modelIdentifier=md.coSimulation.modelIdentifier,
                                   instanceName="plant")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for name, value in parameters.items():
            if types[name] == "Integer":
                fmu.setInteger([self.vr[name]], [int(value)])
            else:
                fmu.setReal([self.vr[name]], [float(value)])
        fmu.exitInitializationMode()


class Case:
    """One figure: its scenario, the compiled loop's set-up, the measurements so far."""

    def __init__(self, fig: str, plant_substeps: tuple[int, ...], against: str | None) -> None:
        import cosim

        file, self.title = FIGURES[fig]
        self.scenario = cosim.load_scenario(ROOT / "scenarios" / file)
        self.old_scenario = None
        if against is not None:  # the same scenario with the controller class of `against`
            target = {c.name: c for c in self.scenario.spec.components}["ctrl"].target
            self.old_scenario = self.scenario.with_overrides(
                {"components.ctrl.class": "controllers_old." + target.split(".", 1)[1]})
        self.setup = ref.setup_from_scenario(self.scenario)
        self.n = self.setup.steps
        self.plant_substeps = plant_substeps
        self.compiled = [f"compiled x{n}" for n in plant_substeps]
        old = ("master, old controllers",) if against is not None else ()
        self.times: dict[str, list[tuple[float, float]]] = {
            k: [] for k in ("master", "master, interpreted engine", *old, *self.compiled, "floor",
                            "floor, compiled")}
        self.loops = {True: self.scenario.with_overrides({"simulation.compiled": True}),
                      False: self.scenario.with_overrides({"simulation.compiled": False})}
        self.build_ms: list[float] = []
        self.master_q6 = self.master_u = None
        self.compiled_q6: dict[int, np.ndarray] = {}
        ref.simulate(self.setup, plant_substeps[0])  # compile (or load numba's cache)

    def run_master(self) -> None:
        for compiled, key in ((True, "master"), (False, "master, interpreted engine")):
            clock = _Clock()
            master = self.loops[compiled].build_master()
            if compiled:
                self.build_ms.append(clock.stop()[0] * 1e3)
            clock = _Clock()
            master.initialize()
            master.advance()
            master.terminate()
            self.times[key].append(clock.stop())
            result = master.result()
            if result.status != "ok":
                raise RuntimeError(f"{self.title}: {key} run {result.status}: {result.message}")
            if master._stepper is None or master._stepper.interpreted is compiled:
                raise RuntimeError(f"{self.title}: {key}: the other engine ran")
            if compiled:
                self.master_q6 = np.array(result["ctrl.q6"])
                self.master_u = np.array(result["ctrl.u"])
            else:
                self.python_dq6 = float(np.max(np.abs(np.array(result["ctrl.q6"])
                                                      - self.master_q6)))
        if self.old_scenario is not None:
            master = self.old_scenario.build_master()
            clock = _Clock()
            old = master.run()
            self.times["master, old controllers"].append(clock.stop())
            self.old_dq6 = float(np.max(np.abs(np.array(old["ctrl.q6"]) - self.master_q6)))

    def run_compiled(self) -> None:
        for n, key in zip(self.plant_substeps, self.compiled, strict=True):
            clock = _Clock()
            self.compiled_q6[n], _ = ref.simulate(self.setup, n)
            self.times[key].append(clock.stop())

    def run_floor(self) -> None:
        """Raw ctypes loop over the plant FMU, fed the master's u and the disturbances;
        then the same from a numba loop (the FMU's own work, no Python per step)."""
        spec = {c.name: c for c in self.scenario.spec.components}["plant"]
        from fmus.build import locate

        path = pathlib.Path(locate("TwoMassContact", 2))
        plant = _Plant(path, dict(spec.parameters))
        inputs = ["u"] + [c.dst_port for c in self.scenario.spec.connections
                          if c.dst == "plant" and c.dst_port != "u"]
        cols = [int(name[1]) - 1 for name in inputs[1:]]
        u, set_u, y, get_y, step = plant.raw(tuple(inputs), OUTPUTS)
        w = self.setup.disturbances
        U = self.master_u
        h, n = self.setup.step, self.n
        rec = np.empty((n, len(OUTPUTS)))
        for k in range(n):
            u[0] = U[k]
            for i, col in enumerate(cols, 1):
                u[i] = w[k, col]
            set_u()
            step(k * h, h)
            get_y()
            rec[k] = y
            if k == 0:
                clock = _Clock()
        wall, cpu = clock.stop()
        plant.close()
        self.times["floor"].append((wall * n / (n - 1), cpu * n / (n - 1)))
        self.floor_x2 = rec[:, 1]
        plant = _Plant(path, dict(spec.parameters))
        U_w = np.ascontiguousarray(np.column_stack([U[:n]] + [w[:n, c] for c in cols]))
        x2, (wall, cpu) = _compiled_floor(plant, tuple(inputs), U_w, h)
        plant.close()
        self.times["floor, compiled"].append((wall, cpu))
        self.compiled_floor_x2 = x2

    def us(self, who: str, cpu: bool = False, best: bool = False) -> float:
        """Median (or best) µs per step."""
        values = [t[1 if cpu else 0] / self.n * 1e6 for t in self.times[who]]
        return min(values) if best else statistics.median(values)

    def report(self) -> str:
        m, f = self.us("master"), self.us("floor")
        mc, fc = self.us("master", cpu=True), self.us("floor", cpu=True)
        xd2 = self.setup.ctrl[1]
        lines = [
            f"{self.title}: {self.n} steps of {self.setup.step:g} s, "
            f"{len(self.times['master'])} runs each (median; best)",
            f"  {'':30s} {'us/step':>8s} {'best':>7s} {'cpu us':>7s} {'run ms':>7s} "
            f"{'master/this':>11s} {'cpu':>6s}  max|dq6| vs master",
        ]
        for key in self.times:
            label = {"master": "master, compiled loop", "floor": "floor (FMU, raw ctypes)"}.get(
                key, key.replace("compiled x", "compiled, RK4 x"))
            if key == "master":
                dq6 = "-"
            elif key == "master, interpreted engine":
                dq6 = f"{self.python_dq6:.2g} m"
            elif key == "master, old controllers":
                dq6 = f"{self.old_dq6:.2g} m"
            elif key == "floor":
                dq6 = f"{np.max(np.abs(self.floor_x2 - xd2 - self.master_q6[1:])):.2g} m (replay)"
            elif key == "floor, compiled":
                dq6 = (f"{np.max(np.abs(self.compiled_floor_x2 - xd2 - self.master_q6[1:])):.2g}"
                       f" m (replay)")
            else:
                n = self.plant_substeps[self.compiled.index(key)]
                dq6 = f"{np.max(np.abs(self.compiled_q6[n] - self.master_q6)):.2g} m"
            lines.append(f"  {label:30s} {self.us(key):8.2f} {self.us(key, best=True):7.2f} "
                         f"{self.us(key, cpu=True):7.2f} {self.us(key) * self.n / 1e3:7.1f} "
                         f"{m / self.us(key):11.2f} {mc / self.us(key, cpu=True):6.2f}  {dq6}")
        n0 = self.plant_substeps[0]
        fine, _ = ref.simulate(self.setup, 4 * n0)
        own = float(np.max(np.abs(fine - self.compiled_q6[n0])))
        lines += [
            f"  master build (components, design): {statistics.median(self.build_ms):.1f} ms;"
            f"  master - floor: {m - f:.2f} us/step (cpu {mc - fc:.2f}); master - compiled "
            f"floor: {m - self.us('floor, compiled'):.2f} us/step "
            f"(cpu {mc - self.us('floor, compiled', cpu=True):.2f})",
            f"  max |q6| = {np.max(np.abs(self.master_q6)):.3g} m;  compiled x{n0} vs "
            f"x{4 * n0} (its own error): {own:.2g} m",
        ]
        return "\n".join(lines)


def _compiled_floor(plant: _Plant, inputs: tuple[str, ...], U: np.ndarray, h: float):
    """The plant FMU stepped from one numba loop calling fmi2SetReal / fmi2DoStep /
    fmi2GetReal through their addresses (``call_c``, as the master's compiled loop), fed
    the rows of ``U``: x2 after each step and (wall, cpu) of the loop."""
    import ctypes

    dll = plant.fmu.dll
    address = lambda f: ctypes.cast(f, ctypes.c_void_p).value  # noqa: E731
    functions = np.array([address(f) for f in (dll.fmi2SetReal, dll.fmi2DoStep,
                                                dll.fmi2GetReal)], dtype=np.uint64)
    vin = np.array([plant.vr[n] for n in inputs], dtype=np.uint32)
    vout = np.array([plant.vr[n] for n in OUTPUTS], dtype=np.uint32)
    inst = np.uintp(address(plant.fmu.component))
    rec = np.zeros((len(U), len(OUTPUTS)))
    global _FLOOR, call_c
    if _FLOOR is None:
        from cosim.components.kernel import compile_function
        from cosim.master.compiled_points import call_c

        _FLOOR = compile_function(_floor_loop)
    clock = _Clock()
    done = _FLOOR(functions, inst, vin, vout, U, h, rec)
    wall, cpu = clock.stop()
    if done != len(U):
        raise RuntimeError(f"the compiled floor's doStep failed at step {done}")
    return rec[:, 1], (wall, cpu)


def _floor_loop(functions, inst, vin, vout, U, h, rec):
    """Set row ``k`` of ``U``, doStep from ``k*h``, outputs into ``rec[k]``; the steps
    done (compiled by numba; ``call_c`` is set when it is compiled)."""
    for k in range(U.shape[0]):
        call_c(functions[0], (inst, vin.ctypes.data, np.uintp(vin.size), U[k].ctypes.data))
        if call_c(functions[1], (inst, k * h, h, np.int32(1))) > 1:
            return k
        call_c(functions[2], (inst, vout.ctypes.data, np.uintp(vout.size), rec[k].ctypes.data))
    return U.shape[0]


_FLOOR = call_c = None


PROFILE_DRIVER = r"""
import cProfile, io, pstats, sys, time
import cosim
GROUPS = (("/controllers/", "controllers"), ("/cosim/master.py", "master (its own code)"),
          ("/cosim/master/", "master (its own code)"),
          ("/cosim/sources.py", "sources"), ("/cosim/expression.py", "sources"),
          ("<expression", "sources"), ("/cosim/fmu_component.py", "FMU component + FMU"),
          ("/cosim/recording.py", "recording"))
def group(file):
    return next((g for pattern, g in GROUPS if pattern in file), "other")
scenario = cosim.load_scenario(sys.argv[1])
if len(sys.argv) > 3:  # the loop: simulation.compiled = true / false
    scenario = scenario.with_overrides({"simulation.compiled": sys.argv[3] == "true"})
scenario.build_master().run()  # warm: FMU unpacked, numba compiled or loaded
prof = cProfile.Profile(time.process_time)  # CPU time: less disturbed by other processes
prof.enable()
master = scenario.build_master()
master.run()
prof.disable()
steps = round((scenario.spec.options.stop - scenario.spec.options.start)
              / scenario.spec.options.step)
stats = pstats.Stats(prof)
by_group = {}
for (file, line, name), (cc, nc, tt, ct, callers) in stats.stats.items():
    if file == "~" and callers:  # a builtin: its time goes to the groups of its callers
        for (cfile, _, _), (_, _, ctt, _) in callers.items():
            by_group[group(cfile)] = by_group.get(group(cfile), 0.0) + ctt
    else:
        by_group[group(file)] = by_group.get(group(file), 0.0) + tt
total = sum(by_group.values())
print(f"{steps} steps, {total:.3f} s CPU under the profiler = {total / steps * 1e6:.2f} us/step;"
      " own time by part (builtins and numpy calls counted to their callers):")
for g, t in sorted(by_group.items(), key=lambda kv: -kv[1]):
    print(f"  {g:28s} {t / steps * 1e6:7.2f} us/step  {100 * t / total:5.1f} %")
out = io.StringIO()
stats.stream = out
stats.sort_stats("tottime").print_stats(int(sys.argv[2]))
print(out.getvalue())
"""


def profile(case: Case, top: int, tree: pathlib.Path = ROOT, loop: str | None = None) -> str:
    """cProfile (CPU time) of one master run (build + run) of ``case`` with the code of
    ``tree`` (a separate process, ``PYTHONPATH=tree``; ``loop`` ``"true"`` / ``"false"``:
    ``simulation.compiled``): the ``top`` entries by own time."""
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(tree)}
    file = pathlib.Path(case.scenario.file).relative_to(ROOT)  # the tree's own copy
    proc = subprocess.run([sys.executable, "-c", PROFILE_DRIVER, str(file), str(top),
                           *([loop] if loop else [])],
                          cwd=tree, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        return f"profile failed:\n{proc.stderr[-2000:]}"
    return proc.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs of each contender")
    parser.add_argument("--plant-substeps", default="2,10",
                        help="RK4 sub-steps of the plant per step in the compiled loop "
                             "(comma-separated: one reference each)")
    parser.add_argument("--figures", default="6,4", help="comma-separated: 6, 4")
    parser.add_argument("--profile", action="store_true",
                        help="also print a cProfile of one master run of each figure "
                             "(with --against: of that revision's code too)")
    parser.add_argument("--top", type=int, default=15, help="profile entries")
    parser.add_argument("--against", metavar="REV", default=None,
                        help="also run the master with the controllers of this git revision "
                             "(bench/old_code.py), side by side")
    args = parser.parse_args(argv)
    if not ref.available():
        print("the compiled reference needs numba: pip install -e .", file=sys.stderr)
        return 2
    from controllers.filter_kernel import compiled_kernel

    substeps = tuple(int(n) for n in args.plant_substeps.split(","))
    if args.against:
        import tempfile

        from old_code import export_revision, import_package_as

        tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench-loop-"))
        export_revision(args.against, tmp, ("controllers",))
        import_package_as(tmp, "controllers", "controllers_old")
    cases = [Case(f.strip(), substeps, args.against) for f in args.figures.split(",")]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; controllers' "
          f"filter kernel: {'numba' if compiled_kernel() else 'numpy'}", flush=True)
    for k in range(args.repeat + 1):  # a first round untimed: numba's caches loaded
        for case in cases:
            case.run_master()
            case.run_compiled()
            case.run_floor()
            if k == 0:
                for times in case.times.values():
                    times.clear()
                case.build_ms.clear()
    for case in cases:
        print(case.report())
    print(f"load average {os.getloadavg()[0]:.2f}")
    if args.profile:
        trees = {"this tree, compiled loop": (ROOT, "true"),
                 "this tree, interpreted engine": (ROOT, "false")}
        if args.against:
            export_revision(args.against, tmp / "tree")
            trees = {args.against: (tmp / "tree", None), **trees}
        for case in cases:
            for name, (tree, loop) in trees.items():
                print(f"--- profile of one master run, {case.title}, code of {name}")
                print(profile(case, args.top, tree, loop))
    return 0


if __name__ == "__main__":
    sys.exit(main())
