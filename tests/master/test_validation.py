"""The one validation layer (cosim.validation): the exact one-line message of each
mistake, from a scenario file, a sweep file and the options of the Python API; the
same mistake reads the same from a file and from Python; one rule for whole numbers
of steps."""

import doctest
import math

import pytest

import cosim.validation
from cosim import load_scenario
from cosim.errors import ConfigError
from cosim.master import Connection, MasterOptions, decimation_factor
from cosim.master.effects import EffectConfig
from cosim.master.loops import LoopSolverOptions
from cosim.results.recording import RecordOptions
from cosim.study.config import read_sweep_config
from cosim.validation import Checker, closest, whole_multiple

BASE = {"connections": '["src.y -> m.u"]', "simulation": "stop = 0.01\nstep = 0.001",
        "src": 'source = "constant"\nvalue = 2.0', "m": 'class = "cosim.components.mock:MockComponent"',
        "extra": ""}


def scenario_text(**changes):
    p = {**BASE, **changes}
    return (f"connections = {p['connections']}\n{p['extra']}\n[simulation]\n{p['simulation']}\n"
            f"[components.src]\n{p['src']}\n[components.m]\n{p['m']}\n")


SIM = "stop = 0.01\nstep = 0.001\n"
SCENARIO_CASES = [
    ({"simulation": SIM + "stpe = 1"},
     "simulation.stpe: unknown key 'stpe'; expected one of: start, stop, step, ordering, "
     "loop_solver, on_failure, divergence_limit, timeout, compiled; did you mean 'step'? (got 1)"),
    ({"simulation": "stop = 0.01\nstep = -1"}, "simulation.step: expected a number > 0 (got -1)"),
    ({"simulation": 'stop = "ten"\nstep = 0.001'},
     "simulation.stop: expected a number (got 'ten')"),
    ({"simulation": SIM + 'ordering = "seidel"'},
     "simulation.ordering: expected \"gauss-seidel\" or \"jacobi\" (got 'seidel')"),
    ({"simulation": SIM + "loop_solver = {max_iterations = 0}"},
     "simulation.loop_solver.max_iterations: expected an integer >= 1 (got 0)"),
    ({"simulation": SIM + "loop_solver = {enabled = 1}"},
     "simulation.loop_solver.enabled: expected true or false (got 1)"),
    ({"simulation": SIM + "timeout = 0"}, "simulation.timeout: expected a number > 0 (got 0)"),
    ({"simulation": "stop = 0.0105\nstep = 0.001"},
     "simulation.stop: stop - start = 0.0105 s is not a whole number of steps of 0.001 s "
     "(10.5 steps); the run would end at 0.01: use stop = 0.01 or 0.011 (got 0.0105)"),
    ({"simulation": "stop = 0.0005\nstep = 0.001"},
     "simulation.stop: stop - start must be at least one communication step (step = 0.001, "
     "start = 0.0) (got 0.0005)"),
    ({"extra": "[recording]\nevery = 1.5"}, "recording.every: expected an integer >= 1 (got 1.5)"),
    ({"connections": '[{from = "src.y", to = "m.u", noise_std = -1}]'},
     "connections[0].noise_std: expected a number >= 0 (got -1)"),
    ({"connections": '[{from = "src.y", to = "m.u", saturation = [1, -1]}]'},
     "connections[0].saturation: expected [lo, hi] with lo <= hi (got [1, -1])"),
    ({"connections": '[{from = "src.y", to = "m.u", delya = 1}]'},
     "connections[0].delya: unknown key 'delya'; expected one of: from, to, delay, "
     "delay_steps, delay_samples, noise_std, noise_seed, quantization, saturation, "
     "break_loop, convert; did you mean 'delay'? (got 1)"),
    ({"connections": '[{from = "src.y", to = "m.u", delay = 0.0015}]'},
     "connections[0].delay: the delay must be a whole multiple of the communication step "
     "(0.001) (got 0.0015)"),
    ({"m": 'class = "cosim.components.mock:MockComponent"\nsample_period = 0.002\n'
           'computation_delay = true'},
     "components.m.computation_delay: expected an integer >= 0 (got True)"),
    ({"m": 'class = "cosim.components.mock:MockComponent"\nsample_perod = 0.002'},
     "components.m.sample_perod: unknown key 'sample_perod'; expected one of: class, "
     "parameters, sample_period, computation_delay, start, jitter, jitter_seed, timing; did "
     "you mean 'sample_period'? (got 0.002)"),
    ({"m": 'fmu = "TwoMassContact"\nfmi_version = 4'},
     "components.m.fmi_version: expected one of 1, 2, 3 (got 4)"),
    ({"m": 'fmu = "TwoMassContact"\nisolation = "thread"'},
     "components.m.isolation: expected \"none\" or \"process\" (got 'thread')"),
    ({"src": 'source = "sine"\nsample_period = 0'},
     "components.src.sample_period: expected a number > 0 (got 0)"),
    ({"src": 'source = "cosine"'},
     "components.src.source: expected one of \"constant\", \"step\", \"ramp\", \"sine\", "
     "\"table\", \"expression\", \"white_noise\" (got 'cosine')"),
]


@pytest.mark.parametrize("changes, message", SCENARIO_CASES,
                         ids=[m.split(":")[0] for _, m in SCENARIO_CASES])
def test_scenario_message(tmp_path, changes, message):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(**changes))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: {message}"
    assert info.value.file == str(path) and info.value.key == message.split(":")[0]


HEAD = 'runner = "study_pointfns:integrator_loop"\n'
AXIS = '[[axis]]\nkey = "ctrl.sample_period"\nvalues = [0.1, 0.2]\n'
METRIC = '[[metric]]\nname = "iae"\nkind = "iae"\nsignal = "plant.x"\n'
SWEEP_CASES = [
    ("colour = 1\n" + HEAD + AXIS,
     "colour: unknown key 'colour'; expected one of: name, description, base, runner, "
     "combine, save_runs, set, axis, derived, variant, metric, critical, plot, "
     "replicates (got 1)"),
    (HEAD + '[[axis]]\nkey = "h"\nlgo = { start = 1, stop = 2, num = 3 }\n',
     "axis[0].lgo: unknown key 'lgo'; expected one of: key, values, log, linspace, group, "
     "name, labels; did you mean 'log'? (got {'start': 1, 'stop': 2, 'num': 3})"),
    (HEAD + '[[axis]]\nkey = "h"\nlog = { start = 1e-3, stop = 1e-1, num = 2.5 }\n',
     "axis[0].log.num: expected an integer >= 1 (got 2.5)"),
    (HEAD + '[[axis]]\nkey = "h"\nlog = { start = 0.0, stop = 1e-1, num = 2 }\n',
     "axis[0].log.start: expected a number > 0 (got 0.0)"),
    (HEAD + 'combine = "cross"\n' + AXIS, "combine: expected \"product\" or \"zip\" (got 'cross')"),
    (HEAD + AXIS + METRIC + '[critical]\nmetric = "iae"\nbelow = 1.0\nrtol = -1\n',
     "critical.rtol: expected a number > 0 (got -1)"),
    (HEAD + AXIS + METRIC + '[critical]\nmetric = "iae"\nbelow = "x"\n',
     "critical.below: expected a number (got 'x')"),
    (HEAD + 'save_runs = 1\n' + AXIS, "save_runs: expected true or false (got 1)"),
    (HEAD + AXIS + '[[metric]]\nname = ""\nkind = "iae"\nsignal = "x"\n',
     "metric[0].name: expected a non-empty string (got '')"),
]


@pytest.mark.parametrize("text, message", SWEEP_CASES,
                         ids=[m.split(":")[0] for _, m in SWEEP_CASES])
def test_sweep_message(tmp_path, text, message):
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        read_sweep_config(path)
    assert str(info.value) == f"{path}: {message}"


OPTION_CASES = [
    (lambda: MasterOptions(stop=0.0105, step=1e-3),
     "simulation.stop: stop - start = 0.0105 s is not a whole number of steps of 0.001 s "
     "(10.5 steps); the run would end at 0.01: use stop = 0.01 or 0.011 (got 0.0105)"),
    (lambda: MasterOptions(start=0.0003, stop=0.01, step=1e-3),
     "simulation.stop: stop - start = 0.0097 s is not a whole number of steps of 0.001 s "
     "(9.7 steps); the run would end at 0.0093: use stop = 0.0093 or 0.0103 (got 0.01)"),
    (lambda: MasterOptions(step=0), "simulation.step: expected a number > 0 (got 0)"),
    (lambda: MasterOptions(stop=True), "simulation.stop: expected a number (got True)"),
    (lambda: MasterOptions(start=-math.inf), "simulation.start: expected a finite number "
                                             "(got -inf)"),
    (lambda: MasterOptions(ordering="Jacobi"),
     "simulation.ordering: expected \"gauss-seidel\" or \"jacobi\" (got 'Jacobi')"),
    (lambda: MasterOptions(divergence_limit=0.0),
     "simulation.divergence_limit: expected a number > 0 (got 0.0)"),
    (lambda: MasterOptions(loop_solver={"enabled": True}),
     "simulation.loop_solver: expected a LoopSolverOptions (got {'enabled': True})"),
    (lambda: LoopSolverOptions(method="secant"),
     "simulation.loop_solver.method: expected \"newton\" or \"broyden\" (got 'secant')"),
    (lambda: LoopSolverOptions(max_iterations=0),
     "simulation.loop_solver.max_iterations: expected an integer >= 1 (got 0)"),
    (lambda: RecordOptions(every=0), "recording.every: expected an integer >= 1 (got 0)"),
    (lambda: RecordOptions(signals="plant.x"),
     "recording.signals: expected a list of 'component.variable' strings (got 'plant.x')"),
    (lambda: EffectConfig(noise_seed=-1), "EffectConfig.noise_seed: expected an integer >= 0 "
                                          "(got -1)"),
    (lambda: Connection("a", "y", "b", "u", break_loop=1),
     "connections.break_loop: expected true or false (got 1)"),
    (lambda: decimation_factor("c", -1, 1e-3),
     "components.c.sample_period: expected a number > 0 (got -1)"),
    (lambda: decimation_factor("c", 0.0025, 1e-3),
     "components.c.sample_period: the sample period of component 'c' (0.0025) is not a whole "
     "multiple of the communication step (0.001) (got 0.0025)"),
]


@pytest.mark.parametrize("make, message", OPTION_CASES,
                         ids=[m.split(":")[0] + str(i) for i, (_, m) in enumerate(OPTION_CASES)])
def test_python_api_message(make, message):
    with pytest.raises(ConfigError) as info:
        make()
    assert str(info.value) == message and info.value.file is None


def test_an_integer_beyond_the_float_range_is_a_config_error():
    with pytest.raises(ConfigError, match=r"^simulation\.stop: expected a finite number "
                                          r"\(got 1000"):
        MasterOptions(stop=10 ** 400)


@pytest.mark.parametrize("setting, value", [("simulation.step", -1),
                                            ("simulation.ordering", "seidel"),
                                            ("simulation.stop", 0.0105)])
def test_the_same_mistake_reads_the_same_from_a_file_and_from_python(tmp_path, setting,
                                                                     value):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text())
    with pytest.raises(ConfigError) as from_file:
        load_scenario(path, {setting: value})
    with pytest.raises(ConfigError) as from_python:
        MasterOptions(**{"stop": 0.01, "step": 0.001, setting.split(".")[1]: value})
    assert str(from_file.value) == f"{path}: {from_python.value}"


@pytest.mark.parametrize("start, stop, step, n", [
    (0.0, 0.1 + 1e-15, 1e-3, 100),          # rounding of a decimal input: accepted
    (0.0, 1000.0 - 5e-7, 1e-3, 1_000_000),  # within 1e-9 of the span: N is the nearest
    (1e-5, 1.50001, 0.01, 150),             # a start that is not a multiple of the step
    (0.0, 25.0, 25.0 / 7, 7),
])
def test_whole_number_of_steps_is_one_rule(tmp_path, start, stop, step, n):
    """The options accept a span within a relative 1e-9 of N steps, with n_steps = N
    (the nearest, not the floor), as the scenario does and as whole_multiple says."""
    assert whole_multiple(stop - start, step) == n
    assert MasterOptions(start=start, stop=stop, step=step).n_steps == n
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(simulation=f"start = {start!r}\nstop = {stop!r}\n"
                                             f"step = {step!r}"))
    assert load_scenario(path).spec.options.n_steps == n


@pytest.mark.parametrize("x, unit, expected", [
    (0.0105, 1e-3, None), (1.0 + 2e-9, 1.0, None), (1.0 + 5e-10, 1.0, 1),
    (3 * 0.1, 0.1, 3), (0.0, 1e-3, 0), (2e-4, 1e-4, 2), (1.5e-4, 1e-4, None),
])
def test_whole_multiple(x, unit, expected):
    assert whole_multiple(x, unit) == expected


def test_closest_key_hint():
    keys = ("start", "stop", "step", "ordering", "loop_solver")
    assert closest("stpe", keys) == "step"          # a swap of neighbours is one edit
    assert closest("Step", keys) == "step"
    assert closest("loop_solvr", keys) == "loop_solver"
    assert closest("colour", keys) is None          # nothing close: no hint
    assert closest("x", ()) is None


def test_checker_fields_names_the_file_and_the_key():
    c = Checker("f.toml")
    from cosim.validation import Integer, Number
    specs = {"a": Number(positive=True), "n": Integer(minimum=1), "raw": None}
    assert c.fields({"a": 2, "raw": [1]}, specs, "t") == {"a": 2.0, "raw": [1]}
    with pytest.raises(ConfigError) as info:
        c.fields({"a": 1.0}, specs, "t", required=("n",))
    assert str(info.value) == "f.toml: t.n: missing key 'n'"
    with pytest.raises(ConfigError) as info:
        c.fields({"n": 0}, specs, "t")
    assert str(info.value) == "f.toml: t.n: expected an integer >= 1 (got 0)"


KINDS = {"uniform": (("low", "high"), ()), "bernoulli": (("p",), ("on_loss",))}


@pytest.mark.parametrize("table, excluded, message", [
    ({"low": 0}, (), "f.toml: t.kind: missing key 'kind' (one of: uniform, bernoulli)"),
    ({"kind": "normal"}, (), "f.toml: t.kind: expected \"uniform\" or \"bernoulli\" (got 'normal')"),
    ({"kind": "uniform", "low": 0, "hihg": 1}, (),
     "f.toml: t.hihg: unknown key 'hihg'; expected one of: kind, low, high; did you mean "
     "'high'? (got 1)"),
    ({"kind": "uniform", "low": 0}, (), "f.toml: t.high: missing key 'high'"),
    ({"kind": "bernoulli", "p": 0.1, "on_loss": "hold"}, ("on_loss",),
     "f.toml: t.on_loss: unknown key 'on_loss'; expected one of: kind, p (got 'hold')"),
])
def test_checker_tagged_table_names_the_kinds_and_the_keys(table, excluded, message):
    with pytest.raises(ConfigError) as info:
        Checker("f.toml").tagged_table(table, "t", "kind", KINDS, excluded=excluded)
    assert str(info.value) == message


def test_checker_tagged_table_returns_the_table_and_its_kind():
    t = {"kind": "bernoulli", "p": 0.1, "on_loss": "hold"}
    assert Checker().tagged_table(t, "t", "kind", KINDS) == (t, "bernoulli")


@pytest.mark.parametrize("value, message", [
    (1.5, "t.p: expected a probability in [0, 1] (got 1.5)"),
    (-0.0001, "t.p: expected a probability in [0, 1] (got -0.0001)"),
    ("0.5", "t.p: expected a number (got '0.5')"),
])
def test_checker_probability(value, message):
    assert Checker().probability(0, "t.p") == 0.0 and Checker().probability(1, "t.p") == 1.0
    with pytest.raises(ConfigError) as info:
        Checker().probability(value, "t.p")
    assert str(info.value) == message


def test_module_examples():
    assert doctest.testmod(cosim.validation).failed == 0
