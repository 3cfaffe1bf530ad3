"""Model Exchange FMUs wrapped with a scipy integrator (events: also tests/conformance)."""

import numpy as np
import pytest

import cosim
from cosim.components.sources import Step
from cosim.errors import ConfigError, StepFailed
from cosim.fmi.fmu_me import MEComponent
from cosim.master import Connection, Master, MasterOptions

A, B, X0 = 2.0, 0.7, 0.5


def exact(t, t_s=0.3, u0=-1.0, u1=2.0):
    """x' = -a x + b u with u = u0 for t < t_s, u1 after (the step is on the grid)."""
    def piece(x_start, u, tau):
        xs = B * u / A
        return xs + (x_start - xs) * np.exp(-A * tau)
    x_s = piece(X0, u0, t_s)
    return np.where(t < t_s, piece(X0, u0, t), piece(x_s, u1, t - t_s))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_linear_ode_model_exchange_matches_analytic(build_test_fmu, fmi_version):
    plant = MEComponent("plant", build_test_fmu("LinearODE", fmi_version),
                        parameters={"a": A, "b": B, "x0": X0},
                        integrator={"method": "DOP853", "rtol": 1e-10, "atol": 1e-12})
    src = Step("src", time=0.3, initial=-1.0, final=2.0)
    r = Master([src, plant], [Connection("src", "y", "plant", "u")],
               MasterOptions(stop=1.0, step=0.01)).run()
    np.testing.assert_allclose(r["plant.x"], exact(r["time"]), rtol=0, atol=1e-9)


def test_model_exchange_from_scenario_and_rollback(build_test_fmu, write_scenario):
    path = write_scenario(f"""
connections = ["src.y -> plant.u"]
[simulation]
stop = 1.0
step = 0.01
[components.src]
source = "step"
time = 0.3
initial = -1.0
final = 2.0
[components.plant]
fmu = "{build_test_fmu('LinearODE', 2)}"
interface = "model-exchange"
integrator = {{method = "RK45", rtol = 1e-9, atol = 1e-12}}
parameters = {{a = {A}, b = {B}, x0 = {X0}}}
""")
    s = cosim.load_scenario(path)
    r = s.run()
    np.testing.assert_allclose(r["plant.x"], exact(r["time"]), rtol=0, atol=1e-8)
    assert r.metadata["components"]["plant"]["interface"] == "model-exchange"
    # rollback: state saved after one step reproduces the next step exactly
    plant = s.build_master().components[1]
    plant.setup(0.0)
    try:
        plant.set_inputs(np.array([1.0]))
        plant.step(0.0, 0.1)
        saved, x1 = plant.get_state(), plant.evaluate()
        plant.step(0.1, 0.1)
        x2 = plant.evaluate()
        plant.set_state(saved)
        np.testing.assert_array_equal(plant.evaluate(), x1)
        plant.step(0.1, 0.1)
        np.testing.assert_array_equal(plant.evaluate(), x2)
    finally:
        plant.terminate()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_time_event_model_matches_analytic(build_test_fmu, fmi_version):
    """A time event between communication points (it was refused: 'announces a time
    event'): y steps 0 -> 1 at t_step = 0.5 and x integrates it, x = max(0, t - 0.5)."""
    plant = MEComponent("plant", build_test_fmu("TimeEvent", fmi_version),
                        integrator={"rtol": 1e-10, "atol": 1e-12})
    r = Master([plant], [], MasterOptions(stop=0.99, step=0.03)).run()
    t = r["time"]
    np.testing.assert_array_equal(r["plant.y"], (t >= 0.5).astype(float))
    np.testing.assert_allclose(r["plant.x"], np.maximum(0.0, t - 0.5), rtol=0, atol=1e-12)


def test_event_indicators_are_accepted():
    """A model with event indicators builds (it was refused: 'the Model Exchange wrapper
    supports models without events'); tests/conformance compares its runs."""
    from fmus.build import locate

    plant = MEComponent("plant", locate("TwoMassContact", 2))
    assert plant._nz == 2


@pytest.mark.parametrize("method,call", [("RK45", "solve_ivp (RK45)"), ("CVode", "CVode")])
def test_non_finite_derivatives_stop_the_run(build_test_fmu, method, call):
    """Derivatives NaN from t_fail = 0.0105 on (GetDerivatives returns Discard): the
    integrator shrinks its steps towards t_fail and gives up (CVode after its 5000
    steps of one call); the step from 0.01 fails, the points before are kept."""
    plant = MEComponent("plant", build_test_fmu("StepError", 2), parameters={"t_fail": 0.0105},
                        integrator={"method": method})
    src = Step("src", final=1.0)
    with pytest.raises(StepFailed) as exc:
        Master([src, plant], [Connection("src", "y", "plant", "u")],
               MasterOptions(stop=0.02, step=1e-3)).run()
    e = exc.value
    assert (e.component, e.time, e.status) == ("plant", 0.01, "integration failed")
    assert e.call == call
    np.testing.assert_array_equal(e.result["time"], np.arange(11) * 1e-3)


def test_bad_integrator_option(build_test_fmu):
    with pytest.raises(ConfigError) as info:
        MEComponent("p", build_test_fmu("LinearODE", 2), integrator={"method": "Euler"})
    assert str(info.value) == ('components.p.integrator.method: expected one of "CVode", '
                               '"BDF", "Radau", "LSODA", "RK45", "DOP853", "RK23" '
                               '(got \'Euler\')')
    with pytest.raises(ConfigError) as info:
        MEComponent("p", build_test_fmu("LinearODE", 2), integrator={"order": 2})
    assert str(info.value) == ("components.p.integrator.order: unknown key 'order'; expected "
                               "one of: method, rtol, atol, max_step (got 2)")


def test_event_iteration_that_never_settles_is_an_error(build_test_fmu):
    """An FMU that keeps asking for another discrete-state update stops the setup after
    100 updates (it went on silently with unsettled discrete states)."""
    class _Restless:
        calls = 0

        def newDiscreteStates(self):
            self.calls += 1
            return True, False, False, False, False, 0.0

    plant = MEComponent("plant", build_test_fmu("LinearODE", 2))
    plant._fmu = _Restless()
    with pytest.raises(StepFailed) as exc:
        plant._event_iteration(0.0)
    assert (exc.value.status, exc.value.call) == ("discrete states never settled",
                                                  "event iteration")
    assert plant._fmu.calls == 100
