"""Classical sliding mode controller of Rascon et al. (2012), eqs. 14-15 with ``u_inf = 0``.

Full state feedback from the plant's physical outputs ``x1, v1, Fd1, x2, v2, Fd2``;
the controller forms the error coordinates of eq. 9 itself::

    q2 = x1 - xd1, q3 = v1, q4 = Fd1, q6 = x2 - xd2, q7 = v2, q8 = Fd2
    q1 = int q2,   q5 = int q6                                  (controller states)
    s  = q2 + q3 + q5 + q6 - zeta,   d(zeta)/dt = u_inf          (eq. 14)
    u  = sigma01 q3 + q4 + f_c(Delta)
         + m1 (-q3 - q6 - q7 + u_inf - lambda s - beta sw(s))     (eq. 15)

with ``Delta = x1 + a - x2 + b + c/2`` (eq. 7), ``f_c`` the smooth contact model
(eqs. 6-8) and ``sw(s) = sign(s)`` or, with a boundary layer, ``sat(s/phi)``.

Discrete-time updates (documented choices)
------------------------------------------
* ``zeta``: ``zeta_{k+1} = zeta_k + h u_inf_k``; exact, since the applied ``u_inf`` is
  held over the sample.  Its initial value is fixed at the first sample instant
  ``t_0`` so that ``s(t_0) = s0``: ``zeta_0 = q2(t_0) + q3(t_0) + q5(t_0) + q6(t_0) - s0``
  (``q5(t_0) = 0``); with the paper's initial state and ``s0 = -1``, ``zeta_0 = 0.98``.
* ``q1``, ``q5``: ``integration = "trapezoidal"`` (default) uses the trapezoidal rule
  on the samples, ``q1(t_k) = q1(t_{k-1}) + h/2 (q2(t_{k-1}) + q2(t_k))`` (second
  order; exact when the integrand is linear between samples, and evaluated with the
  current sample, hence direct feedthrough from ``x1``/``x2``);
  ``integration = "rectangle"`` uses ``q1(t_k) = q1(t_{k-1}) + h q2(t_{k-1})``
  (first order; exact for an integrand held over the sample).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.components.kernel import CompiledKernel
from cosim.components.signals import SignalInfo

from .base import Parameter, SampledController, non_negative, positive
from .model import CONTACT_MODELS, ModelParameters, eta_coefficients

__all__ = ["SlidingModeController", "MODEL_PARAMETERS", "SMC_PARAMETERS", "SIGNAL_INFO"]

_P = ModelParameters()

#: Controller-side model parameters (paper values as defaults).
MODEL_PARAMETERS: dict[str, Parameter] = {
    "m1": Parameter(_P.m1, float, "mass 1 [kg]", positive, "> 0"),
    "m2": Parameter(_P.m2, float, "mass 2 [kg]", positive, "> 0"),
    "sigma01": Parameter(_P.sigma01, float, "viscous friction of mass 1 [N s/m]",
                         non_negative, ">= 0"),
    "sigma02": Parameter(_P.sigma02, float, "viscous friction of mass 2 [N s/m]",
                         non_negative, ">= 0"),
    "sigma11": Parameter(_P.sigma11, float, "Dahl stiffness of mass 1 [N/m]", positive, "> 0"),
    "sigma12": Parameter(_P.sigma12, float, "Dahl stiffness of mass 2 [N/m]", positive, "> 0"),
    "fc1": Parameter(_P.fc1, float, "Coulomb level of mass 1 [N]", positive, "> 0"),
    "fc2": Parameter(_P.fc2, float, "Coulomb level of mass 2 [N]", positive, "> 0"),
    "a": Parameter(_P.a, float, "contact geometry a [m]", math.isfinite, "finite"),
    "b": Parameter(_P.b, float, "contact geometry b [m]", math.isfinite, "finite"),
    "c": Parameter(_P.c, float, "dead-band width [m]", positive, "> 0"),
    "k": Parameter(_P.k, float, "contact stiffness [N/m]", positive, "> 0"),
    "xd2": Parameter(_P.xd2, float, "desired position of mass 2 [m]", math.isfinite, "finite"),
    "xd1": Parameter(None, float, "desired position of mass 1 [m]; default xd2 - a - b - c/2",
                     math.isfinite, "finite", optional=True),
    "contact_model": Parameter("smooth", str, "controller contact model", choices=CONTACT_MODELS),
}

#: Sliding-mode parameters.
SMC_PARAMETERS: dict[str, Parameter] = {
    "lambda": Parameter(2.0, float, "linear reaching gain [1/s]; the theory needs lambda > 0",
                        positive, "> 0"),
    "beta": Parameter(1.0, float, "switching gain [m/s^2]; the theory needs beta >= 0 "
                      "(beta > M/m1 for sliding under |w1| <= M)", non_negative, ">= 0"),
    "s0": Parameter(-1.0, float, "surface value at the first sample [m]", math.isfinite, "finite"),
    "switching": Parameter("sign", str, "switching function: sign(s) or sat(s/phi)",
                           choices=("sign", "sat")),
    "phi": Parameter(0.01, float, "boundary-layer width for switching = 'sat' [m]",
                     positive, "> 0"),
    "integration": Parameter("trapezoidal", str, "discrete update of q1, q5",
                             choices=("trapezoidal", "rectangle")),
}

#: Quantity, symbol and unit of the ports (axis labels and legends of figures).  The
#: sliding variable s = q2 + q3 + q5 + q6 - zeta adds m, m/s and m s (the paper's
#: convention, eq. 14, with unit weights): it is labelled in m, like zeta and s0.
SIGNAL_INFO: dict[str, SignalInfo] = {
    "x1": SignalInfo("measured position of mass 1", "x1", "m"),
    "v1": SignalInfo("measured velocity of mass 1", "v1", "m/s"),
    "Fd1": SignalInfo("measured Dahl friction force on mass 1", "Fd1", "N"),
    "x2": SignalInfo("measured position of mass 2", "x2", "m"),
    "v2": SignalInfo("measured velocity of mass 2", "v2", "m/s"),
    "Fd2": SignalInfo("measured Dahl friction force on mass 2", "Fd2", "N"),
    "u": SignalInfo("control force on mass 1", "u", "N"),
    "s": SignalInfo("sliding variable (eq. 14)", "s", "m"),
    "u_inf": SignalInfo("H-infinity attenuator output (eq. 38)", "u_inf", "m/s"),
    "zeta": SignalInfo("surface integral state, d(zeta)/dt = u_inf", "zeta", "m"),
    "q1": SignalInfo("integral of the position error of mass 1", "q1", "m s"),
    "q2": SignalInfo("position error of mass 1, x1 - xd1", "q2", "m"),
    "q5": SignalInfo("integral of the position error of mass 2", "q5", "m s"),
    "q6": SignalInfo("position error of mass 2, x2 - xd2", "q6", "m"),
    "q7": SignalInfo("velocity of mass 2", "q7", "m/s"),
}


class SlidingModeController(SampledController):
    """Classical SMC (eqs. 14-15, ``u_inf = 0``) with full state feedback.

    Parameters
    ----------
    name : str
        Instance name.
    sample_period : float, optional
        Sample period [s].
    lambda, beta : float
        Gains (defaults 2 and 1).  ``lambda <= 0`` or ``beta < 0`` raise
        :class:`cosim.errors.ConfigError`: the reaching condition of the paper
        (``s ds/dt <= -lambda s^2 - (beta - M/m1)|s|``) needs ``lambda > 0``,
        ``beta >= 0``.
    s0 : float
        Value of ``s`` at the first sample (default -1, the paper's ``s(0)``).
    switching : {"sign", "sat"}
        ``sign(s)`` (with ``sign(0) = 0``) or the boundary layer ``sat(s/phi)``.
    phi : float
        Boundary-layer width (used with ``switching = "sat"``).
    integration : {"trapezoidal", "rectangle"}
        Discrete update of the integrals ``q1``, ``q5`` (see the module notes).
    m1, m2, sigma01, sigma02, sigma11, sigma12, fc1, fc2, a, b, c, k, xd2, xd1 : float
        The controller's model of the plant (paper values by default).
    contact_model : {"smooth", "corrected"}
        The controller's contact model ``f_c`` (eqs. 6-8 literally, or with the
        exact model's asymptotes).

    Notes
    -----
    Inputs ``x1, v1, Fd1, x2, v2, Fd2`` (plant outputs); outputs ``u`` (force [N]),
    ``s``, ``u_inf``, ``zeta``, and the error coordinates ``q1, q2, q5, q6, q7``.
    The inputs' start values are the paper's initial state (``x1 = xd1 - 0.015``,
    ``x2 = xd2 - 0.005``, the rest 0): with Jacobi ordering the first sample sees them,
    and ``zeta(t_0)`` is fixed from them.

    Examples
    --------
    >>> from controllers.smc import SlidingModeController
    >>> c = SlidingModeController("ctrl", sample_period=1e-3)
    >>> c.setup(0.0)
    >>> c.set_inputs([c.xd1 - 0.015, 0.0, 0.0, c.xd2 - 0.005, 0.0, 0.0])
    >>> round(c.output("s"), 12)
    -1.0
    """

    PARAMETERS = {**MODEL_PARAMETERS, **SMC_PARAMETERS}
    INPUTS: tuple[str, ...] = ("x1", "v1", "Fd1", "x2", "v2", "Fd2")
    signal_info = SIGNAL_INFO
    OUTPUTS = ("u", "s", "u_inf", "zeta", "q1", "q2", "q5", "q6", "q7")

    def _configure(self) -> None:
        p = self.params
        self.model = ModelParameters(**{n: p[n] for n in ModelParameters.field_names()})
        self.xd1 = self.model.xd1_value
        self.xd2 = p["xd2"]
        self._delta_offset = p["a"] + p["b"] + 0.5 * p["c"]
        self._lam = p["lambda"]
        self._beta = p["beta"]
        self._inv_phi = 1.0 / p["phi"] if p["switching"] == "sat" else None
        self._trapezoidal = p["integration"] == "trapezoidal"
        self._m1, self._sigma01, self._s0 = p["m1"], p["sigma01"], p["s0"]
        # f_c(Delta) = k (Delta + a tanh(b Delta / c)), rounding as contact_force does
        self._k, self._c = p["k"], p["c"]
        self._eta_a, self._eta_b = eta_coefficients(p["c"], p["contact_model"])
        self._memo: tuple | None = None  # (inputs, _control(inputs)) until state changes
        self.input_names = self.INPUTS
        self.output_names = self.OUTPUTS + self._extra_outputs()
        self._has_extra_outputs = len(self.output_names) > len(self.OUTPUTS)
        # the attenuator's hooks, called only where a subclass provides them
        cls = type(self)
        self._has_attenuator = (cls._u_inf is not SlidingModeController._u_inf
                                or cls._advance_extra is not SlidingModeController._advance_extra)
        # start values = the paper's initial state (q2(0) = -0.015 m, q6(0) = -0.005 m):
        # what the first sample sees under Jacobi ordering or with unconnected inputs
        self.input_start = {n: 0.0 for n in self.input_names}
        self.input_start.update(x1=self.xd1 - 0.015, x2=self.xd2 - 0.005)
        self.direct_feedthrough = self._feedthrough()

    # -- hooks for the H-infinity subclass -------------------------------------------

    def _extra_outputs(self) -> tuple[str, ...]:
        return ()

    def _uinf_inputs(self) -> frozenset[str]:
        """Inputs that ``u_inf`` depends on at the same instant."""
        return frozenset()

    def _u_inf(self, q: tuple[float, ...]) -> float:
        """The attenuator's output at the current instant (0 for classical SMC)."""
        return 0.0

    def _extra_values(self, q: tuple[float, ...]) -> list[float]:
        return []

    def _advance_extra(self, inputs: np.ndarray, q: tuple[float, ...], h: float) -> None:
        """Advance the attenuator's own state over the sample (nothing here)."""

    # -- implementation -------------------------------------------------------------

    def _feedthrough(self) -> dict[str, frozenset[str]]:
        q1_dep = {"x1"} if self._trapezoidal else set()
        q5_dep = {"x2"} if self._trapezoidal else set()
        s_dep = {"x1", "v1", "x2"} | q5_dep
        uinf = self._uinf_inputs()
        u_dep = s_dep | {"Fd1", "v2"} | uinf
        # zeta is fixed from the inputs at the first sample (s(t_0) = s0), held afterwards
        return {"u": frozenset(u_dep), "s": frozenset(s_dep), "u_inf": uinf,
                "zeta": frozenset({"x1", "v1", "x2"}),
                "q1": frozenset(q1_dep), "q2": frozenset({"x1"}), "q5": frozenset(q5_dep),
                "q6": frozenset({"x2"}), "q7": frozenset({"v2"})}

    def _reset(self, start_time: float) -> None:
        self._memo = None
        self._state.update(I1=0.0, I5=0.0, q2_prev=0.0, q6_prev=0.0, h_prev=0.0,
                           started=False, zeta=0.0)

    def _coordinates(self, values: list[float]) -> tuple[float, ...]:
        """Return ``(q1, ..., q8, zeta)`` for the inputs ``values`` (floats, in the order
        of ``input_names``) and the committed state (no side effect)."""
        x1, v1, fd1, x2, v2, fd2 = values[:6]
        st = self._state
        q2 = x1 - self.xd1
        q6 = x2 - self.xd2
        q1, q5 = st["I1"], st["I5"]
        if self._trapezoidal and st["started"]:
            hh = 0.5 * st["h_prev"]
            q1 += hh * (st["q2_prev"] + q2)
            q5 += hh * (st["q6_prev"] + q6)
        zeta = st["zeta"] if st["started"] else q2 + v1 + q5 + q6 - self._s0
        return q1, q2, v1, fd1, q5, q6, v2, fd2, zeta

    def _control(self, inputs: np.ndarray) -> tuple[tuple[float, ...], float, float, float]:
        """Return ``(q, s, u_inf, u)`` for the current inputs and state.

        Computed once per sample: the result is kept for the ``inputs`` object it was
        computed from (``set_inputs`` stores a new array, ``setup``/``set_state`` too)
        until :meth:`_advance` changes the state, so ``evaluate`` (any number of times)
        and ``step`` at one instant share one evaluation of the law.
        """
        memo = self._memo
        if memo is not None and memo[0] is inputs:
            return memo[1]
        values = inputs.tolist()
        q = self._coordinates(values)
        q1, q2, q3, q4, q5, q6, q7, q8, zeta = q
        s = q2 + q3 + q5 + q6 - zeta
        if self._inv_phi is None:
            sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        else:
            sw = min(1.0, max(-1.0, s * self._inv_phi))
        u_inf = self._u_inf(q) if self._has_attenuator else 0.0
        delta = values[0] - values[3] + self._delta_offset
        f_c = self._k * (delta + self._eta_a * math.tanh(self._eta_b * delta / self._c))
        u = (self._sigma01 * q3 + q4 + f_c
             + self._m1 * (-q3 - q6 - q7 + u_inf - self._lam * s - self._beta * sw))
        result = q, s, u_inf, u
        self._memo = inputs, result
        return result

    def _output_values(self, inputs: np.ndarray) -> list[float]:
        q, s, u_inf, u = self._control(inputs)
        values = [u, s, u_inf, q[8], q[0], q[1], q[4], q[5], q[6]]
        if self._has_extra_outputs:
            values += self._extra_values(q)
        return values

    def _outputs(self, inputs: np.ndarray) -> np.ndarray:
        return np.array(self._output_values(inputs))

    def _advance(self, inputs: np.ndarray, time: float, step_size: float) -> None:
        memo = self._memo  # (the check of _control, inline: one call less per sample)
        q, s, u_inf, u = memo[1] if memo is not None and memo[0] is inputs \
            else self._control(inputs)
        self._memo = None  # the state changes below
        st = self._state
        h = step_size
        if self._has_attenuator:
            self._advance_extra(inputs, q, h)
        if self._trapezoidal:
            st["I1"], st["I5"] = q[0], q[4]
            st["q2_prev"], st["q6_prev"], st["h_prev"] = q[1], q[5], h
        else:
            st["I1"] = q[0] + h * q[1]
            st["I5"] = q[4] + h * q[5]
        st["zeta"] = q[8] + h * u_inf
        st["started"] = True

    def compiled_kernel(self) -> CompiledKernel | None:
        """The controller as one compiled function, for the master's compiled loop.

        Every parameter and mode is compiled, here and in
        :class:`controllers.smc_hinf.SMCHinfController` (see
        :mod:`controllers.smc_kernel`): outputs and state bit-identical to the Python
        methods' (with output feedback, where numpy's and scipy's BLAS sum ``g2^T P xi``
        alike; else ``u_inf`` to ``2e-15 sum |g_i xi_i|``).

        Returns
        -------
        cosim.components.kernel.CompiledKernel or None
            ``None`` when numba is not installed, ``COSIM_NUMBA=0``, compiling fails, or
            a subclass overrides a method that computes the outputs or the state: the
            master then calls the Python methods.
        """
        from .smc_kernel import compiled_kernel

        return compiled_kernel(self)

    def describe(self) -> dict[str, Any]:
        """Return the resolved parameters (for the run's metadata)."""
        return {"class": type(self).__name__, "sample_period": self.sample_period,
                **self.params, "xd1_resolved": self.xd1}
