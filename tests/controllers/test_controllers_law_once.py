"""The control law is computed once per sample, with bit-identical results.

``evaluate`` and ``step`` at one instant share one evaluation of the SMC law (eqs. 14-15)
(``SlidingModeController._control`` keeps it for the inputs it was computed from until the
state changes).  The reference is the same controller with the kept value discarded
before every call, i.e. the law recomputed each time, as before the cache: outputs and
states must be equal bit for bit; and ``evaluate_into`` writes what ``evaluate`` returns.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.smc import SlidingModeController
from controllers.smc_hinf import SMCHinfController

XD2 = 0.2269
XD1 = XD2 - 0.14647 - 0.05151 - 0.0126 / 2

CASES = [
    (SlidingModeController, {}),
    (SlidingModeController, {"switching": "sat", "phi": 0.02, "integration": "rectangle"}),
    (SMCHinfController, {"feedback": "state"}),
    (SMCHinfController, {"feedback": "output"}),
    (SMCHinfController, {"feedback": "output", "filter_integration": "euler"}),
]


class Recomputing:
    """Wraps a controller; drops the kept law before every call (the law recomputed)."""

    def __init__(self, ctrl):
        self.ctrl = ctrl

    def __getattr__(self, name):
        method = getattr(self.ctrl, name)

        def call(*args):
            self.ctrl._memo = None
            return method(*args)
        return call


def measurements(n: int, n_inputs: int) -> np.ndarray:
    rng = np.random.default_rng(11)
    y = np.zeros((n, n_inputs))
    y[:, 0] = XD1 + 0.01 * np.cumsum(rng.normal(0, 0.1, n))
    y[:, 1] = rng.normal(0, 0.05, n)
    y[:, 2] = rng.uniform(-0.5, 0.5, n)
    y[:, 3] = XD2 + 0.01 * np.cumsum(rng.normal(0, 0.1, n))
    y[:, 4] = rng.normal(0, 0.05, n)
    y[:, 5] = rng.uniform(-0.5, 0.5, n)
    return y


def run(ctrl, inputs, h, evaluations=2):
    """Outputs (evaluated ``evaluations`` times per sample, as a loop solver may) and the
    state after every sample."""
    ctrl.setup(0.0)
    outs, states = [], []
    for k, y in enumerate(inputs):
        ctrl.set_inputs(y)
        for _ in range(evaluations):
            outs.append(ctrl.evaluate())
        ctrl.step(k * h, h)
        states.append(ctrl.get_state()["state"])
    return np.array(outs), states


@pytest.mark.parametrize("cls,kw", CASES)
def test_cached_law_equals_recomputed_law_bit_for_bit(cls, kw):
    h = 1e-2
    a = cls("a", sample_period=h, **kw)
    b = cls("b", sample_period=h, **kw)
    inputs = measurements(200, len(a.input_names))
    out_a, st_a = run(a, inputs, h)
    out_b, st_b = run(Recomputing(b), inputs, h)
    np.testing.assert_array_equal(out_a, out_b)
    assert np.ptp(out_a[:, 0]) > 1.0            # u moves: the law does work
    for sa, sb in zip(st_a, st_b, strict=True):
        assert sa.keys() == sb.keys()
        for key in sa:
            np.testing.assert_array_equal(sa[key], sb[key])


def test_law_computed_once_per_sample():
    ctrl = SlidingModeController("c", sample_period=1e-3)
    calls = []
    original = ctrl._coordinates
    ctrl._coordinates = lambda values: calls.append(1) or original(values)
    inputs = measurements(50, 6)
    run(ctrl, inputs, 1e-3, evaluations=3)
    assert len(calls) == len(inputs)


def test_new_inputs_or_a_restored_state_recompute_the_law():
    ctrl = SlidingModeController("c", sample_period=1e-2)
    fresh = SlidingModeController("f", sample_period=1e-2)
    y = measurements(3, 6)
    for c in (ctrl, fresh):
        c.setup(0.0)
    ctrl.set_inputs(y[0])
    ctrl.evaluate()
    ctrl.set_inputs(y[1])                        # same instant, new inputs
    fresh.set_inputs(y[1])
    np.testing.assert_array_equal(ctrl.evaluate(), fresh.evaluate())
    snap = ctrl.get_state()
    ctrl.step(0.0, 1e-2)
    ctrl.set_inputs(y[2])
    moved = ctrl.evaluate()
    ctrl.set_state(snap)                         # back to t_0 with y[1]
    np.testing.assert_array_equal(ctrl.evaluate(), fresh.evaluate())
    ctrl.step(0.0, 1e-2)
    ctrl.set_inputs(y[2])
    np.testing.assert_array_equal(ctrl.evaluate(), moved)


@pytest.mark.parametrize("cls,kw", CASES)
def test_evaluate_into_writes_what_evaluate_returns(cls, kw):
    ctrl = cls("c", sample_period=1e-2, **kw)
    ctrl.setup(0.0)
    out = np.full(len(ctrl.output_names), np.nan)
    for k, y in enumerate(measurements(20, len(ctrl.input_names))):
        ctrl.set_inputs(y)
        ctrl.evaluate_into(out)
        np.testing.assert_array_equal(out, ctrl.evaluate())
        ctrl.step(k * 1e-2, 1e-2)


def test_subclass_overriding_outputs_keeps_its_outputs_in_evaluate_into():
    class Doubled(SlidingModeController):
        def _outputs(self, inputs):
            return 2.0 * super()._outputs(inputs)

    ctrl = Doubled("c", sample_period=1e-2)
    plain = SlidingModeController("p", sample_period=1e-2)
    y = measurements(1, 6)[0]
    out = np.empty(len(ctrl.output_names))
    for c in (ctrl, plain):
        c.setup(0.0)
        c.set_inputs(y)
    ctrl.evaluate_into(out)
    np.testing.assert_array_equal(out, 2.0 * plain.evaluate())


@pytest.mark.parametrize("cls,kw", CASES)
def test_evaluate_after_step_with_the_same_inputs_sees_the_new_state(cls, kw):
    # the protocol: after step(t_k, h), evaluate() describes t_k + h (inputs held)
    a = cls("a", sample_period=1e-2, **kw)
    b = cls("b", sample_period=1e-2, **kw)
    y = measurements(1, len(a.input_names))[0]
    for c in (a, b):
        c.setup(0.0)
        c.set_inputs(y)
    before = a.evaluate()
    a.step(0.0, 1e-2)
    b.step(0.0, 1e-2)
    b._memo = None
    after = a.evaluate()
    np.testing.assert_array_equal(after, b.evaluate())
    assert not np.array_equal(after, before)    # the integrals and zeta moved


@pytest.mark.parametrize("model", ["smooth", "corrected"])
def test_contact_model_as_two_numbers_rounds_as_contact_force(model):
    # the per-sample law and the compiled filter take eta as a tanh(b Delta / c)
    from controllers.model import contact_force, eta, eta_coefficients, eta_function

    c, k = 0.0126, 375.42
    a, b = eta_coefficients(c, model)
    f = eta_function(c, model)
    deltas = np.random.default_rng(2).normal(0, 0.02, 2000).tolist() + [0.0, -0.0, c, -c]
    for d in deltas:
        assert f(d) == eta(d, c, model) == a * math.tanh(b * d / c)
        assert k * (d + a * math.tanh(b * d / c)) == contact_force(d, k, c, model)
