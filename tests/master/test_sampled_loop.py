"""A sampled controller without computation delay applies u_k = K(y(t_k)) over
[t_k, t_{k+1}): checked against the exact discretisation of dx/dt = -a x + b u."""

import math

import numpy as np
import pytest

from cosim.components.mock import MockComponent
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.results.recording import RecordOptions

A, B, X0, K = 1.5, 2.0, 1.0, 0.8
H = 1e-3


def closed_loop(path, period, delay=0, ordering="gauss-seidel"):
    plant = FMUComponent("plant", path, parameters={"a": A, "b": B, "x0": X0})
    ctrl = MockComponent("ctrl", sample_period=period, a=-K, b=0.0)  # u = -K x, feedthrough
    opts = MasterOptions(stop=0.3, step=H, ordering=ordering,
                         recording=RecordOptions(signals=("plant.x", "plant.u", "ctrl.y")))
    conns = [Connection("plant", "x", "ctrl", "u"), Connection("ctrl", "y", "plant", "u")]
    return Master([plant, ctrl], conns, opts, computation_delay={"ctrl": delay}).run()


def exact_sampled(t, period, delay=0):
    """x_{k+1} = e^{-aT} x_k + b/a (1 - e^{-aT}) u_k with u_k = -K x_{k-delay}, evaluated
    at the communication points inside each sample."""
    m = round(period / H)
    x_at = np.empty(len(t))
    u_at = np.empty(len(t))
    xk, us = X0, [0.0] * delay
    for n0 in range(0, len(t), m):
        us.append(-K * xk)
        uk = us.pop(0)
        for n in range(n0, min(n0 + m, len(t))):
            tau = t[n] - t[n0]
            x_at[n] = math.exp(-A * tau) * xk + B / A * (1 - math.exp(-A * tau)) * uk
            u_at[n] = uk
        tau = m * H
        xk = math.exp(-A * tau) * xk + B / A * (1 - math.exp(-A * tau)) * uk
    return x_at, u_at


@pytest.mark.parametrize("period,delay", [(H, 0), (5 * H, 0), (5 * H, 1)])
def test_sampled_controller_zero_order_hold(build_test_fmu, period, delay):
    r = closed_loop(build_test_fmu("LinearODE", 2), period, delay)
    x_ref, u_ref = exact_sampled(r["time"], period, delay)
    np.testing.assert_allclose(r["plant.x"], x_ref, rtol=0, atol=1e-7)  # FMU tol 1e-8
    # the input the plant received is exactly the held controller output
    np.testing.assert_array_equal(r["plant.u"], r["ctrl.y"])
    m = round(period / H)
    for n0 in range(0, len(r["time"]) - m, m):  # constant over each sample
        assert np.all(r["plant.u"][n0:n0 + m] == r["plant.u"][n0])
    if delay == 0:  # u_k = K(y(t_k)) exactly, at the sample instant itself
        np.testing.assert_array_equal(r["plant.u"][::m], -K * r["plant.x"][::m])


def test_delayed_controller_output_reaches_feedthrough_plant_at_once(build_test_fmu):
    """The output a delayed controller publishes at t_k is what a feedthrough consumer
    sees at t_k (y = g*u evaluated from the current input, not the previous one)."""
    from cosim.components.sources import Expression

    plant = FMUComponent("plant", build_test_fmu("Feedthrough", 2), parameters={"g": 3.0})
    src = Expression("src", expression="1 + t")
    ctrl = MockComponent("ctrl", sample_period=2 * H, a=2.0, b=0.0)
    conns = [Connection("src", "y", "ctrl", "u"), Connection("ctrl", "y", "plant", "u")]
    for ordering in ("gauss-seidel",):
        r = Master([plant, src, ctrl], conns, MasterOptions(stop=20 * H, step=H,
                                                            ordering=ordering),
                   computation_delay={"ctrl": 1}).run()
        np.testing.assert_array_equal(r["plant.y"], 3.0 * r["ctrl.y"])
        assert r["ctrl.y"][0] == 0.0 and r["ctrl.y"][2] == 2.0 * 1.0
