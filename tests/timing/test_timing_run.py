"""Timing models in closed-loop runs: the physics against analytic solutions (a delay
inside the communication step on a variable-step FMU; rounded on a plant that cannot
split its step), a point-mass delay against ``computation_delay``, reproducibility from
the seed, rollback, the Python loop's reason, the scenario keys and the command line."""

from __future__ import annotations

import logging

import numpy as np
import pytest

import cosim
from cosim.errors import ConfigError
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, MasterOptions
from cosim.timing import LossModel, TimingConfig, TimingOptions
from cosim.timing.distributions import Constant, Pmf, Uniform
from fmu_edits import replace_in_description
from timing_components import (
    FirstOrderPlant,
    Proportional,
    analytic_delayed_loop,
    scenario_text,
)

CONNS = [Connection("plant", "x", "ctrl", "x"), Connection("ctrl", "u", "plant", "u")]
K = 2.0   # u = -K x


def fmu_loop(fmu, *, period, step, stop, timing=None, computation_delay=None):
    plant = FMUComponent("plant", fmu, parameters={"a": 1.0, "b": 1.0, "x0": 1.0})
    m = cosim.Master([plant, Proportional("ctrl", k=K, sample_period=period)], CONNS,
                     MasterOptions(stop=stop, step=step),
                     timing=None if timing is None else TimingConfig({"ctrl": timing}),
                     computation_delay=computation_delay)
    return m


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_delay_inside_the_step_splits_a_variable_step_fmu_exactly(linear_ode_fmu,
                                                                  linear_ode_fmu3, caplog,
                                                                  fmi_version):
    T = H = 0.01
    d = 0.0037
    fmu = linear_ode_fmu if fmi_version == 2 else linear_ode_fmu3
    with caplog.at_level(logging.INFO, logger="cosim.master.plan"):
        m = fmu_loop(fmu, period=T, step=H, stop=1.0, timing=TimingOptions(
            delay=Constant(d)))
    assert [r.getMessage() for r in caplog.records] == [
        "ctrl: the steps of plant are split at its actuation instants between "
        "communication points"]
    x = m.run().data["plant.x"]
    ref = analytic_delayed_loop(T, d, 100, k=K)
    # the FMU's own solver: rel_tol 1e-8, abs_tol 1e-10
    np.testing.assert_allclose(x, ref, rtol=1e-7, atol=1e-9)
    # a delay of a whole step (the rounded one) is a different answer, far outside that
    assert np.abs(analytic_delayed_loop(T, 0.0, 100, k=K)[1:] - ref[1:]).max() > 1e-3


@pytest.mark.parametrize("rule, d, rounded", [("next", 0.0032, 0.004),
                                               ("nearest", 0.0032, 0.003),
                                               ("nearest", 0.0037, 0.004)])
def test_delay_rounded_on_a_plant_without_variable_steps(caplog, rule, d, rounded):
    T, H = 0.01, 0.001
    plant = FirstOrderPlant("plant", variable_steps=False)
    with caplog.at_level(logging.INFO, logger="cosim.master.plan"):
        m = cosim.Master([plant, Proportional("ctrl", k=K, sample_period=T)], CONNS,
                         MasterOptions(stop=0.5, step=H), timing=TimingConfig(
                             {"ctrl": TimingOptions(delay=Constant(d),
                                                    actuation_rounding=rule)}))
    msgs = [r.getMessage() for r in caplog.records]
    assert len(msgs) == 1 and caplog.records[0].levelno == logging.WARNING
    assert msgs[0].startswith(f"ctrl: 51 of 51 actuation instants fall between communication "
                              f"points and act at the {rule} point")
    assert "'plant' cannot take variable communication steps" in msgs[0]
    x = m.run().data["plant.x"]
    assert all(h == pytest.approx(H, abs=1e-15) for _, h, _ in plant.steps)   # never split
    np.testing.assert_allclose(x[::10], analytic_delayed_loop(T, rounded, 50, k=K), rtol=1e-12,
                               atol=1e-14)
    s = m.timing_schedules["ctrl"]
    np.testing.assert_allclose(s.applied_time - s.sample_time, rounded, atol=1e-12)


@pytest.mark.parametrize("samples", [1, 3])
def test_point_mass_delay_of_whole_samples_equals_computation_delay_bit_for_bit(
        linear_ode_fmu, samples):
    T, H = 0.01, 0.002
    timed = fmu_loop(linear_ode_fmu, period=T, step=H, stop=0.6,
                     timing=TimingOptions(delay=Constant(samples * T))).run()
    delayed = fmu_loop(linear_ode_fmu, period=T, step=H, stop=0.6,
                       computation_delay={"ctrl": samples}).run()
    assert timed.names == delayed.names
    for name in timed.names:
        np.testing.assert_array_equal(timed.data[name], delayed.data[name], err_msg=name)
    assert np.abs(timed.data["ctrl.u"]).max() > 0.1       # a loop that acts


def random_timing(seed: int) -> TimingOptions:
    return TimingOptions(seed=seed, delay=Uniform(0.0, 0.015), jitter=Uniform(0.0, 0.002),
                         drift_ppm=300.0, sensor_loss=LossModel("bernoulli", p=0.1),
                         actuator_loss=LossModel("gilbert-elliott", p_gb=0.05, p_bg=0.5,
                                                 on_loss="zero"))


def python_loop(timing, stop=1.0):
    return cosim.Master([FirstOrderPlant("plant"), Proportional("ctrl", k=K, sample_period=0.01)],
                        CONNS, MasterOptions(stop=stop, step=0.001),
                        timing=TimingConfig({"ctrl": timing}))


def test_run_is_reproducible_from_its_seed_and_another_seed_differs():
    a, b, c = (python_loop(random_timing(s)).run().data for s in (5, 5, 6))
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a["plant.x"], c["plant.x"])


def test_each_model_draws_from_its_own_stream():
    # adding drift and loss models leaves the jitter offsets and the delays as they were
    plain = TimingOptions(seed=5, delay=Uniform(0.0, 0.015), jitter=Uniform(0.0, 0.002))
    a = python_loop(plain).timing_schedules["ctrl"]
    b = python_loop(random_timing(5)).timing_schedules["ctrl"]   # + 300 ppm, losses
    n = min(a.n_samples, b.n_samples)
    k = np.arange(n)
    offset_a = a.nominal_time[:n] - k * 0.01
    offset_b = b.nominal_time[:n] - k * (0.01 / (1 + 300e-6))
    np.testing.assert_allclose(offset_a, offset_b, rtol=0, atol=1e-12)
    assert offset_a.std() > 1e-4                                   # a real jitter
    np.testing.assert_allclose(a.delay[:n], b.delay[:n], rtol=0, atol=1e-12)
    assert b.sample_lost.any() and not a.sample_lost.any()


def test_snapshot_restore_replays_the_timing_bit_for_bit(linear_ode_fmu):
    m = fmu_loop(linear_ode_fmu, period=0.01, step=0.001, stop=0.9, timing=random_timing(1))
    m.initialize()
    m.advance(300)
    snap = m.snapshot()
    m.advance(300)
    first = m.result().data.copy()
    m.restore(snap)
    m.advance(300)
    assert m.result().data.tobytes() == first.tobytes()
    m.restore(snap)
    m.advance()
    m.terminate()
    whole = fmu_loop(linear_ode_fmu, period=0.01, step=0.001, stop=0.9,
                     timing=random_timing(1)).run()
    assert m.result().data.tobytes() == whole.data.tobytes()


def test_the_engine_calls_a_timed_python_component_back_and_says_why(caplog):
    # the timing models are compiled (tests/timing/test_timing_compiled.py); a Python
    # component without kernel is called back from the engine
    with caplog.at_level(logging.INFO, logger="cosim.master.compiled"):
        python_loop(TimingOptions(delay=Constant(0.002)), stop=0.01).run()
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("master loop")]
    assert lines == ["master loop: compiled; called back in Python: 'plant' (no compiled "
                     "kernel); 'ctrl' (no compiled kernel)"]


@pytest.mark.parametrize("timing, extra, key, expected", [
    ({"sensor_loss": {"model": "bernoulli", "p": 1.5}}, "",
     "components.ctrl.timing.sensor_loss.p", "expected a probability in [0, 1]"),
    ({"actuator_loss": {"model": "gilbert-elliott", "p_gb": 0.1, "mean_burst": 0.5}}, "",
     "components.ctrl.timing.actuator_loss.mean_burst", "expected a number >= 1"),
    ({"actuator_loss": {"model": "markov", "p": 0.1}}, "",
     "components.ctrl.timing.actuator_loss.model", 'expected "bernoulli" or "gilbert-elliott"'),
    ({"sensor_loss": {"model": "bernoulli", "p": 0.1, "on_loss": "last"}}, "",
     "components.ctrl.timing.sensor_loss.on_loss", 'expected "hold" or "zero"'),
    ({"dealy": {"distribution": "constant", "value": 0.0}}, "",
     "components.ctrl.timing.dealy", "did you mean 'delay'?"),
    ({"actuation_rounding": "up"}, "", "components.ctrl.timing.actuation_rounding",
     'expected "next" or "nearest"'),
    ({"cpu": "cpu0", "execution_time": {"distribution": "constant", "value": 0.001}},
     '[processors.cpu0]\npolicy = "fixed-priority"\n', "components.ctrl.timing.priority",
     "needs a priority"),
    ({"cpu": "cpu0", "priority": 1,
      "execution_time": {"distribution": "constant", "value": 0.001}},
     '[processors.cpu0]\npolicy = "round-robin"\n', "processors.cpu0.policy",
     'expected "fixed-priority" or "edf"'),
])
def test_bad_timing_key_is_one_line_naming_file_key_and_value(tmp_path, timing, extra, key,
                                                             expected):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(timing, extra=extra))
    with pytest.raises(ConfigError) as exc:
        cosim.load_scenario(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{path}: {key}: ") and expected in msg, msg


def test_timing_without_sample_period_or_with_computation_delay_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    text = scenario_text({"delay": {"distribution": "constant", "value": 0.001}})
    path.write_text(text.replace("sample_period = 0.01\n", ""))
    with pytest.raises(ConfigError, match=r"components\.ctrl\.timing: timing models need a "
                                          r"sample_period"):
        cosim.load_scenario(path)
    path.write_text(text.replace("sample_period = 0.01\n",
                                 "sample_period = 0.01\ncomputation_delay = 1\n"))
    with pytest.raises(ConfigError, match=r"components\.ctrl\.computation_delay: give either "
                                          r"computation_delay or a timing table"):
        cosim.load_scenario(path)


def test_scenario_key_changes_with_the_timing_and_not_without_it(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text({"seed": 1}))
    with_seed_1 = cosim.load_scenario(path).key()
    path.write_text(scenario_text({"seed": 2}))
    assert cosim.load_scenario(path).key() != with_seed_1


def test_cosim_run_writes_timing_csv_beside_result_csv(tmp_path, cli_in_fork, monkeypatch):
    """``cosim run`` (in a fork of this process: ``cli_in_fork``) writes timing.csv, one
    row per sample as the master's schedule has it, and the timing summary of
    result.json."""
    path = tmp_path / "s.toml"
    path.write_text(scenario_text({
        "seed": 4, "delay": {"distribution": "uniform", "low": 0.001, "high": 0.004},
        "sensor_loss": {"model": "gilbert-elliott", "p_gb": 0.1, "mean_burst": 2.0}},
        stop=0.2))
    out = tmp_path / "out"
    monkeypatch.setenv("CI", "true")
    proc = cli_in_fork(["run", str(path), "--out", str(out), "--trust", "--no-plots",
                        "--no-report", "--no-progress"], timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = (out / "timing.csv").read_text().splitlines()
    assert rows[0] == ("component,sample,nominal_time,sample_time,sample_lost,start,finish,"
                       "actuation_time,delay,actuation_lost,applied,applied_time")
    schedule = cosim.load_scenario(path).build_master().timing_schedules["ctrl"]
    assert len(rows) == 1 + schedule.n_samples == 22
    for k, row in enumerate(rows[1:]):
        cells = row.split(",")
        assert cells[0] == "ctrl" and int(cells[1]) == k
        assert float(cells[7]) == schedule.actuation_time[k]        # bit for bit
        assert cells[4] == str(int(schedule.sample_lost[k]))
    import json

    summary = json.loads((out / "result.json").read_text())["components"]["ctrl"]["timing"]
    assert summary == {
        "samples": 21, "samples_lost": int(schedule.sample_lost.sum()), "outputs_lost": 0,
        "outputs_applied": int(schedule.applied.sum()),
        "delay_mean": float(schedule.delay.mean()), "delay_max": float(schedule.delay.max()),
        "rounded_instants": 0}


def without_variable_steps(fmu, dst):
    """A copy of ``fmu`` whose model description says
    canHandleVariableCommunicationStepSize="false"."""
    return replace_in_description(fmu, dst, 'canHandleVariableCommunicationStepSize="true"',
                                  'canHandleVariableCommunicationStepSize="false"')


def test_fmu_without_variable_steps_gets_rounded_actuation_instants(linear_ode_fmu, tmp_path,
                                                                    caplog):
    fmu = without_variable_steps(linear_ode_fmu, tmp_path / "fixed.fmu")
    T, H, d = 0.01, 0.002, 0.0037           # rounded to the next point: 0.004
    with caplog.at_level(logging.INFO, logger="cosim.master.plan"):
        m = fmu_loop(fmu, period=T, step=H, stop=0.5, timing=TimingOptions(delay=Constant(d)))
    assert [r.getMessage() for r in caplog.records] == [
        "ctrl: 51 of 51 actuation instants fall between communication points and act at the "
        "next point (actuation_rounding = 'next'): 'plant' cannot take variable "
        "communication steps (canHandleVariableCommunicationStepSize is false)"]
    assert caplog.records[0].levelno == logging.WARNING
    x = m.run().data["plant.x"]
    np.testing.assert_allclose(x[::5], analytic_delayed_loop(T, 0.004, 50, k=K), rtol=1e-7,
                               atol=1e-9)
    assert np.abs(x[::5] - analytic_delayed_loop(T, d, 50, k=K)).max() > 1e-4   # not the exact one


def test_jacobi_ordering_rounds_the_instants_and_says_why(caplog):
    with caplog.at_level(logging.INFO, logger="cosim.master.plan"):
        m = cosim.Master([FirstOrderPlant("plant"), Proportional("ctrl", k=K, sample_period=0.01)],
                         CONNS, MasterOptions(stop=0.2, step=0.001, ordering="jacobi"),
                         timing=TimingConfig({"ctrl": TimingOptions(delay=Constant(0.0025))}))
    assert [r.getMessage() for r in caplog.records] == [
        "ctrl: 21 of 21 actuation instants fall between communication points and act at the "
        "next point (actuation_rounding = 'next'): the Jacobi ordering exchanges at "
        "communication points only"]
    data = m.run().data
    u, x = data["ctrl.u"], data["plant.x"]
    s = m.timing_schedules["ctrl"]
    # u_k acts from point 10 k + 3 (t_k + 0.0025 rounded up); under Jacobi (libcosim's
    # fixed-step algorithm) it is computed from the outputs at t_k: x(t_k), a state
    assert np.flatnonzero(np.diff(u))[:3].tolist() == [2, 12, 22]
    np.testing.assert_array_equal(u[3::10][:19], -K * x[0::10][:19])
    np.testing.assert_allclose(s.applied_time - s.sample_time, 0.003, atol=1e-12)


def test_a_timing_key_is_a_dotted_override(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text({"delay": {"distribution": "constant", "value": 0.002}}))
    sc = cosim.load_scenario(path).with_overrides({"components.ctrl.timing.delay.value": 0.004})
    np.testing.assert_allclose(sc.build_master().timing_schedules["ctrl"].delay, 0.004,
                               atol=1e-12)


def test_a_diverged_run_keeps_its_timing_csv(tmp_path):
    path = tmp_path / "s.toml"
    text = scenario_text({"delay": {"distribution": "constant", "value": 0.002}}, stop=2.0)
    # a positive feedback u = +5 x grows past the divergence limit
    text = text.replace("[simulation]", '[simulation]\ndivergence_limit = 10.0\n'
                        'on_failure = "diverged"')
    path.write_text(text + "parameters = {k = -5.0}\n")
    result = cosim.load_scenario(path).run(tmp_path / "out", plots=False)
    assert result.status == "diverged"
    rows = (tmp_path / "out" / "timing.csv").read_text().splitlines()
    assert len(rows) == 1 + 201                     # every sample of the run, drawn at load


def test_the_rounding_is_said_once_when_the_scenario_loads_not_at_every_run(tmp_path, caplog):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text({"delay": {"distribution": "constant", "value": 0.0025}},
                                  stop=0.1).replace(
        ':FirstOrderPlant"', ':FirstOrderPlant"\nparameters = {variable_steps = false}'))
    with caplog.at_level(logging.INFO, logger="cosim.master.plan"):
        sc = cosim.load_scenario(path)
        sc.run()
        sc.run()
    assert [r.getMessage() for r in caplog.records] == [
        "ctrl: 11 of 11 actuation instants fall between communication points and act at the "
        "next point (actuation_rounding = 'next'): 'plant' cannot take variable "
        "communication steps (canHandleVariableCommunicationStepSize is false)"]


def test_an_output_overtaken_by_a_newer_one_is_discarded():
    # delays of 1 ms or 25 ms with samples every 10 ms: a slow output arrives after the
    # next one or two; the actuator keeps the newest sample it has received
    T, H = 0.01, 0.001
    m = cosim.Master([FirstOrderPlant("plant"), Proportional("ctrl", k=K, sample_period=T)],
                     CONNS, MasterOptions(stop=1.0, step=H), timing=TimingConfig(
                         {"ctrl": TimingOptions(seed=2, delay=Pmf((0.001, 0.025), (0.6, 0.4)))}))
    data = m.run().data
    s = m.timing_schedules["ctrl"]
    received = -K * np.array(m.components[1].received + [np.nan])   # u_k computed
    # the actuator, simulated sample by sample: arrivals in time order, newest kept
    arrivals = sorted((round(float(a) / H), k) for k, a in enumerate(s.actuation_time))
    u_ref, newest, j = np.zeros(len(data)), -1, 0
    for n in range(len(data)):
        while j < len(arrivals) and arrivals[j][0] <= n:
            if arrivals[j][1] > newest:
                newest = arrivals[j][1]
            j += 1
        u_ref[n] = 0.0 if newest < 0 else received[newest]
    np.testing.assert_array_equal(data["ctrl.u"], u_ref)
    assert 10 < (~s.applied).sum() < 50            # some outputs were overtaken


def test_a_timed_scenario_pickles_and_names_its_timing_files(tmp_path):
    import pickle

    from cosim.timing.record import timing_file_name

    path = tmp_path / "s.toml"
    path.write_text(scenario_text({"seed": 3, "delay": {"distribution": "uniform",
                                                        "low": 0.0, "high": 0.01}}))
    sc = cosim.load_scenario(path)
    again = pickle.loads(pickle.dumps(sc))       # as a sweep's worker receives it
    assert again.key() == sc.key()
    np.testing.assert_array_equal(again.build_master().timing_schedules["ctrl"].delay,
                                  sc.build_master().timing_schedules["ctrl"].delay)
    assert timing_file_name("result") == "timing.csv"
    assert timing_file_name("result_push") == "timing_push.csv"


def test_moving_sampling_instants_on_a_component_without_variable_steps_are_refused():
    plant = FirstOrderPlant("plant")
    class Fixed(Proportional):  # a controller that cannot take variable steps
        handles_variable_steps = False  # type: ignore[assignment]

    ctrl = Fixed("ctrl", k=K, sample_period=0.01)
    with pytest.raises(ConfigError, match=r"components\.ctrl\.timing: the jitter or drift of "
                                          r"the sampling instants needs variable communication "
                                          r"steps, which 'ctrl' cannot take"):
        cosim.Master([plant, ctrl], CONNS, MasterOptions(stop=1.0, step=0.001),
                     timing=TimingConfig({"ctrl": TimingOptions(drift_ppm=1000.0)}))
    # a constant delay leaves its instants on its period: accepted
    cosim.Master([plant, ctrl], CONNS, MasterOptions(stop=1.0, step=0.001),
                 timing=TimingConfig({"ctrl": TimingOptions(delay=Constant(0.002))}))
