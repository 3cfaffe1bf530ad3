"""ConstrainedArm against independent scipy references (``arm_reference.py``).

Torques tau1 = 25 + 3 sin 2t N, tau2 = 2 cos t N, sampled at t_k and held over each
communication step by the FMU and by the references alike (the FMU's view exactly).
(The weight is M1 g = 19.62 N: with tau1 around 25 N the arm swings on the branch
q1 > 0, theta in about [-0.9, 0.6] rad over 5 s; tau1 = 20 N would let it leave the
branch, where the reduced reference does not apply.)

Tolerances (stated; errors relative to the range of each output over the run):
- Co-Simulation (FMU rel_tol = 1e-10, abs_tol = 1e-12; references DOP853 rtol 1e-12,
  atol 1e-14): every output, lambda included, within 1e-8 of its range at every
  communication point, against the reduced q2 dynamics and, separately, against the
  Cartesian index-1 form; with the FMU's default rel_tol = 1e-8 within 1e-6.
- Constraint on the FMU's outputs: |q1^2 + q2^2 - r^2| <= 1e-14 r^2 and
  |q1 dq1 + q2 dq2| <= 1e-14 r max|dq| over the run (round-off: the state is the angle).
- lambda at t = 0 for trial torques: the reduced formula to 1e-12 relative
  (|lambda| + 1 N/m).
- Model Exchange through fmpy's CVODE (relative_tolerance 1e-10, constant torques):
  within 1e-6 of each output's range.
- Energy (tau = 0): total energy T + M1 g q1 (and, for g = 0, the kinetic energy)
  constant within 1e-7 of M1 g r + T(0) over 5 s of swinging round the circle.
"""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest

import arm_reference as ref
from fmus_driver import Driver

CS_TOL = 1e-8
CS_TOL_DEFAULT_SOLVER = 1e-6
ME_TOL = 1e-6
RESIDUAL_TOL = 1e-14
LAMBDA_TOL = 1e-12
ENERGY_TOL = 1e-7
TIGHT = dict(rel_tol=1e-10, abs_tol=1e-12)

# (communication step, number of steps): 5 s, 5 s, 3 s
GRIDS = [(0.01, 500), (0.05, 100), (0.0037, 811)]
PARAMS = {"paper": ref.PAPER, "general": ref.GENERAL}

_reference_cache: dict = {}


def reference(form_name: str, p_name: str, h: float, n: int, tau=ref.tau_smooth):
    key = (form_name, p_name, h, n, tau.__name__)
    if key not in _reference_cache:
        form = {"reduced": ref.REDUCED, "cartesian": ref.CARTESIAN}[form_name]
        _reference_cache[key] = ref.simulate_zoh(form, PARAMS[p_name], h, n, tau)[1]
    return _reference_cache[key]


def _set_tau(d: Driver, tau: tuple[float, float]) -> None:
    d.set(tau1=tau[0], tau2=tau[1])


def run_cs(fmu_path, p: ref.ArmParams, h: float, n: int, tau=ref.tau_smooth,
           **solver) -> np.ndarray:
    """Step the CS FMU on t_k = k h with tau(t_k) held; outputs (5 x (n+1)): column 0
    after initialization with tau(0) set, column k+1 after step k (tau(t_k) still set)."""
    d = Driver(fmu_path, "CS")
    try:
        d.setup(0.0, **p.start_values(), **solver)
        out = np.empty((len(ref.OUTPUTS), n + 1))
        _set_tau(d, tau(0.0))
        out[:, 0] = d.get(*ref.OUTPUTS)
        for k in range(n):
            t = k * h
            _set_tau(d, tau(t))
            d.step(t, h)
            out[:, k + 1] = d.get(*ref.OUTPUTS)
        return out
    finally:
        d.close()


def assert_close(out, expected, tol, label):
    for i, name in enumerate(ref.OUTPUTS):
        span = np.ptp(expected[i])
        assert span > 0, f"{label}: {name} does not move"
        err = np.max(np.abs(out[i] - expected[i]))
        assert err <= tol * span, f"{label}: {name} error {err:.3g} > {tol:g} x range {span:.3g}"


@pytest.mark.parametrize("p_name", sorted(PARAMS))
@pytest.mark.parametrize("h,n", GRIDS)
@pytest.mark.parametrize("version", [2, 3])
def test_cs_matches_reduced_dynamics(arm_fmu, version, h, n, p_name):
    expected = reference("reduced", p_name, h, n)
    out = run_cs(arm_fmu[version], PARAMS[p_name], h, n, **TIGHT)
    assert_close(out, expected, CS_TOL, f"FMI{version} CS h={h} {p_name} vs reduced")
    assert out[0].min() > 0.5 * PARAMS[p_name].r  # stayed on the branch q1 > 0


@pytest.mark.parametrize("p_name", sorted(PARAMS))
@pytest.mark.parametrize("version", [2, 3])
def test_cs_matches_cartesian_index1(arm_fmu, version, p_name):
    h, n = GRIDS[0]
    expected = reference("cartesian", p_name, h, n)
    out = run_cs(arm_fmu[version], PARAMS[p_name], h, n, **TIGHT)
    assert_close(out, expected, CS_TOL, f"FMI{version} CS {p_name} vs Cartesian")


def test_default_solver_tolerance(arm_fmu):
    h, n = GRIDS[0]
    out = run_cs(arm_fmu[2], ref.PAPER, h, n)
    assert_close(out, reference("reduced", "paper", h, n), CS_TOL_DEFAULT_SOLVER,
                 "FMI2 CS default rel_tol")


@pytest.mark.parametrize("p_name", sorted(PARAMS))
@pytest.mark.parametrize("version", [2, 3])
def test_constraint_holds_to_round_off(arm_fmu, version, p_name):
    p = PARAMS[p_name]
    h, n = GRIDS[0]
    q1, q2, dq1, dq2, _ = run_cs(arm_fmu[version], p, h, n)
    position = np.abs(q1 ** 2 + q2 ** 2 - p.r ** 2)
    velocity = np.abs(q1 * dq1 + q2 * dq2)
    speed = np.max(np.hypot(dq1, dq2))
    assert speed > 0.1
    assert position.max() <= RESIDUAL_TOL * p.r ** 2, position.max()
    assert velocity.max() <= RESIDUAL_TOL * p.r * speed, velocity.max()


@pytest.mark.parametrize("p_name", sorted(PARAMS))
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("dq2_0", [0.0, 0.8])
def test_lambda_is_direct_feedthrough(arm_fmu, version, p_name, dq2_0):
    """After initialization at t = 0, each trial torque changes lambda at once (no step)
    to the reduced formula's value; the positions and velocities do not change."""
    p = ref.ArmParams(**{**PARAMS[p_name].start_values(), "dq2_0": dq2_0})
    d = Driver(arm_fmu[version], "CS")
    try:
        d.setup(0.0, **p.start_values())
        state = d.get("q1", "q2", "dq1", "dq2")
        previous = None
        for tau in [(0.0, 0.0), (19.62, 0.0), (25.0, -3.0), (-7.5, 12.0), (1e3, 1e2)]:
            _set_tau(d, tau)
            lam = d.get("lambda")[0]
            want = ref.reduced_lambda(p.q2_0, p.dq2_0, tau, p)
            assert math.isclose(lam, want, rel_tol=0, abs_tol=LAMBDA_TOL * (abs(want) + 1)), \
                (tau, lam, want)
            assert lam != previous
            previous = lam
            assert d.get("q1", "q2", "dq1", "dq2") == state
            assert d.time() == 0.0
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_cvode(arm_fmu, version):
    h, n = 0.01, 300
    tau = (23.0, 1.5)

    def constant(t):
        return tau

    constant.__name__ = "constant_23_1.5"
    expected = reference("reduced", "paper", h, n, constant)
    res = fmpy.simulate_fmu(str(arm_fmu[version]), fmi_type="ModelExchange", solver="CVode",
                            relative_tolerance=1e-10, stop_time=n * h, output_interval=h,
                            start_values={"tau1": tau[0], "tau2": tau[1]},
                            output=list(ref.OUTPUTS))
    time = res["time"]
    grid = np.arange(n + 1) * h
    rows = [np.flatnonzero(np.abs(time - tk) < 1e-9)[-1] for tk in grid]
    out = np.vstack([res[name][rows] for name in ref.OUTPUTS])
    assert_close(out, expected, ME_TOL, f"FMI{version} ME")


@pytest.mark.parametrize("g", [9.81, 0.0])
@pytest.mark.parametrize("version", [2, 3])
def test_energy_conserved_round_the_circle(arm_fmu, version, g):
    """tau = 0: T + M1 g q1 is constant while the arm swings (g = 9.81: it falls off the
    top through q1 = 0 to the bottom and back; g = 0: it runs round the circle with
    constant kinetic energy). The plant stays valid on the whole circle."""
    p = ref.ArmParams(g=g, dq2_0=1.5)
    h, n = 0.01, 500
    out = run_cs(arm_fmu[version], p, h, n, tau=ref.tau_zero)
    kinetic, total = ref.energy(out, p)
    scale = p.M1 * 9.81 * p.r + kinetic[0]
    drift = np.max(np.abs(total - total[0]))
    assert drift <= ENERGY_TOL * scale, drift
    assert out[0].min() < -0.9 * p.r  # reached the far side: q1 < 0
    residual = np.abs(out[0] ** 2 + out[1] ** 2 - p.r ** 2).max()
    assert residual <= RESIDUAL_TOL * p.r ** 2


@pytest.mark.parametrize("version", [2, 3])
def test_cartesian_reference_round_the_circle(arm_fmu, version):
    """Through the edge of the branch (q1 = 0), where the reduced model fails, the FMU
    still matches the Cartesian index-1 form (tau = 0, falling from near the top)."""
    p = ref.ArmParams(dq2_0=1.5)
    h, n = 0.01, 300
    _, expected = ref.simulate_zoh(ref.CARTESIAN, p, h, n, ref.tau_zero)
    assert expected[0].min() < -0.9 * p.r
    out = run_cs(arm_fmu[version], p, h, n, tau=ref.tau_zero, **TIGHT)
    assert_close(out, expected, CS_TOL, f"FMI{version} CS through q1 = 0")
