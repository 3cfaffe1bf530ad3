"""2-D robustness maps: the boundary of the region where a loop is stable (or meets a
specification) in a plane such as (sample period, delay fraction) or (sample period,
dropout probability), traced by bisection along rays, and its figure.

The plane is normalised to the unit square, ``u = (log x - log x0) / (log x1 - log
x0)`` (or linear in ``x`` with ``log_x = False``) and ``v = (y - y0) / (y1 - y0)``;
rays leave the corner ``(x0, y0)`` (assumed inside: fast sampling, no delay or
dropout) at angles from 0 (along ``x``) to 90 degrees (along ``y``).  Along each ray
the predicate is bisected in the radius between the corner and the square's edge until
the bracket is narrower than ``rtol`` (of the ray's length); a ray whose edge point is
inside reports the boundary as beyond the square.  The region is assumed star-shaped
from the corner (one crossing per ray).  With the exact predicate of
:func:`exact_stability` (mean-square stability from :func:`~cosim.analysis.
jump_linear_cost`) the traced curve is the analytic boundary; with a Monte-Carlo
predicate (e.g. no replicate of a co-simulation diverges) it is the simulated one, and
:func:`robustness_map_figure` draws both.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from .loop import jump_linear_cost

__all__ = ["Boundary", "trace_boundary", "exact_stability", "robustness_map_figure"]


@dataclass(frozen=True)
class Boundary:
    """A boundary traced along rays.

    Attributes
    ----------
    angles : ndarray
        Ray angles [rad] in the normalised square.
    inside, outside : ndarray, shape (rays, 2)
        Per ray the last point known inside and the first known outside, in ``(x, y)``
        (``outside`` is ``nan`` where the whole ray is inside).
    beyond : ndarray of bool
        The whole ray, to the square's edge, is inside.
    evaluations : int
        Calls of the predicate.
    """

    angles: np.ndarray
    inside: np.ndarray
    outside: np.ndarray
    beyond: np.ndarray
    evaluations: int

    @property
    def points(self) -> np.ndarray:
        """The boundary estimate per ray: the midpoint of ``inside`` and ``outside`` in the
        plane (``inside`` where the ray does not cross it), as ``(x, y)``."""
        return np.where(self.beyond[:, None], self.inside,
                        0.5 * (self.inside + np.nan_to_num(self.outside)))


class _Square:
    def __init__(self, x_range, y_range, log_x: bool) -> None:
        (x0, x1), (y0, y1) = (float(v) for v in x_range), (float(v) for v in y_range)
        if not (x1 > x0 and y1 > y0) or (log_x and not x0 > 0):
            raise ConfigError("expected increasing ranges (x0 > 0 on a log axis)",
                              key="x_range, y_range", value=(x_range, y_range))
        self.x0, self.x1, self.y0, self.y1, self.log_x = x0, x1, y0, y1, log_x

    def point(self, u: float, v: float) -> tuple[float, float]:
        if self.log_x:
            x = math.exp(math.log(self.x0) + u * (math.log(self.x1) - math.log(self.x0)))
        else:
            x = self.x0 + u * (self.x1 - self.x0)
        return x, self.y0 + v * (self.y1 - self.y0)


def trace_boundary(inside: Callable[[float, float], bool], x_range: tuple[float, float],
                   y_range: tuple[float, float], *, rays: int = 9, rtol: float = 0.01,
                   log_x: bool = True) -> Boundary:
    """Trace the boundary of ``{(x, y): inside(x, y)}`` by bisection along rays.

    Parameters
    ----------
    inside : callable
        ``inside(x, y) -> bool``: stable, or meets the specification.
    x_range, y_range : (float, float)
        The square; its corner ``(x0, y0)`` is assumed inside.
    rays : int
        Number of rays, evenly spread from 0 to 90 degrees (``>= 2``).
    rtol : float
        Bisection stops when the bracket is below ``rtol`` of the ray's length.
    log_x : bool
        ``x`` in log scale (a sample period).

    Returns
    -------
    Boundary
    """
    if not (isinstance(rays, int) and rays >= 2):
        raise ConfigError("expected an integer >= 2", key="rays", value=rays)
    if not 0 < rtol < 1:
        raise ConfigError("expected a number in (0, 1)", key="rtol", value=rtol)
    sq = _Square(x_range, y_range, log_x)
    angles = np.linspace(0.0, math.pi / 2, rays)
    inside_pts, outside_pts, beyond = [], [], []
    calls = 0
    for a in angles:
        c, s = math.cos(a), math.sin(a)
        length = 1.0 / max(c, s)                      # to the edge of the unit square
        at = lambda r, c=c, s=s: sq.point(r * c, r * s)  # noqa: E731
        calls += 1
        if inside(*at(length)):
            inside_pts.append(at(length))
            outside_pts.append((math.nan, math.nan))
            beyond.append(True)
            continue
        lo, hi = 0.0, length
        while hi - lo > rtol * length:
            mid = 0.5 * (lo + hi)
            calls += 1
            if inside(*at(mid)):
                lo = mid
            else:
                hi = mid
        inside_pts.append(at(lo))
        outside_pts.append(at(hi))
        beyond.append(False)
    return Boundary(angles, np.array(inside_pts), np.array(outside_pts), np.array(beyond),
                    calls)


def exact_stability(plant: Any, controller: Any, *, y: str = "delay",
                    delay_pmf: Any = None, dropout: Any = 0.0,
                    noise: Any = 1.0) -> Callable[[float, float], bool]:
    """The predicate ``inside(h, value)``: the loop is mean-square stable
    (:func:`~cosim.analysis.jump_linear_cost`) at period ``h`` with a constant delay of
    ``value`` periods (``y = "delay"``) or a dropout probability ``value`` (``y =
    "dropout"``); the other timing setting is fixed by ``delay_pmf`` / ``dropout``.

    Parameters
    ----------
    plant, controller
        As for :func:`~cosim.analysis.jump_linear_cost`.
    y : {"delay", "dropout"}
        What the second coordinate is.
    delay_pmf, dropout
        The fixed one of the two.
    noise : matrix or number
        Process noise (stability does not depend on it).

    Returns
    -------
    callable
    """
    if y not in ("delay", "dropout"):
        raise ConfigError("expected 'delay' or 'dropout'", key="y", value=y)
    n = np.shape(plant.A if hasattr(plant, "A") else plant[0])[0]
    m = np.shape(plant.B if hasattr(plant, "B") else plant[1])[1]

    def inside(h: float, value: float) -> bool:
        timing = ({"delay_pmf": value, "dropout": dropout} if y == "delay"
                  else {"delay_pmf": delay_pmf, "dropout": value})
        return jump_linear_cost(plant, controller, h, Q=np.eye(n), R=np.zeros((m, m)),
                                noise=noise, **timing).stable

    return inside


def robustness_map_figure(traced: Mapping[str, Boundary], *, analytic: Boundary | None = None,
                          x_label: str = "sample period h [s]",
                          y_label: str = "delay [fraction of h]", title: str = "",
                          log_x: bool = True):
    """The map: each traced region shaded with its boundary's points, the analytic
    boundary (when given) as a dashed black line.

    Parameters
    ----------
    traced : mapping of str to Boundary
        Label -> boundary (e.g. ``{"Monte-Carlo": b}``).
    analytic : Boundary, optional
        From :func:`exact_stability` (traced with many rays).
    x_label, y_label, title : str
    log_x : bool

    Returns
    -------
    matplotlib.figure.Figure
    """
    from cosim.results.plotting import WIDTH_IN, figure_style, line_colours, new_figure

    with figure_style():
        fig = new_figure(WIDTH_IN, 4.6)
        ax = fig.subplots()
        colours = line_colours()
        corner = None
        for k, (label, b) in enumerate(traced.items()):
            colour = colours[k % len(colours)]
            corner = _corner(b)
            pts = b.points
            poly = np.vstack([corner, pts, corner])
            ax.fill(poly[:, 0], poly[:, 1], color=colour, alpha=0.2, lw=0,
                    label=f"{label}: inside")
            ax.plot(pts[:, 0], pts[:, 1], marker="o", mfc="none", color=colour, lw=1.0,
                    label=f"{label}: boundary ({b.evaluations} evaluations)")
        if analytic is not None:
            pts = analytic.points
            ax.plot(pts[:, 0], pts[:, 1], "k--", lw=1.2, label="analytic boundary")
        if log_x:
            ax.set_xscale("log")
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
        if title:
            ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7.5, loc="upper right")
        fig.tight_layout()
    return fig


def _corner(b: Boundary) -> np.ndarray:
    """The corner the rays leave from: the first ray runs along x, the last along y."""
    return np.array([b.inside[-1, 0], b.inside[0, 1]])
