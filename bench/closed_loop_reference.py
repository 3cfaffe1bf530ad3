"""The compiled limit: a Rascon closed loop (plant, SMC, H-infinity filter) as one numba function.

:func:`simulate` runs the whole loop of a scenario such as ``rascon2012_fig6.toml`` or
``rascon2012_fig4.toml`` in one call of compiled code, with the exchange semantics of
the master (docs/master.md, Gauss-Seidel, communication step = controller sample period
``H``): at every point ``t_n = n H`` the controller reads the plant's states at ``t_n``
and the sources their value at ``t_n``, computes ``u_n``, and the plant is integrated over
``[t_n, t_n + H]`` with ``u_n`` and the disturbances held.

Plant: the equations of ``fmus/TwoMassContact/readme.md`` (``model.c``), integrated by
the classical RK4 with ``plant_substeps`` equal sub-steps per ``H`` (the FMU integrates
them with its embedded Dormand-Prince 5(4), rel_tol 1e-8).  Contact models 2 and 3 are
smooth; model 1 (the exact dead band) is accepted but RK4 then steps over its kinks
without locating them (the FMU locates them as events), so it matches less closely.

Controller: :class:`controllers.smc.SlidingModeController` (eqs. 14-15, sign or sat
switching, trapezoidal or rectangle integrals, ``zeta(t_0)`` from ``s0``) and, for
:class:`controllers.smc_hinf.SMCHinfController`, ``u_inf = -g2^T P q`` (state feedback)
or ``u_inf = -g2^T P xi`` with the filter of eq. 37 integrated over every sample
(RK4 or forward Euler, the controller's number of sub-steps), all written again here
from the equations (docs/rascon2012.md) with the numbers (``M``, ``L = Z C2^T``, the
gain) taken from the controller object.

The disturbances depend on time only; :func:`tabulate_sources` evaluates the scenario's
expression sources on the grid beforehand with the functions the master's sources use,
so the compiled loop reads the same values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - reported by the bench
    numba = None

__all__ = ["LoopSetup", "setup_from_scenario", "tabulate_sources", "simulate", "available"]

#: ``u_inf`` modes of the compiled loop.
NO_UINF, STATE_FEEDBACK, OUTPUT_FEEDBACK = 0, 1, 2


def available() -> bool:
    """Whether numba is installed (a dependency of the package)."""
    return numba is not None


@dataclass(frozen=True)
class LoopSetup:
    """Everything the compiled loop needs, as numbers and flat float arrays.

    Attributes
    ----------
    steps : int
        Number of communication steps ``N``.
    step : float
        Communication step = sample period ``H`` [s].
    plant : ndarray
        ``m1, m2, sigma01, sigma02, sigma11, sigma12, fc1, fc2, k, a, b, c`` of the FMU.
    contact_model : int
        The FMU's ``contact_model`` (1, 2 or 3).
    x0 : ndarray
        Initial ``x1, x2, v1, v2, Fd1, Fd2``.
    disturbances : ndarray, shape (N + 1, 4)
        ``w1 .. w4`` at every point.
    ctrl : ndarray
        ``xd1, xd2, lambda, beta, s0, m1, sigma01, k, c, Delta offset, eta_a, eta_b,
        1/phi (0 for sign), trapezoidal (1/0)`` of the controller.
    uinf_mode : int
        :data:`NO_UINF`, :data:`STATE_FEEDBACK` or :data:`OUTPUT_FEEDBACK`.
    gain, M, L : ndarray
        ``g2^T P`` (8), the filter's linear part (64, row-major), ``Z C2^T`` (16).
    filter_nonlinear, filter_euler : bool
        The filter's ``f1 + f2`` (eqs. 31-32) or the linear model; Euler or RK4.
    filter_substeps : int
        Filter sub-steps per sample.
    filter_coef : ndarray
        ``sigma11/fc1, k/m2, sigma12/fc2`` of the controller's model.
    """

    steps: int
    step: float
    plant: np.ndarray
    contact_model: int
    x0: np.ndarray
    disturbances: np.ndarray
    ctrl: np.ndarray
    uinf_mode: int
    gain: np.ndarray
    M: np.ndarray
    L: np.ndarray
    filter_nonlinear: bool
    filter_euler: bool
    filter_substeps: int
    filter_coef: np.ndarray


PLANT_NAMES = ("m1", "m2", "sigma01", "sigma02", "sigma11", "sigma12", "fc1", "fc2", "k",
               "a", "b", "c")
STATE_NAMES = ("x1", "x2", "v1", "v2", "Fd1", "Fd2")


def tabulate_sources(scenario, times: np.ndarray) -> dict[str, np.ndarray]:
    """Values of the scenario's expression and constant sources at ``times``.

    Parameters
    ----------
    scenario : cosim.Scenario
        The scenario.
    times : ndarray
        The communication points ``t_n``.

    Returns
    -------
    dict
        ``{"w1": values, ...}`` by source component name (expressions through
        :func:`cosim.expressions.expression.compile_expression`, the master's function).
    """
    from cosim.expressions.expression import compile_expression

    table = {}
    for c in scenario.spec.components:
        if c.kind != "source":
            continue
        if c.target == "expression":
            f = compile_expression(c.parameters["expression"])
            table[c.name] = np.array([f(float(t)) for t in times])
        elif c.target == "constant":
            table[c.name] = np.full(len(times), float(c.parameters.get("value", 0.0)))
        else:
            raise ValueError(f"source {c.name!r} of type {c.target!r}: the compiled loop "
                             "knows expression and constant sources only")
    return table


def _plant_values(spec) -> tuple[np.ndarray, int, np.ndarray]:
    import fmpy

    from fmus.build import locate

    md = fmpy.read_model_description(str(locate("TwoMassContact", spec.fmi_version or 2)))
    start = {v.name: v.start for v in md.modelVariables if v.start is not None}
    start.update(spec.parameters)
    plant = np.array([float(start[n]) for n in PLANT_NAMES])
    x0 = np.array([float(start[f"{n}_0"]) for n in STATE_NAMES])
    return plant, int(start["contact_model"]), x0


def setup_from_scenario(scenario) -> LoopSetup:
    """Read a Rascon scenario (plant ``TwoMassContact``, one SMC controller ``ctrl``).

    Parameters
    ----------
    scenario : cosim.Scenario
        A scenario of the form of ``scenarios/rascon2012_fig4.toml`` / ``fig6``: the
        controller's sample period equal to the communication step, no computation
        delay, sources connected to the plant's ``w1 .. w4``.

    Returns
    -------
    LoopSetup
    """
    from controllers.smc_hinf import SMCHinfController
    from cosim.scenario.build import build_component

    spec = scenario.spec
    comps = {c.name: c for c in spec.components}
    opts = spec.options
    steps = round((opts.stop - opts.start) / opts.step)
    H = opts.step
    ctrl_spec = comps["ctrl"]
    if ctrl_spec.sample_period not in (None, H) or ctrl_spec.computation_delay:
        raise ValueError("the compiled loop needs sample_period = step, no computation delay")
    plant, contact_model, x0 = _plant_values(comps["plant"])
    ctrl = build_component(ctrl_spec)
    p = ctrl.params
    times = opts.start + H * np.arange(steps + 1)
    sources = tabulate_sources(scenario, times)
    w = np.zeros((steps + 1, 4))
    for conn in spec.connections:
        if conn.dst == "plant" and conn.dst_port in ("w1", "w2", "w3", "w4"):
            w[:, int(conn.dst_port[1]) - 1] = sources[conn.src]
    eta_a, eta_b = (-p["c"], 1.0) if p["contact_model"] == "smooth" else (-0.5 * p["c"], 2.0)
    ctrl_values = np.array([ctrl.xd1, ctrl.xd2, p["lambda"], p["beta"], p["s0"], p["m1"],
                            p["sigma01"], p["k"], p["c"], p["a"] + p["b"] + 0.5 * p["c"],
                            eta_a, eta_b, 1.0 / p["phi"] if p["switching"] == "sat" else 0.0,
                            1.0 if p["integration"] == "trapezoidal" else 0.0])
    mode, gain, M, L = NO_UINF, np.zeros(8), np.zeros(64), np.zeros(16)
    nonlinear, euler, nsub, coef = False, False, 1, np.zeros(3)
    if isinstance(ctrl, SMCHinfController):
        m = ctrl.model
        gain = np.array(ctrl.design.gain, float).ravel()
        M, L = np.array(ctrl._M).ravel(), np.array(ctrl._L).ravel()
        mode = OUTPUT_FEEDBACK if p["feedback"] == "output" else STATE_FEEDBACK
        nonlinear = p["filter_model"] == "nonlinear"
        euler = p["filter_integration"] == "euler"
        nsub = ctrl.substeps(H)
        coef = np.array([m.sigma11 / m.fc1, m.k / m.m2, m.sigma12 / m.fc2])
    return LoopSetup(steps, H, plant, contact_model, x0, w, ctrl_values, mode, gain, M, L,
                     nonlinear, euler, nsub, coef)


def simulate(s: LoopSetup, plant_substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Run the compiled loop; return ``(q6, u)`` at the ``N + 1`` points.

    Parameters
    ----------
    s : LoopSetup
        From :func:`setup_from_scenario`.
    plant_substeps : int
        RK4 sub-steps of the plant per communication step.

    Returns
    -------
    q6, u : ndarray
        ``x2 - xd2`` and the control force at ``t_0 .. t_N`` (``u_N`` is evaluated at the
        last point and not applied, like the master's record).
    """
    q6 = np.empty(s.steps + 1)
    u = np.empty(s.steps + 1)
    _LOOP(s.steps, s.step, plant_substeps, s.plant, s.contact_model, s.x0, s.disturbances,
          s.ctrl, s.uinf_mode, s.gain, s.M, s.L, s.filter_nonlinear, s.filter_euler,
          s.filter_substeps, s.filter_coef, q6, u)
    return q6, u


# ----------------------------------------------------------------- compiled parts
def _contact(model, k, c, delta):
    if model == 1:
        if delta >= 0.5 * c:
            return k * (delta - 0.5 * c)
        if delta <= -0.5 * c:
            return k * (delta + 0.5 * c)
        return 0.0
    if model == 2:
        return k * (delta - c * math.tanh(delta / c))
    return k * (delta - 0.5 * c * math.tanh(2.0 * delta / c))


def _plant_rhs(p, model, x, u, w, dx):
    """TwoMassContact, readme.md: ``dx`` for the states ``x1, x2, v1, v2, Fd1, Fd2``."""
    m1, m2, s01, s02, s11, s12, fc1, fc2, k, a, b, c = (p[0], p[1], p[2], p[3], p[4], p[5],
                                                       p[6], p[7], p[8], p[9], p[10], p[11])
    f = _contact(model, k, c, x[0] + a - x[1] + b + 0.5 * c)
    dx[0] = x[2]
    dx[1] = x[3]
    dx[2] = (u + w[0] - s01 * x[2] - x[4] - f) / m1
    dx[3] = (w[1] - s02 * x[3] - x[5] + f) / m2
    dx[4] = s11 * x[2] - s11 * abs(x[2]) * x[4] / fc1 + w[2]
    dx[5] = s12 * x[3] - s12 * abs(x[3]) * x[5] / fc2 + w[3]


def _plant_step(p, model, x, u, w, h, n, k, xs):
    """Classical RK4 over ``h`` in ``n`` sub-steps, inputs held; ``x`` updated in place."""
    dt = h / n
    for _ in range(n):
        _plant_rhs(p, model, x, u, w, k[0])
        for i in range(6):
            xs[i] = x[i] + 0.5 * dt * k[0, i]
        _plant_rhs(p, model, xs, u, w, k[1])
        for i in range(6):
            xs[i] = x[i] + 0.5 * dt * k[1, i]
        _plant_rhs(p, model, xs, u, w, k[2])
        for i in range(6):
            xs[i] = x[i] + dt * k[2, i]
        _plant_rhs(p, model, xs, u, w, k[3])
        for i in range(6):
            x[i] += dt / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


def _filter_rhs(M, L, y, coef, eta_a, eta_b, c, nonlinear, xi, r):
    """Eq. 37: ``r = M xi + L y (+ f2 and the contact term of f1)``."""
    for i in range(8):
        acc = L[2 * i] * y[0] + L[2 * i + 1] * y[1]
        for j in range(8):
            acc += M[8 * i + j] * xi[j]
        r[i] = acc
    if nonlinear:
        r[3] -= coef[0] * abs(xi[2]) * xi[3]
        r[6] += coef[1] * eta_a * math.tanh(eta_b * (xi[1] - xi[5]) / c)
        r[7] -= coef[2] * abs(xi[6]) * xi[7]


def _filter_step(M, L, y, coef, eta_a, eta_b, c, nonlinear, euler, h, n, xi, k, xs):
    dt = h / n
    for _ in range(n):
        _filter_rhs(M, L, y, coef, eta_a, eta_b, c, nonlinear, xi, k[0])
        if euler:
            for i in range(8):
                xi[i] += dt * k[0, i]
            continue
        for i in range(8):
            xs[i] = xi[i] + 0.5 * dt * k[0, i]
        _filter_rhs(M, L, y, coef, eta_a, eta_b, c, nonlinear, xs, k[1])
        for i in range(8):
            xs[i] = xi[i] + 0.5 * dt * k[1, i]
        _filter_rhs(M, L, y, coef, eta_a, eta_b, c, nonlinear, xs, k[2])
        for i in range(8):
            xs[i] = xi[i] + dt * k[2, i]
        _filter_rhs(M, L, y, coef, eta_a, eta_b, c, nonlinear, xs, k[3])
        for i in range(8):
            xi[i] += dt / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


def _loop(N, H, nsub, p, model, x0, W, cp, mode, gain, M, L, nonlinear, euler, fsub, coef,
          q6_out, u_out):
    xd1, xd2, lam, beta, s0, m1, s01, kc, cc, offset, eta_a, eta_b, inv_phi, trap = (
        cp[0], cp[1], cp[2], cp[3], cp[4], cp[5], cp[6], cp[7], cp[8], cp[9], cp[10], cp[11],
        cp[12], cp[13])
    x = x0.copy()
    kp, xs = np.empty((4, 6)), np.empty(6)
    xi, kf, xf, y = np.zeros(8), np.empty((4, 8)), np.empty(8), np.empty(2)
    I1 = I5 = q2_prev = q6_prev = zeta = 0.0
    for n in range(N + 1):
        # controller at t_n (eqs. 14-15): the plant's states, the committed integrals
        q2, q3, q4 = x[0] - xd1, x[2], x[4]
        q6, q7, q8 = x[1] - xd2, x[3], x[5]
        q1, q5 = I1, I5
        if trap > 0.0 and n > 0:
            q1 += 0.5 * H * (q2_prev + q2)
            q5 += 0.5 * H * (q6_prev + q6)
        if n == 0:
            zeta = q2 + q3 + q5 + q6 - s0
        s = q2 + q3 + q5 + q6 - zeta
        if inv_phi == 0.0:
            sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        else:
            sw = min(1.0, max(-1.0, s * inv_phi))
        u_inf = 0.0
        if mode == 1:
            q = (q1, q2, q3, q4, q5, q6, q7, q8)
            for i in range(8):
                u_inf -= gain[i] * q[i]
        elif mode == 2:
            for i in range(8):
                u_inf -= gain[i] * xi[i]
        delta = x[0] - x[1] + offset
        f_c = kc * (delta + eta_a * math.tanh(eta_b * delta / cc))
        u = s01 * q3 + q4 + f_c + m1 * (-q3 - q6 - q7 + u_inf - lam * s - beta * sw)
        q6_out[n] = q6
        u_out[n] = u
        if n == N:
            break
        # advance the controller over the sample, then the plant over [t_n, t_n + H]
        if mode == 2:
            y[0], y[1] = q2, q6
            _filter_step(M, L, y, coef, eta_a, eta_b, cc, nonlinear, euler, H, fsub, xi, kf, xf)
        if trap > 0.0:
            I1, I5, q2_prev, q6_prev = q1, q5, q2, q6
        else:
            I1, I5 = q1 + H * q2, q5 + H * q6
        zeta += H * u_inf
        _plant_step(p, model, x, u, W[n], H, nsub, kp, xs)


if numba is not None:
    _contact = numba.njit(cache=True)(_contact)
    _plant_rhs = numba.njit(cache=True)(_plant_rhs)
    _plant_step = numba.njit(cache=True)(_plant_step)
    _filter_rhs = numba.njit(cache=True)(_filter_rhs)
    _filter_step = numba.njit(cache=True)(_filter_step)
    _LOOP = numba.njit(cache=True)(_loop)
else:  # pragma: no cover
    _LOOP = None
