"""The neutral model API and the shared glue on small test models (tests/fmus/models):
a linear ODE (analytic solution), a time event, a direct feedthrough without states."""

import math
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from fmus.build import build_cached
from fmus_driver import Driver, FMICallException

MODELS = Path(__file__).parent / "models"


@pytest.fixture(scope="module")
def test_fmus(tmp_path_factory):
    return {(name, v): build_cached(MODELS / name, v)
            for name in ("LinearODE", "Step", "Feedthrough", "Blowup") for v in (2, 3)}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", ["LinearODE", "Step", "Feedthrough"])
def test_validate(test_fmus, name, version):
    assert validate_fmu(str(test_fmus[name, version])) == []


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("h", [0.1, 0.0037, 0.25])
def test_linear_ode_lands_on_every_point(test_fmus, version, h):
    """x(t) = u/a + (x0 - u/a) exp(-a t) with u = 1, a = 2, x0 = 1; relative 1e-8
    (FMU rel_tol 1e-10), at t_k = k h, including steps larger than max_step."""
    d = Driver(test_fmus["LinearODE", version])
    try:
        d.setup(u=1.0)
        n = int(round(2.0 / h))
        for k in range(n):
            d.step(k * h, h)
            t = (k + 1) * h
            exact = 0.5 + 0.5 * math.exp(-2.0 * t)
            assert math.isclose(d.get("x")[0], exact, rel_tol=1e-8), t
            # the FMU's clock is exactly tc + h for the tc it was given (no drift)
            assert d.time() == k * h + h
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_time_event_inside_a_step(test_fmus, version):
    """y jumps at t_step = 0.35 inside the step [0.3, 0.4]; x = max(0, t - 0.35) exactly
    (to 1e-12) only if the solver stops at the event."""
    d = Driver(test_fmus["Step", version])
    try:
        d.setup()
        h = 0.1
        for k in range(10):
            d.step(k * h, h)
            t = (k + 1) * h
            y, x = d.get("y", "x")
            assert y == (1.0 if t > 0.35 else 0.0)
            assert abs(x - max(0.0, t - 0.35)) < 1e-12, (t, x)
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_time_event_model_exchange(test_fmus, version):
    res = fmpy.simulate_fmu(str(test_fmus["Step", version]), fmi_type="ModelExchange",
                            stop_time=1.0, output_interval=0.1)
    assert 0.35 in res["time"]
    assert abs(res["x"][-1] - 0.65) < 1e-9


@pytest.mark.parametrize("version", [2, 3])
def test_feedthrough_without_states(test_fmus, version):
    d = Driver(test_fmus["Feedthrough", version])
    try:
        d.setup()
        d.set(u=2.0)
        assert d.get("y") == [6.0]          # direct feedthrough before any step
        d.step(0.0, 0.5)
        d.set(g=-1.5)                       # tunable during the simulation
        assert d.get("y") == [-3.0]
        with pytest.raises(FMICallException):
            d.set(g=0.0)                    # rejected by model_check, value not taken
        assert "invalid parameter: g = 0: expected g != 0" in d.messages()
        assert d.get("g", "y") == [-1.5, -3.0]
        d.step(0.5, 0.5)
        assert d.time() == 1.0
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_non_finite_derivative_is_an_error_not_a_crash(test_fmus, version):
    """x = (2/3)(1 - (1 - t)^1.5) until t = 1; beyond, sqrt(1 - t) is NaN: doStep
    returns Error with a message, and the outputs keep the last finite state."""
    d = Driver(test_fmus["Blowup", version])
    try:
        d.setup()
        d.step(0.0, 0.5)
        assert math.isclose(d.get("x")[0], (2 / 3) * (1 - 0.5 ** 1.5), rel_tol=1e-6)
        with pytest.raises(FMICallException):
            d.step(0.5, 1.0)
        assert "DoStep: the derivatives are not finite after t = " in d.messages()
        assert math.isfinite(d.get("x")[0])
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_state_saved_before_an_error_restores_the_instance(test_fmus, version):
    """FMI 2.0, 2.1.3 (and FMI 3.0): after a call returned Error, the simulation can be
    restarted from an FMU state saved before; the restored instance steps again and
    x(0.9) = (2/3)(1 - 0.1^1.5) (relative 1e-6)."""
    d = Driver(test_fmus["Blowup", version])
    try:
        d.setup()
        d.step(0.0, 0.5)
        state = d.get_state()
        with pytest.raises(FMICallException):
            d.step(0.5, 1.0)
        d.set_state(state)
        assert d.time() == 0.5
        d.step(0.5, 0.4)
        assert math.isclose(d.get("x")[0], (2 / 3) * (1 - 0.1 ** 1.5), rel_tol=1e-6)
        d.free_state(state)
    finally:
        d.close()
