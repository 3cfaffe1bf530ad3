"""Benchmark: the paper's sample-rate study, old code (from git) against new, in one script.

    python bench/bench_study.py [--old REV] [--new REV] [--sweep FILE] [--h 1e-3,1e-2]
                                [--critical] [--workers 2] [--repeat 1] [--no-numba]

Each side runs in its own Python process (``python -c`` with ``PYTHONPATH`` at its
tree): OLD is ``--old REV`` (default ``main``) exported with ``git archive``
(``bench/old_code.py``), NEW is this working tree (or ``--new REV``, exported likewise).
Both load ``--sweep`` (default ``scenarios/rascon2012_sample_rate.toml``) from their own
tree and run it into a fresh directory (nothing reused), the sides alternating
(old, new, old, new, ...) so that a change of the machine's load hits both.

``--h`` keeps only the grid points whose sample period is one of the values given
(after snapping: the values printed by ``--list``), a representative subset when the
full grid takes too long; the critical-period bisection runs only with ``--critical``
(it needs the whole grid's lines).  ``--no-numba`` runs NEW with ``COSIM_NUMBA=0``
(the numpy filter path).

Printed: wall and CPU time (the process and its workers) of each run, the ratio
old / new of the medians, and the comparison of the tables (``summary.csv``, and with
``--critical`` ``critical.csv`` and ``refinement.csv``): byte-identical, or for each
numeric column the largest difference (absolute, and relative to the column's largest
value) and whether the other columns are equal.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from old_code import ROOT, export_revision, resolve_revision  # noqa: E402

DRIVER = r"""
import dataclasses, json, math, sys, time
from cosim.study import load_sweep
sweep_file, out, workers, hs, critical = sys.argv[1], sys.argv[2], int(sys.argv[3]), \
    json.loads(sys.argv[4]), sys.argv[5] == "1"
sweep = load_sweep(sweep_file)
if not critical:
    sweep = dataclasses.replace(sweep, config=dataclasses.replace(
        sweep.config, criteria=(), plots=()))
grid = sweep.points()
axis = sweep.config.axis_keys.index("components.ctrl.sample_period")
if hs is not None:
    grid = [p for p in grid if any(math.isclose(p.axis_values[axis], h, rel_tol=1e-9)
                                   for h in hs)]
if sys.argv[6] == "list":
    print(json.dumps(sorted({p.axis_values[axis] for p in grid})))
    raise SystemExit(0)
sweep.points = lambda: grid
t0 = time.perf_counter()
result = sweep.run(out, workers=workers, progress=False)
print(json.dumps({"wall": time.perf_counter() - t0, "computed": result.n_computed,
                  "points": len(grid), "counts": {s: result.count(s) for s in
                                                 ("ok", "diverged", "failed")}}))
"""

TABLES = ("summary.csv", "critical.csv", "refinement.csv")


def run_side(tree: pathlib.Path, sweep: str, out: pathlib.Path, args, env_extra: dict,
             mode: str = "run") -> dict:
    """Run the driver in ``tree``; return its JSON line plus ``cpu`` (the process tree's
    CPU seconds)."""
    env = {**os.environ, "PYTHONPATH": str(tree), **env_extra}
    hs = json.dumps(None if args.h is None else [float(x) for x in args.h.split(",")])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", DRIVER, str(tree / sweep), str(out),
                           str(args.workers), hs, "1" if args.critical else "0", mode],
                          cwd=tree, env=env, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: the sweep failed:\n{proc.stderr[-3000:]}")
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    if isinstance(info, dict):
        info["cpu"] = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return info


def _read(path: pathlib.Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def compare_table(old: pathlib.Path, new: pathlib.Path) -> str:
    """One paragraph: byte-identical, or the largest differences by column."""
    if old.read_bytes() == new.read_bytes():
        return f"{old.name}: byte-identical ({len(_read(old))} rows)"
    a, b = _read(old), _read(new)
    if len(a) != len(b) or (a and a[0].keys() != b[0].keys()):
        return f"{old.name}: DIFFERENT SHAPE ({len(a)} vs {len(b)} rows)"
    lines = [f"{old.name}: not byte-identical ({len(a)} rows); by column:"]
    for col in a[0].keys() if a else ():
        x, y = [r[col] for r in a], [r[col] for r in b]
        if x == y:
            continue
        nums = [(_number(p), _number(q)) for p, q in zip(x, y, strict=True)]
        if all(p is not None and q is not None for p, q in nums):
            finite = [(p, q) for p, q in nums if math.isfinite(p) and math.isfinite(q)]
            same_nan = all(math.isnan(p) == math.isnan(q) for p, q in nums)
            diff = max((abs(p - q) for p, q in finite), default=0.0)
            scale = max((abs(p) for p, _ in finite), default=0.0)
            worst_rel = max((abs(p - q) / abs(p) for p, q in finite if p != 0), default=0.0)
            n = sum(p != q for p, q in finite)
            lines.append(f"  {col}: {n} values differ, max |diff| {diff:.3g} "
                         f"({diff / scale if scale else 0:.2g} of the column's max), worst "
                         f"relative {worst_rel:.2g}; nan where nan: {same_nan}")
        else:
            n = sum(p != q for p, q in zip(x, y, strict=True))
            lines.append(f"  {col}: {n} text values differ")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--old", default="main", help="git revision of the old code (default main)")
    p.add_argument("--new", default=None, help="git revision of the new code (default: "
                                               "this working tree)")
    p.add_argument("--sweep", default="scenarios/rascon2012_sample_rate.toml",
                   help="sweep file, relative to the repository root")
    p.add_argument("--h", default=None, help="comma-separated sample periods to keep")
    p.add_argument("--critical", action="store_true", help="also run the bisection")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeat", type=int, default=1, help="runs of each side")
    p.add_argument("--no-numba", action="store_true", help="NEW with COSIM_NUMBA=0")
    p.add_argument("--list", action="store_true", help="print the grid's sample periods")
    p.add_argument("--keep", default=None, help="keep the outputs in this directory")
    args = p.parse_args(argv)
    work = pathlib.Path(args.keep or tempfile.mkdtemp(prefix="bench-study-"))
    old_tree = export_revision(args.old, work / "old_tree")
    new_tree = ROOT if args.new is None else export_revision(args.new, work / "new_tree")
    if args.list:
        print(run_side(new_tree, args.sweep, work / "list", args, {}, mode="list"))
        return 0
    sides = {"old": (old_tree, {}), "new": (new_tree, {"COSIM_NUMBA": "0"} if args.no_numba
                                             else {})}
    print(f"old = {args.old} ({resolve_revision(args.old)[:10]}), new = "
          f"{args.new or 'working tree'}{' (COSIM_NUMBA=0)' if args.no_numba else ''}; "
          f"{args.sweep}, h = {args.h or 'all'}, critical: {args.critical}, "
          f"{args.workers} workers; load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} CPUs", flush=True)
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for r in range(args.repeat):
        for name, (tree, env) in sides.items():
            t0 = time.perf_counter()
            info = run_side(tree, args.sweep, work / f"{name}{r}", args, env)
            info["process_wall"] = time.perf_counter() - t0
            runs[name].append(info)
            print(f"  {name} run {r + 1}: {info['points']} points ({info['counts']}), "
                  f"{info['computed']} runs, sweep {info['wall']:.1f} s wall, "
                  f"{info['cpu']:.1f} s CPU (load average {os.getloadavg()[0]:.2f})",
                  flush=True)
    wall = {k: statistics.median(i["wall"] for i in v) for k, v in runs.items()}
    cpu = {k: statistics.median(i["cpu"] for i in v) for k, v in runs.items()}
    print(f"median wall: old {wall['old']:.1f} s, new {wall['new']:.1f} s -> old / new "
          f"{wall['old'] / wall['new']:.2f};  CPU: old {cpu['old']:.1f} s, new "
          f"{cpu['new']:.1f} s -> {cpu['old'] / cpu['new']:.2f}")
    for table in TABLES if args.critical else TABLES[:1]:
        print(compare_table(work / "old0" / table, work / "new0" / table))
    print(f"outputs in {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
