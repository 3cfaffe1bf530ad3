"""Connection noise and rounding to an integer (``convert = "round"``) in the compiled
loop: bit for bit the Python loop's recorded runs, and the noise the inputs receive is the
seeded generator's sequence (one draw per point at which the destination receives)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.components.sources import Sine
from cosim.master import Master, MasterOptions
from cosim.master.compiled import CompiledStepper
from cosim.master.effects import EffectConfig
from cosim.results.recording import RecordOptions
from python_loop_reference import advance_with_rollback, python_loop_result
from test_compiled_loop import H, assert_same, kernel_loop, pd_fmu, pd_loop, run_both

pytest.importorskip("numba")

__all__ = ["pd_fmu"]  # the module fixture, shared

REC = RecordOptions(signals=("plant.x2", "ctrl.x2", "ctrl.u", "plant.u", "ctrl.r", "ref.y"))


@pytest.mark.parametrize("ctrl_period", [None, 5 * H])
def test_noise_bit_identical_and_the_generator_s_sequence(two_mass_fmu, pd_fmu, ctrl_period):
    """Noise on the measurement (with a delay and a quantization after it) and on the
    actuation, the controller every point or every 5th: every value bit for bit; the
    noise ctrl.u carries into plant.u is 0.01 times default_rng(7)'s standard normals,
    one per point the plant receives (every point: over several compiled stretches)."""
    effects = {"x2": EffectConfig(noise_std=1e-3, noise_seed=3, delay_steps=2),
               "u": EffectConfig(noise_std=0.01, noise_seed=7)}
    a, b = run_both(lambda: pd_loop(two_mass_fmu[2], pd_fmu[2], effects=effects,
                                    ctrl_period=ctrl_period, recording=REC))
    assert_same(a, b)
    assert a.status == "ok" and len(a["time"]) == 2001
    z = np.random.default_rng(7).standard_normal(2001) * 0.01
    np.testing.assert_allclose(a["plant.u"] - a["ctrl.u"], z, rtol=0, atol=1e-14)


def test_noise_through_snapshot_and_restore(two_mass_fmu):
    """Advance, snapshot, advance, restore, run on: the noisy connection's generator is
    rolled back with the run in the compiled loop as in the Python loop, bit for bit."""
    comps, conns, kwargs, _ = kernel_loop(two_mass_fmu[2])
    conns[0] = type(conns[0])("plant", "x2", "ctrl", "x2",
                              effects=EffectConfig(noise_std=2e-3, noise_seed=11))
    m = Master(comps, conns, MasterOptions(stop=1.0, step=H), **kwargs)
    m.initialize()
    assert type(m._stepper) is CompiledStepper
    advance_with_rollback(m, 300, 400)
    result = m.result()
    m.terminate()
    assert_same(result, python_loop_result())


def test_round_to_integer_bit_identical(two_mass_fmu, pd_fmu):
    """A connection rounding to an integer (ties to even) after a saturation: the
    controller receives round(clip(ref.y)), bit for bit as in the Python loop."""
    effects = EffectConfig(saturation=(-1.5, 2.5), to_integer=True)

    def build():
        comps, conns, kwargs, options = pd_loop(
            two_mass_fmu[2], pd_fmu[2], recording=REC,
            reference=Sine("ref", amplitude=3.0, frequency=1.0, offset=0.0))
        conns[2] = type(conns[2])("ref", "y", "ctrl", "r", effects=effects)
        return comps, conns, kwargs, options

    a, b = run_both(build)
    assert_same(a, b)
    np.testing.assert_array_equal(a["ctrl.r"], np.round(np.clip(a["ref.y"], -1.5, 2.5)))
    assert set(np.unique(a["ctrl.r"])) == {-2.0, -1.0, 0.0, 1.0, 2.0}
