"""Solution of algebraic loops at one communication point.

The loop variables ("tear variables") are the values delivered to the inputs of the
loop's internal connections.  With ``g(x)`` = evaluate every loop member with the
tear inputs ``x`` and read back what the connections deliver, the solver finds
``x`` with ``r(x) = g(x) - x = 0``:

* ``"newton"``: Newton's method with a forward-difference Jacobian
  (step ``sqrt(eps)*max(1, |x_j|)``), recomputed at every iteration;
* ``"broyden"``: the same first Jacobian, then Broyden's rank-one updates.

Converged when ``max |r| <= tolerance``.  Otherwise, after ``max_iterations``
iterations, or when the Jacobian is singular, :class:`~cosim.errors.LoopNotConverged`
is raised with the time, the residual and the loop members.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cosim.errors import LoopNotConverged
from cosim.validation import Boolean, Choice, Integer, Number, check_fields

__all__ = ["LoopSolverOptions", "solve_loop"]

_SQRT_EPS = math.sqrt(np.finfo(float).eps)


@dataclass(frozen=True)
class LoopSolverOptions:
    """Settings of the loop solver.

    Attributes
    ----------
    enabled : bool
        Solve algebraic loops (otherwise a loop is an error).
    tolerance : float
        Absolute tolerance on the residual (max norm).
    max_iterations : int
        Iteration limit per communication point.
    method : {"newton", "broyden"}
        Jacobian update.
    """

    enabled: bool = False
    tolerance: float = 1e-10
    max_iterations: int = 50
    method: str = "newton"

    def __post_init__(self) -> None:
        check_fields(self, FIELDS, "simulation.loop_solver")


#: The fields of :class:`LoopSolverOptions`: also the keys of ``simulation.loop_solver``.
FIELDS = {"enabled": Boolean(), "tolerance": Number(positive=True),
          "max_iterations": Integer(minimum=1), "method": Choice(("newton", "broyden"))}


def _jacobian(g: Callable[[np.ndarray], np.ndarray], x: np.ndarray, r: np.ndarray) -> np.ndarray:
    n = len(x)
    jac = np.empty((n, n))
    for j in range(n):
        h = _SQRT_EPS * max(1.0, abs(x[j]))
        xp = x.copy()
        xp[j] += h
        jac[:, j] = ((g(xp) - xp) - r) / h
    return jac


def solve_loop(g: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, options: LoopSolverOptions,
               *, time: float, members: list[str]) -> tuple[np.ndarray, int]:
    """Solve ``g(x) = x``.

    Parameters
    ----------
    g : callable
        Loop map; each call evaluates the loop members (it must not commit state).
        On return the last call of ``g`` was at the returned solution.
    x0 : numpy.ndarray
        Initial guess.
    options : LoopSolverOptions
        Tolerance, iteration limit and method.
    time : float
        Communication time (for the error message).
    members : list of str
        Loop members as ``component.port`` (for the error message).

    Returns
    -------
    x : numpy.ndarray
        The solution.
    iterations : int
        Number of iterations used (0 when ``x0`` already solves the loop).

    Raises
    ------
    LoopNotConverged
        No convergence within the iteration limit, or a singular Jacobian.
    """
    x = np.array(x0, dtype=float)
    r = g(x) - x
    res = float(np.max(np.abs(r))) if len(r) else 0.0
    jac = None
    for it in range(options.max_iterations + 1):
        if res <= options.tolerance:
            return x, it
        if it == options.max_iterations or not math.isfinite(res):
            break
        if jac is None or options.method == "newton":
            jac = _jacobian(g, x, r)
        if not np.all(np.isfinite(jac)) or np.linalg.cond(jac) > 1e14:
            break  # singular: the loop has no (isolated) solution
        dx = np.linalg.solve(jac, -r)
        x_new = x + dx
        r_new = g(x_new) - x_new
        if options.method == "broyden":
            dr = r_new - r
            jac = jac + np.outer(dr - jac @ dx, dx) / float(dx @ dx)
        x, r = x_new, r_new
        res = float(np.max(np.abs(r)))
    g(x)  # leave the members evaluated at the last iterate
    raise LoopNotConverged(time, res, members, it)
