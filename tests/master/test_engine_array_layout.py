"""Every table the engine receives is C-ordered: numba compiles the engine once per
combination of argument types, and a Fortran-ordered table (a transposed stack) is
another type, so that a plan with timing models cost a second compilation of the whole
engine (about 20 s of CPU on the first run after installing)."""

from __future__ import annotations

import pathlib

import numpy as np

import cosim

ROOT = pathlib.Path(__file__).resolve().parents[2]


def arrays(value):
    if isinstance(value, np.ndarray):
        yield value
    elif isinstance(value, tuple | list):
        for v in value:
            yield from arrays(v)


def test_the_timing_tables_are_c_ordered():
    # two sampled controllers on one fixed-priority CPU: per-sample schedules, split steps
    scenario = cosim.load_scenario(ROOT / "scenarios" / "robustness_rascon_two_loops.toml")
    master = scenario.with_overrides({"simulation.stop": 0.01}).build_master()
    master.initialize()
    try:
        stepper = master._stepper
        tables = list(arrays(stepper.tm))
        assert len(tables) > 10
        two_d = [a for a in tables if a.ndim == 2 and a.size > 1]
        assert two_d, "the schedules' tables are 2-D"
        assert all(a.flags.c_contiguous for a in tables), [
            (k, a.shape, a.strides) for k, a in enumerate(tables) if not a.flags.c_contiguous]
    finally:
        master.terminate()
