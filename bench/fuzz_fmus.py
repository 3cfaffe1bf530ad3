"""Fuzz campaign: random FMI call sequences on a plant FMU (FMI 2 and 3,
Co-Simulation and Model Exchange), each in a worker process with a deadline.

Run ``python bench/fuzz_fmus.py [--model TwoMassContact] [--sequences 20000] [--seed 0]
[--timeout 10]``.  Prints the counts of sequences, calls, crashes, hangs,
NaN-with-OK (a call returning OK or Warning with a NaN or infinite value) and wrong OK
(a damaged serialized state deserialized with OK or Warning), and the seeds of the
first failures (replay one with ``fmus_fuzz.replay``).  Exit status 1 if any crash,
hang, NaN-with-OK or wrong OK was found.  The sequences are those of the suite's
``tests/fmus/test_fmus_fuzz.py`` (``tests/fmus/fmus_fuzz.py``), more of them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "fmus"))

from fmus.build import locate  # noqa: E402
from fmus_fuzz import run_campaign  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="TwoMassContact")
    p.add_argument("--sequences", type=int, default=20000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timeout", type=float, default=10.0,
                   help="seconds per sequence before it counts as a hang")
    args = p.parse_args(argv)
    fmus = {v: locate(args.model, v) for v in (2, 3)}
    r = run_campaign(fmus, args.sequences, seed=args.seed, timeout=args.timeout,
                     report=lambda so_far: print(f"  ... {so_far.summary()}", flush=True))
    print(f"{args.model}: {r.summary()}")
    for line in r.examples:
        print("  " + line[:400])
    return 1 if (r.crashes or r.hangs or r.nan_with_ok or r.wrong_ok) else 0


if __name__ == "__main__":
    sys.exit(main())
