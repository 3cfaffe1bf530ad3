"""The stationary quadratic cost of a sampled linear loop under random delays and
dropouts (the jump-linear covariance analysis of Jitterbug: Lincoln & Cervin 2002,
Cervin et al. 2003).

The loop:

* plant (continuous time) ``dx = (A x + B u) dt + dw``, ``y = C x + D u``, with ``w`` a
  Wiener process of intensity ``W`` (``E dw dw' = W dt``);
* controller (discrete, period ``h``), run at ``t_k = k h`` on
  ``y_k = y(t_k) + v_k`` (``v_k`` measurement noise of covariance ``V``):
  ``xc_{k+1} = Ac xc_k + Bc y_k``, ``u_k = Cc xc_k + Dc y_k``;
* timing: ``u_k`` reaches the actuator at ``t_k + tau_k``, ``tau_k / h`` drawn
  independently at each sample from a pmf on ``[0, 1]`` (``tau = h``: applied at
  ``t_{k+1}``); before that the actuator holds the previous value (zero-order hold).
  A sample is lost with probability ``p`` (Bernoulli) or by a two-state Markov chain
  (Gilbert-Elliott): then the controller does not run (its state is held) and the
  actuator keeps its value over the whole period (``on_dropout = "zero"``: is set to
  zero at the sample instant).

The state ``z_k = [x(t_k); u(t_k^-); xc_k]`` is a Markov jump linear system whose
mode is (received, delay) or lost; each mode's transition, noise and cost over one
period are composed from the exact held-input intervals
(:mod:`cosim.analysis.intervals`), and the stationary second moment solves the
jump-linear Lyapunov equation (:mod:`cosim.analysis.jump_linear`).  The cost is the
time average of the continuous ``x'Qx + u'Ru`` (``u`` the actuator's value), not its
value at the samples:

.. math::  J = \\lim_{T\\to\\infty} \\frac1T E \\int_0^T (x'Qx + u'Ru)\\,dt

``J = inf`` (and ``stable = False``) when the loop is not mean-square stable.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from .intervals import hold_interval
from .jump_linear import JumpLinearModes, stationary_moments

__all__ = ["LoopCost", "jump_linear_cost", "uniform_delay_pmf", "uniform_delay_quadrature"]


@dataclass(frozen=True)
class LoopCost:
    """The stationary cost of a sampled loop (:func:`jump_linear_cost`).

    Attributes
    ----------
    cost : float
        ``J``, the time average of ``x'Qx + u'Ru``; ``inf`` when unstable.
    stable : bool
        Mean-square stable.
    spectral_radius : float
        Of the second-moment operator (stable iff ``< 1``).
    period : float
        ``h`` [s].
    covariance : ndarray
        ``E z z'`` at the sample instants, ``z = [x; u(t_k^-); xc]`` (``inf`` when
        unstable).
    """

    cost: float
    stable: bool
    spectral_radius: float
    period: float
    covariance: np.ndarray


def uniform_delay_pmf(low: float, high: float, points: int) -> dict[float, float]:
    """A delay pmf with ``points`` equally likely fractions of the period, evenly spaced
    from ``low`` to ``high`` (both included).

    Parameters
    ----------
    low, high : float
        Fractions of the period, ``0 <= low <= high <= 1``.
    points : int
        Number of values (``>= 1``; one value: ``low``).

    Returns
    -------
    dict of float to float

    Examples
    --------
    >>> uniform_delay_pmf(0.0, 0.5, 3)
    {0.0: 0.3333333333333333, 0.25: 0.3333333333333333, 0.5: 0.3333333333333333}
    """
    _check_uniform_delay(low, high, points, "points")
    values = [low] if points == 1 else np.linspace(low, high, points).tolist()
    return {float(v): 1.0 / points for v in values}


def uniform_delay_quadrature(low: float, high: float,
                             nodes: int = 8) -> tuple[list[float], list[float]]:
    """A delay uniformly distributed over ``[low, high]`` (fractions of the period), as
    the ``nodes``-point Gauss-Legendre rule: ``(fractions, probabilities)`` for
    ``jump_linear_cost``'s ``delay_pmf``.

    The period's transition, noise and cost enter the second-moment equation through
    their expectation over the delay, an integral of a smooth (analytic) function of
    it; the Gauss rule integrates it to near machine precision with a few nodes, so
    that the cost is the one of the continuous distribution (a scenario's
    ``delay = {distribution = "uniform", low = low*h, high = high*h}``), whereas
    :func:`uniform_delay_pmf` is a discrete uniform distribution.

    Parameters
    ----------
    low, high : float
        Fractions of the period, ``0 <= low <= high <= 1``.
    nodes : int, optional
        Number of Gauss-Legendre nodes (``>= 1``; default 8).

    Returns
    -------
    (list of float, list of float)
        The fractions (inside ``(low, high)``) and their probabilities (summing to 1).

    Examples
    --------
    >>> f, p = uniform_delay_quadrature(0.0, 0.5, 2)
    >>> [round(x, 6) for x in f], p
    ([0.105662, 0.394338], [0.5, 0.5])
    """
    _check_uniform_delay(low, high, nodes, "nodes")
    x, w = np.polynomial.legendre.leggauss(nodes)
    fractions = low + (high - low) * (x + 1.0) / 2.0
    return [float(f) for f in fractions], [float(v) for v in w / 2.0]


def _check_uniform_delay(low: float, high: float, count: int, name: str) -> None:
    """ConfigError unless ``0 <= low <= high <= 1`` and ``count`` (the argument ``name``)
    is an integer >= 1 (not a bool)."""
    if not (isinstance(count, int) and not isinstance(count, bool) and count >= 1):
        raise ConfigError("expected an integer >= 1", key=name, value=count)
    if not 0.0 <= low <= high <= 1.0:
        raise ConfigError("expected 0 <= low <= high <= 1 (fractions of the period)",
                          key="low, high", value=(low, high))


def _matrix(value: Any, name: str, shape: tuple[int | None, int | None]) -> np.ndarray:
    """``value`` as a 2-D float array of ``shape`` (``None``: any), or ConfigError."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("expected a matrix of numbers", key=name, value=value) from None
    if arr.ndim == 0 and shape == (1, 1):
        arr = arr.reshape(1, 1)
    if arr.ndim != 2 or any(s is not None and s != a for s, a in zip(shape, arr.shape,
                                                                      strict=True)):
        want = " x ".join("any" if s is None else str(s) for s in shape)
        raise ConfigError(f"expected a {want} matrix, got shape {arr.shape}", key=name,
                          value=value)
    if not np.all(np.isfinite(arr)):
        raise ConfigError("expected finite numbers", key=name, value=value)
    return arr


def _weight(value: Any, name: str, size: int, psd: bool = True) -> np.ndarray:
    """A square weight or covariance: a matrix, or a number / vector for a diagonal."""
    arr = np.array(value, dtype=float) if not isinstance(value, np.ndarray) else value
    if np.ndim(arr) == 0:
        arr = float(arr) * np.eye(size)
    elif np.ndim(arr) == 1 and len(arr) == size:
        arr = np.diag(arr)
    arr = _matrix(arr, name, (size, size))
    if not np.allclose(arr, arr.T, atol=1e-12 * max(1.0, float(np.abs(arr).max()))):
        raise ConfigError("expected a symmetric matrix", key=name, value=arr.tolist())
    if psd and np.min(np.linalg.eigvalsh(arr)) < -1e-12 * max(1.0, float(np.abs(arr).max())):
        raise ConfigError("expected a positive semi-definite matrix", key=name,
                          value=arr.tolist())
    return arr


def _state_space(system: Any, name: str) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of a tuple or of an object with those attributes (python-control)."""
    if all(hasattr(system, k) for k in ("A", "B", "C", "D")):
        parts = (system.A, system.B, system.C, system.D)
    elif isinstance(system, Sequence) and len(system) == 4:
        parts = tuple(system)
    else:
        raise ConfigError("expected (A, B, C, D) or a state-space object with A, B, C, D",
                          key=name, value=type(system).__name__)
    A = _matrix(parts[0], f"{name}.A", (None, None))
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError(f"expected a square matrix, got shape {A.shape}", key=f"{name}.A",
                          value=parts[0])
    B = _matrix(parts[1], f"{name}.B", (n, None))
    C = _matrix(parts[2], f"{name}.C", (None, n))
    D = _matrix(parts[3], f"{name}.D", (C.shape[0], B.shape[1]))
    return A, B, C, D


def _controller(controller: Any, p: int, m: int) -> tuple[np.ndarray, ...]:
    """(Ac, Bc, Cc, Dc) of the controller; a plain matrix is a static gain ``u = Dc y``."""
    if not hasattr(controller, "A") and not (isinstance(controller, Sequence)
                                             and len(controller) == 4):
        Dc = _matrix(controller, "controller", (m, p))
        return np.zeros((0, 0)), np.zeros((0, p)), np.zeros((m, 0)), Dc
    if hasattr(controller, "A") and getattr(controller, "dt", True) in (0, None):
        raise ConfigError("expected a discrete-time controller (dt = 0 is continuous time)",
                          key="controller", value=controller.dt)
    parts = ((controller.A, controller.B, controller.C, controller.D)
             if hasattr(controller, "A") else tuple(controller))
    nc = np.shape(parts[0])[0] if np.size(parts[0]) else 0
    Ac = _matrix(parts[0], "controller.A", (nc, nc)) if nc else np.zeros((0, 0))
    Bc = _matrix(parts[1], "controller.B", (nc, p)) if nc else np.zeros((0, p))
    Cc = _matrix(parts[2], "controller.C", (m, nc)) if nc else np.zeros((m, 0))
    Dc = _matrix(parts[3], "controller.D", (m, p))
    return Ac, Bc, Cc, Dc


def _delay_pmf(delay_pmf: Any) -> tuple[np.ndarray, np.ndarray]:
    """(fractions, probabilities) of the delay pmf."""
    if delay_pmf is None:
        return np.zeros(1), np.ones(1)
    if isinstance(delay_pmf, (int, float)) and not isinstance(delay_pmf, bool):
        fractions, probs = np.array([float(delay_pmf)]), np.ones(1)
    elif isinstance(delay_pmf, Mapping):
        fractions = np.array(list(delay_pmf.keys()), dtype=float)
        probs = np.array(list(delay_pmf.values()), dtype=float)
    elif isinstance(delay_pmf, Sequence) and len(delay_pmf) == 2:
        fractions = np.asarray(delay_pmf[0], dtype=float).ravel()
        probs = np.asarray(delay_pmf[1], dtype=float).ravel()
    else:
        raise ConfigError("expected a fraction of the period, {fraction: probability} or "
                          "(fractions, probabilities)", key="delay_pmf", value=delay_pmf)
    if fractions.shape != probs.shape or fractions.size == 0:
        raise ConfigError("expected as many probabilities as fractions", key="delay_pmf",
                          value=delay_pmf)
    if np.any(fractions < 0) or np.any(fractions > 1) or not np.all(np.isfinite(fractions)):
        raise ConfigError("delays must be fractions of the period in [0, 1] (a delay longer "
                          "than the period is not supported)", key="delay_pmf",
                          value=fractions.tolist())
    if np.any(probs < 0) or not math.isclose(float(probs.sum()), 1.0, abs_tol=1e-9):
        raise ConfigError("probabilities must be >= 0 and sum to 1", key="delay_pmf",
                          value=probs.tolist())
    keep = probs > 0
    return fractions[keep], probs[keep] / probs[keep].sum()


def _dropout_chain(dropout: Any) -> np.ndarray:
    """The 2 x 2 chain over (received, lost) of a probability or a matrix."""
    if isinstance(dropout, (int, float)) and not isinstance(dropout, bool):
        p = float(dropout)
        if not 0.0 <= p < 1.0:
            raise ConfigError("expected a probability in [0, 1)", key="dropout", value=dropout)
        return np.array([[1 - p, p], [1 - p, p]])
    chain = _matrix(dropout, "dropout", (2, 2))
    if np.any(chain < 0) or not np.allclose(chain.sum(axis=1), 1.0, atol=1e-12) \
            or chain[1, 1] >= 1.0:
        raise ConfigError("expected a row-stochastic 2 x 2 matrix over (received, lost) "
                          "whose lost state is left with a positive probability",
                          key="dropout", value=chain.tolist())
    return chain


class _Composer:
    """Composes the linear operations of one period on the extended state."""

    def __init__(self, embed: np.ndarray) -> None:
        k = embed.shape[1]
        self.M = embed.copy()
        self.W = np.zeros((embed.shape[0],) * 2)
        self.S = np.zeros((k, k))
        self.c = 0.0

    def apply(self, M: np.ndarray, W: np.ndarray | None = None,
              S: np.ndarray | None = None, c: float = 0.0) -> None:
        """Cost ``S, c`` counted on the state before ``M``; then ``M``, noise ``W``."""
        if S is not None:
            self.S += self.M.T @ S @ self.M
            self.c += float(np.trace(S @ self.W)) + c
        self.W = M @ self.W @ M.T + (0 if W is None else W)
        self.M = M @ self.M


def jump_linear_cost(plant: Any, controller: Any, h: float, *, Q: Any, R: Any, noise: Any,
                     measurement_noise: Any = 0.0, delay_pmf: Any = None,
                     dropout: Any = 0.0, on_dropout: str = "hold",
                     dropout_at: str = "sample") -> LoopCost:
    """The stationary expected cost of a sampled LTI loop with random delays and dropouts.

    Parameters
    ----------
    plant : (A, B, C, D) or state-space object
        The continuous-time plant ``dx = (Ax + Bu) dt + dw``, ``y = Cx + Du``; any
        object with attributes ``A, B, C, D`` (a ``control.StateSpace``) will do.
    controller : (Ac, Bc, Cc, Dc), state-space object or matrix
        Discrete controller ``xc+ = Ac xc + Bc y``, ``u = Cc xc + Dc y``; a matrix
        ``K`` (``m x p``) is the static gain ``u = K y``.
    h : float
        Sample period [s], ``> 0``.
    Q, R : matrix, vector or number
        Weights of ``x`` and ``u`` (a number or vector: a diagonal).
    noise : matrix, vector or number
        Intensity ``W`` of the process noise (``E dw dw' = W dt``).
    measurement_noise : matrix, vector or number
        Covariance ``V`` of the noise added to each sample of ``y`` (default 0).
    delay_pmf : None, float, mapping or (fractions, probabilities)
        The input-output delay as fractions of ``h`` in ``[0, 1]``: ``None`` (no delay),
        a constant fraction, ``{fraction: probability}`` or two sequences.
    dropout : float or 2 x 2 matrix
        Probability that a sample is lost (Bernoulli), or the transition matrix of a
        Markov chain over (received, lost) (Gilbert-Elliott).  A lost sample: the
        controller is not run (its state is held).
    on_dropout : {"hold", "zero"}
        On a lost sample the actuator holds its value over the period (``"hold"``) or
        is set to zero at the sample instant (``"zero"``).
    dropout_at : {"sample", "actuator"}
        What is lost: the whole sample (``"sample"``, the default: the controller is not
        run, its state is held, the actuator holds or is zeroed at the sample instant),
        or the controller's output on its way to the actuator (``"actuator"``: the
        controller runs on the measurement and updates its state, the actuator holds
        its value or, with ``on_dropout = "zero"``, is set to zero at the instant the
        output would have acted, ``t_k + tau_k``; a scenario's ``timing.actuator_loss``).
        The two are the same for a static gain with ``"hold"``.

    Returns
    -------
    LoopCost
        ``cost = inf``, ``stable = False`` when the loop is not mean-square stable.

    Raises
    ------
    cosim.errors.ConfigError
        A matrix of the wrong shape, a pmf that is not one, a delay outside
        ``[0, h]``, a probability outside ``[0, 1)``.

    Examples
    --------
    An integrator ``dx = u dt + dw`` under ``u_k = -x_k / h`` (deadbeat) with unit
    noise and ``Q = 1``: ``x(t_k + t) = (1 - t/h) x_k + w(t)`` with ``E x_k^2 = h``, so
    ``J = (1/h) int_0^h ((1 - t/h)^2 h + t) dt = 5 h / 6``:

    >>> r = jump_linear_cost(([[0.0]], [[1.0]], [[1.0]], [[0.0]]), [[-10.0]], 0.1,
    ...                      Q=1.0, R=0.0, noise=1.0)
    >>> round(r.cost, 12), r.stable
    (0.083333333333, True)
    """
    A, B, C, D = _state_space(plant, "plant")
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    Ac, Bc, Cc, Dc = _controller(controller, p, m)
    nc = Ac.shape[0]
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not (math.isfinite(h) and h > 0):
        raise ConfigError("expected a sample period > 0 [s]", key="h", value=h)
    h = float(h)
    Qm, Rm = _weight(Q, "Q", n), _weight(R, "R", m)
    Wm, Vm = _weight(noise, "noise", n), _weight(measurement_noise, "measurement_noise", p)
    fractions, probs = _delay_pmf(delay_pmf)
    chain2 = _dropout_chain(dropout)
    if on_dropout not in ("hold", "zero"):
        raise ConfigError("expected 'hold' or 'zero'", key="on_dropout", value=on_dropout)
    if dropout_at not in ("sample", "actuator"):
        raise ConfigError("expected 'sample' or 'actuator'", key="dropout_at",
                          value=dropout_at)

    # extended state [x (n); a: the actuator (m); xc (nc); up: the new output (m)]
    nz, N = n + m + nc, n + 2 * m + nc
    ix, ia, ic, iu = (slice(0, n), slice(n, n + m), slice(n + m, nz), slice(nz, N))
    embed = np.zeros((N, nz))
    embed[:nz, :nz] = np.eye(nz)
    project = embed.T

    compute = np.eye(N)   # y = C x + D a + v; xc' = Ac xc + Bc y; up = Cc xc + Dc y
    compute[ic, :] = 0.0
    compute[ic, ix], compute[ic, ia], compute[ic, ic] = Bc @ C, Bc @ D, Ac
    compute[iu, :] = 0.0
    compute[iu, ix], compute[iu, ia], compute[iu, ic] = Dc @ C, Dc @ D, Cc
    g = np.zeros((N, p))
    g[ic], g[iu] = Bc, Dc
    compute_noise = g @ Vm @ g.T
    zero = np.eye(N)      # a := 0 (a lost sample with on_dropout = "zero")
    zero[ia, ia] = 0.0
    switch = np.eye(N)    # a := up
    switch[ia, :] = 0.0
    switch[ia, iu] = np.eye(m)

    intervals: dict[float, Any] = {}   # one set of exponentials per duration

    def evolve(duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        if duration not in intervals:
            intervals[duration] = hold_interval(A, B, Qm, Rm, Wm, duration)
        iv = intervals[duration]
        M, W, S = np.eye(N), np.zeros((N, N)), np.zeros((N, N))
        xa = np.r_[np.arange(n), np.arange(n, n + m)]
        M[np.ix_(xa, xa)] = iv.transition
        W[np.ix_(xa, xa)], S[np.ix_(xa, xa)] = iv.noise, iv.cost
        return M, W, S, iv.noise_cost

    def period(delay: float | None,
               lost: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        comp = _Composer(embed)
        if delay is None:          # lost: nothing computed; the actuator holds or is zeroed
            if on_dropout == "zero":
                comp.apply(zero)
            M, W, S, c = evolve(h)
            comp.apply(M, W, S, c)
        else:                      # (lost: the output does not reach the actuator)
            comp.apply(compute, compute_noise)
            M, W, S, c = evolve(delay * h)
            comp.apply(M, W, S, c)
            if not lost:
                comp.apply(switch)
            elif on_dropout == "zero":
                comp.apply(zero)
            M, W, S, c = evolve(h - delay * h)
            comp.apply(M, W, S, c)
        return project @ comp.M, project @ comp.W @ project.T, comp.S, comp.c

    lost = chain2[0, 1] > 0 or chain2[1, 1] > 0
    n_rec = len(fractions)
    modes = [period(float(f)) for f in fractions]
    if lost and dropout_at == "sample":       # one lost mode
        modes.append(period(None))
        lost_probs = np.ones(1)
    elif lost:                                # a lost mode per delay
        modes += [period(float(f), lost=True) for f in fractions]
        lost_probs = probs
    # mode chain: received modes (one per delay) then lost; the delay is drawn anew
    row_of = {"received": np.r_[chain2[0, 0] * probs,
                                chain2[0, 1] * lost_probs if lost else []],
              "lost": np.r_[chain2[1, 0] * probs, chain2[1, 1] * lost_probs if lost else []]}
    n_lost = len(modes) - n_rec
    chain = np.array([row_of["received"]] * n_rec + [row_of["lost"]] * n_lost)
    jl = JumpLinearModes(np.stack([md[0] for md in modes]), np.stack([md[1] for md in modes]),
                         np.stack([md[2] for md in modes]), np.array([md[3] for md in modes]),
                         chain)
    sol = stationary_moments(jl)
    cost = sol.cost_per_step / h if sol.stable else math.inf
    return LoopCost(cost, sol.stable, sol.spectral_radius, h, sol.covariance)
