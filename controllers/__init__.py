"""Stepped sampled controllers and the H-infinity design (Rascon et al. 2012).

Modules
-------
base
    :class:`~controllers.base.SampledController`, the base of the controllers.
model
    The controllers' plant parameters and smooth contact model (eqs. 6-8).
smc
    :class:`~controllers.smc.SlidingModeController`, classical SMC (eqs. 14-15).
smc_hinf
    :class:`~controllers.smc_hinf.SMCHinfController`, SMC with the H-infinity
    attenuator (eqs. 37-38), output or state feedback.
filter_kernel
    The output-feedback filter over one sample as one loop, compiled by numba (a
    dependency); the numpy path with ``COSIM_NUMBA=0``.
smc_kernel
    The compiled form of both sliding-mode controllers (``compiled_kernel()``), for
    the master's compiled loop; compiled by :mod:`~controllers.smc_kernel_compiled`
    only when asked for.
riccati
    Stabilising solutions of indefinite Riccati equations (Hamiltonian + ordered Schur).
hinf_design
    The linearised design model, :func:`~controllers.hinf_design.design`,
    :func:`~controllers.hinf_design.max_feasible_eps`, saved designs.
motion_force
    :class:`~controllers.motion_force.MotionForceSMC`, sliding-mode motion/force
    control of the constrained arm (Lian & Lin 1998).

In a scenario: ``class = "controllers.smc:SlidingModeController"`` or
``class = "controllers.smc_hinf:SMCHinfController"`` or
``class = "controllers.motion_force:MotionForceSMC"``.
"""

from .base import Parameter, SampledController
from .hinf_design import DesignInfeasible, HinfDesign, design, max_feasible_eps
from .model import ModelParameters
from .motion_force import MotionForceSMC
from .smc import SlidingModeController
from .smc_hinf import SMCHinfController

__all__ = [
    "Parameter", "SampledController", "ModelParameters", "SlidingModeController",
    "SMCHinfController", "MotionForceSMC", "HinfDesign", "DesignInfeasible", "design", "max_feasible_eps",
]
