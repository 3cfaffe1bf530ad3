"""Breaking an algebraic loop at a named connection (``break_loop = true``): the
connection delivers y(t_n^-), its source's output with the source's inputs still as
held over the previous step (at t0: their start values), through its effects."""

import numpy as np
import pytest

import cosim
from cosim.components.mock import MockComponent
from cosim.errors import AlgebraicLoopError, ConfigError
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.effects import EffectConfig
from cosim.results.recording import RecordOptions

H = 1e-3
A1, B1, A2, B2, START = 0.5, 1.0, -3.0, 2.0, 0.75   # p.y = A1 p.u + B1, q.y = A2 q.u + B2


def broken_ring(ordering="gauss-seidel", effects=None, n=8):
    p = MockComponent("p", a=A1, b=B1, input_start=START)
    q = MockComponent("q", a=A2, b=B2, input_start=-9.0)
    conns = [Connection("p", "y", "q", "u", EffectConfig(**(effects or {})), break_loop=True),
             Connection("q", "y", "p", "u")]
    opts = MasterOptions(stop=n * H, step=H, ordering=ordering,
                         recording=RecordOptions(signals=("p.u", "p.y", "q.u", "q.y")))
    return Master([p, q], conns, opts)


def hand_written_ring(n=8, deliver=lambda x: x):
    """The same loop, written out: at each point p's output with its previous input
    (at t0 its start value) reaches q; q's output reaches p at once."""
    rows = []
    p_u_held = START
    for _ in range(n + 1):
        q_u = deliver(A1 * p_u_held + B1)     # y_p(t_n^-)
        q_y = A2 * q_u + B2
        p_u = q_y
        p_y = A1 * p_u + B1
        rows.append((p_u, p_y, q_u, q_y))
        p_u_held = p_u
    return np.array(rows)


def as_array(r):
    return np.column_stack([r["p.u"], r["p.y"], r["q.u"], r["q.y"]])


def test_break_loop_gives_the_hand_written_lagged_loop():
    m = broken_ring()                     # no loop solver: the break removes the loop
    assert m.evaluation_order == [["q"], ["p"]]   # q.u is no same-instant dependency
    np.testing.assert_array_equal(as_array(m.run()), hand_written_ring())


def test_break_loop_with_effects_on_the_delivered_value():
    eff = {"quantization": 0.5, "saturation": (-3.0, 1.2)}

    def deliver(x):
        return min(max(0.5 * float(np.round(x / 0.5)), -3.0), 1.2)

    np.testing.assert_array_equal(as_array(broken_ring(effects=eff).run()),
                                  hand_written_ring(deliver=deliver))


def test_break_loop_with_a_delay_delays_the_held_value():
    """delay d on a break_loop connection: q.u(t_n) = y_p(t_{n-d}^-), the start value
    of q.u before the first sample arrives."""
    r = broken_ring(effects={"delay_steps": 2}).run()
    rows = []
    p_u_held, line = START, [-9.0, -9.0]
    for n in range(9):
        held = A1 * p_u_held + B1
        q_u = line[n % 2]
        line[n % 2] = held
        q_y = A2 * q_u + B2
        rows.append((q_y, A1 * q_y + B1, q_u, q_y))
        p_u_held = q_y
    np.testing.assert_array_equal(as_array(r), np.array(rows))


def test_break_loop_under_jacobi():
    """Under Jacobi every connection delivers y(t_n^-) (the outputs with the inputs
    held over the step before), so after t0 the broken connection is like the other;
    at t0 it delivers y_p(t0^-) (p with its start value) through the start rounds."""
    r = broken_ring(ordering="jacobi").run()
    held = A1 * START + B1                        # y_p(t0^-)
    p_u, q_u = START, -9.0                        # the start values
    p_y, q_y = A1 * p_u + B1, A2 * q_u + B2
    for _ in range(2):                            # one round per component
        p_u, q_u = q_y, held
        p_y, q_y = A1 * p_u + B1, A2 * q_u + B2
    p_u, q_u = q_y, held                          # the inputs of the first step
    rows = [(p_u, p_y, q_u, q_y)]
    for _ in range(8):
        p_y, q_y = A1 * p_u + B1, A2 * q_u + B2   # with the inputs of the step before
        p_u, q_u = q_y, p_y
        rows.append((p_u, p_y, q_u, q_y))
    np.testing.assert_array_equal(as_array(r), np.array(rows))


def test_break_loop_with_fmus(build_test_fmu):
    """Two Feedthrough FMUs (y = g u + c) in a ring broken at f.y -> g.u: g receives
    f's output computed from f's previous input (at t0: f.u's start value 0)."""
    ft = build_test_fmu("Feedthrough", 2)
    f = FMUComponent("f", ft, parameters={"g": 0.5, "c": 1.0})
    g = FMUComponent("g", ft, parameters={"g": -0.8, "c": 0.25})
    conns = [Connection("f", "y", "g", "u", break_loop=True), Connection("g", "y", "f", "u")]
    r = Master([f, g], conns, MasterOptions(stop=10 * H, step=H)).run()
    f_u, f_y, g_y = 0.0, [], []                       # f.u starts at its start value 0
    for _ in range(11):
        g_out = -0.8 * (0.5 * f_u + 1.0) + 0.25
        f_u = g_out
        f_y.append(0.5 * f_u + 1.0)
        g_y.append(g_out)
    np.testing.assert_allclose(r["g.y"], g_y, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r["f.y"], f_y, rtol=0, atol=1e-15)


def test_loop_error_names_connections_and_both_remedies():
    p, q = MockComponent("p"), MockComponent("q")
    with pytest.raises(AlgebraicLoopError) as info:
        Master([p, q], [Connection("p", "y", "q", "u"), Connection("q", "y", "p", "u")],
               MasterOptions(stop=H, step=H))
    msg = str(info.value)
    assert info.value.connections == ["p.y -> q.u", "q.y -> p.u"]
    assert msg == ("algebraic loop through direct feedthrough: p.y -> q.u -> q.y -> p.u -> "
                   "p.y; its connections: 'p.y -> q.u', 'q.y -> p.u'; either enable "
                   "simulation.loop_solver to solve it, or break it at one of these "
                   "connections with break_loop = true (a one-step lag: that connection "
                   "delivers its source's output computed from the source's previous "
                   "inputs)")


SCENARIO = """
connections = [{{from = "p.y", to = "q.u", break_loop = {value}}}, "q.y -> p.u"]
[simulation]
stop = 0.008
step = 0.001
[components.p]
class = "cosim.components.mock:MockComponent"
parameters = {{a = 0.5, b = 1.0, input_start = 0.75}}
[components.q]
class = "cosim.components.mock:MockComponent"
parameters = {{a = -3.0, b = 2.0, input_start = -9.0}}
[recording]
signals = ["p.u", "p.y", "q.u", "q.y"]
"""


def test_scenario_break_loop(write_scenario):
    sc = cosim.load_scenario(write_scenario(SCENARIO.format(value="true")))
    np.testing.assert_array_equal(as_array(sc.run()), hand_written_ring())
    # false: the loop is back, and rejected without the loop solver
    with pytest.raises(AlgebraicLoopError, match="break_loop = true"):
        cosim.load_scenario(write_scenario(SCENARIO.format(value="false"), "f.toml"))


@pytest.mark.parametrize("value", ['"yes"', "1", "[true]"])
def test_scenario_break_loop_must_be_a_boolean(write_scenario, value):
    path = write_scenario(SCENARIO.format(value=value))
    with pytest.raises(ConfigError) as info:
        cosim.load_scenario(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: connections[0].break_loop: expected true or false (got ")


def test_python_api_break_loop_must_be_a_boolean():
    with pytest.raises(ConfigError, match=r"connections.break_loop: expected true or false "
                                          r"\(got 'yes'\)"):
        Connection("p", "y", "q", "u", break_loop="yes")


def test_break_loop_on_a_state_output_changes_nothing(build_test_fmu):
    """A source without direct feedthrough (LinearODE, y = x): y(t_n^-) is its output
    after its last doStep, which the unbroken connection delivers too."""
    def run(brk):
        ode = FMUComponent("ode", build_test_fmu("LinearODE", 2), parameters={"x0": 1.0})
        f = FMUComponent("f", build_test_fmu("Feedthrough", 2), parameters={"g": -2.0})
        conns = [Connection("ode", "x", "f", "u", break_loop=brk),
                 Connection("f", "y", "ode", "u")]
        m = Master([ode, f], conns, MasterOptions(stop=0.05, step=H))
        return m.run().data, m.result().metadata["connections"]

    (broken, names), (plain, _) = run(True), run(False)
    np.testing.assert_array_equal(broken, plain)
    assert names == ["ode.x -> f.u (break_loop)", "f.y -> ode.u"]
