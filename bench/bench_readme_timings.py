"""The timings the README and the docs state, measured (not a test).

Runs each command a user would run, as the README gives it, in a fresh output folder,
and records its wall time and its CPU time (user + system of the command and every
process it started: the pool's workers, the supervised runs), the summary lines it
printed, and the machine: core count, CPU model, load average before and after.

    python bench/bench_readme_timings.py [--only NAME ...] [--out bench/readme_timings.json]

The result is ``bench/readme_timings.json`` (merged: ``--only`` re-measures some entries
and keeps the others); ``tests/master/test_readme_timings.py`` checks that every timing
the README states is the one recorded there, and that the README names the machine.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
RECORD = ROOT / "bench" / "readme_timings.json"

#: name -> the command, ``OUT`` standing for a fresh output folder
COMMANDS = {
    "rascon2012_fig5": "-m cosim.cli run scenarios/rascon2012_fig5.toml --out OUT",
    # the same, as the first run after installing: numba's cache empty (FIRST_RUN)
    "rascon2012_fig5_first_run": "-m cosim.cli run scenarios/rascon2012_fig5.toml --out OUT",
    "rascon2012_quick_sweep":
        "-m cosim.cli sweep scenarios/rascon2012_sample_rate_quick.toml --out OUT",
    "rascon2012_full_sweep": "-m cosim.cli sweep scenarios/rascon2012_sample_rate.toml --out OUT",
    "lian1998_fig2_4": "-m cosim.cli run scenarios/lian1998_fig2_4.toml --out OUT",
    "lian1998_quick_sweep":
        "-m cosim.cli sweep scenarios/lian1998_sample_rate_quick.toml --out OUT",
    "lian1998_full_sweep": "-m cosim.cli sweep scenarios/lian1998_sample_rate.toml --out OUT",
    "gallery": "-m cosim.cli.gallery --work OUT/work --docs OUT/figures",
}

#: The entries measured with an empty numba cache (``NUMBA_CACHE_DIR`` a fresh folder):
#: the engine and the kernels compiled, as on the first run after installing.
FIRST_RUN = {"rascon2012_fig5_first_run"}

_RUN_WALL = re.compile(r"^\[(\w+)\] .*, ([\d.]+) s wall -> ", re.M)


def cpu_model() -> str:
    """The CPU model named in ``/proc/cpuinfo`` (``platform.processor()`` elsewhere)."""
    try:
        text = pathlib.Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown"
    found = re.search(r"^model name\s*:\s*(.+)$", text, flags=re.M)
    return found.group(1).strip() if found else "unknown"


def machine() -> dict:
    """Cores, CPU model, Python of this machine."""
    return {"cores": os.cpu_count(), "cpu_model": cpu_model(),
            "python": platform.python_version(), "platform": platform.platform()}


def measure(name: str) -> dict:
    """Run the command ``name`` of :data:`COMMANDS` once; its wall and CPU seconds."""
    with tempfile.TemporaryDirectory(prefix=f"timing-{name}-") as tmp:
        args = [sys.executable] + COMMANDS[name].replace("OUT", tmp).split()
        env = dict(os.environ, CI="true", PYTHONPATH=str(ROOT))
        if name in FIRST_RUN:
            env["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba-cache")
        load_before = os.getloadavg()[0]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{name}: exit code {done.returncode}\n{done.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"command": COMMANDS[name].replace("-m cosim.cli", "cosim"),
            "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
            "runs_wall_s": {k: float(v) for k, v in _RUN_WALL.findall(done.stdout)},
            "load_before": round(load_before, 2), "load_after": round(os.getloadavg()[0], 2),
            "measured_at": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", action="append", choices=list(COMMANDS), metavar="NAME",
                   help=f"measure only this entry (repeatable): {', '.join(COMMANDS)}")
    p.add_argument("--out", type=pathlib.Path, default=RECORD)
    args = p.parse_args(argv)
    record = json.loads(args.out.read_text()) if args.out.is_file() else {}
    record["machine"] = machine()
    entries = record.setdefault("entries", {})
    for name in args.only or list(COMMANDS):
        entries[name] = measure(name)
        e = entries[name]
        print(f"{name}: {e['wall_s']} s wall, {e['cpu_s']} s CPU (load {e['load_before']} -> "
              f"{e['load_after']})", flush=True)
        args.out.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
