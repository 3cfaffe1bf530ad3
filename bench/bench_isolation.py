"""Benchmark: the cost of process isolation per communication step, old against new.

Run ``python bench/bench_isolation.py [--stop 2.0] [--step 1e-3] [--repeat 5]
[--fmi-version 2|3] [--against REV]``.  Not a test: the numbers depend on the machine
and its load.

The TwoMassContact plant (``fmus.build.locate``) driven by ``u = 3 sin(2 t) + 2``
through the master (``Master.run``) four ways, side by side in this one process:

- ``in process``: the ``FMUComponent`` itself;
- ``isolated (new)``: ``cosim.isolation.ProcessIsolated`` of this tree (shared-memory
  vectors, one byte each way through a pipe);
- ``isolated (new, spin 100us)``: the same with ``spin=1e-4`` (spin-then-block);
- ``isolated (old)``: ``ProcessIsolated`` of git revision ``REV`` (default ``115ea41``,
  a pickled ``multiprocessing`` pipe), its ``cosim/isolation.py`` exported with
  ``git archive`` (``bench/old_code.py``) and imported as ``cosim._isolation_old`` (its
  relative imports are this tree's modules).

The repeats alternate between the four, best of ``--repeat``; set-up (fork, load,
instantiate) is timed apart.  Printed per contender: microseconds per step (wall, and
CPU of this process), the set-up, the final ``x2`` (the same for all).  Then the
round trip alone, out of the master: ``set_inputs`` + ``step`` + ``evaluate_into`` on
the component, ``--calls`` times.  Last the added cost per step of each isolation over
the in-process plant and the ratio old / new of those added costs.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

from cosim.fmu_component import FMUComponent
from cosim.isolation import ProcessIsolated
from cosim.master import Connection, Master, MasterOptions
from cosim.sources import Expression
from fmus.build import locate

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from old_code import export_revision  # noqa: E402

OLD_REVISION = "115ea41"


def load_old_isolation(rev: str, tmp: pathlib.Path):
    """``ProcessIsolated`` of revision ``rev``, imported as ``cosim._isolation_old``."""
    export_revision(rev, tmp, ("cosim/isolation.py",))
    spec = importlib.util.spec_from_file_location("cosim._isolation_old",
                                                  tmp / "cosim" / "isolation.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.ProcessIsolated


def _master(plant, stop: float, step: float) -> Master:
    return Master([Expression("src", expression="3*sin(2*t) + 2"), plant],
                  [Connection("src", "y", "plant", "u")], MasterOptions(stop=stop, step=step))


def time_run(make, path, stop, step):
    """(set-up s, advance wall s, advance CPU s, final x2) of one run."""
    m = _master(make(FMUComponent("plant", path)), stop, step)
    t0 = time.perf_counter()
    m.initialize()
    t1, c1 = time.perf_counter(), time.process_time()
    m.advance()
    t2, c2 = time.perf_counter(), time.process_time()
    result = m.result()
    m.terminate()
    return t1 - t0, t2 - t1, c2 - c1, float(result["plant.x2"][-1])


def time_round_trips(make, path, calls: int, step: float):
    """(wall s, CPU s) of ``calls`` set_inputs + step + evaluate_into on the plant."""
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
        return time.perf_counter() - w0, time.process_time() - c0
    finally:
        plant.terminate()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stop", type=float, default=2.0)
    p.add_argument("--step", type=float, default=1e-3)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--calls", type=int, default=5000)
    p.add_argument("--fmi-version", type=int, default=2, choices=(2, 3))
    p.add_argument("--against", default=OLD_REVISION,
                   help="git revision of the old ProcessIsolated (default %(default)s)")
    args = p.parse_args(argv)
    path = locate("TwoMassContact", args.fmi_version)
    n = int(round(args.stop / args.step))
    with tempfile.TemporaryDirectory() as tmp:
        old = load_old_isolation(args.against, pathlib.Path(tmp))
        contenders = {"in process": lambda c: c, "isolated (new)": ProcessIsolated,
                      f"isolated (old {args.against})": old,
                      "isolated (new, spin 100us)": lambda c: ProcessIsolated(c, spin=1e-4)}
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
    print(f"TwoMassContact FMI {args.fmi_version}, {n} steps of {args.step:g} s, best of "
          f"{args.repeat}; load average {os.getloadavg()[0]:.2f}")
    for label, (setup, wall, cpu, x2) in best.items():
        print(f"  {label:24s} {1e6 * wall / n:8.1f} us/step wall, {1e6 * cpu / n:7.1f} us/step "
              f"cpu (this process), set-up {1e3 * setup:7.1f} ms, final x2 = {x2:.12g}")
    print(f"round trip alone (set_inputs + step + evaluate_into, {args.calls} calls):")
    for label, (wall, cpu) in trips.items():
        print(f"  {label:24s} {1e6 * wall / args.calls:8.1f} us/call wall, "
              f"{1e6 * cpu / args.calls:7.1f} us/call cpu (this process)")
    base_label, new_label, old_label, spin_label = contenders
    base = best[base_label][1]
    new_add = (best[new_label][1] - base) / n
    old_add = (best[old_label][1] - base) / n
    print(f"  isolation adds {1e6 * new_add:.1f} us/step (new, ratio to in process "
          f"{best[new_label][1] / base:.2f}) against {1e6 * old_add:.1f} us/step (old, ratio "
          f"{best[old_label][1] / base:.2f}): old / new added cost {old_add / new_add:.1f}, "
          f"old / new run {best[old_label][1] / best[new_label][1]:.2f}")
    spin_add = (best[spin_label][1] - base) / n
    print(f"  with spin-then-block (spin = 100 us): adds {1e6 * spin_add:.1f} us/step")
    rt_base = trips[base_label][0]
    rt_new = (trips[new_label][0] - rt_base) / args.calls
    rt_old = (trips[old_label][0] - rt_base) / args.calls
    print(f"  round trip adds {1e6 * rt_new:.1f} us/call (new) against {1e6 * rt_old:.1f} "
          f"us/call (old): ratio {rt_old / rt_new:.1f}")


if __name__ == "__main__":
    main()
