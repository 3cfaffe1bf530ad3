"""Benchmark: a Python controller without kernel in the compiled engine (called back
through ``cosim.components.callback`` at its own instants) against the interpreted
engine (``simulation.compiled = false``).

Run ``python bench/bench_callback.py [--stop 5.0] [--repeat 3]``.  Not a test: the
numbers depend on the machine.

The run: the TwoMassContact plant FMU, a sine reference (tabulated), and a PI
controller written in Python (``u = -40 (x2 - r) - 8 v2 + 20 z``, ``dz/dt = r - x2``,
no kernel), sampled every communication step and every
5th, H = 1 ms.  Measurement: ``process_time`` of ``Master.advance()`` after
``initialize()``, per step, best of ``--repeat`` alternating rounds; the ratio is the
compiled engine's to the interpreted engine's.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

from cosim.components.component import Component
from cosim.components.sources import Sine
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from fmus.build import build_cached

ROOT = pathlib.Path(__file__).resolve().parents[1]
H = 1e-3


class PI(Component):
    """The Python PI controller (no kernel; the compiled loop calls it back)."""

    input_names = ("x2", "v2", "r")
    output_names = ("u", "z")
    direct_feedthrough = {"u": frozenset({"x2", "v2", "r"})}
    input_start = {"x2": 0.0, "v2": 0.0, "r": 0.0}

    def __init__(self, name: str, *, sample_period: float | None = None) -> None:
        self.name, self.sample_period = name, sample_period

    def setup(self, start_time: float) -> None:
        self.z, self.u = 0.0, np.zeros(3)

    def set_inputs(self, values: np.ndarray) -> None:
        self.u = np.array(values, dtype=float)

    def evaluate(self) -> np.ndarray:
        x2, v2, r = (float(x) for x in self.u)
        return np.array([-40.0 * (x2 - r) - 8.0 * v2 + 20.0 * self.z, self.z])

    def step(self, time: float, step_size: float) -> None:
        self.z += step_size * (float(self.u[2]) - float(self.u[0]))


def run(plant: pathlib.Path, period: float, stop: float, compiled: bool) -> float:
    """CPU µs per step of the run's stepping."""
    comps = [Sine("ref", amplitude=0.2, frequency=0.5, offset=0.1),
             FMUComponent("plant", plant), PI("ctrl", sample_period=period)]
    conns = [Connection("plant", "x2", "ctrl", "x2"), Connection("plant", "v2", "ctrl", "v2"),
             Connection("ref", "y", "ctrl", "r"), Connection("ctrl", "u", "plant", "u")]
    m = Master(comps, conns, MasterOptions(stop=stop, step=H, compiled=compiled))
    m.initialize()
    assert m._stepper is not None and m._stepper.interpreted is not compiled
    c0 = time.process_time()
    m.advance()
    cpu = time.process_time() - c0
    m.terminate()
    return cpu / round(stop / H) * 1e6


def main(argv: list[str] | None = None) -> None:
    """Print µs per step of both loops and their ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    plant = build_cached(ROOT / "fmus" / "TwoMassContact", 2)
    print(f"TwoMassContact + Python PI, {round(args.stop / H)} steps of 1 ms, CPU µs/step, "
          f"best of {args.repeat}")
    print("| controller sampled every | compiled engine (callback) | interpreted engine | "
          "ratio |")
    print("|---|---|---|---|")
    for period in (H, 5 * H):
        run(plant, period, 0.05, True)          # warm-up: numba's caches loaded
        best = {True: float("inf"), False: float("inf")}
        for _ in range(args.repeat):
            for compiled in (True, False):
                best[compiled] = min(best[compiled], run(plant, period, args.stop, compiled))
        print(f"| {round(period / H)} step(s) | {best[True]:.2f} | {best[False]:.2f} | "
              f"{best[True] / best[False]:.2f} |")


if __name__ == "__main__":
    main()
