"""Stationary second moments and cost of a Markov jump linear system.

The system ``z_{k+1} = M_{r_k} z_k + e_k`` switches between modes ``i = 1..N`` by a
Markov chain ``r_k`` with transition matrix ``Pi`` (``Pi[i, j] = P(r_{k+1} = j | r_k
= i)``), the noise ``e_k`` (zero mean, independent of the past) has covariance
``W_i`` in mode ``i``, and the cost of step ``k`` is ``E[z_k' S_i z_k] + c_i``.  With
``P_j(k) = E[z_k z_k' 1{r_k = j}]`` and ``pi`` the stationary distribution of the
chain,

.. math::  P_j(k+1) = \\sum_i \\Pi_{ij} (M_i P_i(k) M_i' + \\pi_i W_i)

(Costa, Fragoso & Marques, *Discrete-time Markov jump linear systems*, 2005, ch. 3).
The system is mean-square stable iff the spectral radius of this linear operator
(``[Pi_ij (M_i kron M_i)]`` on the stacked ``vec(P_i)``) is below one; the stationary
``P_i`` then solve one linear system and the cost per step is
``sum_i trace(S_i P_i) + pi_i c_i``.  When every row of ``Pi`` is the same (the modes
are drawn independently at each step) the operator is that of ``P = sum_i P_i``
alone, ``P -> sum_i pi_i M_i P M_i'``, a system of size ``n^2`` instead of
``N n^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["JumpLinearModes", "StationaryMoments", "stationary_moments"]


@dataclass(frozen=True)
class JumpLinearModes:
    """The modes of a jump linear system and their Markov chain.

    Attributes
    ----------
    transitions : ndarray, shape (N, n, n)
        ``M_i``.
    noises : ndarray, shape (N, n, n)
        ``W_i``: covariance of the noise added in a step of mode ``i``.
    costs : ndarray, shape (N, n, n)
        ``S_i``: the step's expected cost is ``E z' S_i z + c_i``.
    noise_costs : ndarray, shape (N,)
        ``c_i``.
    chain : ndarray, shape (N, N)
        Row-stochastic ``Pi``.
    """

    transitions: np.ndarray
    noises: np.ndarray
    costs: np.ndarray
    noise_costs: np.ndarray
    chain: np.ndarray


@dataclass(frozen=True)
class StationaryMoments:
    """The stationary solution of a jump linear system.

    Attributes
    ----------
    stable : bool
        Mean-square stable (``spectral_radius < 1``).
    spectral_radius : float
        Of the second-moment operator.
    mode_probabilities : ndarray, shape (N,)
        Stationary distribution ``pi`` of the chain.
    covariances : ndarray, shape (N, n, n)
        ``P_i = E[z z' 1{r = i}]`` (``inf`` when unstable).
    cost_per_step : float
        ``sum_i trace(S_i P_i) + pi_i c_i`` (``inf`` when unstable).
    """

    stable: bool
    spectral_radius: float
    mode_probabilities: np.ndarray
    covariances: np.ndarray
    cost_per_step: float

    @property
    def covariance(self) -> np.ndarray:
        """``E[z z']`` (the sum of the ``P_i``)."""
        return self.covariances.sum(axis=0)


def _stationary_distribution(chain: np.ndarray) -> np.ndarray:
    n = chain.shape[0]
    lhs = np.vstack([chain.T - np.eye(n), np.ones((1, n))])
    rhs = np.zeros(n + 1)
    rhs[-1] = 1.0
    pi, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    pi = np.clip(pi, 0.0, None)
    return pi / pi.sum()


def _check_chain(chain: np.ndarray, n_modes: int) -> None:
    if chain.shape != (n_modes, n_modes):
        raise ConfigError(f"expected a {n_modes} x {n_modes} transition matrix",
                          key="chain", value=chain.shape)
    if np.any(chain < 0) or not np.allclose(chain.sum(axis=1), 1.0, atol=1e-12):
        raise ConfigError("expected a row-stochastic matrix (entries >= 0, rows summing to 1)",
                          key="chain", value=chain.tolist())


def stationary_moments(modes: JumpLinearModes, *, tol: float = 1e-12) -> StationaryMoments:
    """Stationary second moments and cost per step of a Markov jump linear system.

    Parameters
    ----------
    modes : JumpLinearModes
    tol : float
        Rows of the chain that agree to ``tol`` count as identical (independent modes:
        the reduced system of size ``n^2``).

    Returns
    -------
    StationaryMoments
        With ``stable = False`` and infinite moments and cost when the spectral radius
        of the second-moment operator is ``>= 1``.
    """
    M, W, S, c = modes.transitions, modes.noises, modes.costs, modes.noise_costs
    chain = np.asarray(modes.chain, dtype=float)
    n_modes, n = M.shape[0], M.shape[1]
    _check_chain(chain, n_modes)
    pi = _stationary_distribution(chain)
    kron = np.stack([np.kron(m, m) for m in M])  # vec(M P M') = (M kron M) vec(P)
    independent = np.allclose(chain, chain[0][None, :], atol=tol, rtol=0.0)
    if independent:
        op = np.tensordot(pi, kron, axes=1)
        forcing = np.tensordot(pi, W, axes=1).reshape(-1, order="F")
    else:
        nn = n * n
        op = np.zeros((n_modes * nn, n_modes * nn))
        forcing = np.zeros(n_modes * nn)
        for j in range(n_modes):
            for i in range(n_modes):
                op[j * nn:(j + 1) * nn, i * nn:(i + 1) * nn] = chain[i, j] * kron[i]
                forcing[j * nn:(j + 1) * nn] += chain[i, j] * pi[i] * W[i].reshape(-1, order="F")
    radius = float(np.max(np.abs(np.linalg.eigvals(op)))) if op.size else 0.0
    if not radius < 1.0:
        inf = np.full((n_modes, n, n), math.inf)
        return StationaryMoments(False, radius, pi, inf, math.inf)
    sol = np.linalg.solve(np.eye(op.shape[0]) - op, forcing)
    if independent:
        total = sol.reshape(n, n, order="F")
        covs = pi[:, None, None] * total[None, :, :]
    else:
        covs = np.stack([sol[j * n * n:(j + 1) * n * n].reshape(n, n, order="F")
                         for j in range(n_modes)])
    covs = 0.5 * (covs + covs.transpose(0, 2, 1))
    cost = float(sum(np.trace(S[i] @ covs[i]) + pi[i] * c[i] for i in range(n_modes)))
    return StationaryMoments(True, radius, pi, covs, cost)
