"""Benchmark: the cost of process isolation per communication step, old against new.

Run ``python bench/bench_isolation.py [--stop 2.0] [--step 1e-3] [--repeat 5]
[--calls 5000] [--fmi-version 2|3] [--against REV] [--load N]``.  Not a test: the
numbers depend on the machine and its load.

The TwoMassContact plant (``fmus.build.locate``) driven by ``u = 3 sin(2 t) + 2``
through the master (``Master.run``) five ways, side by side in this one process:

- ``in process``: the ``FMUComponent`` itself;
- ``adaptive (default)``: ``cosim.fmi.isolation.ProcessIsolated`` of this tree
  (shared-memory vectors, a pipe that only wakes the other side), its default spin
  policy (``cosim.fmi.isolation_spin.AdaptiveSpin``: spin while it pays);
- ``spin 0``: the same with ``spin=0`` (always block, two wake-ups per round trip);
- ``spin 100us``: the same with ``spin=1e-4`` (a fixed spin-then-block window);
- ``old REV``: ``ProcessIsolated`` of git revision ``REV`` (default ``115ea41``, a
  pickled ``multiprocessing`` pipe), its ``cosim/fmi/isolation.py`` exported with
  ``git archive`` (``bench/old_code.py``, ``import_module_at``) and imported as
  ``cosim._isolation_old`` (its relative imports are this tree's modules, by their
  current names).

The repeats alternate between the five, best of ``--repeat``; set-up (fork, load,
instantiate) is timed apart.  Printed per contender: microseconds per step (wall, and
CPU of this process), the set-up, the final ``x2`` (the same for all).  Then the
round trip alone, out of the master: ``set_inputs`` + ``step`` + ``evaluate_into`` on
the component, ``--calls`` times.  Last the added cost per step of each isolation over
the in-process plant, and what the adaptive policy of the parent did in the round
trips (waits spun and answered, spun then blocked, blocked without spinning).

``--load N`` starts ``N`` busy-loop processes (``python -c "while 1: pass"``) before
the first run and stops them at the end, to show each channel on a machine whose cores
are taken.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from cosim.components.sources import Expression
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.isolation import ProcessIsolated
from cosim.master import Connection, Master, MasterOptions
from fmus.build import locate

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from old_code import import_module_at  # noqa: E402

OLD_REVISION = "115ea41"


def load_old_isolation(rev: str, tmp: pathlib.Path):
    """``ProcessIsolated`` of revision ``rev``, imported as ``cosim._isolation_old``."""
    return import_module_at(rev, "cosim.fmi.isolation", "cosim._isolation_old",
                            tmp).ProcessIsolated


def _master(plant, stop: float, step: float) -> Master:
    return Master([Expression("src", expression="3*sin(2*t) + 2"), plant],
                  [Connection("src", "y", "plant", "u")], MasterOptions(stop=stop, step=step))


def time_run(make, path, stop, step):
    """(set-up s, advance wall s, advance CPU s, final x2) of one run."""
    plant = make(FMUComponent("plant", path))
    m = _master(plant, stop, step)
    t0 = time.perf_counter()
    m.initialize()
    t1, c1 = time.perf_counter(), time.process_time()
    m.advance()
    t2, c2 = time.perf_counter(), time.process_time()
    result = m.result()
    m.terminate()
    return t1 - t0, t2 - t1, c2 - c1, float(result["plant.x2"][-1])


def time_round_trips(make, path, calls: int, step: float):
    """(wall s, CPU s, the parent's spin policy or None) of ``calls`` set_inputs + step
    + evaluate_into on the plant."""
    plant = make(FMUComponent("plant", path))
    plant.setup(0.0)
    try:
        u = np.array([2.0, 0, 0, 0, 0])[:len(plant.input_names)]
        out = np.zeros(len(plant.output_names))
        t = 0.0
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(calls):
            plant.set_inputs(u)
            plant.step(t, step)
            plant.evaluate_into(out)
            t += step
        return (time.perf_counter() - w0, time.process_time() - c0,
                getattr(plant, "_policy", None))
    finally:
        plant.terminate()


def start_load(n: int) -> list[subprocess.Popen]:
    """``n`` busy-loop processes (stopped by :func:`stop_load`)."""
    return [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(n)]


def stop_load(processes: list[subprocess.Popen]) -> None:
    """Kill and reap the busy loops of :func:`start_load`."""
    for p in processes:
        p.kill()
    for p in processes:
        p.wait()


def policy_counts(policy) -> str:
    """What an adaptive policy did, in words ("" for the others)."""
    if not hasattr(policy, "hits"):
        return ""
    return (f" [parent waits: {policy.hits} spun and answered, {policy.misses} spun then "
            f"blocked, {policy.blocked} blocked]")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stop", type=float, default=2.0)
    p.add_argument("--step", type=float, default=1e-3)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--calls", type=int, default=5000)
    p.add_argument("--fmi-version", type=int, default=2, choices=(2, 3))
    p.add_argument("--against", default=OLD_REVISION,
                   help="git revision of the old ProcessIsolated (default %(default)s)")
    p.add_argument("--load", type=int, default=0,
                   help="busy-loop processes run meanwhile (default %(default)s)")
    args = p.parse_args(argv)
    path = locate("TwoMassContact", args.fmi_version)
    n = int(round(args.stop / args.step))
    load = start_load(args.load)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            old = load_old_isolation(args.against, pathlib.Path(tmp))
            contenders = {"in process": lambda c: c,
                          "adaptive (default)": ProcessIsolated,
                          "spin 0": lambda c: ProcessIsolated(c, spin=0),
                          "spin 100us": lambda c: ProcessIsolated(c, spin=1e-4),
                          f"old {args.against}": old}
            best: dict[str, tuple] = {}
            trips: dict[str, tuple] = {}
            for _ in range(args.repeat):
                for label, make in contenders.items():
                    r = time_run(make, path, args.stop, args.step)
                    if label not in best or r[1] < best[label][1]:
                        best[label] = r
                    rt = time_round_trips(make, path, args.calls, args.step)
                    if label not in trips or rt[0] < trips[label][0]:
                        trips[label] = rt
        load_average = os.getloadavg()[0]
    finally:
        stop_load(load)
    print(f"TwoMassContact FMI {args.fmi_version}, {n} steps of {args.step:g} s, best of "
          f"{args.repeat}; {args.load} busy loops, load average {load_average:.2f}, "
          f"{len(os.sched_getaffinity(0))} cores")
    for label, (setup, wall, cpu, x2) in best.items():
        print(f"  {label:24s} {1e6 * wall / n:8.1f} us/step wall, {1e6 * cpu / n:7.1f} us/step "
              f"cpu (this process), set-up {1e3 * setup:7.1f} ms, final x2 = {x2:.12g}")
    print(f"round trip alone (set_inputs + step + evaluate_into, {args.calls} calls):")
    for label, (wall, cpu, policy) in trips.items():
        print(f"  {label:24s} {1e6 * wall / args.calls:8.1f} us/call wall, "
              f"{1e6 * cpu / args.calls:7.1f} us/call cpu (this process)"
              f"{policy_counts(policy)}")
    base_label, *isolated = contenders
    base, rt_base = best[base_label][1], trips[base_label][0]
    for label in isolated:
        print(f"  {label:24s} adds {1e6 * (best[label][1] - base) / n:7.1f} us/step "
              f"(run {best[label][1] / base:.2f} x in process), the round trip "
              f"{1e6 * (trips[label][0] - rt_base) / args.calls:7.1f} us/call")


if __name__ == "__main__":
    main()
