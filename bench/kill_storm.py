"""Kill storm: result writers killed with SIGKILL at random moments, each folder checked
after its kill (repaired as the next reader repairs it: ``cosim.results.streaming.repair_run``).

Run ``python bench/kill_storm.py [--kills 2000] [--runs 0] [--seed 0]``: ``--kills``
stream writers (``cosim.results.streaming.ResultStream``, the writer of ``cosim run``, forked
from a server that has cosim imported; about 0.1 s a kill), then ``--runs`` real
``cosim run`` processes (the StepCrash test FMU; about 2 s a kill).  Prints
``N kills, 0 torn files (after repair), 0 unreadable`` and the details; exit status 1
if any file was torn after the repair, unreadable by numpy or fmpy, off the time grid,
or left with a wrong ``result.json``.  The storms are those of the suite's
``tests/master/test_kill_storm.py`` (``tests/master/kill_storm.py``), larger.
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "master"))

from kill_storm import StormResult, run_storm, stream_storm  # noqa: E402


def _total(results: list[StormResult]) -> StormResult:
    total = StormResult()
    for r in results:
        for name in ("kills", "torn_before_repair", "torn", "unreadable", "killed_status",
                     "not_running", "no_csv", "empty", "rows", "errors"):
            setattr(total, name, getattr(total, name) + getattr(r, name))
        total.examples += r.examples
    return total


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kills", type=int, default=2000, help="stream writers killed")
    p.add_argument("--runs", type=int, default=0, help="cosim run processes killed")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)  # the repairs' warning lines: counted instead
    report = lambda so_far: print(f"  ... {so_far.summary()}", flush=True)  # noqa: E731
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        if args.kills:
            start = time.perf_counter()
            r = stream_storm(Path(tmp) / "stream", args.kills, seed=args.seed, report=report)
            print(f"stream writers: {r.summary()} ({time.perf_counter() - start:.0f} s)")
            results.append(r)
        if args.runs:
            from fmus.build import build_fmu

            fmu = build_fmu(ROOT / "tests" / "master" / "models" / "StepCrash",
                            Path(tmp) / "fmu", 2)
            start = time.perf_counter()
            r = run_storm(Path(tmp) / "run", args.runs, fmu, seed=args.seed, report=report)
            print(f"cosim run: {r.summary()} ({time.perf_counter() - start:.0f} s)")
            results.append(r)
    total = _total(results)
    print(f"{total.kills} kills, {total.torn} torn files (after repair), "
          f"{total.unreadable} unreadable")
    for line in total.examples:
        print("  " + line[:400])
    return 1 if (total.torn or total.unreadable or total.errors) else 0


if __name__ == "__main__":
    sys.exit(main())
