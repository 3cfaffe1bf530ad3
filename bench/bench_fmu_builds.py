"""CPU of FMU builds (the compiler's processes): this tree against a git revision.

``python bench/bench_fmu_builds.py [--against REV] [--repeat N]``

Builds, into a fresh FMU cache and object store, what a default test session builds
first: the plants of ``fmus/`` for FMI 2.0 and 3.0 (``tests/conftest.py``),
``TwoMassContact`` for both FMI 1.0 interfaces, and the conformance models of
``tests/conformance/models`` for the FMI versions they support, two builds at a time
in two threads (as the ``conformance_fmu`` fixture does).  Prints the user + sys CPU
seconds of the compiler's processes (``RUSAGE_CHILDREN`` of a child process that only
builds), the objects in the store and the FMUs, for each contender, and the ratio;
then compares the FMUs of the two contenders member by member (model description,
library, sources) and prints how many members are identical byte for byte.
``--against REV`` (default ``HEAD~1``): the same with the ``fmus`` package of that
revision (``git archive``: the repository is not touched); the model folders are this
tree's for both.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import zipfile

from old_code import ROOT, export_revision

_DRIVER = r"""
import concurrent.futures, json, resource, sys
from pathlib import Path
from fmus.build import build_cached, list_models, locate, object_cache_dir
from fmus.spec import FMI3_ONLY_TYPES, load_spec

def versions(model_dir):  # as tests/conformance/conftest.py
    spec = load_spec(model_dir)
    fmi3_only = any(v.type in FMI3_ONLY_TYPES or v.dimensions for v in spec.variables)
    return (3,) if fmi3_only else (2, 3)

fmus = []
for name in list_models():
    for v in (2, 3):
        fmus.append(locate(name, v))
for iface in ("co-simulation", "model-exchange"):
    fmus.append(locate("TwoMassContact", 1, iface))
conformance = Path(sys.argv[1])
jobs = []
with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
    for d in sorted(p.parent for p in conformance.glob("*/variables.toml")):
        for v in versions(d):
            jobs.append(pool.submit(build_cached, d, v))
    fmus += [job.result() for job in jobs]
u = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"cpu": u.ru_utime + u.ru_stime, "fmus": [str(f) for f in fmus],
                  "objects": len(list(object_cache_dir().glob("*.o")))}))
"""


def run(tree: pathlib.Path, conformance: pathlib.Path, cache: str) -> dict:
    """One fresh build of the workload with the ``fmus`` package of ``tree`` into the
    empty FMU cache ``cache``."""
    env = dict(os.environ, PYTHONPATH=str(tree), COSIM_FMU_CACHE=cache)
    env.pop("COSIM_FMU_OBJECTS", None)
    env.pop("COSIM_BUILD_LOG", None)
    out = subprocess.run([sys.executable, "-c", _DRIVER, str(conformance)], env=env,
                         capture_output=True, text=True, check=True, cwd=cache)
    return json.loads(out.stdout.strip().splitlines()[-1])


def compare(old: list[str], new: list[str]) -> tuple[int, list[str]]:
    """The members identical byte for byte in the FMUs ``old[i]`` and ``new[i]``, and
    the differing ones (``FMU:member``)."""
    same, differ = 0, []
    for a, b in zip(old, new, strict=True):
        with zipfile.ZipFile(a) as za, zipfile.ZipFile(b) as zb:
            names = sorted(set(za.namelist()) | set(zb.namelist()))
            for name in names:
                if name in za.namelist() and name in zb.namelist() and \
                        za.read(name) == zb.read(name):
                    same += 1
                else:
                    differ.append(f"{pathlib.Path(b).name}:{name}")
    return same, differ


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="REV", default="HEAD~1")
    parser.add_argument("--repeat", type=int, default=1, help="median of this many runs")
    args = parser.parse_args()
    old = pathlib.Path(tempfile.mkdtemp(prefix="bench-builds-old-"))
    export_revision(args.against, old, ("fmus",))
    conformance = ROOT / "tests" / "conformance" / "models"
    rows: dict[str, list[dict]] = {"new": [], "old": []}
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory(prefix="bench-builds-") as a, \
                tempfile.TemporaryDirectory(prefix="bench-builds-") as b:
            rows["new"].append(run(ROOT, conformance, a))
            rows["old"].append(run(old, conformance, b))
            same, differ = compare(rows["old"][-1]["fmus"], rows["new"][-1]["fmus"])
    med = {k: statistics.median(r["cpu"] for r in v) for k, v in rows.items()}
    for k in ("old", "new"):
        last = rows[k][-1]
        label = args.against if k == "old" else "this tree"
        print(f"{k:>4s} ({label}): {med[k]:6.1f} s CPU of the compiler, "
              f"{last['objects']} objects, {len(last['fmus'])} FMUs")
    print(f"new/old: {med['new'] / med['old']:.2f}")
    print(f"FMU members identical byte for byte: {same}; differing: {len(differ)}")
    for name in differ:
        print(f"  differs: {name}")


if __name__ == "__main__":
    main()
