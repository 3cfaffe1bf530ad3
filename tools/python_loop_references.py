"""Record the Python loop's results of the differential tests, from a named revision.

The master's engine (:mod:`cosim.master.compiled`) was checked against the Python loop
(``cosim.master.loop.Stepper.run``), run side by side in the differential tests.  This
tool keeps those references once the Python loop is gone: it checks out ``--revision``
(a revision that still has the Python loop; default :data:`REVISION`) into a temporary
folder, runs the differential tests there (:data:`TESTS`, that revision's own test
files) with the plugin :mod:`python_loop_recorder`, which notes every run of the Python
loop (results, failures, the calls components note), and writes them to ``--out``
(default ``tests/data/python_loop.npz``), which the tests compare the engine with
(``tests/python_loop_reference.py``)::

    python tools/python_loop_references.py                   # REVISION, every file of TESTS
    python tools/python_loop_references.py --revision 1c2f13f tests/master/test_compiled_loop.py

The FMUs are built into the FMU cache as usual (``COSIM_FMU_CACHE``), from the
revision's sources; a run is bit for bit the same on the machine and compiler that
recorded it.  The tests of that revision must pass there: the tool exits with pytest's
status, and writes nothing on a failure.
"""

from __future__ import annotations

import argparse
import io
import os
import pathlib
import shutil
import subprocess
import sys
import tarfile
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The last revision with the Python loop whose tests compared it with the engine
#: (main at "Merge branch 'engine3'").
REVISION = "b8d4a82"
#: The differential tests: each runs a scenario in the engine and in the Python loop.
TESTS = ("tests/master/test_compiled_loop.py", "tests/master/test_compiled_effects.py",
         "tests/master/test_compiled_callback.py", "tests/master/test_compiled_loop_solver.py",
         "tests/master/test_interpreted_engine.py", "tests/timing/test_timing_compiled.py")
OUT = ROOT / "tests" / "data" / "python_loop.npz"


def checkout(revision: str, into: pathlib.Path) -> None:
    """The files of ``revision`` (``git archive``) into the folder ``into``."""
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", revision],
                         check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as archive:
        archive.extractall(into, filter="data")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tests", nargs="*", default=list(TESTS),
                        help="test files of the revision (default: TESTS)")
    parser.add_argument("--revision", default=REVISION)
    parser.add_argument("--out", type=pathlib.Path, default=OUT)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="python-loop-") as tmp:
        tree = pathlib.Path(tmp) / "tree"
        tree.mkdir()
        checkout(args.revision, tree)
        record = pathlib.Path(tmp) / "runs.npz"
        env = {**os.environ, "CI": "true",
               "PYTHONPATH": os.pathsep.join([str(tree), str(ROOT / "tools")])}
        status = subprocess.call(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
             "-p", "python_loop_recorder", f"--record-to={record}", *args.tests],
            cwd=tree, env=env)
        if status != 0:
            print(f"the tests of {args.revision} failed (status {status}): nothing written",
                  file=sys.stderr)
            return status
        args.out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(record, args.out)
    print(f"{args.out}: the Python loop's runs of {args.revision} "
          f"({args.out.stat().st_size // 1024} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
