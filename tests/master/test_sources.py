"""Sources and safe expressions of t."""

import doctest
import math

import numpy as np
import pytest

from cosim.components import sources
from cosim.components.sources import Constant, Expression, Ramp, Sine, Step, Table
from cosim.errors import ConfigError
from cosim.expressions import expression
from cosim.expressions.expression import compile_expression
from cosim.scenario import overrides, schema


def values(src, times):
    src.setup(times[0])
    out = []
    for t in times:
        src.set_time(t)
        out.append(src.evaluate()[0])
    return np.array(out)


T = np.linspace(0.0, 2.0, 41)


def test_basic_sources():
    np.testing.assert_array_equal(values(Constant("c", value=2.5), T), 2.5)
    np.testing.assert_array_equal(values(Step("s", time=0.5, initial=-1, final=3), T),
                                  np.where(T >= 0.5, 3.0, -1.0))
    np.testing.assert_allclose(values(Ramp("r", slope=2, start_time=0.5, stop_time=1.5,
                                           offset=1), T),
                               1 + 2 * np.clip(T - 0.5, 0.0, 1.0), atol=1e-15)
    np.testing.assert_allclose(values(Sine("w", amplitude=2, frequency=0.5, phase=0.1,
                                           offset=1), T),
                               1 + 2 * np.sin(2 * np.pi * 0.5 * T + 0.1), atol=1e-15)


@pytest.mark.parametrize("text,f", [
    ("1.5*cos(0.5*t)", lambda t: 1.5 * math.cos(0.5 * t)),
    ("0.4*sin(t)*exp(-0.2*t)", lambda t: 0.4 * math.sin(t) * math.exp(-0.2 * t)),
    ("3*sin(2*t)+2", lambda t: 3 * math.sin(2 * t) + 2),
    ("-t**2 + sqrt(abs(t - 1)) / (1 + tanh(t))", lambda t: -t**2 + math.sqrt(abs(t - 1))
     / (1 + math.tanh(t))),
    ("max(0, min(1, t - 0.5)) + sign(t - 1) + pi + e", lambda t: max(0, min(1, t - 0.5))
     + float(np.sign(t - 1)) + math.pi + math.e),
    ("(t >= 1)*2", lambda t: 2.0 if t >= 1 else 0.0),
])
def test_expressions(text, f):
    np.testing.assert_allclose(values(Expression("x", expression=text), T),
                               [f(t) for t in T], rtol=0, atol=1e-14)


@pytest.mark.parametrize("text,what", [
    ("__import__('os').system('true')", "'Attribute'"),
    ("__import__('os')", "the name '__import__'"),
    ("exp(t)(1)", "this call"),
    ("t.real", "'Attribute'"),
    ("(lambda: 1)()", "'Lambda'"),
    ("[t for t in range(3)]", "'ListComp'"),
    ("x + 1", "the name 'x'"),
    ("'a'", "the constant 'a'"),
    ("sin", "used without a call"),
    ("sin(t, key=1)", "'keyword'"),
    ("1 +", "is not valid"),
])
def test_expression_whitelist(text, what):
    with pytest.raises(ConfigError) as exc:
        compile_expression(text, key="components.src.expression", file="s.toml")
    msg = str(exc.value)
    assert msg.startswith("s.toml: components.src.expression: expression")
    assert repr(text) in msg and what in msg


def test_table_hold_linear_and_step_change(tmp_path):
    csv = tmp_path / "u.csv"
    csv.write_text('"time","u","w"\n0,0,10\n1,2,20\n1,-1,30\n3,3,30\n')
    lin = Table("tab", file=str(csv), interpolation="linear")
    hold = Table("tab", file=str(csv), interpolation="hold")
    assert lin.output_names == ("u", "w")
    t = [-1.0, 0.0, 0.5, 0.999, 1.0, 2.0, 3.0, 4.0]
    lin.setup(0.0)
    hold.setup(0.0)
    got_l, got_h = [], []
    for ti in t:
        lin.set_time(ti)
        hold.set_time(ti)
        got_l.append(lin.evaluate())
        got_h.append(hold.evaluate())
    np.testing.assert_allclose(np.array(got_l)[:, 0], [0, 0, 1, 1.998, -1, 1, 3, 3], atol=1e-12)
    np.testing.assert_allclose(np.array(got_l)[:, 1], [10, 10, 15, 19.99, 30, 30, 30, 30],
                               atol=1e-12)
    np.testing.assert_array_equal(np.array(got_h)[:, 0], [0, 0, 0, 0, -1, -1, 3, 3])


def test_table_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,u\n0,1\n1,x\n")
    with pytest.raises(ConfigError, match="tab.file: non-numeric table entry"):
        Table("tab", file=str(bad))
    with pytest.raises(ConfigError, match="non-decreasing"):
        Table("tab", time=[0, 2, 1], values=[0, 1, 2])
    with pytest.raises(ConfigError, match="cannot read table"):
        Table("tab", file=str(tmp_path / "missing.csv"))
    with pytest.raises(ConfigError, match='interpolation must be "hold" or "linear"'):
        Table("tab", time=[0], values=[1], interpolation="cubic")


def test_sources_pickle():
    import pickle

    e = pickle.loads(pickle.dumps(Expression("x", expression="2*t")))
    e.setup(0.0)
    e.set_time(1.5)
    assert e.evaluate()[0] == 3.0


@pytest.mark.parametrize("module", [expression, sources, overrides, schema])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{module.__name__} has no docstring examples"
    assert result.failed == 0


def test_a_source_signal_info_follows_its_options_and_an_assigned_one_replaces_it():
    """signal_info is derived from unit / quantity; assigned (as on any Component) it
    is the one the figures use (cosim.components.signals)."""
    from cosim.components.signals import SignalInfo, component_signal_info

    src = Ramp("r", slope=2.0, unit="m", quantity="position")
    assert dict(src.signal_info) == {"y": {"quantity": "position", "symbol": "y", "unit": "m"}}
    src.unit = "mm"  # derived when read
    assert src.signal_info["y"] == {"quantity": "position", "symbol": "y", "unit": "mm"}
    src.signal_info = {"y": {"quantity": "reference", "symbol": "r", "unit": "rad"}}
    assert component_signal_info(src) == {"y": SignalInfo("reference", "r", "rad")}
    assert component_signal_info(Ramp("r2", slope=1.0))["y"].unit == ""
