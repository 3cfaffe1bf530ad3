"""Sliding mode control with the nonlinear H-infinity attenuator (Rascon et al. 2012, eqs. 24-38).

The control law is eq. 15 with ``u_inf`` from the attenuator and ``d(zeta)/dt = u_inf``
(see :mod:`controllers.smc` for the SMC part and its discrete-time updates).  Two
variants:

* ``feedback = "output"`` (Fig. 4): ``u_inf = -g2^T P xi`` (eq. 38) with ``xi`` the state
  of the H-infinity filter (eq. 37)::

      dxi/dt = f1(xi) + f2(xi) + [g1 g1^T/gamma^2 - g2 g2^T] P xi + Z C2^T (y - h2(xi))

  driven by the measured positions ``y = [x1 + w5, x2 + w6]`` (``w5``, ``w6`` are
  inputs, 0 unless connected); ``xi(t_0) = 0``.  The other terms of eq. 15 use the
  measured states, as in the paper's simulation of (16).
* ``feedback = "state"`` (Figs. 5-6): ``u_inf = -g2^T P q`` with the error state ``q``.

``f1 + f2`` is eqs. 31-32 literally (``filter_model = "nonlinear"``, default: smooth
contact ``k (Delta + eta(Delta))`` and the Dahl terms), or the linear design model
``A xi`` with its ``kappa`` and leak (``filter_model = "linear"``, the central filter of
the design model).

Between samples the filter is integrated over the sample ``[t_k, t_k + h]`` with the
measurement held at ``y(t_k)``: ``filter_integration = "rk4"`` (classical Runge-Kutta,
``filter_substeps`` equal sub-steps; ``0`` = automatic, the fewest with
``(h/n) * rho(M) <= 0.5`` where ``rho(M)`` is the spectral radius of the filter's linear
part with full contact stiffness) or ``"euler"`` (forward Euler, one step over the
sample unless ``filter_substeps`` says otherwise).  ``u_inf`` at ``t_k`` uses
``xi(t_k)``, so it has no direct feedthrough in the output-feedback variant.  With numba
installed the sample is integrated by the compiled loop of
:mod:`controllers.filter_kernel`, else by numpy (:meth:`SMCHinfController.integrate_filter`);
the two agree to rounding, and ``describe()["filter_kernel"]`` says which ran.

``P``, ``Z`` come from :func:`controllers.hinf_design.design` with the controller's
model parameters and ``gamma, rho, eps, kappa, leak``, or from a saved design
(``design = "path.json"`` or ``.npz``; in a scenario, a relative path is relative to the
scenario file's folder, ``design`` being declared in ``path_parameters``; given to the
constructor directly, to the working directory).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.components.signals import SignalInfo
from cosim.errors import ConfigError

from .base import Parameter, non_negative, positive
from .filter_kernel import WORK_SIZE, compiled_kernel, pack_constants
from .hinf_design import DesignInfeasible, HinfDesign, design, design_model
from .model import ModelParameters, eta_coefficients, eta_function
from .smc import SlidingModeController

__all__ = ["SMCHinfController", "HINF_PARAMETERS"]

_DESIGN_KEYS = ("gamma", "rho", "eps", "kappa", "leak")

#: Parameters of the attenuator.
HINF_PARAMETERS: dict[str, Parameter] = {
    "feedback": Parameter("output", str, "u_inf from the filter state or the error state",
                          choices=("output", "state")),
    "design": Parameter("", str, "saved design file (.json/.npz); empty: compute the design"),
    "gamma": Parameter(1.6, float, "attenuation level; the theory needs gamma > 0",
                       positive, "> 0"),
    "rho": Parameter(1.0, float, "weight of q6 in z", positive, "> 0"),
    "eps": Parameter(0.1, float, "Riccati perturbation eps", positive, "> 0"),
    "kappa": Parameter("regularised", str, "design-model contact stiffness: k or k(1+eta'(0))",
                       choices=("regularised", "jacobian")),
    "leak": Parameter(0.5, float, "design-model leak on q1, q4, q5, q8 [1/s]",
                      non_negative, ">= 0"),
    "filter_model": Parameter("nonlinear", str, "f1 + f2 of the filter",
                              choices=("nonlinear", "linear")),
    "filter_integration": Parameter("rk4", str, "integration of the filter over a sample",
                                    choices=("rk4", "euler")),
    "filter_substeps": Parameter(0, int, "sub-steps per sample (0: automatic)",
                                 lambda n: n >= 0, ">= 0"),
}


class SMCHinfController(SlidingModeController):
    """SMC (eq. 15) with the H-infinity attenuator ``u_inf`` (eqs. 37-38).

    Parameters
    ----------
    name : str
        Instance name.
    sample_period : float, optional
        Sample period [s].
    feedback : {"output", "state"}
        Filter-based output feedback (eq. 37-38) or state feedback ``-g2^T P q``.
    design : str
        Path of a design saved by :meth:`controllers.hinf_design.HinfDesign.save`;
        empty (default) computes it from ``gamma, rho, eps, kappa, leak``.  Those
        given together with a file must agree with it, and the file's model
        parameters with the controller's, else :class:`cosim.errors.ConfigError`.
    gamma, rho, eps : float
        Design inputs (defaults 1.6, 1, 0.1); ``gamma <= 0`` is a ConfigError.
    kappa : {"regularised", "jacobian"}
        Contact stiffness of the design model; ``"jacobian"`` is infeasible
        (:class:`controllers.hinf_design.DesignInfeasible`).
    leak : float
        Design-model leak (default 0.5).
    filter_model : {"nonlinear", "linear"}
        Eqs. 31-32 literally, or the linear design model.
    filter_integration : {"rk4", "euler"}
        Integration of the filter over a sample.
    filter_substeps : int
        Sub-steps per sample; 0 chooses automatically.
    **smc_parameters
        Everything :class:`controllers.smc.SlidingModeController` takes.

    Notes
    -----
    Inputs ``x1, v1, Fd1, x2, v2, Fd2, w5, w6``; outputs those of the classical SMC
    and, with output feedback, the filter state ``xi1..xi8``.
    """

    PARAMETERS = {**SlidingModeController.PARAMETERS, **HINF_PARAMETERS}
    path_parameters = ("design",)  # resolved against the scenario file's folder
    INPUTS = SlidingModeController.INPUTS + ("w5", "w6")
    signal_info = {
        **SlidingModeController.signal_info,
        "w5": SignalInfo("measurement error of x1", "w5", "m"),
        "w6": SignalInfo("measurement error of x2", "w6", "m"),
        **{f"xi{i}": SignalInfo(f"H-infinity filter estimate of q{i} (eq. 37)", f"xi{i}", u)
           for i, u in zip(range(1, 9), ("m s", "m", "m/s", "N", "m s", "m", "m/s", "N"),
                           strict=True)},
    }

    def __init__(self, name: str, *, sample_period: float | None = None,
                 **parameters: Any) -> None:
        self._given = frozenset(parameters)
        super().__init__(name, sample_period=sample_period, **parameters)

    # -- configuration ----------------------------------------------------------------

    def _configure(self) -> None:
        p = self.params
        self._output_feedback = p["feedback"] == "output"
        super()._configure()
        self.design = self._load_design()
        d = self.design
        self._gain = np.array(d.gain)
        self._gain_list = [float(g) for g in d.gain]
        R1 = d.B1 @ d.B1.T / d.gamma**2 - d.B2 @ d.B2.T
        self._L = np.array(d.filter_gain)
        literal = design_model(self.model, kappa="regularised", leak=0.0, rho=d.rho).A
        stiff = literal + R1 @ d.P - self._L @ d.C2
        if p["filter_model"] == "nonlinear":
            self._M = stiff
            self._nonlinear = True
        else:
            self._M = d.A + R1 @ d.P - self._L @ d.C2
            self._nonlinear = False
        self._filter_radius = float(np.max(np.abs(np.linalg.eigvals(stiff))))
        m = self.model
        self._k_m2 = m.k / m.m2
        self._s11 = m.sigma11 / m.fc1
        self._s12 = m.sigma12 / m.fc2
        self._euler = p["filter_integration"] == "euler"
        self._eta = eta_function(m.c, p["contact_model"])
        self._eta_ab = eta_coefficients(m.c, p["contact_model"])
        self._last_substeps = (math.nan, 0)
        self._kernel = compiled_kernel() if self._output_feedback else None
        self._kernel_h = math.nan  # the sample length self._constants are packed for
        self._work = np.empty(WORK_SIZE)

    def _load_design(self) -> HinfDesign:
        p = self.params
        if p["design"]:
            return self._design_from_file(p["design"])
        try:
            return design(gamma=p["gamma"], rho=p["rho"], eps=p["eps"], kappa=p["kappa"],
                          leak=p["leak"], plant=self.model, contact_model=p["contact_model"])
        except DesignInfeasible as exc:
            raise DesignInfeasible(exc.inputs, exc.reason, exc.diagnosis, exc.max_eps, exc.note,
                                   where=f"components.{self.name}.parameters") from None

    def _design_from_file(self, path: str) -> HinfDesign:
        """Load a saved design and check it against the parameters given with it."""
        d = HinfDesign.load(path)
        key = f"components.{self.name}.parameters"
        p = self.params
        kappa = {"regularised": self.model.k, "jacobian": 0.0}[p["kappa"]]
        wanted = {"gamma": p["gamma"], "rho": p["rho"], "eps": p["eps"], "kappa": kappa,
                  "leak": p["leak"]}
        for name in sorted(self._given & set(_DESIGN_KEYS)):
            stored = getattr(d, name)
            if not math.isclose(stored, wanted[name], rel_tol=1e-12, abs_tol=1e-15):
                raise ConfigError(f"{name} = {p[name]!r} disagrees with the design file "
                                  f"({name} = {stored!r}); give one or the other",
                                  key=f"{key}.{name}", value=path)
        fields = [f for f in ModelParameters.field_names() if f not in ("xd1", "xd2")]
        differ = [f"{f} ({getattr(d.plant, f)!r} vs {getattr(self.model, f)!r})" for f in fields
                  if getattr(d.plant, f) != getattr(self.model, f)]
        if differ:
            raise ConfigError("the design file was made for other model parameters: "
                              + ", ".join(differ), key=f"{key}.design", value=path)
        # the design parameters not given take the file's values, so that params,
        # describe() and the run's metadata state the design actually used
        for name in ("gamma", "rho", "eps", "leak"):
            p[name] = float(getattr(d, name))
        kappa_names = {self.model.k: "regularised", 0.0: "jacobian"}
        if d.kappa in kappa_names:
            p["kappa"] = kappa_names[d.kappa]
        return d

    def _extra_outputs(self) -> tuple[str, ...]:
        if self._output_feedback:
            return tuple(f"xi{i}" for i in range(1, 9))
        return ()

    def _uinf_inputs(self) -> frozenset[str]:
        if self._output_feedback:
            return frozenset()
        return frozenset(self.INPUTS[:6])

    def substeps(self, step_size: float) -> int:
        """Number of filter sub-steps used for a sample of length ``step_size``."""
        last_h, n = self._last_substeps  # one value per run, unless there is jitter
        if step_size != last_h:
            n = self._count_substeps(step_size)
            self._last_substeps = step_size, n
        return n

    def _count_substeps(self, step_size: float) -> int:
        n = self.params["filter_substeps"]
        if n > 0:
            return n
        if self._euler:
            return 1
        return max(1, math.ceil(step_size * self._filter_radius / 0.5))

    # -- state --------------------------------------------------------------------------

    def _reset(self, start_time: float) -> None:
        super()._reset(start_time)
        self._state["xi"] = np.zeros(8)

    def _u_inf(self, q: tuple[float, ...]) -> float:
        if self._output_feedback:
            return -float(self._gain @ self._state["xi"])
        g = self._gain_list
        return -(g[0] * q[0] + g[1] * q[1] + g[2] * q[2] + g[3] * q[3]
                 + g[4] * q[4] + g[5] * q[5] + g[6] * q[6] + g[7] * q[7])

    def _extra_values(self, q: tuple[float, ...]) -> list[float]:
        if self._output_feedback:
            return self._state["xi"].tolist()
        return []

    def _advance_extra(self, inputs: np.ndarray, q: tuple[float, ...], h: float) -> None:
        if not self._output_feedback:
            return
        x = inputs.tolist()
        y1 = x[0] + x[6] - self.xd1
        y2 = x[3] + x[7] - self.xd2
        xi = self._state["xi"]
        if self._kernel is None:
            self._state["xi"] = self.integrate_filter(xi, self._L @ np.array([y1, y2]), h)
            return
        if h != self._kernel_h:
            self._kernel_h = h
            n = self.substeps(h)
            self._constants = pack_constants(
                self._M, self._L, n, h / n, self._euler, self._nonlinear, self._s11,
                self._k_m2, self._s12, *self._eta_ab, self.model.c)
        xi = xi.copy()  # a new array each sample, as on the numpy path
        self._kernel(self._constants, xi, self._work, y1, y2)
        self._state["xi"] = xi

    # -- the filter ODE (numpy path) ----------------------------------------------------

    def filter_rhs(self, xi: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Right-hand side of eq. 37 for the filter state ``xi``.

        Parameters
        ----------
        xi : ndarray, shape (8,)
            Filter state.
        b : ndarray, shape (8,)
            ``Z C2^T [y1 - xd1, y2 - xd2]`` for the held measurement.

        Returns
        -------
        ndarray, shape (8,)
            ``d xi / dt``.
        """
        r = self._M @ xi + b
        if self._nonlinear:
            x = xi.tolist()
            r[3] -= self._s11 * abs(x[2]) * x[3]
            r[6] += self._k_m2 * self._eta(x[1] - x[5])
            r[7] -= self._s12 * abs(x[6]) * x[7]
        return r

    def integrate_filter(self, xi: np.ndarray, b: np.ndarray, h: float) -> np.ndarray:
        """Integrate the filter over ``h`` with ``b`` held; returns the new state.

        Parameters
        ----------
        xi : ndarray, shape (8,)
            Filter state at the start of the sample.
        b : ndarray, shape (8,)
            ``Z C2^T [y1 - xd1, y2 - xd2]`` for the held measurement.
        h : float
            Length of the sample [s].

        Returns
        -------
        ndarray, shape (8,)
            The filter state after ``h`` (numpy path; the compiled path of
            :mod:`controllers.filter_kernel` agrees to rounding).
        """
        n = self.substeps(h)
        dt = h / n
        f = self.filter_rhs
        x = xi
        if self._euler:
            for _ in range(n):
                x = x + dt * f(x, b)
            return x
        half = 0.5 * dt
        sixth = dt / 6.0
        for _ in range(n):
            k1 = f(x, b)
            k2 = f(x + half * k1, b)
            k3 = f(x + half * k2, b)
            k4 = f(x + dt * k3, b)
            x = x + sixth * (k1 + 2.0 * (k2 + k3) + k4)
        return x

    def describe(self) -> dict[str, Any]:
        """Resolved parameters and the design summary (for the run's metadata)."""
        info = {**super().describe(), "design_summary": self.design.summary(),
                "design_source": self.design.source}
        if self._output_feedback and self.sample_period is not None:
            info["filter_substeps_used"] = self.substeps(self.sample_period)
        if self._output_feedback:
            info["filter_kernel"] = "numpy" if self._kernel is None else "numba"
        return info
