"""Exact analysis of sampled linear loops (Jitterbug-style jump-linear covariance).

:func:`jump_linear_cost` computes the stationary expected quadratic cost
``J = lim 1/T E int_0^T (x'Qx + u'Ru) dt`` of a continuous-time LTI plant driven by
white noise and controlled by a linear discrete controller whose outputs reach the
actuator after a random delay (a pmf over fractions of the period) or are lost
(Bernoulli or Markov dropouts, the actuator holds), by solving the jump-linear
Lyapunov equation of the second moments.  See ``docs/analysis.md``.

Modules: :mod:`cosim.analysis.intervals` (the Van Loan integrals of one held
interval), :mod:`cosim.analysis.jump_linear` (the stationary second moment of a
Markov jump linear system), :mod:`cosim.analysis.loop` (the loop: plant, controller,
timing, into modes), :mod:`cosim.analysis.maps` (2-D robustness maps by bisection along
rays).
"""

from __future__ import annotations

from .intervals import HoldInterval, hold_interval
from .jump_linear import JumpLinearModes, StationaryMoments, stationary_moments
from .loop import LoopCost, jump_linear_cost, uniform_delay_pmf, uniform_delay_quadrature
from .maps import Boundary, exact_stability, robustness_map_figure, trace_boundary

__all__ = [
    "HoldInterval", "hold_interval", "JumpLinearModes", "StationaryMoments",
    "stationary_moments", "LoopCost", "jump_linear_cost", "uniform_delay_pmf",
    "uniform_delay_quadrature",
    "Boundary", "trace_boundary", "exact_stability", "robustness_map_figure",
]
