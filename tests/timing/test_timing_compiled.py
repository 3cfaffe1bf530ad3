"""The timing models and the sample-time jitter in the compiled loop: bit for bit the
Python loop's recorded runs (tests/python_loop_reference.py) (random delays, jitter, drift, dropouts held or zeroed, a shared
processor, a network, an FMU as the timed controller, rounding under Jacobi, rollback),
and the exact analytic solution of a delay inside the communication step."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import cosim
from cosim.components.component import Component
from cosim.components.kernel import ADVANCE, OUTPUTS, CompiledKernel, kernel_signature
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, MasterOptions
from cosim.master.compiled import CompiledStepper
from cosim.timing import (
    LossModel,
    NetworkOptions,
    ProcessorOptions,
    TimingConfig,
    TimingOptions,
)
from cosim.timing.distributions import Constant, Uniform
from fmus.build import build_cached
from python_loop_reference import advance_with_rollback, python_loop_result
from timing_components import analytic_delayed_loop

numba = pytest.importorskip("numba")

ROOT = pathlib.Path(__file__).resolve().parents[2]
K = 2.0


class PKernel(Component):
    """``u = -k x`` sampled, with a kernel doing the same operation."""

    input_names = ("x",)
    output_names = ("u",)
    input_start = {"x": 0.0}
    direct_feedthrough = {"u": frozenset({"x"})}

    def __init__(self, name, *, k=K, sample_period=None):
        self.name, self.k, self.sample_period = name, k, sample_period

    def setup(self, start_time):
        self.x = 0.0

    def set_inputs(self, values):
        self.x = float(values[0])

    def evaluate(self):
        return np.array([-self.k * self.x])

    def step(self, time, step_size):
        pass

    def get_state(self):
        return self.x

    def set_state(self, state):
        self.x = state

    def compiled_kernel(self):
        return CompiledKernel(_p_kernel(), np.array([self.k]), lambda data: None,
                              lambda code: ValueError(f"kernel code {code}"))


_KERNEL: list = []


def _p_kernel():
    if not _KERNEL:
        @numba.cfunc(kernel_signature(), cache=True)
        def kernel(data, n_data, inputs, n_inputs, outputs, n_outputs, t, h, action):
            if action == OUTPUTS:
                outputs[0] = -data[0] * inputs[0]
                return 0
            if action == ADVANCE:
                return 0
            return 3

        _KERNEL.append(kernel)
    return _KERNEL[0]


def loops(fmu, n=1):
    """``n`` LinearODE plants, each under its own P controller ``ctrl{k}``."""
    comps, conns = [], []
    for k in range(n):
        comps += [FMUComponent(f"plant{k}", fmu, parameters={"a": 1.0, "b": 1.0,
                                                             "x0": 1.0 + k}),
                  PKernel(f"ctrl{k}", k=K + k, sample_period=0.01)]
        conns += [Connection(f"plant{k}", "x", f"ctrl{k}", "x"),
                  Connection(f"ctrl{k}", "u", f"plant{k}", "u")]
    return comps, conns


def run_both(build, timing, *, stop=1.0, step=0.001, snapshot=False, **kwargs):
    """The run compiled (asserted to be), and the Python loop's as recorded: results."""
    options = kwargs.pop("options", {})
    comps, conns = build()
    m = cosim.Master(comps, conns, MasterOptions(stop=stop, step=step, **options),
                     timing=timing, **kwargs)
    m.initialize()
    assert type(m._stepper) is CompiledStepper and not m._stepper.interpreted
    if snapshot:
        advance_with_rollback(m, 300, 400)
    else:
        m.advance()
    out = m.result()
    m.terminate()
    return out, python_loop_result()


def assert_same(a, b):
    assert (a.status, a.message) == (b.status, b.message) == ("ok", "")
    assert a.names == b.names
    for name in a.names:
        np.testing.assert_array_equal(a.data[name], b.data[name], err_msg=name)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_delay_inside_the_step_compiled_is_exact(linear_ode_fmu, linear_ode_fmu3,
                                                 fmi_version):
    """T = H = 0.01, a constant delay 0.0037: the plant's step split there, compiled,
    equals the analytic solution to the FMU solver's tolerance and the Python loop bit
    for bit."""
    fmu = linear_ode_fmu if fmi_version == 2 else linear_ode_fmu3
    timing = TimingConfig({"ctrl0": TimingOptions(delay=Constant(0.0037))})
    a, b = run_both(lambda: loops(fmu), timing, step=0.01)
    assert_same(a, b)
    np.testing.assert_allclose(a.data["plant0.x"], analytic_delayed_loop(0.01, 0.0037, 100, k=K),
                               rtol=1e-7, atol=1e-9)


def random_timing(seed, **extra):
    return TimingOptions(seed=seed, delay=Uniform(0.0, 0.015), jitter=Uniform(0.0, 0.002),
                         drift_ppm=300.0, sensor_loss=LossModel("bernoulli", p=0.1),
                         actuator_loss=LossModel("gilbert-elliott", p_gb=0.05, p_bg=0.5,
                                                 on_loss="zero"), **extra)


@pytest.mark.parametrize("seed", [1, 2])
def test_random_delays_jitter_drift_dropouts_bit_identical(linear_ode_fmu, seed):
    """Uniform delays (split steps), jitter and drift (variable controller steps),
    Bernoulli measurement losses (held) and Gilbert-Elliott output losses (zeros)."""
    timing = TimingConfig({"ctrl0": random_timing(seed)})
    a, b = run_both(lambda: loops(linear_ode_fmu), timing)
    assert_same(a, b)
    s = cosim.Master(*loops(linear_ode_fmu), MasterOptions(stop=1.0, step=0.001),
                     timing=timing).timing_schedules["ctrl0"]
    assert s.sample_lost.any() and s.actuation_lost.any() and s.event_split.any()
    assert (a.data["ctrl0.u"] == 0.0).sum() > 1          # zeros applied on a loss


def test_sensor_loss_held_and_rounded_under_jacobi(linear_ode_fmu):
    """Jacobi: the instants between points rounded to the next point (no split), the
    measurement losses held: bit for bit."""
    timing = TimingConfig({"ctrl0": TimingOptions(
        seed=4, delay=Uniform(0.0, 0.02), sensor_loss=LossModel("bernoulli", p=0.3))})
    a, b = run_both(lambda: loops(linear_ode_fmu), timing, options={"ordering": "jacobi"})
    assert_same(a, b)


def test_shared_processor_and_networks_bit_identical(linear_ode_fmu):
    """Two controllers on one fixed-priority processor, the measurements on a lossy
    network with a latency, the outputs on a network with a bandwidth."""
    timing = TimingConfig(
        {"ctrl0": TimingOptions(seed=1, cpu="cpu", priority=1.0,
                                execution_time=Uniform(0.001, 0.004),
                                sensor_network="can", actuator_network="eth",
                                frame_bytes=8.0),
         "ctrl1": TimingOptions(seed=2, cpu="cpu", priority=2.0,
                                execution_time=Uniform(0.002, 0.006),
                                sensor_network="can", frame_bytes=8.0)},
        processors={"cpu": ProcessorOptions()},
        networks={"can": NetworkOptions(latency=Uniform(0.0, 0.001),
                                        loss=LossModel("bernoulli", p=0.1), seed=3),
                  "eth": NetworkOptions(bandwidth=2e4, seed=4)})
    a, b = run_both(lambda: loops(linear_ode_fmu, n=2), timing)
    assert_same(a, b)


def test_rollback_replays_the_timing_compiled(linear_ode_fmu):
    """Snapshot, advance, restore, run on: bit for bit the Python loop's run."""
    timing = TimingConfig({"ctrl0": random_timing(3)})
    assert_same(*run_both(lambda: loops(linear_ode_fmu), timing, snapshot=True))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_as_the_timed_controller(linear_ode_fmu, fmi_version):
    """The PD FMU (bench/models/PDController) as the timed component, its inputs set
    and outputs read by the compiled loop's C calls at its samples."""
    pd = build_cached(ROOT / "bench" / "models" / "PDController", fmi_version)
    plant = linear_ode_fmu if fmi_version == 2 else build_cached(
        ROOT / "tests" / "master" / "models" / "LinearODE", 3)

    def build():
        comps = [FMUComponent("plant", plant, parameters={"x0": 1.0}),
                 FMUComponent("ctrl", pd, sample_period=0.005,
                              parameters={"Kp": 3.0, "Kd": 0.0})]
        return comps, [Connection("plant", "x", "ctrl", "x2"),
                       Connection("ctrl", "u", "plant", "u")]

    timing = TimingConfig({"ctrl": TimingOptions(seed=5, delay=Uniform(0.0, 0.004),
                                                 sensor_loss=LossModel("bernoulli", p=0.2))})
    a, b = run_both(build, timing, input_start={"ctrl.v2": 0.0, "ctrl.r": 0.0})
    assert_same(a, b)
    assert np.abs(a.data["ctrl.u"]).max() > 0.5


def test_sample_time_jitter_bit_identical(linear_ode_fmu):
    """The older sample-time jitter (whole steps drawn per sample): the controller's
    instants k*m + j_k, the draws of its generator, bit for bit."""
    def build():
        comps, conns = loops(linear_ode_fmu)
        comps[1].sample_period = 0.005
        return comps, conns

    a, b = run_both(build, None, jitter={"ctrl0": (3, 9)})
    assert_same(a, b)
    u = a.data["ctrl0.u"]
    gaps = np.diff(np.flatnonzero(np.diff(u) != 0.0))
    assert set(gaps) <= set(range(2, 9)) and len(set(gaps)) > 2   # 5 + (j_{k+1} - j_k)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_failure_inside_a_split_step_as_in_python(fmi_version):
    """StepError's derivative turns NaN at t = 0.0545, inside the piece [0.0537, 0.06]
    of a step split at an actuation instant: the same StepFailed (call, status, the
    time the piece starts) and the same partial result."""
    def run():
        plant = FMUComponent("plant", build_cached(ROOT / "tests" / "master" / "models"
                                                   / "StepError", fmi_version),
                             parameters={"t_fail": 0.0545})
        m = cosim.Master([plant, PKernel("ctrl", sample_period=0.01)],
                         [Connection("plant", "x", "ctrl", "x"),
                          Connection("ctrl", "u", "plant", "u")],
                         MasterOptions(stop=0.2, step=0.01),
                         timing=TimingConfig({"ctrl": TimingOptions(delay=Constant(0.0037))}))
        m.initialize()
        assert type(m._stepper) is CompiledStepper
        with pytest.raises(cosim.errors.StepFailed) as info:
            m.advance()
        m.terminate()
        return info.value

    a, b = run(), python_loop_result()
    assert str(a) == str(b) and a.call == b.call and a.status == b.status == "Error"
    assert a.time == b.time == pytest.approx(0.0537, abs=1e-12)
    for name in a.result.names:
        np.testing.assert_array_equal(a.result.data[name], b.result.data[name])
    assert len(a.result.data["time"]) == 6
