"""A Python component without kernel in the compiled loop,
called through a C callback (cosim.components.callback): the same calls with the same
values as in the Python loop, results and failures bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.components.component import Component
from cosim.components.sources import Sine
from cosim.errors import StepFailed
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.compiled import CompiledStepper
from cosim.timing import LossModel, TimingConfig, TimingOptions
from cosim.timing.distributions import Uniform
from python_loop_reference import advance_with_rollback, python_loop_run
from test_compiled_loop import H, assert_same

pytest.importorskip("numba")

class NotingPI(Component):
    """``u = -kp (x2 - r) - kd v2 + ki z``, ``dz/dt = r - x2`` (Euler over each sample),
    no kernel; every call is noted in :attr:`calls` (name, time or step, inputs); the
    integral beyond ``zmax`` makes ``step`` raise."""

    input_names = ("x2", "v2", "r")
    output_names = ("u", "z")
    direct_feedthrough = {"u": frozenset({"x2", "v2", "r"})}
    input_start = {"x2": 0.0, "v2": 0.0, "r": 0.0}

    def __init__(self, name, *, sample_period=None, zmax=math.inf, feedthrough=True):
        self.name, self.sample_period, self.zmax = name, sample_period, zmax
        if not feedthrough:
            self.direct_feedthrough = {}
        self.calls: list[tuple] = []

    def setup(self, start_time):
        self.z, self.u = 0.0, np.zeros(3)

    def set_inputs(self, values):
        self.u = np.array(values, dtype=float)
        self.calls.append(("set_inputs", tuple(self.u)))

    def evaluate(self):
        x2, v2, r = (float(x) for x in self.u)
        self.calls.append(("evaluate", x2, v2, r, self.z))
        return np.array([-40.0 * (x2 - r) - 8.0 * v2 + 20.0 * self.z, self.z])

    def step(self, time, step_size):
        self.calls.append(("step", time, step_size))
        z = self.z + step_size * (float(self.u[2]) - float(self.u[0]))
        if abs(z) > self.zmax:
            raise ValueError("the integral left [-zmax, zmax]")
        self.z = z

    def get_state(self):
        return (self.z, self.u.copy(), len(self.calls))

    def set_state(self, state):
        self.z, self.u = state[0], state[1].copy()


def loop(plant, *, period=5 * H, zmax=math.inf, feedthrough=True):
    comps = [Sine("ref", amplitude=0.2, frequency=0.5, offset=0.1), FMUComponent("plant", plant),
             NotingPI("ctrl", sample_period=period, zmax=zmax, feedthrough=feedthrough)]
    conns = [Connection("plant", "x2", "ctrl", "x2"), Connection("plant", "v2", "ctrl", "v2"),
             Connection("ref", "y", "ctrl", "r"), Connection("ctrl", "u", "plant", "u")]
    return comps, conns


def run_both(build, stop=1.0, **kwargs):
    """The compiled engine's run (result or exception, the controller's calls), and the
    Python loop's as recorded."""
    comps, conns = build()
    m = Master(comps, conns, MasterOptions(stop=stop, step=H), **kwargs)
    m.initialize()
    assert type(m._stepper) is CompiledStepper and not m._stepper.interpreted
    try:
        m.advance()
        out = (m.result(), comps[2].calls)
    except Exception as exc:  # noqa: BLE001 - compared below
        out = (exc, comps[2].calls)
    finally:
        m.terminate()
    python, calls = python_loop_run()
    return out, (python, calls[comps[2].name])


@pytest.mark.parametrize("period, feedthrough", [(H, True), (5 * H, True), (5 * H, False)])
def test_the_same_calls_and_results_as_the_python_loop(two_mass_fmu, period, feedthrough):
    (a, calls_a), (b, calls_b) = run_both(lambda: loop(two_mass_fmu[2], period=period,
                                                       feedthrough=feedthrough))
    assert_same(a, b)
    assert calls_a == calls_b
    steps = [c for c in calls_a if c[0] == "step"]
    assert len(steps) == round(1.0 / period)                # at its own instants only
    assert a["ctrl.z"][-1] != 0.0


def test_with_timing_models_and_rollback(two_mass_fmu):
    """Random delays (the plant's steps split) and lost measurements, snapshot and
    restore in the middle: bit for bit, the same calls."""
    timing = TimingConfig({"ctrl": TimingOptions(seed=2, delay=Uniform(0.0, 0.004),
                                                 sensor_loss=LossModel("bernoulli", p=0.2))})
    comps, conns = loop(two_mass_fmu[2])
    m = Master(comps, conns, MasterOptions(stop=1.0, step=H), timing=timing)
    m.initialize()
    assert type(m._stepper) is CompiledStepper
    advance_with_rollback(m, 300, 300)
    result, noted = m.result(), comps[2].calls
    m.terminate()
    python, calls = python_loop_run()
    assert_same(result, python)
    assert noted == calls["ctrl"]


def test_a_failing_step_fails_as_in_the_python_loop(two_mass_fmu):
    """The component's ValueError from step: the same StepFailed, with the raising line,
    and the same partial result."""
    (a, _), (b, _) = run_both(lambda: loop(two_mass_fmu[2], zmax=0.01), stop=3.0)
    assert isinstance(a, StepFailed) and a.call == "step" and a.status == "ValueError"
    assert a.location and a.location.split(":")[0] == b.location.split(":")[0]
    assert a.location.split(": ", 1)[1] == b.location.split(": ", 1)[1]   # the raising line
    assert_same(a, b)


class Timed(NotingPI):
    """Notes the times it is told (``set_time``) too."""

    def set_time(self, t):
        self.calls.append(("set_time", t))


def test_set_time_at_the_instants_of_the_python_loop(two_mass_fmu):
    def build():
        comps, conns = loop(two_mass_fmu[2])
        comps[2] = Timed("ctrl", sample_period=5 * H)
        return comps, conns

    (a, calls_a), (b, calls_b) = run_both(build)
    assert_same(a, b)
    assert calls_a == calls_b
    times = [c[1] for c in calls_a if c[0] == "set_time"]
    np.testing.assert_array_equal(times, np.arange(201) * 5 * H)
