"""H-infinity design of the attenuator of Rascon et al. (2012), eqs. 24-38.

The design model is the sliding dynamics (21) linearised at the origin::

    dq/dt = A q + B1 w + B2 u_inf,   z = C1 q + D12 u_inf,   y = C2 q + D21 w

with ``B1 = g1`` (eq. 33), ``B2 = g2`` (eq. 34), ``C1 = rho [0; e6^T]``,
``D12 = [1; 0]``, ``C2 = [e2^T; e6^T]`` (eq. 35) and ``D21 = [0 | I2]`` (eq. 36).
Two options change ``A`` (``docs/rascon2012.md``):

* ``kappa``: the local contact stiffness in the ``q7`` row.  ``"jacobian"`` is the
  Jacobian of the smooth model, ``k (1 + eta'(0)) = 0``; ``"regularised"`` uses
  ``kappa = k``; a number sets it directly.
* ``leak``: ``-leak`` on the diagonal of the marginal states ``q1, q4, q5, q8``.

``P`` and ``Z`` solve the perturbed Riccati equations (stabilising, positive definite)::

    P A + A^T P + P (B1 B1^T/gamma^2 - B2 B2^T) P + C1^T C1 + eps I = 0
    Ae Z + Z Ae^T + Z (P B2 B2^T P/gamma^2 - C2^T C2) Z + B1 B1^T + eps I = 0,
    Ae = A + B1 B1^T P / gamma^2

On the true Jacobian no such solution exists for any ``eps`` (the linearised friction
states are not controllable from ``u_inf``); :func:`design` then raises
:class:`DesignInfeasible` naming the cause (found by a PBH stabilisability test) and
the largest feasible ``eps`` of the regularised model (:func:`max_feasible_eps`).

Examples
--------
>>> from controllers.hinf_design import design
>>> d = design()                      # regularised model, leak 0.5, gamma 1.6, eps 0.1
>>> bool(d.residual_P < 1e-9 and d.residual_Z < 1e-9)
True
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pathlib
import zipfile
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from cosim.errors import ConfigError, UserError

from .model import ModelParameters, eta_slope_at_zero
from .riccati import RiccatiFailure, relative_residual, solve_care_indefinite

__all__ = [
    "DesignModel", "HinfDesign", "DesignInfeasible", "EpsSearch",
    "design_model", "design", "max_feasible_eps", "stabilisability_report",
    "LEAK_STATES", "STATE_NAMES",
]

STATE_NAMES = ("q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8")
#: The four marginal states that get the leak (0-based indices of q1, q4, q5, q8).
LEAK_STATES = (0, 3, 4, 7)
#: The regularised model's default leak (used to report the largest feasible eps).
DEFAULT_LEAK = 0.5


class DesignInfeasible(UserError):
    """The H-infinity design has no stabilising positive definite solution.

    Attributes
    ----------
    inputs : dict
        gamma, rho, eps, kappa, leak of the failed design.
    reason : str
        Which check failed.
    diagnosis : list of str
        Structural causes found (zero contact stiffness, uncontrollable modes).
    max_eps : EpsSearch or None
        The largest feasible eps of the regularised model (same gamma, rho).
    note : str
        The sentence reporting ``max_eps``.
    where : str
        Where the design was asked for (``components.ctrl.parameters``), if known.
    """

    def __init__(self, inputs: dict, reason: str, diagnosis: list[str],
                 max_eps: EpsSearch | None, note: str = "", where: str = "") -> None:
        self.inputs = dict(inputs)
        self.reason = reason
        self.diagnosis = list(diagnosis)
        self.max_eps = max_eps
        self.note = note
        self.where = where
        args = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in self.inputs.items())
        text = f"H-infinity design infeasible ({args}): {reason}"
        if where:
            text = f"{where}: {text}"
        if self.diagnosis:
            text += "; cause: " + "; ".join(self.diagnosis)
        if note:
            text += "; " + note
        super().__init__(text)


@dataclass(frozen=True)
class DesignModel:
    """Linearised design model ``(A, B1, B2, C1, C2)`` and the options that made it."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    kappa: float
    leak: float
    rho: float
    plant: ModelParameters


@dataclass(frozen=True)
class EpsSearch:
    """Result of :func:`max_feasible_eps`: ``value`` is feasible, ``bracket[1]`` is not."""

    value: float
    bracket: tuple[float, float]
    evaluations: int


@dataclass(frozen=True, eq=False)
class HinfDesign:
    """A checked H-infinity design (compared by identity; compare ``P``, ``Z`` explicitly).

    Attributes
    ----------
    gamma, rho, eps, kappa, leak : float
        Design inputs (``kappa`` resolved to N/m).
    plant : ModelParameters
        The model parameters it was designed for.
    A, B1, B2, C1, C2 : ndarray
        The design model.
    P, Z : ndarray
        Solutions of the two Riccati equations.
    residual_P, residual_Z : float
        Relative residuals.
    eig_P, eig_Z : ndarray
        Eigenvalues of ``A + (B1 B1^T/gamma^2 - B2 B2^T) P`` and of
        ``Ae + Z (P B2 B2^T P/gamma^2 - C2^T C2)``.
    eig_loop : ndarray
        Eigenvalues of the linear closed loop (design model + central filter, 16 states).
    min_eig_P, min_eig_Z : float
        Smallest eigenvalues (positive definiteness).
    """

    gamma: float
    rho: float
    eps: float
    kappa: float
    leak: float
    plant: ModelParameters
    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    P: np.ndarray
    Z: np.ndarray
    residual_P: float
    residual_Z: float
    eig_P: np.ndarray
    eig_Z: np.ndarray
    eig_loop: np.ndarray
    min_eig_P: float
    min_eig_Z: float
    source: str = field(default="computed", compare=False)

    @property
    def gain(self) -> np.ndarray:
        """State-feedback gain ``g2^T P`` (``u_inf = -gain @ q``), shape (8,)."""
        return (self.B2.T @ self.P)[0]

    @property
    def filter_gain(self) -> np.ndarray:
        """Output-injection gain ``Z C2^T`` of the filter (eq. 37), shape (8, 2)."""
        return self.Z @ self.C2.T

    def summary(self) -> str:
        """Human-readable one-paragraph summary."""
        return (f"H-infinity design gamma={self.gamma:g} rho={self.rho:g} eps={self.eps:g} "
                f"kappa={self.kappa:g} N/m leak={self.leak:g}: residuals P {self.residual_P:.2e}, "
                f"Z {self.residual_Z:.2e}; min eig P {self.min_eig_P:.3g}, "
                f"Z {self.min_eig_Z:.3g}; max Re eig: P-loop {self.eig_P.real.max():.3g}, "
                f"Z-loop {self.eig_Z.real.max():.3g}, "
                f"closed loop {self.eig_loop.real.max():.3g}; gain g2'P = "
                + np.array2string(self.gain, precision=4))

    # -- persistence -------------------------------------------------------------

    def to_dict(self) -> dict:
        """Plain-data form (the inputs and P, Z; the rest is recomputed on load)."""
        return {"format": "rascon2012-hinf-design/1", "gamma": self.gamma, "rho": self.rho,
                "eps": self.eps, "kappa": self.kappa, "leak": self.leak,
                "plant": dataclasses.asdict(self.plant),
                "P": self.P.tolist(), "Z": self.Z.tolist()}

    def save(self, path: str | pathlib.Path) -> pathlib.Path:
        """Write the design to ``path`` (``.json`` or ``.npz``); returns the path."""
        path = pathlib.Path(path)
        data = self.to_dict()
        if path.suffix == ".json":
            path.write_text(json.dumps(data, indent=1))
        elif path.suffix == ".npz":
            np.savez(path, P=self.P, Z=self.Z,
                     meta=json.dumps({k: v for k, v in data.items() if k not in ("P", "Z")}))
        else:
            raise ConfigError("design file must end in .json or .npz", key="design",
                              value=str(path))
        return path

    @classmethod
    def load(cls, path: str | pathlib.Path, *, tol: float = 1e-8) -> HinfDesign:
        """Read a design written by :meth:`save` and re-check it.

        The design model is rebuilt from the stored inputs and the stored ``P``, ``Z``
        must solve its Riccati equations to relative residual ``tol``; otherwise a
        :class:`cosim.errors.ConfigError` names the file.
        """
        path = pathlib.Path(path)
        try:
            if path.suffix == ".json":
                data = json.loads(path.read_text())
            elif path.suffix == ".npz":
                with np.load(path) as npz:
                    data = json.loads(str(npz["meta"]))
                    data["P"], data["Z"] = npz["P"], npz["Z"]
            else:
                raise ConfigError("design file must end in .json or .npz", key="design",
                                  value=str(path))
            plant = ModelParameters(**data["plant"])
            P = np.array(data["P"], dtype=float)
            Z = np.array(data["Z"], dtype=float)
            inputs = {k: float(data[k]) for k in ("gamma", "rho", "eps", "kappa", "leak")}
        except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"cannot read H-infinity design: {exc}", file=str(path),
                              key="design") from exc
        model = design_model(plant, kappa=inputs["kappa"], leak=inputs["leak"], rho=inputs["rho"])
        d = _assemble(model, inputs["gamma"], inputs["eps"], P, Z, source=str(path))
        if not (d.residual_P <= tol and d.residual_Z <= tol):
            raise ConfigError(
                f"stored P, Z do not solve the design's Riccati equations (relative residuals "
                f"{d.residual_P:.3g}, {d.residual_Z:.3g}; expected <= {tol:g})",
                file=str(path), key="design")
        return d


def _resolve_kappa(kappa: str | float, plant: ModelParameters, contact_model: str) -> float:
    if isinstance(kappa, str):
        if kappa == "regularised":
            return float(plant.k)
        if kappa == "jacobian":
            return float(plant.k * (1.0 + eta_slope_at_zero(contact_model)))
        raise ConfigError("kappa must be 'regularised', 'jacobian' or a number [N/m]",
                          key="kappa", value=kappa)
    kappa = float(kappa)
    if not math.isfinite(kappa) or kappa < 0:
        raise ConfigError("kappa must be a finite number >= 0 [N/m]", key="kappa", value=kappa)
    return kappa


def design_model(plant: ModelParameters | None = None, *, kappa: str | float = "regularised",
                 leak: float = DEFAULT_LEAK, rho: float = 1.0,
                 contact_model: str = "smooth") -> DesignModel:
    """Return the linearised design model of the sliding dynamics (21) at the origin.

    Parameters
    ----------
    plant : ModelParameters, optional
        Model parameters (paper values by default).
    kappa : {"regularised", "jacobian"} or float
        Local contact stiffness: ``k``, ``k (1 + eta'(0)) = 0``, or a value [N/m].
    leak : float
        Leak ``>= 0`` on ``q1, q4, q5, q8`` [1/s].
    rho : float
        Weight of ``q6`` in ``z`` (eq. 24).
    contact_model : {"smooth", "corrected"}
        Contact model whose ``eta'(0)`` the true Jacobian uses.

    Returns
    -------
    DesignModel
    """
    p = plant or ModelParameters()
    kap = _resolve_kappa(kappa, p, contact_model)
    leak = float(leak)
    if not math.isfinite(leak) or leak < 0:
        raise ConfigError("leak must be a finite number >= 0 [1/s]", key="leak", value=leak)
    A = np.zeros((8, 8))
    A[0, 1] = 1.0                                   # q1' = q2
    A[1, 2] = 1.0                                   # q2' = q3
    A[2, [2, 5, 6]] = -1.0                          # q3' = -q3 - q6 - q7 (+ u_inf)
    A[3, 2] = p.sigma11                             # q4' = sigma11 q3
    A[4, 5] = 1.0                                   # q5' = q6
    A[5, 6] = 1.0                                   # q6' = q7
    A[6, 1] = kap / p.m2                            # q7' = kappa (q2 - q6)/m2
    A[6, 5] = -kap / p.m2                           #       - sigma02 q7/m2 - q8/m2
    A[6, 6] = -p.sigma02 / p.m2
    A[6, 7] = -1.0 / p.m2
    A[7, 6] = p.sigma12                             # q8' = sigma12 q7
    for i in LEAK_STATES:
        A[i, i] -= leak
    B1 = np.zeros((8, 6))
    B1[2, 0] = 1.0 / p.m1
    B1[3, 2] = 1.0
    B1[6, 1] = 1.0 / p.m2
    B1[7, 3] = 1.0
    B2 = np.zeros((8, 1))
    B2[2, 0] = 1.0
    C1 = np.zeros((2, 8))
    C1[1, 5] = rho
    C2 = np.zeros((2, 8))
    C2[0, 1] = 1.0
    C2[1, 5] = 1.0
    return DesignModel(A=A, B1=B1, B2=B2, C1=C1, C2=C2, kappa=kap, leak=leak, rho=float(rho),
                       plant=p)


def _combination(w: np.ndarray) -> str:
    """Format a left eigenvector as a combination of the q's (last nonzero entry scaled to 1)."""
    nz = [i for i in range(len(w)) if abs(w[i]) > 1e-9 * np.max(np.abs(w))]
    w = w / w[nz[-1]]
    text = ""
    for i in reversed(nz):
        coef = w[i]
        mag = "" if abs(abs(coef) - 1) < 1e-12 else f"{abs(coef):.4g}*"
        text += f" {'-' if coef < 0 else '+'} {mag}{STATE_NAMES[i]}"
    text = text.strip()
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


def _echelon(rows: np.ndarray) -> list[np.ndarray]:
    """Reduced row echelon basis of the span of ``rows``, pivoting from the last state.

    Pivoting from ``q8`` backwards writes each vector with one "own" state
    (``q8 - q6``, ``q4 - q2``), which reads better than an SVD basis.
    """
    R = np.array(rows[:, ::-1], dtype=complex)
    m, n = R.shape
    r = 0
    for col in range(n):
        if r == m:
            break
        piv = r + int(np.argmax(np.abs(R[r:, col])))
        if abs(R[piv, col]) < 1e-9:
            continue
        R[[r, piv]] = R[[piv, r]]
        R[r] /= R[r, col]
        for i in range(m):
            if i != r:
                R[i] -= R[i, col] * R[r]
        r += 1
    R[np.abs(R) < 1e-12] = 0.0
    return [row[::-1] for row in R[:r]]


def stabilisability_report(A: np.ndarray, B: np.ndarray, *,
                           tol: float = 1e-9) -> list[tuple[complex, str]]:
    """Uncontrollable modes of ``(A, B)`` that are not strictly stable (PBH test).

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    tol : float
        Eigenvalues with ``Re > -tol`` are checked; rank decisions use ``tol`` too.

    Returns
    -------
    list of (eigenvalue, combination)
        For each such eigenvalue, each left eigenvector ``w`` (``w^T A = lambda w^T``,
        ``w^T B = 0``) written as a combination of ``q1..q8``.  Empty if stabilisable.
    """
    n = A.shape[0]
    found: list[tuple[complex, str]] = []
    seen: list[complex] = []
    for lam in np.linalg.eigvals(A):
        if lam.real <= -tol or any(abs(lam - s) < 1e-6 for s in seen):
            continue
        seen.append(lam)
        M = np.hstack([A - lam * np.eye(n), B])
        W = sla.null_space(M.conj().T, rcond=1e-9)
        for w in _echelon(W.T):
            found.append((complex(lam), _combination(w.real)))
    return found


def _unreachable_states(A: np.ndarray, B: np.ndarray) -> list[str]:
    """States with no component in the reachable subspace of ``(A, B)``."""
    n = A.shape[0]
    blocks, Ak = [], B
    for _ in range(n):
        blocks.append(Ak)
        Ak = A @ Ak
    basis = sla.orth(np.hstack(blocks), rcond=1e-10)
    return [STATE_NAMES[i] for i in range(n) if np.linalg.norm(basis[i]) < 1e-8]


def _diagnose(model: DesignModel, contact_model: str) -> list[str]:
    out = []
    p = model.plant
    if model.kappa == 0.0:
        slope = eta_slope_at_zero(contact_model)
        text = (f"zero local contact stiffness kappa = k*(1 + eta'(0)) = "
                f"{p.k:g}*(1 + ({slope:g})) "
                f"= 0 N/m")
        unreachable = _unreachable_states(model.A, model.B2)
        if unreachable:
            text += f", so {', '.join(unreachable)} are not reachable from u_inf"
        out.append(text)
    modes = stabilisability_report(model.A, model.B2)
    if modes:
        friction = sorted({s for _, c in modes for s in ("q4", "q8") if s in c})
        desc = ", ".join(f"{c} (eigenvalue {lam.real:.3g})" for lam, c in modes)
        text = f"(A, B2) is not stabilisable: uncontrollable mode(s) {desc}"
        if friction:
            text += f" involving the linearised Dahl friction state(s) {', '.join(friction)}"
        out.append(text + "; no eps can help")
    return out


def _assemble(model: DesignModel, gamma: float, eps: float, P: np.ndarray, Z: np.ndarray,
              *, source: str = "computed", eig_P=None, eig_Z=None) -> HinfDesign:
    A, B1, B2, C1, C2 = model.A, model.B1, model.B2, model.C1, model.C2
    n = A.shape[0]
    B1B1, B2B2 = B1 @ B1.T, B2 @ B2.T
    R1 = B1B1 / gamma**2 - B2B2
    Q1 = C1.T @ C1 + eps * np.eye(n)
    Ae = A + B1B1 @ P / gamma**2
    R2 = P @ B2B2 @ P / gamma**2 - C2.T @ C2
    Q2 = B1B1 + eps * np.eye(n)
    res_P = relative_residual(A, R1, Q1, P)
    res_Z = relative_residual(Ae.T, R2, Q2, Z)
    if eig_P is None:
        eig_P = np.linalg.eigvals(A + R1 @ P)
    if eig_Z is None:
        eig_Z = np.linalg.eigvals(Ae + Z @ R2)
    L = Z @ C2.T @ C2
    loop = np.block([[A, -B2B2 @ P], [L, A + R1 @ P - L]])
    arrays = {"A": A, "B1": B1, "B2": B2, "C1": C1, "C2": C2, "P": P, "Z": Z}
    for a in arrays.values():
        a.setflags(write=False)
    return HinfDesign(gamma=float(gamma), rho=model.rho, eps=float(eps), kappa=model.kappa,
                      leak=model.leak, plant=model.plant, **arrays,
                      residual_P=res_P, residual_Z=res_Z, eig_P=eig_P, eig_Z=eig_Z,
                      eig_loop=np.linalg.eigvals(loop),
                      min_eig_P=float(np.linalg.eigvalsh(P).min()),
                      min_eig_Z=float(np.linalg.eigvalsh(Z).min()), source=source)


def _check_inputs(gamma: float, rho: float, eps: float) -> None:
    for name, value in (("gamma", gamma), ("rho", rho), ("eps", eps)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            raise ConfigError(f"{name} must be a finite number > 0", key=name, value=value)


def _solve(model: DesignModel, gamma: float, eps: float) -> HinfDesign:
    """Solve both Riccati equations; raise ``RiccatiFailure`` with the failed check."""
    A, B1, B2, C2 = model.A, model.B1, model.B2, model.C2
    n = A.shape[0]
    B1B1, B2B2 = B1 @ B1.T, B2 @ B2.T
    R1 = B1B1 / gamma**2 - B2B2
    Q1 = model.C1.T @ model.C1 + eps * np.eye(n)
    try:
        sol_P = solve_care_indefinite(A, R1, Q1)
    except RiccatiFailure as exc:
        raise RiccatiFailure(f"control Riccati equation (P): {exc.reason}",
                             exc.eigenvalues) from None
    if sol_P.min_eigenvalue <= 0:
        raise RiccatiFailure(f"control Riccati equation (P): stabilising solution not positive "
                             f"definite (min eigenvalue {sol_P.min_eigenvalue:.3g})",
                             sol_P.hamiltonian_eigenvalues)
    P = sol_P.X
    Ae = A + B1B1 @ P / gamma**2
    R2 = P @ B2B2 @ P / gamma**2 - C2.T @ C2
    Q2 = B1B1 + eps * np.eye(n)
    try:
        sol_Z = solve_care_indefinite(Ae.T, R2, Q2)
    except RiccatiFailure as exc:
        raise RiccatiFailure(f"filter Riccati equation (Z): {exc.reason}",
                             exc.eigenvalues) from None
    if sol_Z.min_eigenvalue <= 0:
        raise RiccatiFailure(f"filter Riccati equation (Z): stabilising solution not positive "
                             f"definite (min eigenvalue {sol_Z.min_eigenvalue:.3g})",
                             sol_Z.hamiltonian_eigenvalues)
    d = _assemble(model, gamma, eps, P, sol_Z.X, eig_P=sol_P.closed_loop_eigenvalues,
                  eig_Z=sol_Z.closed_loop_eigenvalues.conj())
    if d.eig_loop.real.max() >= 0:
        raise RiccatiFailure(f"the linear closed loop with the central filter is not Hurwitz "
                             f"(max Re = {d.eig_loop.real.max():.3g})", d.eig_loop)
    return d


@functools.lru_cache(maxsize=256)
def _design_cached(gamma, rho, eps, kappa, leak, plant, contact_model) -> HinfDesign:
    model = design_model(plant, kappa=kappa, leak=leak, rho=rho, contact_model=contact_model)
    return _solve(model, gamma, eps)


def design(*, gamma: float = 1.6, rho: float = 1.0, eps: float = 0.1,
           kappa: str | float = "regularised", leak: float = DEFAULT_LEAK,
           plant: ModelParameters | None = None, contact_model: str = "smooth",
           explain: bool = True) -> HinfDesign:
    """Solve the H-infinity design and check it.

    Parameters
    ----------
    gamma : float
        Attenuation level (> 0).
    rho : float
        Weight of ``q6`` in the controlled output (> 0).
    eps : float
        Perturbation ``eps I`` of both Riccati equations (> 0).
    kappa : {"regularised", "jacobian"} or float
        Contact stiffness of the design model (see :func:`design_model`).
    leak : float
        Leak on ``q1, q4, q5, q8`` (>= 0).
    plant : ModelParameters, optional
        Model parameters (paper values by default).
    contact_model : {"smooth", "corrected"}
        Contact model (only ``eta'(0)`` matters here).
    explain : bool
        On failure, diagnose the cause and search the largest feasible eps of the
        regularised model (a few dozen extra designs); ``False`` skips both.

    Returns
    -------
    HinfDesign
        Stabilising, positive definite ``P`` and ``Z`` with their residuals and
        closed-loop eigenvalues (results are cached; arrays are read-only).

    Raises
    ------
    DesignInfeasible
        No stabilising positive definite solution (e.g. the paper's literal design:
        ``kappa = "jacobian"``, ``leak = 0``, ``eps = 500``).
    cosim.errors.ConfigError
        For a non-positive ``gamma``, ``rho``, ``eps`` or a negative ``leak``.
    """
    _check_inputs(gamma, rho, eps)
    plant = plant or ModelParameters()
    try:
        return _design_cached(float(gamma), float(rho), float(eps), kappa, float(leak), plant,
                              contact_model)
    except RiccatiFailure as exc:
        model = design_model(plant, kappa=kappa, leak=leak, rho=rho, contact_model=contact_model)
        inputs = {"gamma": float(gamma), "rho": float(rho), "eps": float(eps),
                  "kappa": f"{model.kappa:g} N/m"
                  + (f" ({kappa})" if isinstance(kappa, str) else ""),
                  "leak": float(leak)}
        if not explain:
            raise DesignInfeasible(inputs, exc.reason, [], None) from None
        diagnosis = _diagnose(model, contact_model)
        reg_leak = float(leak) if leak > 0 else DEFAULT_LEAK
        try:
            search = max_feasible_eps(gamma=gamma, rho=rho, kappa="regularised", leak=reg_leak,
                                      plant=plant, contact_model=contact_model)
            note = (f"largest feasible eps of the regularised model (kappa = k = {plant.k:g} N/m, "
                    f"leak {reg_leak:g}, gamma {gamma:g}, rho {rho:g}): {search.value:.4g} "
                    f"(infeasible from {search.bracket[1]:.4g})")
        except DesignInfeasible as inner:
            search = None
            note = f"the regularised model has no feasible eps either ({inner.reason})"
        raise DesignInfeasible(inputs, exc.reason, diagnosis, search, note) from None


def max_feasible_eps(*, gamma: float = 1.6, rho: float = 1.0, kappa: str | float = "regularised",
                     leak: float = DEFAULT_LEAK, plant: ModelParameters | None = None,
                     contact_model: str = "smooth", eps_min: float = 1e-8, eps_max: float = 1e8,
                     rtol: float = 1e-5) -> EpsSearch:
    """Largest ``eps`` for which :func:`design` succeeds (bisection on a log scale).

    Parameters
    ----------
    gamma, rho, kappa, leak, plant, contact_model
        As in :func:`design`.
    eps_min, eps_max : float
        Search interval.
    rtol : float
        Relative width of the final bracket.

    Returns
    -------
    EpsSearch
        ``value`` (feasible), ``bracket = (value, first infeasible eps found)``; if
        ``eps_max`` is feasible, ``bracket[1]`` is ``inf``.

    Raises
    ------
    DesignInfeasible
        If even ``eps_min`` is infeasible.

    Notes
    -----
    The search assumes feasibility is monotone in eps (true for this family: larger
    eps is a stronger requirement); only the returned bracket is verified.
    """
    count = 0

    def ok(eps: float) -> bool:
        nonlocal count
        count += 1
        try:
            design(gamma=gamma, rho=rho, eps=eps, kappa=kappa, leak=leak, plant=plant,
                   contact_model=contact_model, explain=False)
            return True
        except DesignInfeasible:
            return False

    if not ok(eps_min):
        design(gamma=gamma, rho=rho, eps=eps_min, kappa=kappa, leak=leak, plant=plant,
               contact_model=contact_model, explain=False)
    lo, hi = eps_min, eps_min
    while hi < eps_max:
        hi = min(hi * 10.0, eps_max)
        if not ok(hi):
            break
        lo = hi
    else:
        return EpsSearch(lo, (lo, math.inf), count)
    while hi / lo - 1.0 > rtol:
        mid = math.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return EpsSearch(lo, (lo, hi), count)
