"""Sources on the whole communication grid (cosim.expressions.expression.evaluate_on_grid,
Source.outputs_on_grid, cosim.master.tables): bit for bit the values of the
evaluation at each point, and the master's results unchanged by the tabulation."""

import math

import numpy as np
import pytest

from cosim.components.mock import MockComponent
from cosim.components.sources import Constant, Expression, Ramp, Sine, Source, Step, Table
from cosim.errors import StepFailed
from cosim.expressions.expression import compile_expression, evaluate_on_grid
from cosim.master import Connection, Master, MasterOptions

H = 1e-3
N = 4000
GRID = 0.0 + np.arange(N + 1) * H          # t_n = t0 + n*H, as the master computes it
OFFSET_GRID = -1.3 + np.arange(N + 1) * 7.3e-4

EXPRESSIONS = [
    "1.5*cos(0.5*t)", "0.2*sin(3*t)", "0.4*sin(t)*exp(-0.2*t)",   # Fig. 6's disturbances
    "3*sin(2*t)+2", "-t**2 + sqrt(abs(t - 1)) / (1 + tanh(t))",
    "exp(t) - tan(t) + sinh(t) - cosh(0.5*t) + atan(t) + log(2 + t) + log10(3 + t)",
    "asin(t/10) + acos(-t/10) + atan2(t, 1 - t) + hypot(t, 3)",
    "max(0, min(1, t - 0.5)) + sign(t - 1) + pi + e",
    "(t >= 1)*2", "(0.5 < t <= 1.5) * 2**70 + (t != 2)", "1 < t < 2 < 3",
    "floor(7*t) // 2 + ceil(t) % 3 + t % 0.3 + t // 0.7", "abs(t + 1)**1.7 - 2**t",
    "t", "0", "7", "2**0.5 * t / 3", "-(-t) + +t - inf*0*(t > 1e9)", "min(t, 1) * 2**60",
    "abs(t - 1) ** 3 + sign(0)",
]


def per_point(text, times):
    f = compile_expression(text)
    return np.array([f(t) for t in times.tolist()])


@pytest.mark.parametrize("times", [GRID, OFFSET_GRID], ids=["grid", "offset-grid"])
@pytest.mark.parametrize("text", EXPRESSIONS)
def test_expression_on_grid_is_bit_identical(text, times):
    expected = per_point(text, times)
    got = evaluate_on_grid(text, times)
    assert got.dtype == np.float64 and got.shape == expected.shape
    # bit for bit, NaN included (inf*0 is NaN at every point of one expression)
    np.testing.assert_array_equal(got.view(np.int64), expected.view(np.int64))


def test_numpy_transcendentals_are_not_used_where_they_differ():
    """Why the functions are math's per element: numpy's exp may differ from the C
    library's in the last bit (it does on AVX-512 machines); evaluate_on_grid does
    not, whatever numpy does on this machine."""
    t = np.arange(200001) * 1e-4
    ours = evaluate_on_grid("exp(-0.2*t)", t)
    np.testing.assert_array_equal(ours, [math.exp(-0.2 * x) for x in t.tolist()])


@pytest.mark.parametrize("text", ["1/(t - 0.5)", "log(1 - t)", "sqrt(2 - t)",
                                  "acos(t)", "exp(1000*t)**2", "t % (t > 10)"])
def test_expression_raising_somewhere_is_evaluated_point_by_point(text):
    times = np.arange(4001) * 1e-3                  # up to 4: every one fails somewhere
    f = compile_expression(text)
    with pytest.raises((ArithmeticError, ValueError, TypeError)):
        [f(t) for t in times.tolist()]
    assert evaluate_on_grid(text, times) is None


def source_per_point(src, times):
    src.setup(float(times[0]))
    rows = []
    for t in times.tolist():
        src.set_time(t)
        rows.append(src.evaluate())
    return np.array(rows)


@pytest.mark.parametrize("make", [
    lambda: Constant("c", value=-2.5),
    lambda: Step("s", time=0.75, initial=-1, final=3),
    lambda: Ramp("r", slope=2, start_time=0.5, stop_time=1.5, offset=1),
    lambda: Sine("w", amplitude=2, frequency=0.5, phase=0.1, offset=1),
    lambda: Table("tab", time=[0, 1, 1, 2.5], values=[0, 2, -1, 4]),
    lambda: Expression("x", expression="0.4*sin(t)*exp(-0.2*t)"),
], ids=["constant", "step", "ramp", "sine", "table", "expression"])
def test_sources_on_grid_are_bit_identical(make):
    src = make()
    expected = source_per_point(src, OFFSET_GRID)
    got = make().outputs_on_grid(OFFSET_GRID)
    assert got.shape == (N + 1, 1)
    np.testing.assert_array_equal(got.view(np.int64), expected.view(np.int64))


# ----------------------------------------------------------------- in the master
def fig6_like(tabulate, monkeypatch, ordering="gauss-seidel"):
    """Three disturbance sources (one of them sampled with jitter) into a mock chain."""
    if not tabulate:
        monkeypatch.setattr(Source, "outputs_on_grid", lambda self, times: None)
        for cls in (Constant, Step, Sine, Expression):
            monkeypatch.setattr(cls, "outputs_on_grid", lambda self, times: None)
    w1 = Expression("w1", expression="1.5*cos(0.5*t)")
    w2 = Sine("w2", amplitude=0.2, frequency=3 / (2 * math.pi))
    w3 = Expression("w3", expression="0.4*sin(t)*exp(-0.2*t)", sample_period=5 * H)
    add = MockComponent("add", inputs=("a", "b", "c"), outputs=("x", "y", "z"), a=2.0)
    slow = MockComponent("slow", sample_period=4 * H, feedthrough=False)
    conns = [Connection("w1", "y", "add", "a"), Connection("w2", "y", "add", "b"),
             Connection("w3", "y", "add", "c"), Connection("add", "z", "slow", "u")]
    return Master([w1, add, w2, w3, slow], conns,
                  MasterOptions(stop=0.3, step=H, ordering=ordering), jitter={"w3": (2, 5)})


@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi"])
def test_master_results_are_unchanged_by_the_tables(monkeypatch, ordering):
    m = fig6_like(True, monkeypatch, ordering)
    tabulated = m.run()
    assert m._stepper.tables.tabulated == {0, 2, 3}           # the three sources
    with monkeypatch.context() as mp:
        m2 = fig6_like(False, mp, ordering)
        plain = m2.run()
        assert not m2._stepper.tables.tabulated
    assert tabulated.names == plain.names
    for name in tabulated.names:
        np.testing.assert_array_equal(tabulated[name], plain[name])


def test_tabulated_run_rolls_back_bit_for_bit(monkeypatch):
    whole = fig6_like(True, monkeypatch).run()
    m = fig6_like(True, monkeypatch)
    m.initialize()
    m.advance(100)
    snap = m.snapshot()
    m.advance(50)
    m.restore(snap)
    m.advance()
    for name in whole.names:
        np.testing.assert_array_equal(m.result()[name], whole[name])


def test_a_source_failing_mid_run_still_fails_at_its_point():
    src = Expression("src", expression="log(0.0045 - t)")
    b = MockComponent("b")
    with pytest.raises(StepFailed) as info:
        Master([src, b], [Connection("src", "y", "b", "u")],
               MasterOptions(stop=0.01, step=H)).run()
    e = info.value
    assert (e.component, e.call, e.status, e.time) == ("src", "evaluate", "ValueError", 0.005)
    assert len(e.result.data) == 5


def test_a_long_run_is_not_tabulated():
    """Above MAX_TABLE_VALUES points a source is evaluated point by point (no grid is
    allocated: a 1e10-point run must not ask for 80 GB)."""
    from cosim.master.tables import MAX_TABLE_VALUES, SourceTables

    src, b = Expression("src", expression="sin(t)"), MockComponent("b")
    m = Master([src, b], [Connection("src", "y", "b", "u")],
               MasterOptions(stop=1e10, step=1.0))
    assert m.options.n_steps + 1 > MAX_TABLE_VALUES
    assert SourceTables(m.components, m._plan, m.options).tabulated == frozenset()
