"""Benchmark: a stiff Model Exchange FMU (Robertson's kinetics) in the master, with its
default integrator, against ``fmpy.simulate_fmu(solver="CVode")`` on the same FMU.

Run ``python bench/bench_stiff_me.py [--stop 100] [--step 0.1] [--rtol 1e-8]
[--repeat 3] [--fmi-version 2|3] [--methods BDF,RK45]``.  Not a test: the numbers
depend on the machine.  ``--non-stiff`` instead runs the plant ``TwoMassContact`` as
Model Exchange under a force set at every step (``3 sin(2 t_k) + 2`` N, 2 s at
``H = 1e-3``), with CVode (default options, and rtol 1e-10 / atol 1e-12), RK45 and
DOP853, against its Co-Simulation interface (embedded solver, rtol 1e-8): CPU time and
the largest difference of ``x2``.

The FMU is ``tests/master/models/Robertson`` (``y1' = -k1 y1 + k3 y2 y3``, ``y2' = k1 y1
- k3 y2 y3 - k2 y2^2``, ``y3' = k2 y2^2``, k = 0.04, 3e7, 1e4; ``y2`` declares nominal
1e-5), built with the project's toolchain into the FMU cache.

Contenders, each over ``[0, stop]`` with outputs every ``step``:

- the master: ``Master([MEComponent("r", fmu)], ...)``, the default integrator (CVode,
  ``rtol`` 1e-8, ``atol`` 1e-10 times each state's nominal) unless ``--rtol`` is given
  (then ``rtol`` and ``atol = rtol``: fmpy's absolute tolerance, ``rtol`` times the
  nominal);
- ``fmpy.simulate_fmu(fmi_type="ModelExchange", solver="CVode",
  relative_tolerance=rtol, output_interval=step)`` (its absolute tolerance is ``rtol``
  times each state's nominal);
- with ``--methods``: the master with other integrators (scipy's, restarted at every
  communication step), once each.

Timed: the whole call (reading the model description, unzipping, instantiating,
integrating, recording), best of ``--repeat`` runs alternating between the contenders:
wall time and the process's CPU time.  Differences: per signal ``max |y - y_ref| / max
|y_ref|`` on the grid, against fmpy's result and against scipy's Radau at rtol 1e-11
(the truth here).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fmpy  # noqa: E402

from cosim.fmi.fmu_me import MEComponent, default_method  # noqa: E402
from cosim.master import Master, MasterOptions  # noqa: E402
from fmus.build import build_cached  # noqa: E402

MODEL = ROOT / "tests" / "master" / "models" / "Robertson"
SIGNALS = ("y1", "y2", "y3")
K1, K2, K3 = 0.04, 3.0e7, 1.0e4


def robertson(t, y):
    return [-K1 * y[0] + K3 * y[1] * y[2], K1 * y[0] - K3 * y[1] * y[2] - K2 * y[1] ** 2,
            K2 * y[1] ** 2]


def jacobian(t, y):
    return [[-K1, K3 * y[2], K3 * y[1]], [K1, -K3 * y[2] - 2 * K2 * y[1], -K3 * y[1]],
            [0.0, 2 * K2 * y[1], 0.0]]


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def run_master(fmu, stop, step, integrator):
    plant = MEComponent("r", fmu, integrator=integrator)
    r = Master([plant], [], MasterOptions(stop=stop, step=step)).run()
    return r["time"], np.column_stack([r[f"r.{s}"] for s in SIGNALS])


def run_fmpy(fmu, stop, step, rtol):
    r = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode", stop_time=stop,
                          output_interval=step, relative_tolerance=rtol,
                          output=list(SIGNALS))
    # rows at the output grid (fmpy adds none here: no events)
    return r["time"], np.column_stack([r[s] for s in SIGNALS])


def non_stiff(repeat: int) -> None:
    """The plant as Model Exchange under a per-step input (see the module docstring)."""
    from cosim.components.sources import Expression
    from cosim.fmi.fmu_component import FMUComponent
    from cosim.master import Connection
    from fmus.build import locate

    plant = locate("TwoMassContact", 2)

    def run(make):
        best, result = np.inf, None
        for _ in range(repeat):
            src = Expression("src", expression="3*sin(2*t) + 2")
            c = time.process_time()
            result = Master([src, make()], [Connection("src", "y", "m", "u")],
                            MasterOptions(stop=2.0, step=1e-3, compiled=False)).run()
            best = min(best, time.process_time() - c)
        return result, best

    cs, cpu_cs = run(lambda: FMUComponent("m", plant))
    print(f"TwoMassContact, u_k = 3 sin(2 t_k) + 2, 2 s at H = 1e-3; load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'integrator':36s} {'cpu s':>8s} {'max |x2 - x2_CS| m':>20s}")
    print(f"{'Co-Simulation (embedded DP5)':36s} {cpu_cs:8.3f} {0.0:20.1e}")
    for label, opts in (("CVode (default)", {}), ("CVode rtol 1e-10 atol 1e-12",
                                                   {"rtol": 1e-10, "atol": 1e-12}),
                        ("RK45", {"method": "RK45"}), ("DOP853", {"method": "DOP853"})):
        r, cpu = run(lambda o=opts: MEComponent("m", plant, integrator=o))
        print(f"{label:36s} {cpu:8.3f} {np.abs(r['m.x2'] - cs['m.x2']).max():20.1e}")


def differences(y, ref):
    return np.abs(y - ref).max(axis=0) / np.abs(ref).max(axis=0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stop", type=float, default=100.0)
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--rtol", type=float, default=None,
                    help="both tools' relative tolerance (default: the master's default "
                         "integrator options, fmpy at rtol 1e-8)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fmi-version", type=int, default=2, choices=(2, 3))
    ap.add_argument("--methods", default="",
                    help="comma-separated other integrators of the master to time once")
    ap.add_argument("--non-stiff", action="store_true",
                    help="the plant TwoMassContact under a per-step input instead")
    a = ap.parse_args(argv)
    if a.non_stiff:
        non_stiff(a.repeat)
        return
    fmu = build_cached(MODEL, a.fmi_version)
    rtol = 1e-8 if a.rtol is None else a.rtol
    integrator = {} if a.rtol is None else {"rtol": a.rtol, "atol": a.rtol}
    print(f"Robertson ME, FMI {a.fmi_version}, [0, {a.stop:g}] s, outputs every {a.step:g} s; "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"master: {default_method()} {integrator or '(default options)'}; "
          f"fmpy: CVode rtol {rtol:g}")
    best = {"master": (np.inf, np.inf), "fmpy": (np.inf, np.inf)}
    results = {}
    for _ in range(a.repeat):
        for name, fn in (("master", lambda: run_master(fmu, a.stop, a.step, integrator)),
                         ("fmpy", lambda: run_fmpy(fmu, a.stop, a.step, rtol))):
            results[name], wall, cpu = timed(fn)
            best[name] = (min(best[name][0], wall), min(best[name][1], cpu))
    t_m, y_m = results["master"]
    t_f, y_f = results["fmpy"]
    assert np.allclose(t_m, t_f, rtol=0, atol=1e-9 * a.stop), "the grids differ"
    ref = solve_ivp(robertson, (0.0, a.stop), [1.0, 0.0, 0.0], method="Radau", rtol=1e-11,
                    atol=[1e-15, 1e-20, 1e-15], t_eval=t_m, jac=jacobian).y.T
    print(f"{'contender':28s} {'wall s':>8s} {'cpu s':>8s} {'cpu / fmpy':>10s} "
          f"{'max rel diff vs fmpy':>22s} {'vs Radau':>10s}")
    for name in ("master", "fmpy"):
        wall, cpu = best[name]
        y = results[name][1]
        vs_fmpy = differences(y, y_f).max() if name == "master" else 0.0
        print(f"{name:28s} {wall:8.3f} {cpu:8.3f} {cpu / best['fmpy'][1]:10.2f} "
              f"{vs_fmpy:22.2e} {differences(y, ref).max():10.2e}")
    for method in filter(None, a.methods.split(",")):
        (t, y), wall, cpu = timed(lambda m=method: run_master(
            fmu, a.stop, a.step, {**integrator, "method": m}))
        print(f"{'master, ' + method:28s} {wall:8.3f} {cpu:8.3f} {cpu / best['fmpy'][1]:10.2f} "
              f"{differences(y, y_f).max():22.2e} {differences(y, ref).max():10.2e}")


if __name__ == "__main__":
    main()
