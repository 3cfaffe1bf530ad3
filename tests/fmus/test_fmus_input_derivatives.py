"""First-order input interpolation (FMI 2.0 Co-Simulation, ``canInterpolateInputs``):
``fmi2SetRealInputDerivatives`` makes the input ``u(t) = u(t_c) + du (t - t_c)`` over the
step from ``t_c``, evaluated by the embedded solver at every stage.

References and tolerances (stated):
- TwoMassContact (smooth contact model 3, FMU rel_tol 1e-10, abs_tol 1e-12) against an
  independent scipy reference (``fmus_reference.rhs``, DOP853 rtol 1e-12, atol 1e-14)
  integrated piece by piece with the same piecewise-linear inputs: every output within
  LIN_TOL = 1e-8 of its range at every communication point (observed 1.1e-9); the
  zero-order-hold reference differs from the FMU by more than 1000 LIN_TOL (the
  derivatives are used; observed 5.7e-3).
- The master's ``input_extrapolation = "linear"`` (u only, w = 0) against the same
  reference with the master's slopes: MASTER_TOL = 5e-8 (observed 1.2e-8, on Fd1, the
  same with "hold" against the held reference: the Dahl |v| kinks, not the
  interpolation, limit it); the held reference differs by more than 100 MASTER_TOL.
- The semantics (anchoring, persistence, re-anchoring, hold) on LinearODE with a = 0
  (dx/dt = u, exact for a piecewise-linear u): within 1e-12.
- Get/set and serialized FMU state with derivatives set: bit for bit.
"""

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import fmus_reference as ref
from fmus.build import build_cached
from fmus_driver import Driver, FMICallException

MODELS = Path(__file__).parent / "models"
SOLVER = dict(rel_tol=1e-10, abs_tol=1e-12)
MODEL = 3
LIN_TOL = 1e-8
MASTER_TOL = 5e-8
H, N = 0.01, 200          # 2 s


def u_and_slope(t):
    """u(t) = 3 sin(2t) + 2 N (ref.u_signal) and its time derivative."""
    return ref.u_signal(t), 6.0 * math.cos(2.0 * t)


def w1_and_slope(t):
    """w1(t) = 1.5 cos(0.5 t) N (eq. 39) and its time derivative."""
    return 1.5 * math.cos(0.5 * t), -0.75 * math.sin(0.5 * t)


def piecewise_reference(h, n, inputs, model=MODEL):
    """Outputs (8 x (n+1)) on t_k = k h; over piece k the inputs are inputs(k, t)
    = (u, (w1, w2, w3, w4)), integrated by solve_ivp independently of the FMU."""
    t = np.arange(n + 1) * h
    ys = np.empty((6, n + 1))
    ys[:, 0] = ref.Y0
    y = np.array(ref.Y0, dtype=float)
    for k in range(n):
        def f(tt, yy, k=k):
            u, w = inputs(k, tt)
            return ref.rhs(tt, yy, u, w, model)
        sol = solve_ivp(f, (t[k], t[k + 1]), y, method="DOP853", rtol=1e-12, atol=1e-14)
        assert sol.status == 0, sol.message
        y = sol.y[:, -1]
        ys[:, k + 1] = y
    return ref.outputs(ys, model)


def linear_inputs(k, t):
    """Value and slope at t_k for u and w1 (w2..w4 of eq. 39 held)."""
    tk = k * H
    u, du = u_and_slope(tk)
    w1, dw1 = w1_and_slope(tk)
    w = ref.w_disturbed(tk)
    return u + du * (t - tk), (w1 + dw1 * (t - tk), w[1], w[2], w[3])


def held_inputs(k, t):
    tk = k * H
    return ref.u_signal(tk), ref.w_disturbed(tk)


def _rel_err(got, want):
    scale = np.ptp(want, axis=1)
    return np.max(np.abs(got - want) / scale[:, None])


def _set_point(d, k, derivatives=True):
    t = k * H
    u, du = u_and_slope(t)
    w1, dw1 = w1_and_slope(t)
    w = ref.w_disturbed(t)
    d.set(u=u, w1=w1, w2=w[1], w3=w[2], w4=w[3])
    if derivatives:
        d.fmu.setRealInputDerivatives([d.vr("u"), d.vr("w1")], [1, 1], [du, dw1])


def _advance(d, k0, k1, set_first=True):
    rows = []
    for k in range(k0, k1):
        if k > k0 or set_first:
            _set_point(d, k)
        d.step(k * H, H)
        rows.append(d.get(*ref.OUTPUTS))
    return np.array(rows)


@pytest.fixture
def plant2(two_mass_fmu):
    d = Driver(two_mass_fmu[2])
    yield d
    d.close()


def test_declared_only_where_enabled(two_mass_fmu, tmp_path):
    assert Driver(two_mass_fmu[2]).md.coSimulation.canInterpolateInputs is True
    ft = Driver(build_cached(MODELS / "Feedthrough", 2))
    try:
        assert ft.md.coSimulation.canInterpolateInputs is False
        ft.setup()
        with pytest.raises(FMICallException):
            ft.fmu.setRealInputDerivatives([ft.vr("u")], [1], [1.0])
        assert "inputs are held constant over a step (canInterpolateInputs=false)" \
            in ft.messages()
    finally:
        ft.close()


def test_plant_follows_piecewise_linear_inputs(plant2):
    plant2.setup(0.0, contact_model=MODEL, **SOLVER)
    first = np.array(plant2.get(*ref.OUTPUTS))
    got = np.column_stack([first, _advance(plant2, 0, N).T])
    want = piecewise_reference(H, N, linear_inputs)
    zoh = piecewise_reference(H, N, held_inputs)
    err, err_zoh = _rel_err(got, want), _rel_err(got, zoh)
    assert err < LIN_TOL, err
    assert err_zoh > 1000 * LIN_TOL, err_zoh


def test_semantics_on_an_integrator(tmp_path):
    """dx/dt = u (a = 0): x gains u(t_c) h + du h^2 / 2 over a step."""
    d = Driver(build_cached(MODELS / "LinearODE", 2))
    vr = [d.vr("u")]

    def step(t, h=0.5):
        d.step(t, h)
        return d.get("x", "u")

    try:
        d.init(a=0.0, x0=0.0, u=1.0)
        d.fmu.setRealInputDerivatives(vr, [1], [2.0])       # set in initialization mode
        d.exit_init()
        np.testing.assert_allclose(step(0.0), [0.75, 2.0], atol=1e-12)
        d.set(u=0.0)                                        # value only: slope 2 stays
        np.testing.assert_allclose(step(0.5), [1.0, 1.0], atol=1e-12)
        np.testing.assert_allclose(step(1.0), [1.75, 2.0], atol=1e-12)  # nothing set
        d.fmu.setRealInputDerivatives(vr, [1], [-4.0])      # derivative only: from u = 2
        np.testing.assert_allclose(step(1.5), [2.25, 0.0], atol=1e-12)
        d.fmu.setRealInputDerivatives(vr, [1], [3.0])       # derivative, then value
        d.set(u=1.0)
        np.testing.assert_allclose(step(2.0, 0.25), [2.25 + 0.25 + 1.5 * 0.0625, 1.75],
                                   atol=1e-12)
        d.fmu.setRealInputDerivatives(vr, [1], [0.0])       # 0: held again
        np.testing.assert_allclose(step(2.25), [2.59375 + 0.875, 1.75], atol=1e-12)
    finally:
        d.close()


def _fails(d, fn, *args):
    n = len(d.log)
    with pytest.raises(FMICallException):
        fn(*args)
    new = d.log[n:]
    assert new and all(s >= 3 for s, _ in new)
    return "\n".join(m for _, m in new)


@pytest.mark.parametrize("name,order,value,expected", [
    (9999, 1, 1.0, "fmi2SetRealInputDerivatives: unknown value reference 9999."),
    ("x1", 1, 1.0, "variable x1 (value reference 10) is not a continuous Real input"),
    ("m1", 1, 1.0, "variable m1 (value reference 20) is not a continuous Real input"),
    ("contact_model", 1, 1.0, "variable contact_model (value reference 32) is of type "
                              "Integer/Int32, not Real/Float64"),
    ("u", 2, 1.0, "variable u (value reference 1): derivative order 2 is not supported "
                  "(inputs are interpolated linearly: order 1 only)."),
    ("u", 0, 1.0, "variable u (value reference 1): derivative order 0 is not allowed "
                  "(1 is the first derivative)."),
    ("w2", 1, math.nan, "variable w2 (value reference 3): derivative nan is not finite."),
    ("w2", 1, -math.inf, "variable w2 (value reference 3): derivative -inf is not finite."),
])
def test_bad_arguments_are_errors(plant2, name, order, value, expected):
    plant2.setup()
    vr = name if isinstance(name, int) else plant2.vr(name)
    msg = _fails(plant2, plant2.fmu.setRealInputDerivatives, [vr], [order], [value])
    assert expected in msg, msg


def test_all_or_nothing_and_call_sequence(plant2, two_mass_fmu):
    plant2.setup(u=1.0)
    _fails(plant2, plant2.fmu.setRealInputDerivatives, [plant2.vr("u"), plant2.vr("x1")],
           [1, 1], [5.0, 1.0])
    plant2.step(0.0, 0.1)
    assert plant2.get("u") == [1.0]      # the valid first entry was not applied either
    plant2.fmu.terminate()
    msg = _fails(plant2, plant2.fmu.setRealInputDerivatives, [plant2.vr("u")], [1], [1.0])
    assert "Illegal call sequence: not allowed in Terminated" in msg
    me = Driver(two_mass_fmu[2], "ME")
    try:
        fn = me.fmu.dll.fmi2SetRealInputDerivatives   # not wrapped by fmpy's FMU2Model
        fn.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                       ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_double)]
        fn.restype = ctypes.c_int
        vr, order, val = (ctypes.c_uint * 1)(1), (ctypes.c_int * 1)(1), (ctypes.c_double * 1)(1)
        assert fn(me.fmu.component, vr, 1, order, val) == 3
        assert "instance is not Co-Simulation" in me.messages()
    finally:
        me.close()


def test_state_with_derivatives_restores_bit_for_bit(plant2, two_mass_fmu):
    n1, n2 = 60, 140
    plant2.setup(contact_model=MODEL)
    _advance(plant2, 0, n1)
    _set_point(plant2, n1)               # value and derivatives at t1: part of the state
    state = plant2.get_state()
    data = plant2.serialize(state)
    first = _advance(plant2, n1, n2, set_first=False)
    plant2.set_state(state)
    assert np.array_equal(first, _advance(plant2, n1, n2, set_first=False))
    plant2.set_state(state)              # control: the same without the derivatives at t1
    plant2.fmu.setRealInputDerivatives([plant2.vr("u"), plant2.vr("w1")], [1, 1], [0.0, 0.0])
    assert not np.array_equal(first, _advance(plant2, n1, n2, set_first=False))
    plant2.free_state(state)
    e = Driver(two_mass_fmu[2], instance_name="other")
    try:
        e.setup(contact_model=MODEL)
        restored = e.deserialize(bytes(data))
        e.set_state(restored)
        assert np.array_equal(first, _advance(e, n1, n2, set_first=False))
        e.free_state(restored)
    finally:
        e.close()


# ---- the master's input_extrapolation = "linear" on the plant (cosim.fmi.fmu_component)

def _master_run(path, extrapolation):
    from cosim.components.sources import Sine
    from cosim.fmi.fmu_component import FMUComponent
    from cosim.master import Connection, Master, MasterOptions

    plant = FMUComponent("plant", path, parameters={"contact_model": MODEL, **SOLVER},
                         input_extrapolation=extrapolation)
    src = Sine("src", amplitude=3.0, frequency=1.0 / math.pi, offset=2.0)  # ref.u_signal
    signals = tuple(f"plant.{n}" for n in ref.OUTPUTS)
    opts = MasterOptions(stop=N * H, step=H)        # records every output
    r = Master([plant, src], [Connection("src", "y", "plant", "u")], opts).run()
    np.testing.assert_allclose(r["time"], np.arange(N + 1) * H, rtol=0, atol=1e-12)
    return np.vstack([r[s] for s in signals])


def test_master_linear_extrapolation_runs_on_the_plant(two_mass_fmu):
    """The master passes the slopes (u_k - u_{k-1}) / H (0 at the first step): the
    reference extrapolates u linearly from the last two communication points."""
    def master_linear(k, t):
        uk = ref.u_signal(k * H)
        slope = (uk - ref.u_signal((k - 1) * H)) / H if k > 0 else 0.0
        return uk + slope * (t - k * H), (0.0, 0.0, 0.0, 0.0)

    def master_hold(k, t):
        return ref.u_signal(k * H), (0.0, 0.0, 0.0, 0.0)

    linear = _master_run(two_mass_fmu[2], "linear")
    want = piecewise_reference(H, N, master_linear)
    held = piecewise_reference(H, N, master_hold)
    assert _rel_err(linear, want) < MASTER_TOL
    assert _rel_err(linear, held) > 100 * MASTER_TOL, _rel_err(linear, held)
    assert _rel_err(_master_run(two_mass_fmu[2], "hold"), held) < MASTER_TOL
