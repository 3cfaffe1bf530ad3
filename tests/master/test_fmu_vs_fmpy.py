"""What must be shown 1: the master runs FMI 2.0 and 3.0 Co-Simulation FMUs exactly as
fmpy.simulate_fmu does (same communication points, same input), to 1e-12; and the
result agrees with an independent scipy solution of the model's ODE."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

from cosim.components.sources import Table
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions

# input table shared by both simulators: linear pieces and a step change at t = 0.3
T_TAB = [0.0, 0.3, 0.3, 1.0, 2.0]
U_TAB = [0.0, 1.5, -1.0, 2.0, 2.0]
PARAMS = {"a": 2.0, "b": 0.7, "x0": 0.5}
H = 0.01
STOP = 2.0


def run_master(path):
    plant = FMUComponent("plant", path, parameters=PARAMS)
    src = Table("src", time=T_TAB, values=U_TAB, interpolation="linear")
    opts = MasterOptions(start=0.0, stop=STOP, step=H)
    return Master([plant, src], [Connection("src", "y", "plant", "u")], opts).run()


def run_fmpy(path):
    signals = np.array(list(zip(T_TAB, U_TAB, strict=True)), dtype=[("time", float), ("u", float)])
    return simulate_fmu(str(path), start_time=0.0, stop_time=STOP, output_interval=H,
                        input=signals, start_values=PARAMS, fmi_type="CoSimulation",
                        output=["x"])


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_linear_ode_matches_fmpy(build_test_fmu, fmi_version):
    path = build_test_fmu("LinearODE", fmi_version)
    ours, ref = run_master(path), run_fmpy(path)
    assert len(ours.data) == len(ref) == round(STOP / H) + 1
    np.testing.assert_allclose(ours["time"], ref["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours["plant.x"], ref["x"], rtol=0, atol=1e-12)
    # the input really varied (the comparison is not trivial)
    assert np.ptp(ours["src.y"]) > 2.0


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_linear_ode_matches_scipy(build_test_fmu, fmi_version):
    """Independent reference: the ODE with the input held over each step (ZOH of the
    sampled table), integrated by solve_ivp step by step."""
    ours = run_master(build_test_fmu("LinearODE", fmi_version))
    a, b, x = PARAMS["a"], PARAMS["b"], PARAMS["x0"]
    t = ours["time"]
    ref = [x]
    for k in range(len(t) - 1):
        u_k = np.interp(t[k], [0.0, 0.3], [0.0, 1.5]) if t[k] < 0.3 - 1e-12 else \
            np.interp(t[k], [0.3, 1.0, 2.0], [-1.0, 2.0, 2.0])
        sol = solve_ivp(lambda _t, y, u_k=u_k: -a * y + b * u_k, (t[k], t[k + 1]), [x],
                        rtol=1e-12, atol=1e-14)
        x = sol.y[0, -1]
        ref.append(x)
    np.testing.assert_allclose(ours["plant.x"], ref, rtol=0, atol=1e-7)  # FMU solver tol 1e-8


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_time_event_fmu_matches_fmpy(build_test_fmu, fmi_version):
    """A time event inside a communication step (t_step = 0.505, H = 0.01)."""
    path = build_test_fmu("TimeEvent", fmi_version)
    params = {"t_step": 0.505}
    plant = FMUComponent("plant", path, parameters=params)
    src = Table("src", time=[0.0, 1.0], values=[0.0, 1.0], interpolation="linear")
    ours = Master([src, plant], [Connection("src", "y", "plant", "u")],
                  MasterOptions(stop=1.0, step=H)).run()
    signals = np.array([(0.0, 0.0), (1.0, 1.0)], dtype=[("time", float), ("u", float)])
    ref = simulate_fmu(str(path), stop_time=1.0, output_interval=H, input=signals,
                       start_values=params, fmi_type="CoSimulation", output=["x", "y"])
    np.testing.assert_allclose(ours["plant.x"], ref["x"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ours["plant.y"], ref["y"])
    # analytic: x(t) = t^2/2 (ZOH of u = t: sum of held values) + (t - 0.505) after the event
    t = ours["time"]
    held = np.array([H * H * (k * (k - 1) / 2) for k in range(len(t))])  # sum_{j<k} (jH) H
    np.testing.assert_allclose(ours["plant.x"], held + np.maximum(t - 0.505, 0.0), atol=1e-8)
