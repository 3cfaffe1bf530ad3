"""Stiff Model Exchange: CVode (cosim.fmi.cvode, fmpy's SUNDIALS) and scipy's implicit
methods on Robertson's kinetics (tests/master/models/Robertson), against a separate
scipy Radau solution of the same equations at tight tolerances; CVode's events on the
bouncing ball against its analytic bounces; the Jacobian from directional derivatives.

Relative error of a signal: ``max |y - y_ref| / max |y_ref|`` over the grid.
"""

from __future__ import annotations

import ctypes
import functools
import pathlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.errors import ConfigError
from cosim.fmi import cvode
from cosim.fmi.fmu_me import MEComponent, default_method
from cosim.master import Master, MasterOptions
from fmus.build import build_cached

pytestmark = pytest.mark.skipif(not cvode.available(), reason="fmpy's SUNDIALS does not load")

K1, K2, K3 = 0.04, 3.0e7, 1.0e4
CONFORMANCE = pathlib.Path(__file__).parents[1] / "conformance" / "models"


def robertson(t, y):
    return [-K1 * y[0] + K3 * y[1] * y[2],
            K1 * y[0] - K3 * y[1] * y[2] - K2 * y[1] ** 2,
            K2 * y[1] ** 2]


def robertson_jacobian(y):
    return np.array([[-K1, K3 * y[2], K3 * y[1]],
                     [K1, -K3 * y[2] - 2 * K2 * y[1], -K3 * y[1]],
                     [0.0, 2 * K2 * y[1], 0.0]])


STOP, STEP = 40.0, 0.5
GRID = np.arange(81) * STEP


@functools.lru_cache(maxsize=1)
def reference_on_grid():
    """Robertson by scipy's Radau on GRID (computed once)."""
    return reference(GRID)


def reference(t_eval):
    """Robertson by scipy's Radau, rtol 1e-10, atol 1e-14 (y2 < 4e-5: 1e-19)."""
    sol = solve_ivp(robertson, (0.0, t_eval[-1]), [1.0, 0.0, 0.0], method="Radau",
                    rtol=1e-10, atol=[1e-14, 1e-19, 1e-14], t_eval=t_eval,
                    jac=lambda t, y: robertson_jacobian(y))
    assert sol.success
    return sol.y


def relative_errors(result, name, ref):
    return [np.abs(result[f"{name}.y{k + 1}"] - ref[k]).max() / np.abs(ref[k]).max()
            for k in range(3)]


@pytest.fixture(scope="module")
def robertson_fmu():
    return build_cached(pathlib.Path(__file__).parent / "models" / "Robertson", 2)


def test_the_default_is_cvode():
    assert default_method() == "CVode"


@pytest.mark.parametrize("integrator", [{}, {"method": "CVode", "rtol": 1e-10}])
def test_robertson_agrees_with_radau(robertson_fmu, integrator):
    """Over 40 s (y2 peaks at 3.65e-5 near t = 4e-3 and decays; y3 reaches 0.29) with
    the default integrator (CVode, rtol 1e-8) and tighter ones: every signal within
    1e-6 of Radau's, relative to its largest value, and y1 + y2 + y3 = 1 to 1e-6."""
    plant = MEComponent("r", robertson_fmu, integrator=integrator)
    r = Master([plant], [], MasterOptions(stop=STOP, step=STEP)).run()
    np.testing.assert_array_equal(r["time"], GRID)
    ref = reference_on_grid()
    assert max(relative_errors(r, "r", ref)) < 1e-6
    assert ref[2][-1] > 0.25 and ref[1].max() > 3e-5        # the stiff transient happened
    np.testing.assert_allclose(r["r.y1"] + r["r.y2"] + r["r.y3"], 1.0, rtol=0, atol=1e-6)


def test_cvode_rollback_repeats_the_steps(robertson_fmu):
    """A snapshot restarts CVode as its restore does: the steps after a restore are bit
    for bit the steps after the snapshot."""
    plant = MEComponent("r", robertson_fmu)
    plant.setup(0.0)
    try:
        plant.step(0.0, 0.01)
        saved = plant.get_state()
        plant.step(0.01, 0.01)
        plant.step(0.02, 0.01)
        after = plant.evaluate().copy()
        plant.set_state(saved)
        plant.step(0.01, 0.01)
        plant.step(0.02, 0.01)
        np.testing.assert_array_equal(plant.evaluate(), after)
        assert after[1] > 1e-5
    finally:
        plant.terminate()


def bouncing_ball(t, h0=1.0, g=9.81, e=0.7, v_min=0.5):
    """Height, velocity and bounce count of the conformance ball, written out."""
    h, v, n = np.empty_like(t), np.empty_like(t), np.zeros_like(t)
    t_bounce, v_up, count, rest = np.sqrt(2 * h0 / g), 0.0, 0, False
    starts = [(0.0, h0, 0.0, 0)]                     # (start, height, velocity, bounces)
    while not rest:
        v_up = e * g * (t_bounce - starts[-1][0]) if count == 0 else e * v_up
        count += 1
        if v_up < v_min:
            rest = True
            starts.append((t_bounce, 0.0, 0.0, count))
        else:
            starts.append((t_bounce, 0.0, v_up, count))
            t_bounce += 2 * v_up / g
    for k, tk in enumerate(t):
        t_s, h_s, v_s, c = [s for s in starts if s[0] <= tk][-1]
        resting = c == count and rest
        tau = tk - t_s
        h[k] = 0.0 if resting else h_s + v_s * tau - g * tau ** 2 / 2
        v[k] = 0.0 if resting else v_s - g * tau
        n[k] = c
    return h, v, n, [s[0] for s in starts[1:]]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_cvode_state_events_are_the_analytic_bounces(fmi_version):
    """CVode's root finding on the event indicator h: the seven bounces (the last
    leaves the ball at rest) at their analytic times, h and v within 1e-7 on the grid."""
    path = build_cached(CONFORMANCE / "BouncingBall", fmi_version)
    plant = MEComponent("b", path, integrator={"method": "CVode", "rtol": 1e-10,
                                               "atol": 1e-12})
    r = Master([plant], [], MasterOptions(stop=3.0, step=0.01)).run()
    h, v, n, bounces = bouncing_ball(r["time"])
    assert len(bounces) == 7 and bounces[-1] < 3.0
    np.testing.assert_array_equal(r["b.bounces"], n)
    np.testing.assert_allclose(r["b.h"], h, rtol=0, atol=1e-7)
    np.testing.assert_allclose(r["b.v"], v, rtol=0, atol=1e-7)


def test_unknown_method_lists_the_choices(robertson_fmu):
    with pytest.raises(ConfigError) as info:
        MEComponent("r", robertson_fmu, integrator={"method": "cvode"})
    assert str(info.value) == ('components.r.integrator.method: expected one of "CVode", '
                               '"BDF", "Radau", "LSODA", "RK45", "DOP853", "RK23" '
                               "(got 'cvode')")


class _DirectionalDerivatives:
    """The Robertson FMU with ``getDirectionalDerivative`` (none of the project's FMUs
    provides it): ``J @ seed`` of the analytic Jacobian at the FMU's current states."""

    def __init__(self, fmu):
        self._fmu, self.calls = fmu, 0

    def __getattr__(self, name):
        return getattr(self._fmu, name)

    def getDirectionalDerivative(self, unknowns, knowns, seed):
        assert list(unknowns) == [7, 8, 9] and list(knowns) == [4, 5, 6]  # der(y), y
        self.calls += 1
        x = (ctypes.c_double * 3)()
        self._fmu.getContinuousStates(x, 3)
        return list(robertson_jacobian(np.array(x[:])) @ np.asarray(seed))


class _RobertsonWithDirectionalDerivatives(MEComponent):
    def setup(self, start_time):
        super().setup(start_time)
        self._fmu = self.wrapper = _DirectionalDerivatives(self._fmu)


@pytest.mark.parametrize("method", ["CVode", "BDF"])
def test_directional_derivatives_are_the_jacobian(robertson_fmu, method):
    plant = _RobertsonWithDirectionalDerivatives("r", robertson_fmu,
                                                 integrator={"method": method})
    plant.directional_derivatives = True
    assert plant.jacobian_source == "directional derivatives"
    r = Master([plant], [], MasterOptions(stop=STOP, step=STEP)).run()
    assert max(relative_errors(r, "r", reference_on_grid())) < 1e-6
    assert r.metadata["components"]["r"]["jacobian"] == "directional derivatives"
    assert plant.wrapper.calls >= 3   # one call per column, at least once
    # the columns: J[:, j] = J e_j
    plant.setup(0.0)
    try:
        x = np.array([0.9, 2e-5, 0.1])
        np.testing.assert_array_equal(plant._jacobian(0.0, x), robertson_jacobian(x))
    finally:
        plant.terminate()


def test_cvode_newton_uses_the_jacobian_given():
    """cosim.fmi.cvode alone: Robertson with CVode's difference quotients and with the
    analytic Jacobian (called, written into CVode's column-major matrix) agrees with
    Radau."""
    ref = reference_on_grid()
    for name, jac in (("dq", None), ("analytic", robertson_jacobian)):
        jacobians = [0]

        def rhs(t, x, dx):
            dx[0], dx[1], dx[2] = robertson(t, [x[0], x[1], x[2]])
            return 0

        def jacobian(t, x, out, jac=jac, jacobians=jacobians):
            jacobians[0] += 1
            out[:] = jac(x)

        cv = cvode.CVodeIntegrator(3, 0, rhs, None, None if jac is None else jacobian, 0.0,
                                   np.array([1.0, 0.0, 0.0]), 1e-10,
                                   np.array([1e-14, 1e-19, 1e-14]))
        try:
            rows = [cv.advance(t)[1] for t in GRID[1:]]
        finally:
            cv.free()
        y = np.vstack([[1.0, 0.0, 0.0], rows]).T
        assert (np.abs(y - ref).max(axis=1) / np.abs(ref).max(axis=1)).max() < 1e-7, name
        assert (jacobians[0] > 10) == (jac is not None), name


def test_cli_unknown_integrator_is_one_line(robertson_fmu, tmp_path, cli_in_fork,
                                            monkeypatch):
    """cosim run on a scenario whose integrator is misspelt: exit code 2, one line naming
    the file, the key, the choices and the value; no traceback (``cosim.cli.main`` in a
    fork, run from the scenario's folder)."""
    scenario = tmp_path / "stiff.toml"
    scenario.write_text(f"""
[simulation]
stop = 1.0
step = 0.1
[components.r]
fmu = "{robertson_fmu}"
interface = "model-exchange"
integrator = {{method = "cvode", rtol = 1e-9}}
""")
    monkeypatch.chdir(tmp_path)
    done = cli_in_fork(["run", scenario.name, "--out", str(tmp_path / "out")], timeout=300)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        'cosim: error: stiff.toml: components.r.integrator.method: expected one of "CVode", '
        '"BDF", "Radau", "LSODA", "RK45", "DOP853", "RK23" (got \'cvode\')']
