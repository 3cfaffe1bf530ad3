"""Each scenario mistake is one clear message naming the file, the key and the value;
``cosim run`` exits with code 2 and prints no traceback."""

import pytest

from cosim import load_scenario
from cosim.cli import main
from cosim.errors import AlgebraicLoopError, ConfigError

BASE = {
    "connections": '["src.y -> m.u"]',
    "simulation": "stop = 0.01\nstep = 0.001",
    "src": 'source = "constant"\nvalue = 2.0',
    "m": 'class = "cosim.components.mock:MockComponent"\nparameters = { a = 2.0 }',
    "extra": "",
}


def scenario(**changes):
    p = {**BASE, **changes}
    return (f"connections = {p['connections']}\n{p['extra']}\n"
            f"[simulation]\n{p['simulation']}\n"
            f"[components.src]\n{p['src']}\n[components.m]\n{p['m']}\n")


CASES = [
    # (id, changes, expected key, expected value repr, words in the message)
    ("unknown top-level key", {"extra": "colour = 3"}, "colour", "3", ["unknown key 'colour'"]),
    ("unknown simulation key", {"simulation": "stop = 0.01\nstep = 0.001\nstpe = 1"},
     "simulation.stpe", "1", ["unknown key 'stpe'", "expected one of"]),
    ("unknown component key", {"m": 'class = "cosim.components.mock:MockComponent"\nperiod = 0.1'},
     "components.m.period", "0.1", ["unknown key 'period'"]),
    ("wrong type", {"simulation": 'stop = "ten"\nstep = 0.001'}, "simulation.stop", "'ten'",
     ["expected a number"]),
    ("unknown component", {"connections": '["src.y -> ctrl.u"]'}, "connections[0]",
     "'src.y -> ctrl.u'", ["unknown component 'ctrl'"]),
    ("unknown variable", {"connections": '["src.y -> m.x"]'}, "connections[0]",
     "'src.y -> m.x'", ["no input 'x'", "its inputs: u"]),
    ("unknown output", {"connections": '["src.z -> m.u"]'}, "connections[0]",
     "'src.z -> m.u'", ["no output 'z'"]),
    ("input connected twice", {"connections": '["src.y -> m.u", "m.y -> m.u"]'},
     "connections[1]", "'m.y -> m.u'", ["connected twice"]),
    ("non-divisible period",
     {"m": 'class = "cosim.components.mock:MockComponent"\nsample_period = 0.0025'},
     "components.m.sample_period", "0.0025", ["not a whole multiple", "0.001"]),
    ("stop <= start", {"simulation": "start = 1.0\nstop = 1.0\nstep = 0.001"},
     "simulation.stop", "1.0", ["stop must be greater than start"]),
    ("bad expression", {"src": 'source = "expression"\nexpression = "__import__(\'os\')"'},
     "components.src.expression", None, ["not allowed"]),
    ("unknown parameter", {"m": 'class = "cosim.components.mock:MockComponent"\nparameters = {gain=1}'},
     "components.m.parameters", None, ["unexpected keyword argument 'gain'"]),
    ("unknown class", {"m": 'class = "nowhere.module:Thing"'}, "components.m.class",
     "'nowhere.module:Thing'", ["cannot import module 'nowhere.module'"]),
    ("unknown recorded signal", {"extra": '[recording]\nsignals = ["m.q"]'},
     "recording.signals", "'m.q'", ["unknown signal"]),
    ("signal recorded twice", {"extra": '[recording]\nsignals = ["m.y", "src.y", "m.y"]'},
     "recording.signals", "'m.y'", ["signal recorded twice"]),
    ("plotted signal not recorded",
     {"extra": '[recording]\nsignals = ["m.y"]\n[[plots]]\nfile = "p.png"\nsignals = ["src.y"]'},
     "plots[0]", "'src.y'", ["not recorded"]),
    ("missing step", {"simulation": "stop = 1.0"}, "simulation.step", None, ["missing key"]),
]
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_scenario_mistake(tmp_path, capsys, case):
    _, changes, key, value, words = case
    path = tmp_path / "bad.toml"
    path.write_text(scenario(**changes))
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    e = exc.value
    msg = str(e)
    assert e.file == str(path) and msg.startswith(f"{path}: {key}: ")
    assert e.key == key
    if value is not None:
        assert f"(got {value})" in msg
    for w in words:
        assert w in msg
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosim: error: ") and err.count("\n") == 1
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_unconnected_input_without_start_value(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario(connections="[]",
                             m='class = "tests_master_nostart:NoStartMock"'))
    # a component whose input has no start value: defined in a module written here
    (tmp_path / "tests_master_nostart.py").write_text(
        "from cosim.components.mock import MockComponent\n"
        "class NoStartMock(MockComponent):\n"
        "    def __init__(self, name, **kw):\n"
        "        super().__init__(name, **kw)\n"
        "        self.input_start = {}\n")
    import sys

    sys.path.insert(0, str(tmp_path))
    try:
        with pytest.raises(ConfigError) as exc:
            load_scenario(path)
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("tests_master_nostart", None)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: components.m: input m.u is not connected and has no start")
    assert "components.m.start.u" in msg and "(got 'm.u')" in msg


def test_toml_syntax_error(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[simulation\nstop = 1")
    with pytest.raises(ConfigError, match=r"s\.toml: invalid TOML"):
        load_scenario(path)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_bad_override_names_key(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario())
    with pytest.raises(ConfigError) as exc:
        load_scenario(path, {"components.ctlr.sample_period": 0.002})
    assert "there is no table 'components.ctlr'" in str(exc.value)
    with pytest.raises(ConfigError, match="simulation.stop: expected a number"):
        load_scenario(path, {"simulation.stop": "x"})
    assert main(["run", str(path), "--set", "simulation.step=-1"]) == 2
    assert "simulation.step: expected a number > 0 (got -1)" in capsys.readouterr().err


def test_algebraic_loop_in_scenario_is_a_user_error(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(scenario(connections='["m.y -> m.u"]'))
    with pytest.raises(AlgebraicLoopError, match=r"s\.toml: algebraic loop .*m\.y -> m\.u"):
        load_scenario(path)
    assert main(["run", str(path)]) == 2
