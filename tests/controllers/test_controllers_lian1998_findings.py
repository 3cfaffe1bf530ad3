"""Lian & Lin (1998) closed loop: plant FMU ConstrainedArm + MotionForceSMC through the
scenarios, and the four findings of docs/lian1998.md, measured on runs.

1. The literal law: the master's loop solver fails at t = 0 (no root).
2. The causal implementation diverges at the gain 1 + M1 q1^2/(q1^2 + (M1/m2) q2^2)
   (2.96 at the start) per sample, for every sample period.
3. Discontinuous laws: the force error does not shrink with h, the position error
   shrinks like h; boundary layer: both shrink until the layer dominates.
4. The loop-solved boundary-layer run converges (order 1 in h) to a solve_ivp
   simulation of the continuous-time closed loop (tests/controllers/lian1998_reference.py).
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import cosim
import lian1998_reference as ref
from cosim.cli import main as cosim_main
from cosim.errors import LoopNotConverged
from cosim.study import metrics

SCENARIOS = pathlib.Path(__file__).resolve().parents[2] / "scenarios"
FIG = SCENARIOS / "lian1998_fig2_4.toml"
LITERAL = SCENARIOS / "lian1998_literal.toml"
CAUSAL = SCENARIOS / "lian1998_causal.toml"


def sampled(h, stop, law="sgn", path=FIG, **extra):
    over = {"simulation.stop": stop, "simulation.step": h, "components.ctrl.sample_period": h,
            "components.ctrl.parameters.switching": law, "plots": []}
    if path == FIG:
        over["recording.every"] = 1
    over.update(extra)
    return cosim.load_scenario(path, overrides=over)


# -- the solvable loop ----------------------------------------------------------------

@pytest.mark.parametrize("law", ["sgn", "boundary_layer", "linear"])
def test_solvable_loop_converges_in_one_or_two_newton_iterations(law, monkeypatch):
    """Python's Newton solver (cosim.master.loops) at every sample: the interpreted
    engine's own iteration is made to give up, so that each solve goes to it (the
    engine's own solver: tests/master/test_compiled_loop_solver.py)."""
    import cosim.master.compiled as engine
    from cosim.master.interpreted_points import load

    iterations = []

    def recording(*args, **kwargs):
        x, it = solve(*args, **kwargs)
        iterations.append(it)
        return x, it

    def give_up_first(L, n, *args):
        """The engine's iteration, but for its first try at each point: False."""
        if (L, n) in tried:
            return iterate(L, n, *args)    # from Python's solution: accepted at once
        tried.add((L, n))
        return False

    solve, interpreted, tried = engine.solve_loop, load(), set()
    iterate = interpreted._iterate
    monkeypatch.setattr(engine, "solve_loop", recording)
    monkeypatch.setattr(interpreted, "_iterate", give_up_first)
    r = sampled(1e-3, 0.3, law, **{"simulation.compiled": False}).run(plots=False)
    assert r.status == "ok"
    assert len(iterations) == 301                  # one solve per sample
    # the loop is linear: one Newton step solves it up to the error of the
    # forward-difference Jacobian; a second one when the torque jumps (sgn switching)
    # (measured means over 1 s: sgn 1.89, boundary_layer 1.08, linear 1.73)
    assert max(iterations) <= 2, np.bincount(iterations)


# -- finding 1 -----------------------------------------------------------------------

def test_literal_law_stops_at_t0_with_the_loop_failure():
    with pytest.raises(LoopNotConverged) as info:
        cosim.load_scenario(LITERAL, {"simulation.stop": 0.01}).run(plots=False)
    exc = info.value
    assert exc.time == 0.0
    assert {"ctrl.lambda", "plant.lambda", "ctrl.tau1", "plant.tau1"} <= set(exc.members)
    # no measured force comes closer than 8.73 N/m (test_controllers_motion_force.py)
    assert exc.residual > 8.7
    assert exc.result.status == "failed" and len(exc.result.data) == 0


def test_literal_scenario_on_the_command_line(capsys, tmp_path):
    code = cosim_main(["run", str(LITERAL), "--no-plots", "--out", str(tmp_path),
                       "--set", "simulation.stop=0.01"])
    assert code == 1
    err = capsys.readouterr().err
    assert err.startswith("cosim: run failed: algebraic loop did not converge at t = 0 after")
    assert "loop members: plant.lambda, ctrl.lambda" in err


# -- finding 2 -----------------------------------------------------------------------

def causal_gain(q1, q2, m1=1.0, m2=1.0):
    """d lambda_plant / d lambda_m of the solvable law with exact nominal masses."""
    big = m1 + m2
    return 1.0 + big * q1 ** 2 / (q1 ** 2 + big / m2 * q2 ** 2)


@pytest.mark.parametrize("law", ["sgn", "boundary_layer", "linear"])
@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2, 1e-1])
def test_causal_implementation_diverges_at_the_derived_rate(law, h):
    r = sampled(h, 60 * h, law, path=CAUSAL).run(plots=False)
    assert r.status == "diverged"
    n_div = round(r.metadata["failure_time"] / h)
    assert n_div <= 30, n_div
    lam = r["plant.lambda"]
    # growth[j] = (lambda_{j+2} - lambda_{j+1}) / (lambda_{j+1} - lambda_j): the factor
    # at sample j + 1 (the increments remove the slowly varying part of the map)
    growth = np.diff(lam)[1:] / np.diff(lam)[:-1]
    k = slice(3, len(growth) - 1)
    q2 = r["plant.q2"]
    want = causal_gain(np.sqrt(1 - q2 ** 2), q2)[1:-1][k]
    if h <= 1e-3:    # the state hardly moves over the samples: the factor is clean
        np.testing.assert_allclose(growth[k], want, rtol=2e-2)
    else:            # it moves: the factor is still above 2 at every sample
        assert np.all(np.abs(growth[k]) > 2.0)
    assert 2.9 < causal_gain(math.sqrt(0.99), 0.1) < 3.0


# -- finding 3 -----------------------------------------------------------------------

WINDOW = (1.5, 3.0)


def _errors(h, law):
    r = sampled(h, WINDOW[1], law).run(plots=False)
    assert r.status == "ok"
    return (metrics.max_abs(r.time, r["ctrl.e_q2"], WINDOW),
            metrics.rms(r.time, r["ctrl.e_lambda"], WINDOW))


@pytest.mark.parametrize("law", ["sgn", "linear"])
def test_discontinuous_laws_position_error_follows_h_force_error_does_not_shrink(law):
    (eq_coarse, el_coarse), (eq_fine, el_fine) = _errors(8e-3, law), _errors(2e-3, law)
    assert 3.0 < eq_coarse / eq_fine < 5.0          # h ratio 4
    assert el_fine > 5.0 and el_coarse > 5.0        # [N/m]: the full switching amplitude
    assert 0.7 < el_coarse / el_fine < 1.4


def test_boundary_layer_errors_shrink_until_the_layer_dominates():
    (eq_1, el_1), (eq_2, el_2), (eq_3, el_3) = (_errors(h, "boundary_layer")
                                                for h in (1e-2, 4e-3, 2e-3))
    assert el_1 > 1.0 and el_2 < 1e-3 and el_3 < 1e-3   # force: chattering, then settled
    assert eq_1 > 1.2 * eq_2                            # position shrinks ...
    assert eq_2 == pytest.approx(eq_3, rel=0.01)        # ... to the layer's floor
    assert 5e-3 < eq_3 < 1.2e-2                         # ~ eps/Lambda = 1 cm


# -- finding 4 -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def continuous_loop():
    sol = solve_ivp(lambda t, x: ref.closed_loop_rhs(t, x)[0], (0.0, 2.0), [0.1, 0.0, 0.0],
                    method="LSODA", rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.status == 0
    return sol


def test_boundary_layer_run_converges_to_the_continuous_closed_loop(continuous_loop):
    """Max differences over 0-2 s (force: 0.1-2 s, after the 20 ms force transient):
    q2 < 1e-4 * h/1e-3 m, q2' < 4e-3 * h/1e-3 m/s, lambda < 1e-4 * h/1e-3 N/m
    (measured at h = 1e-3 s: 4.8e-5 m, 1.8e-3 m/s, 3.0e-5 N/m), and halving h halves
    them (first order: zero-order hold of the torque, rectangle rule on z)."""
    errors = {}
    for h in (1e-3, 5e-4):
        r = sampled(h, 2.0, "boundary_layer").run(plots=False)
        x = continuous_loop.sol(r.time)
        late = r.time >= 0.1
        lam_ref = np.array([ref.closed_loop_rhs(t, xi)[1]
                            for t, xi in zip(r.time[late][::20], x.T[late][::20], strict=True)])
        errors[h] = np.array([np.max(np.abs(r["plant.q2"] - x[0])),
                              np.max(np.abs(r["plant.dq2"] - x[1])),
                              np.max(np.abs(r["plant.lambda"][late][::20] - lam_ref)),
                              np.max(np.abs(r["ctrl.z"] - x[2]))])
        assert np.all(errors[h][:3] < np.array([1e-4, 4e-3, 1e-4]) * h / 1e-3), errors[h]
    ratio = errors[5e-4] / errors[1e-3]
    assert np.all((ratio > 0.4) & (ratio < 0.6)), ratio


# -- the quick study (slow) ------------------------------------------------------------

@pytest.mark.slow
def test_quick_sample_rate_study(tmp_path):
    """Findings 2 and 3 over the quick study's grid (20 s runs, h = 1e-3 .. 0.1 s)."""
    from cosim.study import load_sweep

    result = load_sweep(SCENARIOS / "lian1998_sample_rate_quick.toml").run(tmp_path,
                                                                           workers=2)
    rows = {(r["variant"], r["components.ctrl.sample_period"]): r for r in result.rows}
    hs = sorted({h for _, h in rows})
    for law in ("sgn", "boundary_layer", "linear"):
        for h in hs:      # causal: diverged within 30 samples at every period
            row = rows[(f"{law}_causal", h)]
            assert row["status"] == "diverged" and row["diverged_time"] <= 30 * h
    for law in ("sgn", "linear"):  # position error ~ h, force error flat
        fine, coarse = rows[(law, hs[0])], rows[(law, hs[1])]
        ratio = hs[1] / hs[0]
        assert 0.6 * ratio < coarse["max_e_q2_last"] / fine["max_e_q2_last"] < 1.4 * ratio
        assert 0.7 < coarse["rms_e_lambda_last"] / fine["rms_e_lambda_last"] < 1.4
    bl = [rows[("boundary_layer", h)] for h in hs[:2]]
    assert all(r["rms_e_lambda_last"] < 1e-3 for r in bl)
    assert bl[0]["max_e_q2_last"] == pytest.approx(bl[1]["max_e_q2_last"], rel=0.01)
