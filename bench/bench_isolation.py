"""Benchmark: the cost of process isolation per communication step.

Run ``python bench/bench_isolation.py [--stop 2.0] [--step 1e-3] [--repeat 3]
[--fmi-version 2|3]``.  Not a test: the numbers depend on the machine and its load.

The TwoMassContact plant driven by ``u = 3 sin(2 t) + 2`` through the master
(``Master.run``), once in process (``FMUComponent``) and once in a child process
(``cosim.isolation.ProcessIsolated``: one pipe round trip per step, the outputs
returning with the step's reply).  The repeats alternate between the two, best of
``--repeat``; set-up (fork, load, instantiate) is timed apart.  Printed: microseconds
per step (wall and CPU of this process), the added cost per step and the ratio.
"""

from __future__ import annotations

import argparse
import os
import time

from cosim.fmu_component import FMUComponent
from cosim.isolation import ProcessIsolated
from cosim.master import Connection, Master, MasterOptions
from cosim.sources import Expression
from fmus.build import locate


def _master(path, isolated: bool, stop: float, step: float) -> Master:
    plant = FMUComponent("plant", path)
    if isolated:
        plant = ProcessIsolated(plant)
    return Master([Expression("src", expression="3*sin(2*t) + 2"), plant],
                  [Connection("src", "y", "plant", "u")], MasterOptions(stop=stop, step=step))


def _time_once(path, isolated, stop, step):
    m = _master(path, isolated, stop, step)
    t0 = time.perf_counter()
    m.initialize()
    t1, c1 = time.perf_counter(), time.process_time()
    m.advance()
    t2, c2 = time.perf_counter(), time.process_time()
    result = m.result()
    m.terminate()
    return t1 - t0, t2 - t1, c2 - c1, float(result["plant.x2"][-1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stop", type=float, default=2.0)
    p.add_argument("--step", type=float, default=1e-3)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--fmi-version", type=int, default=2, choices=(2, 3))
    args = p.parse_args(argv)
    path = locate("TwoMassContact", args.fmi_version)
    n = int(round(args.stop / args.step))
    best = {False: None, True: None}
    for _ in range(args.repeat):
        for isolated in (False, True):
            r = _time_once(path, isolated, args.stop, args.step)
            if best[isolated] is None or r[1] < best[isolated][1]:
                best[isolated] = r
    print(f"TwoMassContact FMI {args.fmi_version}, {n} steps of {args.step:g} s, best of "
          f"{args.repeat}; load average {os.getloadavg()[0]:.2f}")
    for isolated in (False, True):
        setup, wall, cpu, x2 = best[isolated]
        label = "isolated (child process)" if isolated else "in process"
        print(f"  {label:26s} {1e6 * wall / n:8.1f} us/step wall, {1e6 * cpu / n:8.1f} us/step "
              f"cpu (this process), set-up {1e3 * setup:7.1f} ms, final x2 = {x2:.12g}")
    base, iso = best[False][1], best[True][1]
    print(f"  isolation adds {1e6 * (iso - base) / n:.1f} us/step (ratio {iso / base:.2f})")


if __name__ == "__main__":
    main()
