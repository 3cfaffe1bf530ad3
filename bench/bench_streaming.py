"""Benchmark: the cost of streaming the result to disk, per communication step.

Run ``python bench/bench_streaming.py [--stop 20] [--step 1e-3] [--repeat 5]
[--every 1]``.  Not a test: the numbers depend on the machine and its load.

Case: the ``TwoMassContact`` plant FMU with ``u = 3 sin(2 t) + 2`` from an expression
source; the plant's 8 outputs and ``u`` are recorded at every point (10 columns with
``time``).  Three ways, run side by side in one process, best of ``--repeat``:

- **memory**: ``Master.advance()`` after ``initialize()``, the rows kept in memory
  (the Python API without an output folder);
- **memory + CSV**: the same, then ``RunResult.write`` (the whole CSV written at the
  end: what ``cosim run`` did before streaming);
- **streamed**: ``Master.stream_results(ResultStream(...))``, ``advance()``, then
  ``ResultStream.finish`` (the CSV grows in chunks about once a second, ``fsync`` at
  most once a second);
- **supervised**: the same in a supervised child (``cosim.runtime.supervisor.run``: the
  recorder's buffer in memory shared with the parent, the breadcrumbs written there:
  what ``cosim run`` does now); timed in the child, from the first step to the last.

Printed: microseconds per step of each, the ratios streamed / memory, streamed /
(memory + CSV) and supervised / streamed, and the wall time of one supervised call of
a function doing nothing (the fork, once per ``cosim run`` or sweep point).
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import tempfile
import time

import cosim
from cosim.results.streaming import ResultStream
from cosim.runtime import supervisor

__all__ = ["scenario", "measure", "main"]


def scenario(stop: float, step: float, every: int) -> cosim.Scenario:
    """The benchmark's scenario: the plant FMU driven by an expression source.

    Parameters
    ----------
    stop, step : float
        Stop time and communication step (s).
    every : int
        ``recording.every``.

    Returns
    -------
    cosim.Scenario
    """
    return cosim.Scenario.from_dict({
        "simulation": {"stop": stop, "step": step},
        "components": {"plant": {"fmu": "TwoMassContact"},
                       "src": {"source": "expression", "expression": "3*sin(2*t) + 2"}},
        "connections": ["src.y -> plant.u"],
        "recording": {"every": every},
    })


def measure(sc: cosim.Scenario, how: str, out: pathlib.Path) -> float:
    """Seconds of one run ``how`` (``memory``, ``memory+csv``, ``streamed``).

    Parameters
    ----------
    sc : cosim.Scenario
        The scenario.
    how : str
        Which way (see the module docstring; ``supervised``: :func:`measure` of
        ``streamed`` in a supervised child).
    out : pathlib.Path
        Output folder (emptied first).

    Returns
    -------
    float
        Wall seconds from the first step to the last (and the file written).
    """
    if how == "supervised":
        return supervisor.run(measure, sc, "streamed", out).value
    shutil.rmtree(out, ignore_errors=True)
    master = sc.build_master()
    stream = ResultStream(out) if how == "streamed" else None
    master.stream_results(stream)
    master.initialize()
    t0 = time.perf_counter()
    master.advance()
    if stream is not None:
        stream.finish({"status": "ok"})
    elif how == "memory+csv":
        master.result().write(out)
    wall = time.perf_counter() - t0
    master.terminate()
    return wall


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).
    """
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--every", type=int, default=1)
    args = ap.parse_args(argv)
    sc = scenario(args.stop, args.step, args.every)
    n = sc.spec.options.n_steps
    ways = ("memory", "memory+csv", "streamed", "supervised")
    best = {w: float("inf") for w in ways}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):  # interleaved, so that load changes hit every way
            for w in ways:
                best[w] = min(best[w], measure(sc, w, pathlib.Path(tmp) / w))
    print(f"TwoMassContact + expression source, {n} steps of {args.step:g} s, "
          f"10 columns recorded every {args.every} point(s), best of {args.repeat}")
    for w in ways:
        print(f"  {w:<12} {best[w] / n * 1e6:8.2f} us/step")
    print(f"  streamed / memory       = {best['streamed'] / best['memory']:.3f}")
    print(f"  streamed / memory + CSV = {best['streamed'] / best['memory+csv']:.3f}")
    print(f"  supervised / streamed   = {best['supervised'] / best['streamed']:.3f}")
    fork = min(_timed_noop() for _ in range(args.repeat))
    print(f"  one supervised call of a no-op: {fork * 1e3:.1f} ms")


def _noop() -> None:
    return None


def _timed_noop() -> float:
    t0 = time.perf_counter()
    supervisor.run(_noop)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
