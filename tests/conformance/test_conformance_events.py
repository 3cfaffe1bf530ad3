"""Conformance: FMI 3.0 Co-Simulation with Event Mode and early return.

The suite's BouncingBall, Stair and EventInput declare ``hasEventMode`` and
``mightReturnEarlyFromDoStep``: the master instantiates them with ``eventModeUsed`` and
``earlyReturnAllowed``; each ``fmi3DoStep`` stops at an event (``eventHandlingNeeded``,
``earlyReturn``, ``lastSuccessfulTime``), the master handles it in Event Mode and steps
on to the communication point.  Checked against a hand-written fmpy ``FMU3Slave`` loop
making the same calls (bit for bit), against the analytic event times, and with
``event_mode = false`` against the FMU handling its events inside ``doStep``.
"""

from __future__ import annotations

import pathlib

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave

from cosim.components.sources import Step
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions

_GETTERS = {"Float64": "getFloat64", "Int32": "getInt32", "Boolean": "getBoolean"}
MODELS = pathlib.Path(__file__).parent / "models"


def _update(fmu) -> None:
    while True:
        needed, terminate, *_ = fmu.updateDiscreteStates()
        assert not terminate
        if not needed:
            return


def _fmpy_event_loop(path, stop: float, step: float, inputs=None):
    """The FMI 3.0 calls of Co-Simulation with Event Mode and early return, by hand:
    ``inputs(t) -> {name: int}`` gives discrete inputs, set in Event Mode when they
    change.  Returns (outputs at each point by name, the event times)."""
    md = read_model_description(path)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="m")
    fmu.instantiate(eventModeUsed=True, earlyReturnAllowed=True)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    _update(fmu)
    fmu.enterStepMode()
    by_name = {v.name: v for v in md.modelVariables}
    outs = [v for v in md.modelVariables if v.causality == "output"]
    rows, events, current = [], [], {}
    n_steps = int(round(stop / step))
    for n in range(n_steps + 1):
        t, t_end = n * step, (n + 1) * step
        wanted = inputs(t) if inputs else {}
        if any(current.get(k) != x for k, x in wanted.items()) and n > 0:
            fmu.enterEventMode()
            events.append(t)
            for k, x in wanted.items():
                fmu.setInt32([by_name[k].valueReference], [x])
            _update(fmu)
            fmu.enterStepMode()
        current = dict(wanted)
        rows.append([float(getattr(fmu, _GETTERS[v.type])([v.valueReference])[0])
                     for v in outs])
        if n == n_steps:
            break
        while True:
            event, terminate, early, last = fmu.doStep(t, t_end - t)
            assert not terminate
            if not event:
                break
            t = last if early else t_end
            events.append(t)
            fmu.enterEventMode()
            _update(fmu)
            fmu.enterStepMode()
            if not early:
                break
    fmu.terminate()
    fmu.freeInstance()
    return {v.name: np.array([r[i] for r in rows]) for i, v in enumerate(outs)}, events


def _run(path, stop, step, **kw):
    comp = FMUComponent("m", path, **kw)
    return comp, Master([comp], [], MasterOptions(stop=stop, step=step)).run()


@pytest.mark.parametrize("model,stop,step", [("BouncingBall", 3.0, 0.01), ("Stair", 4.8, 0.3)])
def test_co_simulation_event_mode_matches_a_hand_written_fmpy_loop(conformance_fmu, model,
                                                                   stop, step):
    """Bit for bit with the same FMI 3.0 calls made by hand (instantiated with
    eventModeUsed and earlyReturnAllowed; after each early return, Event Mode and a
    doStep over the rest of the communication step), and the same event times."""
    path = conformance_fmu(model, 3)
    comp, r = _run(path, stop, step)
    assert comp.event_mode_used and comp.early_return_allowed
    ref, events = _fmpy_event_loop(path, stop, step)
    for name, column in ref.items():
        np.testing.assert_array_equal(r[f"m.{name}"], column, err_msg=name)
    assert comp.event_times == events
    assert r.metadata["components"]["m"]["event_mode"] is True
    assert r.metadata["components"]["m"]["events"] == len(events)


def test_bouncing_ball_event_mode_stops_at_the_analytic_bounce_times(conformance_fmu):
    """Each bounce is an early return at its exact time: t_1 = sqrt(2 h0 / g),
    t_{k+1} = t_k + 2 e^k v_1 / g (v_1 = g t_1), to 1e-9 s (the FMU's solver: rel 1e-10),
    and the ball comes to rest at the first rebound slower than v_min = 0.5 m/s (the
    7th).  fmpy's simulate_fmu with use_event_mode records rows at those times too.
    (Right after a bounce h = 0 rises from zero: the indicator's sign change is a second,
    empty event within 1e-9 s, which is merged here.)"""
    path = conformance_fmu("BouncingBall", 3)
    comp, r = _run(path, 3.0, 0.01)
    times = np.array(comp.event_times)
    bounces = times[np.r_[True, np.diff(times) > 1e-9]]
    g, e, v_min = 9.81, 0.7, 0.5
    t1 = np.sqrt(2 * 1.0 / g)
    speeds = g * t1 * e ** np.arange(8)            # rebound speed after bounce k is e^k v_1
    n_bounces = int(np.argmax(speeds[1:] < v_min)) + 1
    exact = t1 + np.r_[0.0, np.cumsum(2 * speeds[1:n_bounces] / g)]
    assert n_bounces == 7 and len(bounces) == n_bounces
    np.testing.assert_allclose(bounces, exact, rtol=0, atol=1e-9)
    assert r["m.bounces"][-1] == 7 and r["m.resting"][-1] == 1
    # between two grid points, the counter steps at the bounce
    k = int(np.searchsorted(r["time"], exact[0]))
    assert r["m.bounces"][k - 1] == 0 and r["m.bounces"][k] == 1
    sim = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=3.0,
                            output_interval=0.01, use_event_mode=True,
                            early_return_allowed=True)
    assert np.isin(bounces, sim["time"]).all()
    # handling the events inside doStep (event_mode = false) locates them alike
    comp_off, off = _run(path, 3.0, 0.01, event_mode=False)
    assert not comp_off.event_mode_used and comp_off.event_times == []
    for q in ("h", "v"):
        np.testing.assert_allclose(off[f"m.{q}"], r[f"m.{q}"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(off["m.bounces"], r["m.bounces"])


def test_stair_event_mode_time_events_inside_a_step(conformance_fmu):
    """Time events at 1, 2, 3, 4 s inside communication steps of 0.3 s: early returns at
    exactly those times (the step is split there), the counter floor(t) on the grid and
    x = integral of the counter to 1e-9."""
    comp, r = _run(conformance_fmu("Stair", 3), 4.8, 0.3)
    assert comp.event_times == [1.0, 2.0, 3.0, 4.0]
    t = r["time"]
    n = np.floor(t + 1e-9)
    np.testing.assert_array_equal(r["m.counter"], n)
    np.testing.assert_allclose(r["m.x"], n * (n - 1) / 2 + n * (t - n), rtol=0, atol=1e-9)


def test_discrete_input_is_set_in_event_mode(conformance_fmu):
    """With event mode a discrete input is set in Event Mode where it changes (as fmpy
    does at an input event): x = integral of k is exact and the FMU's event update saw
    the change; bit for bit with the hand-written loop.  With ``event_mode=False`` the
    input is set in Step Mode (no event: the change count stays 0), x the same."""
    path = conformance_fmu("EventInput", 3)

    def run(**kw):
        comp = FMUComponent("m", path, **kw)
        src = Step("s", time=0.5, initial=0.0, final=3.0)
        conn = [Connection("s", "y", "m", "k")]
        return comp, Master([src, comp], conn, MasterOptions(stop=1.0, step=0.1)).run()

    comp, r = run()
    t = r["time"]
    np.testing.assert_allclose(r["m.x"], 3.0 * np.maximum(t - 0.5, 0.0), rtol=0, atol=1e-12)
    assert r["m.changes"][-1] == 1 and comp.event_times == [0.5]
    ref, events = _fmpy_event_loop(path, 1.0, 0.1, inputs=lambda t: {"k": 3 if t >= 0.5 else 0})
    np.testing.assert_array_equal(r["m.x"], ref["x"])
    np.testing.assert_array_equal(r["m.changes"], ref["changes"])
    assert events == [0.5]
    comp_off, off = run(event_mode=False)
    np.testing.assert_allclose(off["m.x"], r["m.x"], rtol=0, atol=1e-12)
    assert off["m.changes"][-1] == 0


def test_event_mode_is_refused_by_an_fmu_without_it(conformance_fmu):
    """An FMU without hasEventMode is instantiated with eventModeUsed = false (the
    toolchain's FMU refuses eventModeUsed, in one log line)."""
    from cosim.fmi.fmu_description import describe_fmu

    path = conformance_fmu("AllTypes", 3)
    assert not FMUComponent("m", path).event_mode_used
    assert "hasEventMode" not in describe_fmu(path)   # cosim info names it where it is
    assert "hasEventMode=True, mightReturnEarlyFromDoStep=True" in describe_fmu(
        conformance_fmu("Stair", 3))
    md = read_model_description(path)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="m")
    messages = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(eventModeUsed=True,
                        logMessage=lambda env, status, cat, msg: messages.append(msg.decode()))
    assert messages == ["fmi3InstantiateCoSimulation: eventModeUsed is not supported "
                        "(hasEventMode=false): events are handled inside fmi3DoStep."]


def test_event_mode_false_in_a_scenario(conformance_fmu):
    """``event_mode = false`` in the component's table keeps the old behaviour; a value
    that is no boolean is a one-line error naming the key; the default (true) leaves
    the scenario's key as it was."""
    import cosim
    from cosim.errors import ConfigError

    doc = {"simulation": {"stop": 0.1, "step": 0.01},
           "components": {"m": {"fmu": str(conformance_fmu("Stair", 3))}}}
    base = cosim.Scenario.from_dict(doc)
    on = base.build_master().components[0]
    doc["components"]["m"]["event_mode"] = True
    assert cosim.Scenario.from_dict(doc).key() == base.key()
    doc["components"]["m"]["event_mode"] = False
    off = cosim.Scenario.from_dict(doc)
    assert off.key() != base.key()
    assert on.event_mode_used and not off.build_master().components[0].event_mode_used
    doc["components"]["m"]["event_mode"] = "no"
    with pytest.raises(ConfigError) as exc:
        cosim.Scenario.from_dict(doc)
    assert "components.m.event_mode" in str(exc.value) and "\n" not in str(exc.value)


def test_event_mode_rollback_is_bit_identical(conformance_fmu):
    """A snapshot before the first bounce, restored after it: the same steps again give
    the same numbers bit for bit (the FMU state is saved in Step Mode, between events)."""
    comp = FMUComponent("m", conformance_fmu("BouncingBall", 3))
    master = Master([comp], [], MasterOptions(stop=1.0, step=0.01))
    master.initialize()
    master.advance(40)                      # t = 0.4, before the bounce at 0.4515
    with master.snapshot() as snap:
        master.advance(30)                  # through the bounce
        first = master.result().data.copy()
        master.restore(snap)
        master.advance(30)
        np.testing.assert_array_equal(master.result().data, first)
    master.advance()
    master.terminate()
    assert master.result()["m.bounces"][-1] == 1   # the second bounce is at 1.0837 s


def test_termination_in_event_mode_is_a_normal_end(tmp_path):
    """EarlyStop built with Event Mode: the step returns early at the state event
    x = x_stop = 0.35 and the FMU asks to terminate in fmi3UpdateDiscreteStates: a
    normal end there (status "terminated", the last row at 0.35 with x = 0.35 to
    1e-12), as without event mode where fmi3DoStep ends the simulation."""
    import shutil

    from fmus.build import build_fmu

    model = tmp_path / "EarlyStop"
    shutil.copytree(MODELS / "EarlyStop", model)
    toml = model / "variables.toml"
    toml.write_text(toml.read_text().replace(
        "step_size = 0.1\n", "step_size = 0.1\nhas_event_mode = true\n"
                             "might_return_early = true\n", 1))
    path = build_fmu(model, tmp_path / "out", 3)
    comp = FMUComponent("e", path)
    assert comp.early_return_allowed
    r = Master([comp], [], MasterOptions(stop=1.0, step=0.1)).run()
    assert r.status == "terminated" and r.ok and len(r["time"]) == 5
    assert abs(r["time"][-1] - 0.35) < 1e-12 and abs(r["e.x"][-1] - 0.35) < 1e-12
    assert r.metadata["terminated_by"]["call"] == "fmi3UpdateDiscreteStates"
    assert comp.event_times == [r["time"][-1]]


def test_an_fmu_refusing_event_mode_is_instantiated_again_without_it(conformance_fmu, caplog):
    """EventModeRefused declares hasEventMode but its fmi3InstantiateCoSimulation returns
    NULL with eventModeUsed (fmpy's ``simulate_fmu(use_event_mode=True)`` fails alike):
    without ``event_mode`` it is instantiated again without Event Mode, with one WARNING
    naming the FMU, and the run is bit for bit the run with ``event_mode = false``; the
    counter is floor(t) and x its exact integral (to 1e-9)."""
    import logging

    path = conformance_fmu("EventModeRefused", 3)
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=0.1, use_event_mode=True)
    with caplog.at_level(logging.WARNING, logger="cosim.fmi.fmu_component"):
        comp, r = _run(path, 3.0, 0.1)
    records = [x for x in caplog.records if x.name == "cosim.fmi.fmu_component"]
    assert [x.getMessage() for x in records] == [
        "m: the FMU EventModeRefused.fmu declares hasEventMode but refused to be "
        "instantiated with eventModeUsed; instantiated again without it (events handled "
        "inside fmi3DoStep, as with event_mode = false)"]
    assert r.status == "ok" and not comp.event_mode_used
    assert r.metadata["components"]["m"]["event_mode"] is False
    _, off = _run(path, 3.0, 0.1, event_mode=False)
    assert r.data.tobytes() == off.data.tobytes()
    t = r["time"]
    n = np.floor(t + 1e-9)
    np.testing.assert_array_equal(r["m.counter"], n)
    np.testing.assert_allclose(r["m.x"], n * (n - 1) / 2 + n * (t - n), rtol=0, atol=1e-9)


def test_event_mode_true_makes_the_refusal_an_error(conformance_fmu):
    """``event_mode = true`` asks for Event Mode: the FMU refusing it is a one-line
    StepFailed at the start (from a scenario as from Python), not a fallback."""
    import cosim
    from cosim.errors import StepFailed

    path = conformance_fmu("EventModeRefused", 3)
    doc = {"simulation": {"stop": 0.5, "step": 0.1, "on_failure": "error"},
           "components": {"m": {"fmu": str(path), "event_mode": True}}}
    with pytest.raises(StepFailed) as exc:
        cosim.Scenario.from_dict(doc).run()
    message = str(exc.value)
    assert "\n" not in message and message.startswith(
        "m: fmi3InstantiateCoSimulation returned Error at t = 0; FMU log: the FMU "
        "EventModeRefused.fmu declares hasEventMode but refused to be instantiated with "
        "eventModeUsed, and event_mode = true asks for it (without event_mode it runs "
        "without Event Mode)")
