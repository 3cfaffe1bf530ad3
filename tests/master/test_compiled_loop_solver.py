"""Algebraic loops in the compiled loop against the Python loop's recorded runs
(differential tests, tests/python_loop_reference.py).

The compiled loop solves a loop with its own quasi-Newton iteration (a Jacobian kept
from point to point, Broyden updates) to the Python solver's criteria (``max |r| <=
tolerance`` within ``max_iterations``), so the two paths agree within the loop's
tolerance, not bit for bit; where the compiled iteration does not converge the point
is run in Python, so a loop failure is the Python solver's, with its message and
partial result.  Systems: rings of feedthrough FMUs (linear, three members, no
solution), a nonlinear kernel component in a ring with an FMU, a loop that loses its
solution mid-run, and the Lian & Lin scenario (docs/lian1998.md) with every law.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import cosim
from cosim.components.component import Component
from cosim.components.kernel import (
    ADVANCE,
    OUTPUTS,
    CompiledKernel,
    kernel_signature,
    numba_enabled,
)
from cosim.errors import LoopNotConverged
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.compiled import CompiledStepper
from cosim.master.loops import LoopSolverOptions
from python_loop_reference import python_loop_result

pytestmark = pytest.mark.skipif(not numba_enabled(),
                                reason="numba not installed or COSIM_NUMBA=0")

class TanhGain(Component):
    """``y = a(t) (u + k tanh(u)) + b``, ``a = a0`` before ``t_s``, ``a1`` from it on;
    its kernel does the same operations."""

    input_names = ("u",)
    output_names = ("y",)
    direct_feedthrough = {"y": frozenset({"u"})}
    input_start = {"u": 0.0}

    def __init__(self, name, a0=0.5, a1=0.5, t_s=math.inf, k=0.0, b=1.0):
        self.name, self.sample_period = name, None
        self.constants = (a0, a1, t_s, k, b)

    def setup(self, start_time):
        self.u, self.t = 0.0, start_time

    def set_time(self, t):
        self.t = t

    def set_inputs(self, values):
        self.u = float(values[0])

    def evaluate(self):
        a0, a1, t_s, k, b = self.constants
        a = a0 if self.t < t_s else a1
        return np.array([a * (self.u + k * math.tanh(self.u)) + b])

    def step(self, time, step_size):
        self.t = time + step_size

    def compiled_kernel(self):
        return CompiledKernel(_tanh_kernel(), np.array(self.constants), lambda data: None)


_KERNEL: list = []


def _tanh_kernel():
    if not _KERNEL:
        import numba

        @numba.cfunc(kernel_signature(), cache=True)
        def kernel(data, n_data, inputs, n_inputs, outputs, n_outputs, t, h, action):
            if action == OUTPUTS:
                a = data[0] if t < data[2] else data[1]
                outputs[0] = a * (inputs[0] + data[3] * math.tanh(inputs[0])) + data[4]
            return 0 if action in (OUTPUTS, ADVANCE) else 1

        _KERNEL.append(kernel)
    return _KERNEL[0]


def run_both(build, stop, tolerance=1e-12, max_iterations=20):
    """The result (or the exception) of the compiled engine, and the Python loop's as
    recorded."""
    comps, conns = build()
    ls = LoopSolverOptions(enabled=True, tolerance=tolerance, max_iterations=max_iterations)
    m = Master(comps, conns, MasterOptions(stop=stop, step=1e-3, loop_solver=ls))
    try:
        m.initialize()
        assert type(m._stepper) is CompiledStepper and not m._stepper.interpreted
        m.advance()
        out = m.result()
    except LoopNotConverged as exc:
        out = exc
    finally:
        m.terminate()
    return out, python_loop_result()


def fmu_ring(path, gains, offsets):
    comps = [FMUComponent(f"f{k}", path, parameters={"g": g, "c": c})
             for k, (g, c) in enumerate(zip(gains, offsets, strict=True))]
    n = len(comps)
    conns = [Connection(f"f{k}", "y", f"f{(k + 1) % n}", "u") for k in range(n)]
    return comps, conns


@pytest.fixture(scope="module")
def feedthrough(build_test_fmu):
    return build_test_fmu("Feedthrough", 2)


@pytest.mark.parametrize("gains, offsets", [((0.5, -3.0), (1.0, 2.0)),
                                            ((0.5, -0.8, 1.5), (0.0, 1.0, -0.25))])
def test_linear_fmu_rings(feedthrough, gains, offsets):
    compiled, python = run_both(lambda: fmu_ring(feedthrough, gains, offsets), 0.05)
    assert compiled.status == python.status == "ok" and len(compiled.data) == 51
    # the fixed point of y_k = g_k y_{k-1} + c_k
    G = np.prod(gains)
    y0 = offsets[0]
    for g, c in zip(gains[1:], offsets[1:], strict=True):
        y0 = g * y0 + c
    y0 = y0 / (1.0 - G)     # y0 = G y0 + (...): y0 of f_{n-1} feeding f0
    ys = [gains[0] * y0 + offsets[0]]
    for g, c in zip(gains[1:], offsets[1:], strict=True):
        ys.append(g * ys[-1] + c)
    for k, y in enumerate(ys):
        np.testing.assert_allclose(compiled[f"f{k}.y"], y, rtol=0, atol=1e-11)
        np.testing.assert_allclose(compiled[f"f{k}.y"], python[f"f{k}.y"], rtol=0, atol=1e-11)


def test_ring_without_solution_fails_as_in_python(feedthrough):
    compiled, python = run_both(lambda: fmu_ring(feedthrough, (1.0, 1.0), (1.0, 1.0)), 0.05)
    assert isinstance(compiled, LoopNotConverged) and isinstance(python, LoopNotConverged)
    assert str(compiled) == str(python)
    assert "at t = 0 " in str(compiled) and compiled.members == python.members
    assert len(compiled.result.data) == 0 and compiled.result.status == "failed"


def test_nonlinear_loop_within_the_tolerance(feedthrough):
    """x = g (a (x + k tanh x) + b) + c, a from 0.8 to 0.6 at t = 25 ms: several
    Newton steps at t0 and at the jump.  The residual in x = f.y is the solver's
    (tolerance 1e-12 on each tear) carried through the ring: |dr/dx| <= 3.2."""
    def build():
        comps = [TanhGain("n", a0=0.8, a1=0.6, t_s=0.025, k=2.0, b=2.0),
                 FMUComponent("f", feedthrough, parameters={"g": -0.9, "c": 0.2})]
        return comps, [Connection("n", "y", "f", "u"), Connection("f", "y", "n", "u")]

    compiled, python = run_both(build, 0.05, tolerance=1e-12)
    x = compiled["f.y"]
    a = np.where(compiled["time"] < 0.025, 0.8, 0.6)
    residual = -0.9 * (a * (x + 2.0 * np.tanh(x)) + 2.0) + 0.2 - x
    assert np.max(np.abs(residual)) <= 4e-12
    assert np.ptp(x) > 0.05                 # the solution moved at the jump
    np.testing.assert_allclose(compiled["f.y"], python["f.y"], rtol=0, atol=1e-11)
    np.testing.assert_allclose(compiled["n.y"], python["n.y"], rtol=0, atol=1e-11)


def test_loop_losing_its_solution_mid_run(feedthrough):
    """From t = 5.5 ms on, y = u + 1 in a ring with y = u: no solution at t = 6 ms; the
    Python solver's failure, message and the six points before it."""
    def build():
        comps = [TanhGain("p", a0=0.5, a1=1.0, t_s=0.0055, b=1.0),
                 FMUComponent("f", feedthrough, parameters={"g": 1.0, "c": 0.0})]
        return comps, [Connection("p", "y", "f", "u"), Connection("f", "y", "p", "u")]

    compiled, python = run_both(build, 0.02)
    assert isinstance(compiled, LoopNotConverged) and str(compiled) == str(python)
    assert compiled.time == 0.006
    np.testing.assert_array_equal(compiled.result["time"], np.arange(6) * 1e-3)
    np.testing.assert_allclose(compiled.result["p.y"], 2.0, rtol=0, atol=1e-12)


# -- Lian & Lin (docs/lian1998.md) ------------------------------------------------------

FIG = "scenarios/lian1998_fig2_4.toml"


def lian(law, compiled, stop=0.3, h=1e-3):
    scenario = cosim.load_scenario(
        pathlib_root() / FIG,
        {"simulation.stop": stop, "simulation.step": h, "components.ctrl.sample_period": h,
         "components.ctrl.parameters.switching": law, "recording.every": 1, "plots": [],
         "simulation.compiled": compiled})
    master = scenario.build_master()
    result = master.run()
    return result, master._stepper


def pathlib_root():
    import pathlib

    return pathlib.Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("law", ["sgn", "boundary_layer", "linear"])
def test_lian1998_compiled_equals_python_within_the_loop_tolerance(law):
    """0.3 s at h = 1e-3 s (tolerance 1e-9 on the residual, in N/m and N): positions
    to 1e-12 m, the force to 2e-8 N/m, the torques to 1e-7 N (measured: 3e-14 m,
    1.6e-9 N/m, 9.3e-9 N); fewer than 6 evaluations of the loop per sample (measured
    5.2-5.5: 4.2-4.5 quasi-Newton steps, one forward-difference Jacobian in the run;
    the Python solver: 1 + 4 per Newton iteration)."""
    compiled, stepper = lian(law, True)
    python = python_loop_result()
    assert isinstance(stepper, CompiledStepper)
    assert compiled.status == python.status == "ok" and len(compiled.data) == 301
    for name, bound in (("plant.q2", 1e-12), ("plant.q1", 1e-12), ("plant.lambda", 2e-8),
                        ("ctrl.tau1", 1e-7), ("ctrl.tau2", 1e-7), ("ctrl.z", 1e-10)):
        assert np.max(np.abs(compiled[name] - python[name])) <= bound, name
    solves, steps, jacobians, evaluations = stepper.loop_stats
    assert solves == 301 and jacobians <= 5
    assert evaluations / solves < 6.0 and steps / solves < 5.0
