"""H-infinity design: Riccati residuals, definiteness, stability, infeasibility, eps search.

References are independent of ``controllers.hinf_design``: the design model is checked
against a finite-difference Jacobian of eqs. 31-32 written here, the Riccati residuals
are recomputed here from the equations of the spec, and the definite special case of the
solver is compared with ``scipy.linalg.solve_continuous_are``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from controllers.hinf_design import (
    DesignInfeasible,
    HinfDesign,
    design,
    design_model,
    max_feasible_eps,
    stabilisability_report,
)
from controllers.riccati import RiccatiFailure, solve_care_indefinite
from cosim.errors import ConfigError, UserError

# Paper values (Section VII), written out here on purpose.
M1, M2, S02, S11, S12, FC1, FC2, K, C = 1.06238, 1.111, 2.1141, 1.0, 1.0, 1.0, 1.0, 375.42, 0.0126


def f12(q, *, with_eta=True):
    """f1 + f2 of eqs. 31-32 (sliding dynamics with the smooth contact model)."""
    q1, q2, q3, q4, q5, q6, q7, q8 = q
    d = q2 - q6
    eta = -C * (1 - math.exp(-d / (0.5 * C))) / (1 + math.exp(-d / (0.5 * C)))
    return np.array([
        q2, q3, -q3 - q6 - q7,
        S11 * q3 - S11 * abs(q3) * q4 / FC1,
        q6, q7,
        -S02 / M2 * q7 - q8 / M2 + K / M2 * q2 - K / M2 * q6 + (K * eta / M2 if with_eta else 0.0),
        S12 * q7 - S12 * abs(q7) * q8 / FC2,
    ])


def jacobian(fun, n=8, h=1e-7):
    J = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (fun(e) - fun(-e)) / (2 * h)
    return J


def riccati_residuals(d):
    """Relative residuals of the spec's two equations, computed from scratch."""
    n = 8
    I = np.eye(n)
    g = d.gamma
    EP = (d.P @ d.A + d.A.T @ d.P + d.P @ (d.B1 @ d.B1.T / g**2 - d.B2 @ d.B2.T) @ d.P
          + d.C1.T @ d.C1 + d.eps * I)
    Ae = d.A + d.B1 @ d.B1.T @ d.P / g**2
    EZ = (Ae @ d.Z + d.Z @ Ae.T + d.Z @ (d.P @ d.B2 @ d.B2.T @ d.P / g**2 - d.C2.T @ d.C2) @ d.Z
          + d.B1 @ d.B1.T + d.eps * I)
    norm = np.linalg.norm
    sP = norm(d.P @ d.A) * 2 + norm(d.P) ** 2 + norm(d.C1) ** 2 + d.eps
    sZ = norm(Ae @ d.Z) * 2 + norm(d.Z) ** 2 + norm(d.B1) ** 2 + d.eps
    return np.linalg.norm(EP) / sP, np.linalg.norm(EZ) / sZ


def test_design_model_is_the_jacobian_of_eqs_31_32():
    # true Jacobian (smooth contact, eta'(0) = -1): kappa = 0, no leak; tolerance 1e-6
    true = design_model(kappa="jacobian", leak=0.0)
    np.testing.assert_allclose(true.A, jacobian(f12), atol=1e-6)
    # regularised: Jacobian without the eta term (contact stiffness k), leak on q1, q4, q5, q8
    reg = design_model(kappa="regularised", leak=0.5)
    expected = jacobian(lambda q: f12(q, with_eta=False)) - 0.5 * np.diag([1, 0, 0, 1, 1, 0, 0, 1])
    np.testing.assert_allclose(reg.A, expected, atol=1e-6)
    # g1 (eq. 33), g2 (eq. 34), h1 (eq. 34 with rho), h2 (eq. 35)
    g1 = np.zeros((8, 6))
    g1[2, 0], g1[3, 2], g1[6, 1], g1[7, 3] = 1 / M1, 1, 1 / M2, 1
    np.testing.assert_array_equal(reg.B1, g1)
    np.testing.assert_array_equal(reg.B2[:, 0], [0, 0, 1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(reg.C2, np.eye(8)[[1, 5]])
    np.testing.assert_array_equal(design_model(rho=2.0).C1, [np.zeros(8), 2.0 * np.eye(8)[5]])


def test_default_design_is_stabilising_positive_definite_small_residual():
    d = design()
    assert (d.gamma, d.rho, d.eps, d.kappa, d.leak) == (1.6, 1.0, 0.1, K, 0.5)
    rP, rZ = riccati_residuals(d)
    assert rP < 1e-9 and rZ < 1e-9
    assert d.residual_P < 1e-9 and d.residual_Z < 1e-9
    np.testing.assert_allclose(d.P, d.P.T, atol=0)
    np.testing.assert_allclose(d.Z, d.Z.T, atol=0)
    assert np.linalg.eigvalsh(d.P).min() > 0 and np.linalg.eigvalsh(d.Z).min() > 0
    g = d.gamma
    R1 = d.B1 @ d.B1.T / g**2 - d.B2 @ d.B2.T
    assert np.linalg.eigvals(d.A + R1 @ d.P).real.max() < 0
    Ae = d.A + d.B1 @ d.B1.T @ d.P / g**2
    R2 = d.P @ d.B2 @ d.B2.T @ d.P / g**2 - d.C2.T @ d.C2
    assert np.linalg.eigvals(Ae + d.Z @ R2).real.max() < 0
    L = d.Z @ d.C2.T
    loop = np.block([[d.A, -d.B2 @ d.B2.T @ d.P], [L @ d.C2, d.A + R1 @ d.P - L @ d.C2]])
    assert np.linalg.eigvals(loop).real.max() < 0
    np.testing.assert_allclose(d.gain, d.P[2], rtol=0, atol=0)


def test_indefinite_solver_matches_scipy_care_on_a_definite_case():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(5, 5))
    B = rng.normal(size=(5, 2))
    Q = np.eye(5) * 0.3
    X = solve_care_indefinite(A, -B @ B.T, Q).X
    np.testing.assert_allclose(X, sla.solve_continuous_are(A, B, Q, np.eye(2)),
                               rtol=1e-9, atol=1e-12)


def test_solver_refuses_eigenvalues_on_the_imaginary_axis():
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])  # undamped oscillator, no input, no weight
    with pytest.raises(RiccatiFailure, match="imaginary axis"):
        solve_care_indefinite(A, np.zeros((2, 2)), np.zeros((2, 2)))


def test_literal_design_refused_naming_the_cause():
    with pytest.raises(DesignInfeasible) as info:
        design(kappa="jacobian", leak=0.0, eps=500.0)
    err = info.value
    assert isinstance(err, UserError)
    msg = str(err)
    assert "zero local contact stiffness" in msg and "eps=500" in msg
    assert "not stabilisable" in msg and "q4" in msg and "q8" in msg
    # independent PBH test: at eigenvalue 0, [A, B2] loses rank by two (q4 - q2, q8 - q6)
    m = design_model(kappa="jacobian", leak=0.0)
    assert np.linalg.matrix_rank(np.hstack([m.A, m.B2])) == 6
    for w in ([0, -S11, 0, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, -S12, 0, 1]):
        np.testing.assert_allclose(np.array(w) @ np.hstack([m.A, m.B2]), 0, atol=1e-15)
    # reports the largest feasible eps of the regularised model, and it is right
    search = max_feasible_eps()
    assert err.max_eps == search
    assert f"{search.value:.4g}" in msg


def test_diagnosis_follows_the_model_not_a_fixed_text():
    # contact stiffness restored, no leak: friction modes still uncontrollable, no stiffness claim
    with pytest.raises(DesignInfeasible) as info:
        design(kappa="regularised", leak=0.0)
    msg = str(info.value)
    assert "not stabilisable" in msg and "q4" in msg and "q8" in msg
    assert "contact stiffness kappa" not in msg
    # with the leak the model is stabilisable: no structural cause for an eps too large
    assert stabilisability_report(design_model().A, design_model().B2) == []
    with pytest.raises(DesignInfeasible) as info:
        design(eps=500.0)
    assert info.value.diagnosis == [] and "not stabilisable" not in str(info.value)


def test_eps_search_boundary():
    s = max_feasible_eps(gamma=1.6, leak=0.5)
    assert s.bracket[0] == s.value and s.bracket[1] > s.value
    assert s.bracket[1] / s.value - 1 < 1e-4
    d = design(eps=s.value)
    assert d.residual_P < 1e-9 and d.residual_Z < 1e-9
    with pytest.raises(DesignInfeasible):
        design(eps=s.value * (1 + 1e-3), explain=False)
    # the spec's "about 0.24" (l = 0.5, gamma = 1.6), checked to +-0.01
    assert abs(s.value - 0.24) < 0.01


def test_eps_search_other_leak():
    s = max_feasible_eps(leak=0.1)
    design(eps=s.value, leak=0.1)
    with pytest.raises(DesignInfeasible):
        design(eps=s.value * (1 + 1e-3), leak=0.1, explain=False)


@pytest.mark.parametrize("suffix", [".json", ".npz"])
def test_save_load_roundtrip(tmp_path, suffix):
    d = design(eps=0.05)
    path = d.save(tmp_path / f"design{suffix}")
    e = HinfDesign.load(path)
    np.testing.assert_array_equal(e.P, d.P)
    np.testing.assert_array_equal(e.Z, d.Z)
    assert (e.gamma, e.rho, e.eps, e.kappa, e.leak) == (d.gamma, d.rho, d.eps, d.kappa, d.leak)
    assert e.residual_P < 1e-9 and e.source == str(path)


def test_load_rejects_a_design_that_does_not_solve_its_equations(tmp_path):
    import json
    path = design().save(tmp_path / "d.json")
    data = json.loads(path.read_text())
    data["eps"] = 0.2  # P, Z of eps = 0.1 do not solve the eps = 0.2 equations
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError, match="d.json.*do not solve"):
        HinfDesign.load(path)
    with pytest.raises(ConfigError, match="cannot read"):
        HinfDesign.load(tmp_path / "missing.json")
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"PK\x03\x04 not a zip archive")  # zip magic, broken archive
    with pytest.raises(ConfigError, match=r"corrupt.npz.*cannot read"):
        HinfDesign.load(corrupt)


@pytest.mark.parametrize("kw", [{"gamma": 0.0}, {"gamma": -1.6}, {"rho": 0.0}, {"eps": -0.1},
                                {"leak": -0.5}, {"kappa": "nonsense"}])
def test_bad_design_inputs(kw):
    with pytest.raises(ConfigError):
        design(**kw)


def test_eps_search_on_an_unstabilisable_model_raises():
    with pytest.raises(DesignInfeasible):
        max_feasible_eps(kappa="jacobian", leak=0.0)


def test_eps_search_reports_an_open_bracket_when_everything_is_feasible():
    s = max_feasible_eps(eps_min=1e-3, eps_max=1e-2)
    assert s.value == 1e-2 and s.bracket == (1e-2, math.inf)


@pytest.mark.parametrize("kappa", ["jacobian", "regularised"])
@pytest.mark.parametrize("leak", [0.0, 0.5, 1.0])
def test_the_papers_eps_500_fails_in_every_variant(kappa, leak):
    with pytest.raises(DesignInfeasible):
        design(kappa=kappa, leak=leak, eps=500.0, explain=False)
    with pytest.raises(DesignInfeasible):
        design(kappa=kappa, leak=leak, eps=500.0, gamma=10.0, explain=False)
