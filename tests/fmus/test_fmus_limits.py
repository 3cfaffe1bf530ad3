"""Bounded work and wrong-OK cases of the plant core (issue 12): extreme values end a
doStep quickly with Error naming the time, the step and the likely cause; non-finite
communication points are refused; a tiny legal step far from t = 0 succeeds; extreme
start values are refused at ExitInitializationMode; Model Exchange refuses non-finite
states and does not return OK for non-finite derivatives; the experiment tolerance of
the importer sets ``rel_tol``.

Each case runs in a subprocess with a timeout where a hang is the failure mode, so a
regression is a failed test, not a hung suite."""

import ctypes
import math
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmus_driver import Driver, FMICallException

VERSIONS = [2, 3]
HERE = Path(__file__).resolve().parent


@pytest.fixture(params=VERSIONS)
def plant(request, two_mass_fmu):
    d = Driver(two_mass_fmu[request.param])
    yield d
    d.close()


def _fails(d, fn, *args):
    n = len(d.log)
    with pytest.raises(FMICallException):
        fn(*args)
    assert all(s >= 2 for s, _ in d.log[n:])
    msg = "\n".join(m for _, m in d.log[n:])
    assert msg, "a failing call must log why"
    return msg


def _run_isolated(fmu, body, timeout=30.0):
    """Run ``body`` (using ``d``, a set-up-free Driver on ``fmu``) in a child process;
    return (seconds, stdout)."""
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(HERE)!r})
        from fmus_driver import Driver, FMICallException
        d = Driver({str(fmu)!r})
    """) + body
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, proc.stderr
    return time.monotonic() - t0, proc.stdout


STEP_AND_REPORT = """
try:
    d.step(0.0, {h!r})
    print("OK")
except FMICallException:
    print("ERROR")
print(d.messages())
"""


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("values,h", [
    ({"m2": 1e-12}, 1e-5),       # stiff: the explicit solver's step is ~1e-12 s
    ({"x2_0": 1e9}, 1.0),        # extreme start value
    ({}, 1e300),                 # a communication step no solver can cover
])
def test_extreme_values_end_the_step_with_an_error(two_mass_fmu, version, values, h):
    """Each ends within seconds (one doStep took minutes); the timeout of the child
    process is the hang detector."""
    body = f"d.setup(**{values!r})\n" + STEP_AND_REPORT.format(h=h)
    seconds, out = _run_isolated(two_mass_fmu[version], body)
    first, _, msg = out.partition("\n")
    assert first == "ERROR", out
    assert "DoStep" in msg and "t = " in msg
    assert "stiff" in msg or "extreme" in msg or "internal steps" in msg, msg


@pytest.mark.parametrize("tc", [math.inf, -math.inf, math.nan])
def test_non_finite_communication_point_is_an_error(plant, tc):
    plant.setup()
    msg = _fails(plant, plant.step, tc, 0.01)
    assert "currentCommunicationPoint" in msg
    plant.step(0.0, 0.01)   # still usable at the right time
    assert plant.time() == pytest.approx(0.01, abs=1e-15)


def test_infinite_step_size_is_an_error(plant):
    plant.setup()
    msg = _fails(plant, plant.step, 0.0, math.inf)
    assert "communicationStepSize = inf" in msg


def test_tiny_step_far_from_zero_succeeds(plant):
    """At t = 1000 a legal step of 5e-12 s is integrated (it failed with "step size
    too small" and left the instance in Error), and the instance goes on."""
    plant.setup(start_time=1000.0, v1_0=0.3)
    x0, v0 = plant.get("x1", "v1")
    plant.step(1000.0, 5e-12)
    x1, = plant.get("x1")
    assert x1 - x0 == pytest.approx(v0 * 5e-12, rel=1e-3, abs=2e-16 * abs(x0))
    plant.step(1000.0 + 5e-12, 0.01)


@pytest.mark.parametrize("values", [
    {"k": 0.0, "x1_0": 1e308, "x2_0": -1e308},
    {"x1_0": 1e308, "x2_0": -1e308},
])
def test_start_values_giving_non_finite_outputs_are_refused(plant, values):
    plant.init(**values)
    msg = _fails(plant, plant.exit_init)
    assert "ExitInitializationMode" in msg and "not finite" in msg
    # still in initialization mode: sane values are accepted
    plant.set(x1_0=0.0, x2_0=0.2, k=375.42)
    plant.exit_init()
    plant.step(0.0, 0.01)


def _me(two_mass_fmu, version):
    d = Driver(two_mass_fmu[version], kind="ME")
    d.setup()
    if version == 2:
        d.fmu.enterContinuousTimeMode()
    else:
        d.fmu.enterContinuousTimeMode()
    return d


@pytest.mark.parametrize("version", VERSIONS)
def test_model_exchange_refuses_non_finite_states(two_mass_fmu, version):
    d = _me(two_mass_fmu, version)
    try:
        x = np.array([0.0, 0.2, math.nan, 0.0, 0.0, 0.0])
        px = x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        set_x = d.fmu.fmi2SetContinuousStates if version == 2 else d.fmu.fmi3SetContinuousStates
        msg = _fails(d, set_x, d.fmu.component, px, 6)
        assert "SetContinuousStates" in msg and "not finite" in msg
        get_x = d.fmu.fmi2GetContinuousStates if version == 2 else d.fmu.fmi3GetContinuousStates
        y = np.zeros(6)
        get_x(d.fmu.component, y.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 6)
        assert np.all(np.isfinite(y)), "the refused states must not stick"
    finally:
        d.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_model_exchange_non_finite_derivatives_are_not_ok(two_mass_fmu, version):
    """Finite states whose derivatives overflow: GetDerivatives does not return OK."""
    d = _me(two_mass_fmu, version)
    try:
        x = np.array([1e308, -1e308, 1e308, -1e308, 0.0, 0.0])
        px = x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        set_x = d.fmu.fmi2SetContinuousStates if version == 2 else d.fmu.fmi3SetContinuousStates
        set_x(d.fmu.component, px, 6)
        dx = np.zeros(6)
        get_dx = (d.fmu.fmi2GetDerivatives if version == 2
                  else d.fmu.fmi3GetContinuousStateDerivatives)
        msg = _fails(d, get_dx, d.fmu.component,
                     dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 6)
        assert "GetDerivatives" in msg and "not finite" in msg
    finally:
        d.close()


def _rhs(p):
    def f(t, y):
        x1, x2, v1, v2, F1, F2 = y
        delta = x1 + p["a"] - x2 + p["b"] + 0.5 * p["c"]
        if delta >= 0.5 * p["c"]:
            fc = p["k"] * (delta - 0.5 * p["c"])
        elif delta <= -0.5 * p["c"]:
            fc = p["k"] * (delta + 0.5 * p["c"])
        else:
            fc = 0.0
        return [v1, v2, (p["u"] - p["s01"] * v1 - F1 - fc) / p["m1"],
                (-p["s02"] * v2 - F2 + fc) / p["m2"],
                p["s11"] * v1 - p["s11"] * abs(v1) * F1 / p["fc1"],
                p["s12"] * v2 - p["s12"] * abs(v2) * F2 / p["fc2"]]
    return f


@pytest.mark.parametrize("version", VERSIONS)
def test_experiment_tolerance_sets_rel_tol(two_mass_fmu, version):
    """A loose experiment tolerance (FMI 2 setupExperiment, FMI 3
    enterInitializationMode) is used by the embedded solver: the error against a tight
    scipy solution grows by orders of magnitude; a rel_tol set explicitly wins."""
    p = dict(m1=1.06238, m2=1.111, s01=7.695, s02=2.1141, s11=1.0, s12=1.0, fc1=1.0,
             fc2=1.0, k=375.42, a=0.14647, b=0.05151, c=0.0126, u=3.0)
    # one long communication step with contact switchings (events located inside)
    y0 = [0.00762, 0.2219, 0.0, 0.0, 0.0, 0.0]
    sol = solve_ivp(_rhs(p), (0.0, 0.5), y0, method="DOP853", rtol=1e-12, atol=1e-14)
    exact = sol.y[:, -1]

    def error(tolerance, **values):
        d = Driver(two_mass_fmu[version])
        try:
            if version == 2:
                d.fmu.setupExperiment(tolerance=tolerance, startTime=0.0)
                d.set(u=3.0, max_step=0.5, abs_tol=1e-12, **values)
                d.fmu.enterInitializationMode()
            else:
                d.set(u=3.0, max_step=0.5, abs_tol=1e-12, **values)
                d.fmu.enterInitializationMode(tolerance=tolerance, startTime=0.0)
            d.exit_init()
            d.step(0.0, 0.5)
            return np.max(np.abs(np.array(d.get("x1", "x2", "v1", "v2", "Fd1", "Fd2"))
                                 - exact))
        finally:
            d.close()

    loose, tight = error(1e-2), error(1e-9)
    assert loose > 100 * tight, (loose, tight)
    assert error(1e-2, rel_tol=1e-9) == pytest.approx(tight, rel=1e-6, abs=1e-15)


def test_get_of_a_non_finite_value_is_not_ok(plant):
    """In Initialization Mode the outputs follow the start values before any check: a
    NaN output is returned with Discard and a message, not with OK."""
    plant.init(k=0.0, x1_0=1e308, x2_0=-1e308)
    msg = _fails(plant, plant.get, "f")
    assert "variable f (value reference 16) = " in msg and "nan is not finite" in msg
    assert plant.get("x1") == [1e308]     # finite values are still OK


def test_get_in_step_mode_never_returns_non_finite_with_ok(plant):
    """Finite inputs whose sum overflows: the derivative is inf; GetReal says Discard."""
    plant.setup()
    plant.set(u=1.7e308, w1=1.7e308)
    msg = _fails(plant, plant.get, "der(v1)")
    assert "variable der(v1) (value reference 52) = inf is not finite" in msg


@pytest.mark.parametrize("version", VERSIONS)
def test_model_exchange_non_finite_states_are_not_ok(version):
    """Found by the fuzz campaign on ConstrainedArm: in Initialization Mode the states
    follow the start values before the model's check (theta = asin(q2_0 / r) is NaN for
    |q2_0| > r); GetContinuousStates returned them with OK."""
    from fmus.build import locate

    d = Driver(locate("ConstrainedArm", version), kind="ME")
    try:
        d.init(r=1.0, q2_0=2.0)
        x = np.zeros(d.md.numberOfContinuousStates)
        get_x = d.fmu.fmi2GetContinuousStates if version == 2 else d.fmu.fmi3GetContinuousStates
        msg = _fails(d, get_x, d.fmu.component,
                     x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), len(x))
        assert "GetContinuousStates: state 0 = " in msg and "is not finite" in msg
    finally:
        d.close()
