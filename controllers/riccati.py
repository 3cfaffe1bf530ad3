"""Stabilising solutions of indefinite algebraic Riccati equations.

Solves ``A^T X + X A + X R X + Q = 0`` with symmetric ``R`` of any sign (the
H-infinity case ``R = B1 B1^T/gamma^2 - B2 B2^T``) from the stable invariant
subspace of the Hamiltonian ``H = [[A, R], [-Q, -A^T]]``, computed with an ordered
real Schur form (``scipy.linalg.schur(..., sort="lhp")``).  If ``[X1; X2]`` spans that
subspace, ``X = X2 X1^{-1}`` and the closed-loop matrix ``A + R X`` has the stable
eigenvalues of ``H``.  Optional Newton (Kleinman) steps polish the solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["RiccatiSolution", "RiccatiFailure", "solve_care_indefinite", "relative_residual"]


class RiccatiFailure(ArithmeticError):
    """No stabilising solution (``reason``; the Hamiltonian's spectrum in ``eigenvalues``)."""

    def __init__(self, reason: str, eigenvalues: np.ndarray) -> None:
        self.reason = reason
        self.eigenvalues = eigenvalues
        super().__init__(reason)


@dataclass(frozen=True)
class RiccatiSolution:
    """A stabilising solution and its checks.

    Attributes
    ----------
    X : ndarray
        The symmetric solution.
    residual : float
        Relative residual ``||A^T X + X A + X R X + Q||_F`` divided by the sum of the
        norms of the four terms.
    closed_loop_eigenvalues : ndarray
        Eigenvalues of ``A + R X``.
    hamiltonian_eigenvalues : ndarray
        Eigenvalues of the Hamiltonian.
    min_eigenvalue : float
        Smallest eigenvalue of ``X`` (positive definiteness).
    """

    X: np.ndarray
    residual: float
    closed_loop_eigenvalues: np.ndarray
    hamiltonian_eigenvalues: np.ndarray
    min_eigenvalue: float


def relative_residual(A: np.ndarray, R: np.ndarray, Q: np.ndarray, X: np.ndarray) -> float:
    """Relative residual of ``A^T X + X A + X R X + Q = 0`` (Frobenius norms)."""
    terms = (A.T @ X, X @ A, X @ R @ X, Q)
    res = np.linalg.norm(sum(terms))
    scale = sum(np.linalg.norm(t) for t in terms)
    return float(res / scale) if scale > 0 else float(res)


def solve_care_indefinite(A: np.ndarray, R: np.ndarray, Q: np.ndarray, *,
                          imag_tol: float = 1e-9, newton_steps: int = 2) -> RiccatiSolution:
    """Return the stabilising solution of ``A^T X + X A + X R X + Q = 0``.

    Parameters
    ----------
    A, R, Q : ndarray, shape (n, n)
        ``R`` and ``Q`` symmetric (``R`` may be indefinite).
    imag_tol : float
        Hamiltonian eigenvalues with ``|Re| <= imag_tol * ||H||`` count as lying on the
        imaginary axis (then no stabilising solution exists).
    newton_steps : int
        Newton refinement steps after the Schur solution (each solves one Lyapunov
        equation; a step is kept only if it lowers the residual).

    Returns
    -------
    RiccatiSolution

    Raises
    ------
    RiccatiFailure
        When the Hamiltonian has eigenvalues on the imaginary axis, the stable subspace
        is not a graph (``X1`` singular), or ``A + R X`` is not Hurwitz.
    """
    n = A.shape[0]
    H = np.block([[A, R], [-Q, -A.T]])
    eigs = np.linalg.eigvals(H)
    scale = max(float(np.linalg.norm(H, 1)), 1.0)
    on_axis = np.abs(eigs.real) <= imag_tol * scale
    if np.any(on_axis):
        raise RiccatiFailure(
            f"the Hamiltonian has {int(on_axis.sum())} eigenvalue(s) on the imaginary axis "
            f"(closest |Re| = {np.min(np.abs(eigs.real)):.3g})", eigs)
    T, U, sdim = sla.schur(H, output="real", sort="lhp")
    if sdim != n:
        raise RiccatiFailure(f"the Hamiltonian has {sdim} stable eigenvalues, expected {n}", eigs)
    X1, X2 = U[:n, :n], U[n:, :n]
    cond = np.linalg.cond(X1)
    if not np.isfinite(cond) or cond > 1e12:
        raise RiccatiFailure(f"the stable subspace is not a graph (cond(X1) = {cond:.3g}): "
                             "the solution is unbounded", eigs)
    X = np.linalg.solve(X1.T, X2.T).T
    X = 0.5 * (X + X.T)
    res = relative_residual(A, R, Q, X)
    for _ in range(newton_steps):
        Acl = A + R @ X
        # Newton: Acl^T Xn + Xn Acl = X R X - Q
        try:
            Xn = sla.solve_continuous_lyapunov(Acl.T, X @ R @ X - Q)
        except (np.linalg.LinAlgError, ValueError):  # pragma: no cover - defensive
            break
        Xn = 0.5 * (Xn + Xn.T)
        res_n = relative_residual(A, R, Q, Xn)
        if not np.all(np.isfinite(Xn)) or res_n >= res:
            break
        X, res = Xn, res_n
    cl = np.linalg.eigvals(A + R @ X)
    if np.max(cl.real) >= 0:
        raise RiccatiFailure(f"A + R X is not Hurwitz (max Re = {np.max(cl.real):.3g})", eigs)
    return RiccatiSolution(X=X, residual=res, closed_loop_eigenvalues=cl,
                           hamiltonian_eigenvalues=eigs,
                           min_eigenvalue=float(np.min(np.linalg.eigvalsh(X))))
