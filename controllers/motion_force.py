"""Sliding-mode motion/force control of a constrained arm (Lian & Lin 1998), sampled.

The plant (FMU ``ConstrainedArm``, see ``docs/lian1998.md``) is a planar Cartesian arm
with two prismatic joints ``q = [q1, q2]`` [m] held on the circle
``h(q) = q1^2 + q2^2 - r^2 = 0``::

    M q'' + G = tau + A^T lambda,   M = diag(M1, m2),  M1 = m1 + m2,
    G = [M1 g, 0]^T,                A = dh/dq = [2 q1, 2 q2]

``lambda`` [N/m] is the constraint multiplier (``lambda > 0`` pushes outward).  On the
branch ``q1 = Omega(q2) = sqrt(r^2 - q2^2) > 0``: ``Omega' = -q2/q1``,
``Omega'' = -r^2/q1^3``.

The control law (the example of the paper, in the reduced coordinates of
``T = [[1, Omega'], [0, 1]]``; ``z`` = integral of ``lambda_d - lambda_m``)::

    e_p = q2d - q2,  e_p' = q2d' - q2',  dl = lambda_d - lambda_m
    s1 = 2 q1 z,                     s2 = Lambda e_p + e_p' + 2 q2 z
    qr2' = q2d' + Lambda e_p + 2 q2 z
    qr1'' = 2 q1' z,                 qr2'' = q2d'' + Lambda e_p' + 2 q2' z
        (formulation = "literal": qr1'' += 2 q1 dl, qr2'' += 2 q2 dl)
    a = qr1'' + Omega' qr2'' + Omega'' q2' qr2' + g
    p1 = a (s1 + Omega' s2),         p2 = qr2'' s2       (the projections s^T Y)
    taubar1 = w1 - 2 q1 lambda_m + a phi1
    taubar2 = w2 + Omega' a phi1 + qr2'' phi2
        (formulation = "solvable": taubar1 += M1h kappa dl,
         taubar2 += (Omega' M1h kappa + 2 m2h q2) dl,  kappa = 2 (q1^2 - q2^2)/q1)
    tau1 = taubar1,  tau2 = taubar2 - Omega' taubar1

with the switching law

* ``"sgn"`` (eqs. 6-7): ``w = K sgn(s)``, ``phi_i = rho_i sgn(p_i)``;
* ``"boundary_layer"`` (Remark 2): ``w = K sat(s/eps)``,
  ``phi_i = rho_i sat(p_i / (eps |Y_i|))`` with ``|Y_i|`` the Euclidean norm of
  column ``i`` of ``Y = [[a, 0], [Omega' a, qr2'']]`` (``phi_i = 0`` when it is 0);
* ``"linear"`` (Remark 1): ``w = Ks s``, ``phi_i = rho_i sgn(p_i)``.

``sgn(0) = 0``, ``sat(x) = min(1, max(-1, x))``.

Discrete-time update (the integration rule)
-------------------------------------------
``z`` is the controller's only state, advanced in :meth:`step` by the rectangle rule
on the sample: ``z_{k+1} = z_k + h (lambda_d(t_k) - lambda_m(t_k))``, with
``lambda_m(t_k)`` the measured force at the sample instant, which the controller
holds over the sample like its torque.  ``z(t_0) = z0`` (default 0).  Hence ``z`` at
``t_k`` does not depend on the inputs at ``t_k``: ``s1``, ``s2`` and the switching
terms depend on the positions and velocities only, and with
``formulation = "solvable"`` the torque is affine in ``lambda_m``.

The desired trajectories are ``q2d = r sin(phi_d)``, ``phi_d = A sin t``
(``A = pi/4``), and ``lambda_d = L0 + L1 sin t`` (``10 + 5 sin t``), with ``t`` the
communication time the master passes to :meth:`set_time`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.components.kernel import CompiledKernel
from cosim.components.signals import SignalInfo
from cosim.errors import CosimError, UserError

from .base import Parameter, SampledController, positive

__all__ = ["MotionForceSMC", "ConstraintViolation", "InitialPositionInadmissible",
           "SWITCHING_LAWS", "FORMULATIONS", "SIGNAL_INFO"]

#: Names of the switching laws.
SWITCHING_LAWS = ("sgn", "boundary_layer", "linear")
#: Names of the formulations: the law as printed, and the variant with a solvable loop.
FORMULATIONS = ("solvable", "literal")


#: Quantity, symbol and unit of the controller's ports (axis labels, legends).
SIGNAL_INFO: dict[str, SignalInfo] = {
    "q1": SignalInfo("measured joint position q1", "q1", "m"),
    "q2": SignalInfo("measured joint position q2", "q2", "m"),
    "dq1": SignalInfo("measured joint velocity q1'", "q1'", "m/s"),
    "dq2": SignalInfo("measured joint velocity q2'", "q2'", "m/s"),
    "lambda": SignalInfo("measured constraint multiplier", "lambda_m", "N/m"),
    "tau1": SignalInfo("joint force on q1", "tau1", "N"),
    "tau2": SignalInfo("joint force on q2", "tau2", "N"),
    "e_q2": SignalInfo("position error q2d - q2", "e_q2", "m"),
    "e_dq2": SignalInfo("velocity error q2d' - q2'", "e_q2'", "m/s"),
    "e_lambda": SignalInfo("force error lambda_d - lambda_m", "e_lambda", "N/m"),
    "s1": SignalInfo("sliding variable s1 = 2 q1 z", "s1", "m/s"),
    "s2": SignalInfo("sliding variable s2 = Lambda e_p + e_p' + 2 q2 z", "s2", "m/s"),
    "q2d": SignalInfo("desired joint position", "q2d", "m"),
    "dq2d": SignalInfo("desired joint velocity", "q2d'", "m/s"),
    "lambda_d": SignalInfo("desired constraint multiplier", "lambda_d", "N/m"),
    "z": SignalInfo("integral of the force error", "z", "N s/m"),
}


class ConstraintViolation(CosimError):
    """The measured position is off the constraint circle or off the ``q1 > 0`` branch.

    Parameters
    ----------
    component : str
        The controller's name.
    time : float
        Sample instant [s].
    message : str
        What is wrong, with the values.
    """

    def __init__(self, component: str, time: float, message: str) -> None:
        self.component = component
        self.time = time
        super().__init__(f"{component}: at t = {time:.16g}: {message}")


class InitialPositionInadmissible(ConstraintViolation, UserError):
    """The measured position at the first sample is inadmissible: a user mistake
    (``cosim run`` exits with code 2)."""


def _sat(x: float) -> float:
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _finite(value: float) -> bool:
    return math.isfinite(value)


_PARAMETERS: dict[str, Parameter] = {
    "formulation": Parameter("solvable", str, "'solvable' (switching on Y without the "
                             "force term, plus force feed-through) or 'literal' (eqs. 6-7 "
                             "as printed)", choices=FORMULATIONS),
    "switching": Parameter("sgn", str, "switching law: 'sgn' (eqs. 6-7), 'boundary_layer' "
                           "(Remark 2), 'linear' (Ks s, Remark 1)", choices=SWITCHING_LAWS),
    "Lambda": Parameter(5.0, float, "position error gain Lambda [1/s]", positive, "> 0"),
    "K1": Parameter(5.0, float, "switching gain K1 [N]", positive, "> 0"),
    "K2": Parameter(5.0, float, "switching gain K2 [N]", positive, "> 0"),
    "Ks1": Parameter(20.0, float, "linear gain Ks1 of switching = 'linear' [N s/m]",
                     positive, "> 0"),
    "Ks2": Parameter(20.0, float, "linear gain Ks2 of switching = 'linear' [N s/m]",
                     positive, "> 0"),
    "rho1": Parameter(3.0, float, "bound rho1 >= |m1 + m2| [kg]", positive, "> 0"),
    "rho2": Parameter(1.5, float, "bound rho2 >= |m2| [kg]", positive, "> 0"),
    "boundary_layer": Parameter(0.05, float, "boundary-layer width eps [m/s]", positive,
                                "> 0"),
    "M1h": Parameter(2.0, float, "nominal m1 + m2 of the force feed-through [kg]",
                     positive, "> 0"),
    "m2h": Parameter(1.0, float, "nominal m2 of the force feed-through [kg]", positive, "> 0"),
    "r": Parameter(1.0, float, "radius of the constraint circle [m] (must equal the "
                   "plant's)", positive, "> 0"),
    "g": Parameter(9.81, float, "gravity [m/s^2] (must equal the plant's)", _finite, "finite"),
    "angle_amplitude": Parameter(math.pi / 4, float, "amplitude A of the desired angle "
                                 "A sin t [rad]", lambda v: math.isfinite(v) and abs(v) < 1.5,
                                 "finite, |A| < 1.5 (q1d > 0)"),
    "lambda_mean": Parameter(10.0, float, "mean L0 of lambda_d = L0 + L1 sin t [N/m]",
                             _finite, "finite"),
    "lambda_amplitude": Parameter(5.0, float, "amplitude L1 of lambda_d [N/m]", _finite,
                                  "finite"),
    "z0": Parameter(0.0, float, "initial force-error integral z(t0) [N s/m]", _finite,
                    "finite"),
    "constraint_tolerance": Parameter(1e-6, float, "admissible | |q| - r | of the measured "
                                      "position [m]", positive, "> 0"),
}


class MotionForceSMC(SampledController):
    """Sliding-mode motion/force controller of the constrained arm (module notes).

    Parameters
    ----------
    name : str
        Instance name.
    sample_period : float, optional
        Sample period [s].
    formulation : {"solvable", "literal"}
        ``"solvable"`` (default): the switching terms use ``qr''`` without the force
        term ``A^T (lambda_d - lambda_m)``, which enters instead through the force
        feed-through ``Mbar_h A^T (lambda_d - lambda_m)`` with nominal inertia
        ``M1h``, ``m2h``; the torque is affine in ``lambda_m`` and the force loop has a
        unique root.  ``"literal"``: eqs. 6-7 as printed, the force term inside
        ``qr''`` and so inside the switching functions.
    switching : {"sgn", "boundary_layer", "linear"}
        The switching law (module notes).
    Lambda, K1, K2, Ks1, Ks2, rho1, rho2, boundary_layer : float
        Gains (defaults 5, 5, 5, 20, 20, 3, 1.5, 0.05).
    M1h, m2h : float
        Nominal ``m1 + m2`` and ``m2`` of the force feed-through (defaults 2, 1).
    r, g : float
        Radius [m] and gravity [m/s^2]; a scenario rejects values that differ from
        the connected plant FMU's parameters of the same names.
    angle_amplitude, lambda_mean, lambda_amplitude : float
        The desired trajectories ``q2d = r sin(A sin t)``, ``lambda_d = L0 + L1 sin t``.
    z0 : float
        Initial value of ``z``.
    constraint_tolerance : float
        Largest admissible ``| sqrt(q1^2 + q2^2) - r |`` of the measured position.

    Raises
    ------
    ConstraintViolation
        At run time (from :meth:`evaluate`), when the measured position is off the
        circle by more than ``constraint_tolerance`` or has ``q1 <= 0``; at the first
        sample as :class:`InitialPositionInadmissible` (a user error).

    Notes
    -----
    Inputs ``q1, q2, dq1, dq2, lambda``; outputs ``tau1, tau2`` [N], ``e_q2`` [m],
    ``e_dq2`` [m/s], ``e_lambda`` [N/m], ``s1, s2`` [m/s], ``q2d`` [m], ``dq2d`` [m/s],
    ``lambda_d`` [N/m], ``z`` [N s/m].  Errors are desired minus measured.

    Examples
    --------
    >>> from controllers.motion_force import MotionForceSMC
    >>> c = MotionForceSMC("ctrl", sample_period=1e-3)
    >>> c.setup(0.0)
    >>> c.set_time(0.0)
    >>> c.set_inputs([0.99**0.5, 0.1, 0.0, 0.0, 10.0])
    >>> round(c.output("s2"), 6)       # Lambda (0 - 0.1) + pi/4
    0.285398
    """

    PARAMETERS = _PARAMETERS
    INPUTS = ("q1", "q2", "dq1", "dq2", "lambda")
    OUTPUTS = ("tau1", "tau2", "e_q2", "e_dq2", "e_lambda", "s1", "s2", "q2d", "dq2d",
               "lambda_d", "z")
    #: Parameters that must equal the connected plant FMU's parameters of the same name.
    matched_parameters = ("r", "g")
    signal_info = SIGNAL_INFO

    def _configure(self) -> None:
        p = self.params
        self.input_names = self.INPUTS
        self.output_names = self.OUTPUTS
        self._literal = p["formulation"] == "literal"
        self._law = p["switching"]
        q2_0 = 0.1 * p["r"]
        self.input_start = {"q1": math.sqrt(p["r"] ** 2 - q2_0 ** 2), "q2": q2_0,
                            "dq1": 0.0, "dq2": 0.0, "lambda": p["lambda_mean"]}
        # tau2 = w2 + qr2'' phi2 + Omega' (2 q1 lambda_m - w1) (+ 2 m2h q2 dl): the
        # terms in a (and so dq1) cancel between taubar2 and Omega' taubar1
        self.direct_feedthrough = {
            "tau1": frozenset(self.INPUTS),
            "tau2": frozenset({"q1", "q2", "dq2", "lambda"}),
            "e_q2": frozenset({"q2"}), "e_dq2": frozenset({"dq2"}),
            "e_lambda": frozenset({"lambda"}),
            "s1": frozenset({"q1"}), "s2": frozenset({"q2", "dq2"}),
        }
        self._time = 0.0

    # -- component protocol -----------------------------------------------------------

    def set_time(self, time: float) -> None:
        """Set the sample instant ``t_k`` [s] of the next evaluation (called by the master).

        Parameters
        ----------
        time : float
            Communication time.
        """
        self._time = float(time)

    def _reset(self, start_time: float) -> None:
        self._time = start_time
        self._state.update(z=self.params["z0"], started=False)

    def desired(self, time: float) -> tuple[float, float, float, float]:
        """Return ``(q2d, q2d', q2d'', lambda_d)`` at ``time``.

        Parameters
        ----------
        time : float
            Time [s].

        Returns
        -------
        tuple of float
            Desired position [m], velocity [m/s], acceleration [m/s^2], force [N/m].
        """
        p = self.params
        r, amp = p["r"], p["angle_amplitude"]
        st, ct = math.sin(time), math.cos(time)
        ang = amp * st
        dang = amp * ct
        q2d = r * math.sin(ang)
        dq2d = r * math.cos(ang) * dang
        ddq2d = -r * math.sin(ang) * dang * dang - r * math.cos(ang) * amp * st
        return q2d, dq2d, ddq2d, p["lambda_mean"] + p["lambda_amplitude"] * st

    def _check_position(self, q1: float, q2: float) -> None:
        r = self.params["r"]
        problem = None
        if not q1 > 0.0:
            problem = (f"measured q1 = {q1:.6g} m is not > 0: off the q1 > 0 branch of the "
                       f"constraint circle")
        elif abs(math.hypot(q1, q2) - r) > self.params["constraint_tolerance"]:
            problem = (f"measured position (q1, q2) = ({q1:.6g}, {q2:.6g}) m is off the "
                       f"circle of radius r = {r:g} m by {math.hypot(q1, q2) - r:.3g} m "
                       f"(tolerance {self.params['constraint_tolerance']:g} m)")
        if problem is not None:
            cls = ConstraintViolation if self._state.get("started") else \
                InitialPositionInadmissible
            raise cls(self.name, self._time, problem)

    def _law_values(self, inputs: np.ndarray) -> list[float]:
        """The outputs for ``inputs`` at ``self._time`` (no side effect)."""
        q1, q2, dq1, dq2, lam = (float(v) for v in inputs)
        self._check_position(q1, q2)
        p = self.params
        z = self._state["z"]
        q2d, dq2d, ddq2d, lam_d = self.desired(self._time)
        om1 = -q2 / q1
        om2 = -p["r"] ** 2 / q1 ** 3
        ep, dep, dl = q2d - q2, dq2d - dq2, lam_d - lam
        lam_gain = p["Lambda"]
        s1 = 2.0 * q1 * z
        s2 = lam_gain * ep + dep + 2.0 * q2 * z
        qr2_d = dq2d + lam_gain * ep + 2.0 * q2 * z
        qr1_dd = 2.0 * dq1 * z
        qr2_dd = ddq2d + lam_gain * dep + 2.0 * dq2 * z
        if self._literal:
            qr1_dd += 2.0 * q1 * dl
            qr2_dd += 2.0 * q2 * dl
        a = qr1_dd + om1 * qr2_dd + om2 * dq2 * qr2_d + p["g"]
        w1, w2, phi1, phi2 = self._switching(s1, s2, a, qr2_dd, om1)
        tb1 = w1 - 2.0 * q1 * lam + a * phi1
        tb2 = w2 + om1 * a * phi1 + qr2_dd * phi2
        if not self._literal:
            kappa = 2.0 * (q1 * q1 - q2 * q2) / q1
            tb1 += p["M1h"] * kappa * dl
            tb2 += (om1 * p["M1h"] * kappa + 2.0 * p["m2h"] * q2) * dl
        return [tb1, tb2 - om1 * tb1, ep, dep, dl, s1, s2, q2d, dq2d, lam_d, z]

    def _switching(self, s1: float, s2: float, a: float, qr2_dd: float,
                   om1: float) -> tuple[float, float, float, float]:
        """Return ``(w1, w2, phi1, phi2)`` of the switching law."""
        p = self.params
        proj1, proj2 = a * (s1 + om1 * s2), qr2_dd * s2
        if self._law == "boundary_layer":
            eps = p["boundary_layer"]
            n1, n2 = abs(a) * math.sqrt(1.0 + om1 * om1), abs(qr2_dd)
            phi1 = p["rho1"] * _sat(proj1 / (eps * n1)) if n1 > 0.0 else 0.0
            phi2 = p["rho2"] * _sat(proj2 / (eps * n2)) if n2 > 0.0 else 0.0
            return p["K1"] * _sat(s1 / eps), p["K2"] * _sat(s2 / eps), phi1, phi2
        phi1, phi2 = p["rho1"] * _sgn(proj1), p["rho2"] * _sgn(proj2)
        if self._law == "linear":
            return p["Ks1"] * s1, p["Ks2"] * s2, phi1, phi2
        return p["K1"] * _sgn(s1), p["K2"] * _sgn(s2), phi1, phi2

    def _outputs(self, inputs: np.ndarray) -> np.ndarray:
        return np.array(self._law_values(inputs))

    def _advance(self, inputs: np.ndarray, time: float, step_size: float) -> None:
        st = self._state
        e_lambda = self.desired(time)[3] - float(inputs[4])
        st["z"] = st["z"] + step_size * e_lambda       # rectangle rule, lambda_m held
        st["started"] = True
        self._time = time + step_size

    def compiled_kernel(self) -> CompiledKernel | None:
        """The controller as one compiled function, for the master's compiled loop.

        Every formulation and switching law is compiled (see
        :mod:`controllers.motion_force_kernel`): outputs and state bit-identical to the
        Python methods'; a position the check refuses makes the master run that point
        in Python, which raises the check's error.

        Returns
        -------
        cosim.components.kernel.CompiledKernel or None
            ``None`` when numba is not installed, ``COSIM_NUMBA=0``, compiling fails, or
            a subclass overrides a method that computes the outputs or the state: the
            master then calls the Python methods.
        """
        from .motion_force_kernel import compiled_kernel

        return compiled_kernel(self)

    def describe(self) -> dict[str, Any]:
        """Return the resolved parameters (for the run's metadata)."""
        return {"class": type(self).__name__, "sample_period": self.sample_period,
                **self.params}
