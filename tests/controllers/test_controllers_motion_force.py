"""The motion/force sliding-mode controller (controllers.motion_force) against the
matrix-form reference of tests/controllers/lian1998_reference.py, and its force loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lian1998_reference as ref
from controllers.motion_force import (
    ConstraintViolation,
    InitialPositionInadmissible,
    MotionForceSMC,
)
from cosim.errors import ConfigError, UserError

LAWS = ("sgn", "boundary_layer", "linear")
FORMS = ("solvable", "literal")
Q0 = (math.sqrt(0.99), 0.1)              # the spec's initial position, q2(0) = 0.1 m


def _controller(t=0.0, z=0.0, **params):
    c = MotionForceSMC("ctrl", sample_period=1e-3, z0=z, **params)
    c.setup(0.0)
    c.set_time(t)
    return c


def _outputs(c, q, dq, lam):
    c.set_inputs([q[0], q[1], dq[0], dq[1], lam])
    return dict(zip(c.output_names, c.evaluate(), strict=True))


def _random_states(n, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        ang = rng.uniform(-1.2, 1.2)
        q = np.array([math.cos(ang), math.sin(ang)])
        w = rng.uniform(-2, 2)
        dq = w * np.array([-q[1], q[0]])        # tangent to the circle
        yield rng.uniform(0, 20), q, dq, rng.uniform(-20, 40), rng.uniform(-1, 1)


@pytest.mark.parametrize("formulation", FORMS)
@pytest.mark.parametrize("switching", LAWS)
def test_law_agrees_with_the_matrix_form(switching, formulation):
    for t, q, dq, lam, z in _random_states(25):
        c = _controller(t, z, switching=switching, formulation=formulation)
        y = _outputs(c, q, dq, lam)
        tau, s = ref.law(t, q, dq, lam, z, switching, formulation)
        np.testing.assert_allclose([y["tau1"], y["tau2"]], tau, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose([y["s1"], y["s2"]], s, rtol=1e-12, atol=1e-13)
        q2d, dq2d, _, lam_d = ref.desired(t)
        assert y["e_q2"] == pytest.approx(q2d - q[1], abs=1e-14)
        assert y["e_dq2"] == pytest.approx(dq2d - dq[1], abs=1e-14)
        assert y["e_lambda"] == pytest.approx(lam_d - lam, abs=1e-12)
        assert (y["q2d"], y["dq2d"], y["lambda_d"]) == pytest.approx((q2d, dq2d, lam_d),
                                                                      abs=1e-14)


def test_desired_velocity_and_acceleration_are_the_derivatives():
    c = _controller()
    for t in (0.0, 0.7, 2.0, 4.5):
        d = 1e-6
        (_, v0, a0, _), (pp, vp, _, _), (pm, vm, _, _) = (c.desired(t), c.desired(t + d),
                                                           c.desired(t - d))
        assert v0 == pytest.approx((pp - pm) / (2 * d), abs=1e-8)
        assert a0 == pytest.approx((vp - vm) / (2 * d), abs=1e-8)


@pytest.mark.parametrize("formulation", FORMS)
def test_direct_feedthrough_is_declared_exactly(formulation):
    c = _controller(1.3, 0.2, formulation=formulation)
    q, dq, lam = np.array([math.cos(0.3), math.sin(0.3)]), np.array([-0.1, 0.3]), 12.0
    base = np.array([q[0], q[1], dq[0], dq[1], lam])

    def evaluate(inputs):
        c.set_inputs(inputs)
        return c.evaluate()

    y0 = evaluate(base)
    for j, name in enumerate(c.input_names):
        x = base.copy()
        x[j] += 1e-3 if name not in ("q1", "q2") else 0.0
        if name in ("q1", "q2"):       # move along the circle (the check needs it)
            ang = 0.3 + (1e-3 if name == "q2" else -1e-3)
            x[0], x[1] = math.cos(ang), math.sin(ang)
        changed = {o for o, a, b in zip(c.output_names, y0, evaluate(x), strict=True)
                   if abs(a - b) > 1e-12 * (1 + abs(a))}
        declared = {o for o, deps in c.direct_feedthrough.items()
                    if name in deps or (name in ("q1", "q2") and deps & {"q1", "q2"})}
        assert changed == declared, name


def test_solvable_torque_is_affine_in_the_force_and_literal_is_not():
    for form, affine in (("solvable", True), ("literal", False)):
        c = _controller(0.0, formulation=form)
        taus = np.array([[_outputs(c, Q0, (0, 0), lam)[k] for k in ("tau1", "tau2")]
                         for lam in (0.0, 15.0, 30.0)])
        second = taus[0] - 2 * taus[1] + taus[2]
        assert (np.max(np.abs(second)) < 1e-10) == affine, form


def _residual(c, q, dq, lam):
    y = _outputs(c, q, dq, lam)
    return ref.plant(q, dq, [y["tau1"], y["tau2"]])[1] - lam


@pytest.mark.parametrize("switching", LAWS)
def test_literal_force_loop_has_no_root_at_t0(switching):
    """Finding 1: plant force minus measured force, over every measured force.

    The residual is continuous and piecewise linear in lambda_m (V-shaped, the kink
    where the regressor entry a crosses zero); its minimum is 8.73 N/m > 0."""
    c = _controller(0.0, switching=switching, formulation="literal")
    lams = np.concatenate([np.linspace(-1e4, 1e4, 2001), np.linspace(0, 40, 4001)])
    res = np.array([_residual(c, Q0, (0, 0), lam) for lam in lams])
    assert np.all(res > 8.5)
    # the bottom of the V, where a = 0: independent of the scan's resolution
    _, q2 = Q0
    om1 = -q2 / Q0[0]
    a_slope = -(2 * Q0[0] + om1 * 2 * q2)             # da / d lambda_m
    a_at_10 = om1 * 5 * math.pi / 4 + ref.G           # a at lambda_m = lambda_d(0) = 10
    kink = 10 - a_at_10 / a_slope
    assert kink == pytest.approx(14.78, abs=0.01)
    bottom = _residual(c, Q0, (0, 0), kink)
    assert res.min() >= bottom - 1e-6
    expected = {"sgn": 8.729, "boundary_layer": 8.728, "linear": 8.659}[switching]
    assert bottom == pytest.approx(expected, abs=2e-3)


@pytest.mark.parametrize("switching", LAWS)
def test_solvable_force_loop_has_one_root_and_the_causal_gain_is_2_96(switching):
    """Finding 2's factor: d lambda_plant / d lambda_m of the solvable law
    = 1 + M1 q1^2 / (q1^2 + (M1/m2) q2^2) = 2.9604 at the initial position."""
    c = _controller(0.0, switching=switching)
    r0, r1 = _residual(c, Q0, (0, 0), 0.0), _residual(c, Q0, (0, 0), 1.0)
    gain = 1.0 + (r1 - r0)
    q1, q2 = Q0
    assert gain == pytest.approx(1 + 2 * q1 ** 2 / (q1 ** 2 + 2 * q2 ** 2), rel=1e-9)
    assert gain == pytest.approx(2.9604, abs=1e-4)
    root = r0 / (r0 - r1)
    assert abs(_residual(c, Q0, (0, 0), root)) < 1e-9


def test_z_is_advanced_by_the_rectangle_rule():
    c = _controller(0.0, z=0.1)
    h = 1e-2
    t = 0.0
    z = 0.1
    for lam in (9.0, 11.0, 14.0):
        c.set_time(t)
        c.set_inputs([Q0[0], Q0[1], 0.0, 0.0, lam])
        assert c.output("z") == pytest.approx(z, abs=1e-15)
        c.step(t, h)
        z += h * (10 + 5 * math.sin(t) - lam)
        t += h
    c.set_time(t)
    assert c.output("z") == pytest.approx(z, abs=1e-15)
    snap = c.get_state()
    c.step(t, h)
    c.set_state(snap)
    assert c.output("z") == pytest.approx(z, abs=1e-15)


def test_a_position_off_the_branch_at_the_first_sample_is_a_user_error():
    c = _controller()
    c.set_inputs([-math.sqrt(0.99), 0.1, 0, 0, 10])
    with pytest.raises(InitialPositionInadmissible, match=r"ctrl: at t = 0: measured q1 = "
                       r"-0\.994987 m is not > 0: off the q1 > 0 branch") as info:
        c.evaluate()
    assert isinstance(info.value, UserError)
    c.set_inputs([1.1, 0.1, 0, 0, 10])
    with pytest.raises(InitialPositionInadmissible, match=r"off the circle of radius r = 1 m"):
        c.evaluate()


def test_a_position_off_the_circle_later_is_a_run_failure():
    c = _controller()
    c.set_inputs([Q0[0], Q0[1], 0, 0, 10])
    c.step(0.0, 1e-3)
    c.set_time(1e-3)
    c.set_inputs([Q0[0] + 1e-3, Q0[1], 0, 0, 10])
    with pytest.raises(ConstraintViolation, match=r"at t = 0\.001: .* by 0\.000995 m") \
            as info:
        c.evaluate()
    assert not isinstance(info.value, UserError)


@pytest.mark.parametrize("params, match", [
    ({"Lambda": -1.0}, r"parameters\.Lambda: parameter 'Lambda' must be > 0"),
    ({"switching": "tanh"}, r"parameters\.switching: .*'sgn', 'boundary_layer', 'linear'"),
    ({"formulation": "M6"}, r"must be one of 'solvable', 'literal'"),
    ({"boundary_layer": 0.0}, r"boundary_layer' must be > 0"),
    ({"angle_amplitude": 2.0}, r"\|A\| < 1\.5"),
])
def test_bad_parameters_are_config_errors(params, match):
    with pytest.raises(ConfigError, match=match):
        MotionForceSMC("ctrl", sample_period=1e-3, **params)
