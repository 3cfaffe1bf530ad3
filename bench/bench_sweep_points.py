"""Benchmark: the CPU a serial sweep spends per cheap point, old code (from git) against new.

    python bench/bench_sweep_points.py [--old REV] [--points 64] [--pad-mb 400] [--repeat 3]
                                       [--kind function|scenario]

A sweep's points run supervised: main forks a child per point
(:func:`cosim.runtime.supervisor.run`), this tree keeps one child across the points
(:mod:`cosim.runtime.point_process`).  A fork and an exit cost the kernel more the more
memory the sweep's process has mapped, so each side runs in its own Python process
(``PYTHONPATH`` at its tree: OLD is ``--old REV``, default ``main``, exported with
``git archive``, ``bench/old_code.py``; NEW is this working tree) padded to
``--pad-mb`` MB of touched memory (a notebook with data loaded), and runs a serial
sweep (``workers=1``) of ``--points`` points of the analytic point function of
``tests/study/study_pointfns.py`` (``integrator_loop``: sample periods from 0.01 to
1.5 s, 10 s each; no criterion, no plot; ``--kind scenario``: the sampled P loop of
Python components of ``tests/study/loop_scenario.toml``, 1 s at h = 1/10 ... 1/73 s, through the master) into a
fresh directory, after a warm-up sweep
of 2 points (imports).  The sides alternate (old, new, old, ...), ``--repeat`` times.

Printed for each run: user and system CPU seconds of the sweep (its process and the
children it reaped: the points' processes) per point, and the ratio old / new of the
medians of user + system per point; the two sides' ``summary.csv`` must be identical
but for the ``key`` column (the script fails otherwise; a scenario's key holds the path of
its base file).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from old_code import ROOT, export_revision, resolve_revision  # noqa: E402

SWEEP = """
runner = "study_pointfns:integrator_loop"
set = {{ "sim.stop" = 10.0 }}
[[axis]]
key = "ctrl.sample_period"
log = {{ start = 0.01, stop = 1.5, num = {num} }}
[[metric]]
name = "iae"
kind = "iae"
signal = "plant.x"
reference = "ref.r"
[[metric]]
name = "max_e_last5"
kind = "max_abs"
signal = "plant.x"
reference = "ref.r"
last = 5.0
"""

#: ``--kind scenario``: the sampled P loop of Python components of the study tests
#: (``tests/study/loop_scenario.toml``), 1 s per point
SCENARIO_SWEEP = """
base = "{base}"
set = {{ "simulation.stop" = 1.0 }}
[[axis]]
key = "components.ctrl.sample_period"
values = {periods}
[derived]
"simulation.step" = "${{components.ctrl.sample_period}}"
[[metric]]
name = "iae"
kind = "iae"
signal = "plant.x"
reference = 1.0
"""

DRIVER = r"""
import json, resource, sys
import numpy as np
from cosim.study import load_sweep
sweep_file, warm_file, out, pad_mb = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
pad = np.ones(pad_mb * 2**20 // 8)  # touched: resident, mapped by every fork
load_sweep(warm_file).run(out + "-warm", workers=1, progress=False)
sweep = load_sweep(sweep_file)

def cpu():
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + c.ru_utime, s.ru_stime + c.ru_stime

(u0, s0) = cpu()
result = sweep.run(out, workers=1, progress=False)
(u1, s1) = cpu()
print(json.dumps({"user": u1 - u0, "sys": s1 - s0, "computed": result.n_computed,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "ok": result.count("ok"), "pad": float(pad[-1])}))
"""


def run_side(tree: pathlib.Path, work: pathlib.Path, name: str, pad_mb: int,
             args: argparse.Namespace) -> dict:
    """One sweep in a fresh Python process on ``tree``'s code; its JSON line."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), str(tree / "tests" / "study")]),
           "CI": "1"}
    out = work / name
    for file, num in (("sweep", args.points), ("warm", 2)):
        text = (SWEEP.format(num=num) if args.kind == "function" else SCENARIO_SWEEP.format(
            periods=[1.0 / n for n in range(10, 10 + num)],
            base=tree / "tests" / "study" / "loop_scenario.toml"))
        (work / f"{file}-{name}.toml").write_text(text)
    proc = subprocess.run([sys.executable, "-c", DRIVER, str(work / f"sweep-{name}.toml"),
                           str(work / f"warm-{name}.toml"), str(out), str(pad_mb)],
                          cwd=work, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: the sweep failed:\n{proc.stderr[-3000:]}")
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    info["summary"] = _without_keys((out / "summary.csv").read_text())
    return info


def _without_keys(table: str) -> str:
    """``summary.csv`` without its ``key`` column (a scenario's key holds the path of its
    base file, which is each side's own)."""
    rows = list(csv.reader(io.StringIO(table)))
    k = rows[0].index("key")
    return "\n".join(",".join(r[:k] + r[k + 1:]) for r in rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--old", default="main", help="git revision of the old code (default main)")
    p.add_argument("--points", type=int, default=64, help="points of the sweep (default 64)")
    p.add_argument("--pad-mb", type=int, default=400,
                   help="touched memory of the sweep's process in MB (default 400)")
    p.add_argument("--repeat", type=int, default=3, help="runs of each side (default 3)")
    p.add_argument("--kind", choices=("function", "scenario"), default="function",
                   help="the points: the analytic point function (default), or a scenario "
                        "of Python components (tests/study/loop_scenario.toml, 1 s)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-sweep-points-") as tmp:
        work = pathlib.Path(tmp)
        old = export_revision(args.old, work / "old")
        print(f"old: {args.old} ({resolve_revision(args.old)[:10]}), new: {ROOT}; "
              f"{args.points} points ({args.kind}), process padded to {args.pad_mb} MB",
              flush=True)
        per_point: dict[str, list[float]] = {"old": [], "new": []}
        summaries: dict[str, str] = {}
        for r in range(args.repeat):
            for side, tree in (("old", old), ("new", ROOT)):
                info = run_side(tree, work, f"{side}{r}", args.pad_mb, args)
                if info["computed"] != args.points:
                    raise SystemExit(f"{side}: {info['computed']} points computed, "
                                     f"expected {args.points}")
                summaries.setdefault(side, info["summary"])
                if info["summary"] != summaries[side]:
                    raise SystemExit(f"{side}: summary.csv changed between runs")
                user, system = (1e3 * info[k] / args.points for k in ("user", "sys"))
                per_point[side].append(user + system)
                print(f"{side} run {r + 1}: {user:6.2f} ms user + {system:6.2f} ms sys per "
                      f"point ({info['ok']} ok, max RSS {info['rss_mb']:.0f} MB)", flush=True)
        if summaries["old"] != summaries["new"]:
            raise SystemExit("the two sides' summary.csv differ")
        med = {side: statistics.median(v) for side, v in per_point.items()}
        print(f"median CPU per point: old {med['old']:.2f} ms, new {med['new']:.2f} ms; "
              f"old / new = {med['old'] / med['new']:.1f}; summary.csv identical (keys aside)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
