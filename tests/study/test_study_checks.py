"""Sweeps fail loudly (docs/study.md, "Mistakes and failed points").

A mistake in a sweep (a mistyped axis key, a metric on a signal that is not recorded,
an override value of the wrong type at some point) is one line and exit code 2 before
any point runs: nothing is computed, no output folder is made.  A sweep whose points
all fail exits with code 1; the summary line says how many failed and why.
"""

import shutil
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.errors import ConfigError
from cosim.study import Sweep, load_sweep, read_sweep_config
from cosim.study.adapter import ScenarioRunner, load_base_scenario
from cosim.study.check import check_sweep
from cosim.study.reasons import MAX_CHARS, failure_text, frequent_reasons

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
STEP_ERROR = HERE.parent / "master" / "models" / "StepError"

SWEEP = """
base = "loop_scenario.toml"
set = {{ "components.plant.parameters.counter" = "{counter}" }}
[[axis]]
key = "components.ctrl.sample_period"
values = {periods}
[[axis]]
key = "{delay_key}"
values = [0, 1]
[derived]
"simulation.step" = "${{components.ctrl.sample_period}}"
[[variant]]
name = "k2"
[[variant]]
name = "k3"
set = {{ "components.ctrl.parameters.gain" = 3.0{k3_extra} }}
[[metric]]
name = "iae"
kind = "iae"
signal = "{signal}"
reference = {reference}
"""


@pytest.fixture
def sweep_file(tmp_path):
    """``sweep_file(**fields) -> (path, counter)``: a sweep of loop_scenario.toml whose
    plant appends a line to ``counter`` each time a run starts."""
    shutil.copy(HERE / "loop_scenario.toml", tmp_path / "loop_scenario.toml")
    counter = tmp_path / "runs_started.txt"

    def make(periods="[0.01, 0.05, 0.1]", delay_key="components.ctrl.computation_delay",
             signal="plant.x", reference="1.0", k3_extra=""):
        path = tmp_path / "sweep.toml"
        path.write_text(SWEEP.format(counter=counter, periods=periods, delay_key=delay_key,
                                     signal=signal, reference=reference, k3_extra=k3_extra))
        return path, counter

    return make


def _refused(path, counter, capsys, tmp_path):
    """Run ``cosim sweep path``: exit 2, one line, nothing run or written; the line."""
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err and captured.out == ""
    assert not counter.exists()  # no point started
    assert not out.exists()      # no summary.csv, no store
    with pytest.raises(ConfigError) as exc:  # the Python API: the same error
        load_sweep(path)
    assert lines[0] == f"cosim: error: {exc.value}"
    return lines[0]


def test_typo_in_an_axis_key(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(delay_key="components.ctrl.computation_dely")
    line = _refused(path, counter, capsys, tmp_path)
    assert line == (
        f"cosim: error: {path}: axis[1].key: rejected by the base scenario "
        "loop_scenario.toml: components.ctrl.computation_dely: unknown key "
        "'computation_dely'; expected one of: class, parameters, sample_period, "
        "computation_delay, start, jitter, jitter_seed, timing; did you mean 'computation_delay'? "
        "(got 'components.ctrl.computation_dely')")


def test_typo_in_a_table_of_an_axis_key(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(delay_key="components.ctlr.computation_delay")
    line = _refused(path, counter, capsys, tmp_path)
    assert f"{path}: axis[1].key: rejected by the base scenario loop_scenario.toml: " in line
    assert line.endswith("(got 'components.ctlr.computation_delay')")


def test_typo_in_a_parameter_of_a_python_component(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(delay_key="components.ctrl.parameters.gian")
    line = _refused(path, counter, capsys, tmp_path)
    assert line == (
        f"cosim: error: {path}: axis[1].key: rejected by the base scenario "
        "loop_scenario.toml: components.ctrl.parameters.gian: unknown parameter 'gian' of "
        "study_components:PGain; its parameters: gain, ref; did you mean 'gain'? "
        "(got 'components.ctrl.parameters.gian')")


def test_metric_on_a_signal_that_is_not_recorded(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(signal="plant.xx")
    line = _refused(path, counter, capsys, tmp_path)
    assert line == (
        f"cosim: error: {path}: metric[0].signal: not a signal recorded by the base "
        "scenario loop_scenario.toml (recorded: time, ctrl.u, plant.x; see "
        "recording.signals); did you mean 'plant.x'? (got 'plant.xx')")


def test_metric_reference_on_a_signal_that_is_not_recorded(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(reference='"ref.r"')
    line = _refused(path, counter, capsys, tmp_path)
    assert f"{path}: metric[0].reference: not a signal recorded by the base scenario" in line
    assert line.endswith("(got 'ref.r')")


def test_signal_not_recorded_by_one_variant_names_the_point(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(k3_extra=', "recording.signals" = ["ctrl.u"]')
    line = _refused(path, counter, capsys, tmp_path)
    assert line == (
        f"cosim: error: {path}: metric[0].signal: not a signal recorded by point 6 "
        "(variant 'k3', sample_period = 0.01, computation_delay = 0) of the base scenario "
        "loop_scenario.toml (recorded: time, ctrl.u; see recording.signals) "
        "(got 'plant.x')")


def test_override_value_of_the_wrong_type_at_one_point(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(periods='[0.01, 0.05, "fast"]')
    line = _refused(path, counter, capsys, tmp_path)
    assert line == (
        f"cosim: error: {path}: axis[0].values: rejected by the base scenario "
        "loop_scenario.toml: simulation.step: expected a number (set through "
        "derived.simulation.step), at point 4 (variant 'k2', sample_period = fast, "
        "computation_delay = 0) (got 'fast')")


def test_variant_override_of_the_wrong_type(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(k3_extra=', "components.ctrl.jitter" = "none"')
    line = _refused(path, counter, capsys, tmp_path)
    assert line == (
        f"cosim: error: {path}: variant[1].set.components.ctrl.jitter: rejected by the base "
        "scenario loop_scenario.toml: components.ctrl.jitter: expected a number, at point 6 "
        "(variant 'k3', sample_period = 0.01, computation_delay = 0) (got 'none')")


def test_period_that_does_not_divide_the_stop_time(sweep_file, capsys, tmp_path):
    path, counter = sweep_file(periods="[0.01, 0.03]")
    line = _refused(path, counter, capsys, tmp_path)
    assert f"{path}: axis[0].values: rejected by the base scenario loop_scenario.toml: " \
           "simulation.stop: stop - start = 10 s is not a whole number of steps of 0.03 s" in line
    assert "(set through derived.simulation.step), at point 2 " in line
    assert line.endswith("(got 0.03)")


def test_sweep_run_refuses_an_unchecked_sweep_before_writing(sweep_file, tmp_path):
    path, counter = sweep_file(delay_key="components.ctrl.computation_dely")
    config = read_sweep_config(path)  # a Sweep built by hand, not by load_sweep
    sweep = Sweep(config, ScenarioRunner(str(config.base)))
    with pytest.raises(ConfigError, match=r"axis\[1\]\.key: .*did you mean 'computation_delay'"):
        sweep.run(tmp_path / "out", workers=1)
    assert not (tmp_path / "out").exists() and not counter.exists()


def test_check_builds_neither_master_nor_fmu(monkeypatch):
    """The check reads the schema and the components' ports (an FMU's from its model
    description); it never builds the master or compiles an FMU (a model of fmus/ is
    looked up where loading the base scenario located it)."""
    import dataclasses

    import cosim.master.master as master_module
    import cosim.scenario.scenario as scenario_module
    import fmus.build
    from cosim.study.grid import expand_grid

    config = read_sweep_config(ROOT / "scenarios" / "rascon2012_sample_rate_quick.toml")
    base = load_base_scenario(str(config.base))  # builds its master once, as load_sweep does

    def forbidden(*args, **kwargs):
        raise AssertionError("built during the check")

    monkeypatch.setattr(scenario_module, "build_master", forbidden)
    monkeypatch.setattr(master_module.Master, "__init__", forbidden)
    monkeypatch.setattr(fmus.build, "build_fmu", forbidden)
    monkeypatch.setattr(fmus.build, "build_cached", forbidden)
    check_sweep(config, base, expand_grid(config))

    # a typo in an option of a source (its table's keys): the source's parameters
    typo = dataclasses.replace(config.axes[3], key="components.w1.expresion")
    bad = dataclasses.replace(config, axes=config.axes[:3] + (typo,) + config.axes[4:])
    with pytest.raises(ConfigError, match=r"axis\[3\]\.key: rejected by the base scenario "
                       r"rascon2012_fig6\.toml: components\.w1\.expresion: unknown parameter "
                       r"'expresion' of the expression source; its parameters: expression, "
                       r"output, unit, quantity; did you mean 'expression'\? "
                       r"\(got 'components\.w1\.expresion'\)"):
        check_sweep(bad, base, expand_grid(bad))
    metric = dataclasses.replace(config.metrics[0], signal="ctrl.q66")
    bad = dataclasses.replace(config, metrics=(metric,))
    with pytest.raises(ConfigError, match=r"metric\[0\]\.signal: not a signal recorded by "
                       r"the base scenario rascon2012_fig6\.toml .*did you mean 'ctrl\.q6'"):
        check_sweep(bad, base, expand_grid(bad))


# ------------------------------------------------------------ FMU points that fail

FMU_SCENARIO = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 1.0
step = 0.1
compiled = false
[components.src]
source = "constant"
value = 1.0
[components.plant]
fmu = "{fmu}"
parameters = {{ t_fail = 0.45 }}
"""

FMU_SWEEP = """
name = "{name}"
base = "fmu_scenario.toml"
[[axis]]
key = "{key}"
values = {values}
[[metric]]
name = "x_end"
kind = "final_value"
signal = "{signal}"
"""


@pytest.fixture
def fmu_sweep(tmp_path):
    """``fmu_sweep(name, key, values, signal) -> path``: a sweep of a scenario whose plant
    FMU (tests/master/models/StepError) fails its doStep from ``t_fail`` on."""
    import fmus.build

    fmu = fmus.build.build_cached(STEP_ERROR, 2)
    (tmp_path / "fmu_scenario.toml").write_text(FMU_SCENARIO.format(fmu=fmu))

    def make(name, key, values, signal="plant.x"):
        path = tmp_path / f"{name}.toml"
        path.write_text(FMU_SWEEP.format(name=name, key=key, values=values, signal=signal))
        return path

    return make


def test_all_points_failed_exits_1_with_the_reasons(fmu_sweep, tmp_path, capsys):
    path = fmu_sweep("allfail", "components.src.value", "[1.0, 2.0, 3.0]")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 1
    line = capsys.readouterr().out.strip()
    assert line.startswith('sweep allfail: 3 points (0 ok, 0 diverged, 3 failed: 3 x "'
                           'StepFailed: plant: fmi2DoStep returned Error at t = 0.4; FMU log: ')
    assert "), 3 computed, 0 reused, serial, " in line
    assert (out / "summary.csv").read_text().count("fmi2DoStep returned Error at t = 0.4") == 3


def test_some_points_failed_says_how_many_and_why(fmu_sweep, tmp_path, capsys):
    path = fmu_sweep("somefail", "components.plant.parameters.t_fail", "[0.25, 0.45, 5.0]")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    line = capsys.readouterr().out.strip()
    # the two failures differ only in their time: one reason, its time shown as "t = ..."
    assert line.startswith('sweep somefail: 3 points (1 ok, 0 diverged, 2 failed: 2 x "'
                           'StepFailed: plant: fmi2DoStep returned Error at t = ...')
    assert "), 3 computed, 0 reused, " in line
    result = load_sweep(path).run(tmp_path / "out", workers=1)  # reused from the store
    assert not result.all_failed and result.count("failed") == 2
    assert [r["status"] for r in result.rows] == ["failed", "failed", "ok"]
    assert result.rows[2]["x_end"] == pytest.approx(1.0)  # x = integral of u = 1 over 1 s


def test_metric_on_a_missing_fmu_output(fmu_sweep, tmp_path, capsys):
    path = fmu_sweep("nosignal", "components.src.value", "[1.0]", signal="plant.der(x)")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"cosim: error: {path}: metric[0].signal: not a signal recorded by the "
                   "base scenario fmu_scenario.toml (recorded: time, plant.x, src.y; see "
                   "recording.signals) (got 'plant.der(x)')")
    assert not (tmp_path / "out").exists()


def test_typo_in_a_parameter_of_an_fmu(fmu_sweep, tmp_path, capsys):
    path = fmu_sweep("fmutypo", "components.plant.parameters.t_fial", "[0.25]")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"cosim: error: {path}: axis[0].key: rejected by the base scenario "
        "fmu_scenario.toml: components.plant.parameters.t_fial: unknown parameter 't_fial': "
        "the FMU StepError.fmu has no variable of that name; its parameters: t_fail, "
        "rel_tol, abs_tol, max_step; did you mean 't_fail'? "
        "(got 'components.plant.parameters.t_fial')")
    assert not (tmp_path / "out").exists()


def test_fmu_parameter_value_of_the_wrong_type(fmu_sweep, tmp_path, capsys):
    path = fmu_sweep("fmutype", "components.plant.parameters.t_fail", '[0.25, "late"]')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"cosim: error: {path}: axis[0].values: rejected by the base scenario "
        "fmu_scenario.toml: components.plant.parameters.t_fail: 't_fail' is of type Real: "
        "expected a number, at point 1 (t_fail = late) (got 'late')")
    assert not (tmp_path / "out").exists()


def test_point_function_sweep_whose_points_all_fail_exits_1(loop_sweep, tmp_path, capsys):
    """A sweep of a point function (no scenario to check against): a metric on a signal
    it does not return fails every point, and the sweep exits with code 1."""
    path = loop_sweep(num=2, gains="[2.0]")
    text = path.read_text().replace('signal = "ctrl.u"', 'signal = "ctrl.uu"')
    path.write_text(text.replace("stop = 1.5", "stop = 0.1"))  # no unstable period
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 1
    line = capsys.readouterr().out.strip()
    assert line.startswith("sweep loop: 2 points (0 ok, 0 diverged, 2 failed: 2 x \"metric "
                           "'tv_u': no recorded signal 'ctrl.uu' (recorded: time, plant.x, ")


# ------------------------------------------------------------------ the reasons


def test_frequent_reasons_rank_group_and_cut():
    reasons = ["b"] + ["a at t = 0.5"] * 2 + ["a at t = 1e-3", "c", "d", "x" * 500]
    assert frequent_reasons(reasons) == [(3, "a at t = ..."), (1, "b"), (1, "c")]
    assert frequent_reasons(["a at t = 0.5"] * 4) == [(4, "a at t = 0.5")]
    (n, cut), = frequent_reasons(["x" * 500])
    assert n == 1 and len(cut) == MAX_CHARS and cut.endswith("...")
    rows = [{"status": "failed", "reason": r} for r in reasons] + [{"status": "ok",
                                                                     "reason": ""}]
    assert failure_text(rows) == ('7 failed: 3 x "a at t = ...", 1 x "b", 1 x "c"; '
                                  '2 other reasons (summary.csv)')
    assert failure_text(rows[-1:]) == "0 failed"


# --------------------------------------------------------------- what the docs show


def _documented_lines(start):
    """The lines of docs/study.md's ``text`` blocks that begin with ``start``."""
    import re

    text = (ROOT / "docs" / "study.md").read_text()
    blocks = re.findall(r"```text\n(.*?)```", text, re.S)
    return [line for b in blocks for line in b.splitlines() if line.startswith(start)]


def test_documented_mistakes_are_the_messages(sweep_file):
    documented = _documented_lines("sweep.toml: ")
    assert len(documented) == 3
    made = []
    for fields in ({"delay_key": "components.ctrl.computation_dely"}, {"signal": "plant.xx"},
                   {"periods": '[0.01, 0.05, "fast"]'}):
        path, _ = sweep_file(**fields)
        with pytest.raises(ConfigError) as exc:
            load_sweep(path)
        made.append(str(exc.value).replace(str(path), "sweep.toml"))
    assert made == documented


def test_documented_summary_lines_are_the_lines(fmu_sweep, tmp_path, capsys):
    documented = _documented_lines("sweep ")
    assert [d.split(":")[0] for d in documented] == ["sweep allfail", "sweep somefail"]
    for doc_line, (name, key, values) in zip(documented, [
            ("allfail", "components.src.value", "[1.0, 2.0, 3.0]"),
            ("somefail", "components.plant.parameters.t_fail", "[0.25, 0.45, 5.0]")], strict=True):
        main(["sweep", str(fmu_sweep(name, key, values)), "--out", str(tmp_path / name),
              "--workers", "1", "--no-report"])
        line = capsys.readouterr().out.strip()
        upto = ", 3 computed, 0 reused, serial, "  # then the wall time and the folder
        assert line.split(upto)[0] == doc_line.split(upto)[0]
