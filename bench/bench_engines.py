"""Benchmark: CPU microseconds per step of a scenario's base run with each of the
master's engines, side by side, and their ratios.

Run ``python bench/bench_engines.py [SCENARIO] [--repeat 3]`` (default:
``scenarios/rascon2012_fig5.toml``).  Not a test: the numbers depend on the machine.

Engines
-------
- ``compiled``: the compiled loop (:mod:`cosim.master.compiled_points`, numba);
- ``interpreted``: the same engine's source run as plain Python, its C calls through
  ctypes (:mod:`cosim.master.interpreted_points`; what runs where numba is not
  enabled, ``COSIM_NUMBA=0`` here, or ``simulation.compiled = false``), Python
  controllers through their callbacks.

The master has no other loop: the former Python loop's runs are kept as reference
results only (``tests/python_loop_reference.py``).

Each engine runs ``Master.advance()`` after ``initialize()`` (every point, step and
recorded row; set-up not timed), best of ``--repeat`` runs, in CPU time
(``time.process_time``).  Which engine ran is checked, not assumed.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIG5 = ROOT / "scenarios" / "rascon2012_fig5.toml"

#: engine -> (COSIM_NUMBA, simulation.compiled)
ENGINES = {"compiled": (None, None), "interpreted": ("0", None)}


def per_step(scenario_file: pathlib.Path, engine: str, repeat: int) -> float:
    """Best CPU µs per step of ``engine`` on the scenario's base run."""
    import cosim
    from cosim.master.compiled import CompiledStepper

    numba, compiled = ENGINES[engine]
    old = os.environ.get("COSIM_NUMBA")
    if numba is None:
        os.environ.pop("COSIM_NUMBA", None)
    else:
        os.environ["COSIM_NUMBA"] = numba
    try:
        best = float("inf")
        for _ in range(repeat):
            scenario = cosim.load_scenario(scenario_file)
            if compiled is not None:
                scenario = scenario.with_overrides({"simulation.compiled": compiled})
            master = scenario.build_master()
            master.initialize()
            stepper = master._stepper
            assert isinstance(stepper, CompiledStepper)
            ran = "interpreted" if stepper.interpreted else "compiled"
            if ran != engine:
                raise SystemExit(f"{engine}: the master ran the {ran} engine")
            t0 = time.process_time()
            master.advance()
            dt = time.process_time() - t0
            n = master.options.n_steps
            master.terminate()
            best = min(best, dt / n * 1e6)
        return best
    finally:
        if old is None:
            os.environ.pop("COSIM_NUMBA", None)
        else:
            os.environ["COSIM_NUMBA"] = old


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", type=pathlib.Path, default=FIG5)
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = parser.parse_args()
    us = {e: per_step(args.scenario, e, args.repeat) for e in ENGINES}
    print(f"{args.scenario.name}: CPU us per step (best of {args.repeat})")
    for e, v in us.items():
        print(f"  {e:12s} {v:8.2f} us/step")
    print(f"  interpreted / compiled x{us['interpreted'] / us['compiled']:.2f}")


if __name__ == "__main__":
    main()
