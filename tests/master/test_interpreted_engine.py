"""The interpreted engine (cosim.master.interpreted_points: the compiled loop's own
source run as plain Python, its C calls through ctypes) against the Python loop's
recorded runs (tests/python_loop_reference.py): where
numba is not enabled the master runs it, and every value, status and message is the
Python loop's, bit for bit (FMI 2 and 3, multi-rate with a computation delay and
effects, noise, Jacobi, failures, an FMU ending the run, callbacks, timing models with
split steps, algebraic loops)."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

import cosim
from cosim.components.sources import Sine
from cosim.errors import LoopNotConverged, SignalNotFinite, StepFailed
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.compiled import CompiledStepper
from cosim.master.effects import EffectConfig
from cosim.master.options import LoopSolverOptions
from cosim.results.recording import RecordOptions
from cosim.timing import LossModel, TimingConfig, TimingOptions
from cosim.timing.distributions import Uniform
from python_loop_reference import advance_with_rollback, python_loop_run
from test_compiled_callback import loop as callback_loop
from test_compiled_loop import H, assert_same, pd_fmu, pd_loop  # noqa: F401 (fixture)
from test_compiled_loop import run_both as engine_and_recorded
from test_compiled_loop_solver import fmu_ring


@pytest.fixture(autouse=True)
def no_numba(monkeypatch):
    """numba disabled: the master's engine runs interpreted."""
    monkeypatch.setenv("COSIM_NUMBA", "0")


def run_both(build, stop=1.0, **master):
    """``build()`` (components, connections, master kwargs, options) run by the
    interpreted engine (asserted to be the one that ran), and the Python loop's
    recorded run: both results, or exceptions."""
    return engine_and_recorded(build, stop, interpreted=True, **master)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmus_bit_identical(two_mass_fmu, pd_fmu, fmi_version):  # noqa: F811
    """Two FMUs and a tabulated source: every value bit for bit; the source is
    r = 0.1 + 0.2 sin(pi t) and the PD law u = -40 (x2 - r) - 8 v2 holds at each point
    (Gauss-Seidel: the plant's outputs of the point)."""
    rec = RecordOptions(signals=("plant.x2", "plant.v2", "ctrl.u", "ref.y", "ctrl.r"))
    a, b = run_both(lambda: pd_loop(two_mass_fmu[fmi_version], pd_fmu[fmi_version],
                                    recording=rec, stop=1.0))
    assert_same(a, b)
    assert len(a["time"]) == 1001 and a.status == "ok"
    np.testing.assert_array_equal(a["time"], np.arange(1001) * H)
    np.testing.assert_allclose(a["ref.y"], 0.1 + 0.2 * np.sin(np.pi * a["time"]),
                               rtol=0, atol=1e-15)
    np.testing.assert_array_equal(a["ctrl.r"], a["ref.y"])
    np.testing.assert_allclose(a["ctrl.u"], -40.0 * (a["plant.x2"] - a["ref.y"])
                               - 8.0 * a["plant.v2"], rtol=0, atol=1e-12)
    assert np.ptp(a["plant.x2"]) > 0.05


def test_multirate_delay_effects_noise_jacobi(two_mass_fmu, pd_fmu):  # noqa: F811
    """A controller at 5 H with a computation delay, a delayed, noisy and quantized
    measurement, a saturated actuation, a source at 3 H, every 3rd point recorded;
    then Jacobi: bit for bit, and the effects acted."""
    effects = {"x2": EffectConfig(delay_steps=3, quantization=1e-3, noise_std=1e-3,
                                  noise_seed=3),
               "u": EffectConfig(saturation=(-2.0, 1.5), noise_std=0.01, noise_seed=7)}
    rec = RecordOptions(signals=("plant.x2", "ctrl.u", "plant.u", "ctrl.x2"), every=3)
    ref = lambda: Sine("ref", amplitude=0.2, frequency=0.5, offset=0.1,  # noqa: E731
                       sample_period=3 * H)
    for ordering in ("gauss-seidel", "jacobi"):
        a, b = run_both(lambda o=ordering: pd_loop(
            two_mass_fmu[2], pd_fmu[2], effects=effects, ctrl_period=5 * H,
            delay={"ctrl": 2}, recording=rec, reference=ref(), ordering=o), stop=0.6)
        assert_same(a, b)
        assert a["plant.u"].max() <= 1.5 + 0.05 and np.ptp(a["plant.x2"]) > 1e-3
        q = a["ctrl.x2"] / 1e-3
        np.testing.assert_array_equal(q, np.round(q))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_failures_as_in_python(build_test_fmu, fmi_version):
    """doStep failing at t = 0.01, a NaN output at t = 0.021, the divergence limit:
    the same errors, messages and partial results."""
    def build(model, parameters, **options):
        return lambda: ([Sine("src", amplitude=1.0, frequency=2.0, offset=1.5),
                         FMUComponent("f", build_test_fmu(model, fmi_version),
                                      parameters=parameters)],
                        [Connection("src", "y", "f", "u")], {}, options)

    a, b = run_both(build("StepError", {"t_fail": 0.0105}), stop=0.05)
    assert isinstance(a, StepFailed) and a.time == 0.01 and len(a.result["time"]) == 11
    assert_same(a, b)
    a, b = run_both(build("NaNOutput", {"t_nan": 0.0203}), stop=0.05)
    assert isinstance(a, SignalNotFinite) and a.time == pytest.approx(0.021)
    assert_same(a, b)
    a, b = run_both(build("NaNOutput", {"t_nan": 0.0203}, divergence_limit=1.6), stop=0.05)
    assert a.status == "diverged" and "exceeds the divergence limit 1.6" in a.message
    assert_same(a, b)


def _with_options(build):
    comps, conns = build()
    return comps, conns, {}, {}


@pytest.mark.parametrize("period", [H, 5 * H])
def test_callbacks_the_same_calls(two_mass_fmu, period):
    """A Python component through its callback: the same calls with the same values
    in the same order, the same results; its exception at the same point."""
    def run(zmax):
        a, b = run_both(lambda: _with_options(lambda: callback_loop(
            two_mass_fmu[2], period=period, zmax=zmax)), stop=0.5)
        return a, b

    a, b = run(math.inf)
    assert_same(a, b)
    assert a["ctrl.z"][-1] != 0.0
    a, b = run(1e-4)
    assert isinstance(a, StepFailed) and "the integral left" in str(a)
    assert_same(a, b)


def test_timing_models_split_steps(two_mass_fmu):
    """Random delays (the plant's steps split at the actuation instants) and lost
    measurements held, snapshot and restore in the middle: bit for bit."""
    timing = TimingConfig({"ctrl": TimingOptions(seed=2, delay=Uniform(0.0, 0.004),
                                                 sensor_loss=LossModel("bernoulli", p=0.2))})
    comps, conns = callback_loop(two_mass_fmu[2], period=5 * H)
    rec = RecordOptions(signals=("plant.x2", "plant.u", "ctrl.u", "ctrl.z"))
    m = cosim.Master(comps, conns, MasterOptions(stop=0.5, step=H, compiled=True,
                                                 recording=rec), timing=timing)
    m.initialize()
    assert type(m._stepper) is CompiledStepper and m._stepper.interpreted
    advance_with_rollback(m, 200, 100)
    a, calls_a = m.result(), comps[2].calls
    m.terminate()
    b, calls = python_loop_run()
    calls_b = calls["ctrl"]
    assert_same(a, b)
    assert calls_a == calls_b
    changed = np.flatnonzero(np.diff(a["plant.u"])) + 1
    assert len(changed) > 10 and np.any(changed % 5 != 0)   # actuated after a delay


def test_algebraic_loop(build_test_fmu):
    """A ring of two feedthrough FMUs (y = g u + c): the loop solved at each point to the
    fixed point u0 = (g1 c0 + c1) / (1 - g0 g1)... as the Python loop; a ring without
    solution fails with the same LoopNotConverged."""
    path = build_test_fmu("Feedthrough", 2)
    ls = LoopSolverOptions(enabled=True, tolerance=1e-12, max_iterations=20)
    g, c = (0.5, -3.0), (1.0, 2.0)
    a, b = run_both(lambda: (*fmu_ring(path, g, c), {}, {"loop_solver": ls}), stop=0.05)
    assert a.status == b.status == "ok"
    y0 = (c[0] + g[0] * c[1]) / (1 - g[0] * g[1])   # y0 = g0 (g1 y0 + c1) + c0
    np.testing.assert_allclose(a["f0.y"], y0, rtol=1e-10)
    np.testing.assert_allclose(a["f1.y"], g[1] * y0 + c[1], rtol=1e-10)
    np.testing.assert_allclose(a["f0.y"], b["f0.y"], rtol=1e-11)
    a, b = run_both(lambda: (*fmu_ring(path, (1.0, 1.0), (1.0, 0.0)), {},
                             {"loop_solver": ls}), stop=0.05)
    assert isinstance(a, LoopNotConverged) and str(a) == str(b)


def test_the_log_says_interpreted(two_mass_fmu, pd_fmu, caplog):  # noqa: F811
    """``cosim -v run``'s line: the interpreted engine and why."""
    comps, conns, kwargs, _ = pd_loop(two_mass_fmu[2], pd_fmu[2])
    m = Master(comps, conns, MasterOptions(stop=0.01, step=H), **kwargs)
    with caplog.at_level(logging.INFO, logger="cosim.master.compiled"):
        m.initialize()
    m.terminate()
    assert caplog.records[-1].getMessage() == (
        "master loop: interpreted (numba is not installed, or COSIM_NUMBA=0)")
