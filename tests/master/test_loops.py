"""What must be shown 4: algebraic loops through direct feedthrough."""

import numpy as np
import pytest

from cosim.components.mock import MockComponent
from cosim.components.sources import Expression
from cosim.errors import AlgebraicLoopError, LoopNotConverged
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.loops import LoopSolverOptions

RING = [Connection("p", "y", "q", "u"), Connection("q", "y", "p", "u")]


def ring(a1, b1, a2, b2, solver=True, method="newton", stop=0.05):
    p = MockComponent("p", a=a1, b=b1)
    q = MockComponent("q", a=a2, b=b2)
    ls = LoopSolverOptions(enabled=solver, tolerance=1e-13, max_iterations=20, method=method)
    return Master([p, q], RING, MasterOptions(stop=stop, step=1e-3, loop_solver=ls))


@pytest.mark.parametrize("method", ["newton", "broyden"])
def test_ring_fixed_point(method):
    a1, b1, a2, b2 = 0.5, 1.0, -3.0, 2.0
    r = ring(a1, b1, a2, b2, method=method).run()
    # fixed point of y1 = a1 y2 + b1, y2 = a2 y1 + b2
    y1 = (a1 * b2 + b1) / (1 - a1 * a2)
    y2 = a2 * y1 + b2
    np.testing.assert_allclose(r["p.y"], y1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["q.y"], y2, rtol=0, atol=1e-12)
    # and the loop equations hold at every point
    np.testing.assert_allclose(r["p.y"], a1 * r["q.y"] + b1, rtol=0, atol=1e-12)


def test_three_member_loop_with_fmus(build_test_fmu):
    """Two feedthrough FMUs y = g u + c and a pass-through mock in a ring (three members;
    the mock also passes an unrelated source signal)."""
    path = build_test_fmu("Feedthrough", 2)
    f1 = FMUComponent("f1", path, parameters={"g": 0.5, "c": 0.0})
    f2 = FMUComponent("f2", path, parameters={"g": -0.8, "c": 1.0})
    src = Expression("src", expression="sin(3*t)")
    add = MockComponent("add", inputs=("u1", "u2"), outputs=("y1", "y2"), a=1.0)
    conns = [Connection("src", "y", "add", "u1"), Connection("f2", "y", "add", "u2"),
             Connection("add", "y2", "f1", "u"), Connection("f1", "y", "f2", "u")]
    ls = LoopSolverOptions(enabled=True, tolerance=1e-13)
    m = Master([src, add, f1, f2], conns, MasterOptions(stop=0.5, step=0.01, loop_solver=ls))
    assert ["add", "f1", "f2"] in m.evaluation_order
    r = m.run()
    # f1.y = 0.5 * f2.y ; f2.y = -0.8 f1.y + 1 => f1.y = 0.5 / 1.4
    np.testing.assert_allclose(r["f1.y"], 0.5 / 1.4, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["f2.y"], -0.8 * r["f1.y"] + 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["add.y1"], np.sin(3 * r["time"]), rtol=0, atol=1e-15)


def test_loop_rejected_without_solver_names_members():
    with pytest.raises(AlgebraicLoopError) as exc:
        ring(0.5, 1.0, 2.0, 0.0, solver=False)
    assert exc.value.members == ["p.y", "q.u", "q.y", "p.u", "p.y"]
    assert "p.y -> q.u -> q.y -> p.u -> p.y" in str(exc.value)
    assert "loop_solver" in str(exc.value)


def test_loop_without_solution_stops_with_time_and_residual():
    # y1 = y2 + 1, y2 = y1 + 1: no solution (singular)
    m = ring(1.0, 1.0, 1.0, 1.0)
    with pytest.raises(LoopNotConverged) as exc:
        m.run()
    e = exc.value
    assert e.time == 0.0
    assert e.residual >= 1.0
    assert e.members == ["p.y", "q.u", "q.y", "p.u", "p.y"]
    assert "t = 0" in str(e) and "residual" in str(e)
    assert e.result.status == "failed" and len(e.result.data) == 0


def test_loop_failure_in_diverged_mode_returns_result():
    from dataclasses import replace

    m = ring(1.0, 1.0, 1.0, 1.0)
    m2 = Master(m.components, m.connections, replace(m.options, on_failure="diverged"))
    r = m2.run()
    assert r.status == "diverged" and r.failure_time == 0.0
    assert "did not converge" in r.message


def test_delay_breaks_the_loop():
    from cosim.master.effects import EffectConfig

    p = MockComponent("p", a=0.5, b=1.0)
    q = MockComponent("q", a=1.0, b=0.0)
    conns = [Connection("p", "y", "q", "u"),
             Connection("q", "y", "p", "u", EffectConfig(delay_steps=1))]
    r = Master([p, q], conns, MasterOptions(stop=0.01, step=1e-3)).run()
    # p.y_n = 0.5 * q.y_{n-1} + 1, q.y = p.y; p.u starts at 0
    y = [1.0]
    for _ in range(10):
        y.append(0.5 * y[-1] + 1.0)
    np.testing.assert_array_equal(r["p.y"], y)


class _SwitchingGain(MockComponent):
    """y = g(t)*u + 1 with g = 0.5 before t_s and g = 1 from t_s on (then a ring with
    y = u has no solution)."""

    def __init__(self, name, *, sample_period=None, t_s=0.0):
        super().__init__(name, sample_period=sample_period, a=0.5, b=1.0)
        self.t_s = t_s

    def set_time(self, t):
        self.a = 0.5 if t < self.t_s else 1.0


def test_loop_losing_its_solution_mid_run_keeps_partial_result():
    p = _SwitchingGain("p", t_s=0.0055)
    q = MockComponent("q", a=1.0, b=0.0)
    ls = LoopSolverOptions(enabled=True, tolerance=1e-12)
    m = Master([p, q], RING, MasterOptions(stop=0.02, step=1e-3, loop_solver=ls))
    with pytest.raises(LoopNotConverged) as exc:
        m.run()
    e = exc.value
    assert e.time == 0.006 and e.residual > 0.5
    assert "at t = 0.006" in str(e)
    part = e.result
    np.testing.assert_array_equal(part["time"], np.arange(6) * 1e-3)
    np.testing.assert_allclose(part["p.y"], 2.0, rtol=0, atol=1e-12)  # y = 0.5 y + 1
