"""Conformance: what the master does with the suite's FMUs as a whole run: an
FMU-requested termination is a normal end, a start time off the step grid meets fmpy's
steps, and two FMUs that declare no output dependencies run with a loop break."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from scipy.integrate import solve_ivp

from cosim.errors import AlgebraicLoopError
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.fmu_me import MEComponent
from cosim.master import Connection, Master, MasterOptions


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_requested_termination_is_a_normal_end(conformance_fmu, fmi_version):
    """EarlyStop terminates at x = t = 0.35 (a state event inside the step from 0.3):
    status "terminated", the last row at the FMU's time with its outputs there, bit for
    bit what fmpy.simulate_fmu records; the metadata names the FMU and the time (it was
    a failed run: 'fmi2DoStep returned Discard')."""
    path = conformance_fmu("EarlyStop", fmi_version)
    r = Master([FMUComponent("e", path)], [], MasterOptions(stop=1.0, step=0.1)).run()
    assert r.status == "terminated" and r.ok
    ref = fmpy.simulate_fmu(str(path), stop_time=1.0, output_interval=0.1,
                            early_return_allowed=True)
    np.testing.assert_array_equal(r["time"], ref["time"])
    np.testing.assert_array_equal(r["e.x"], ref["x"])
    t_end = r["time"][-1]
    assert abs(t_end - 0.35) < 1e-12 and len(r["time"]) == 5
    assert r.metadata["status"] == "terminated"
    assert r.metadata["terminated_by"] == {"component": "e", "time": t_end,
                                           "call": f"fmi{fmi_version}DoStep"}
    # off the step's resolution (0.1): to a thousandth of the step, 0.35
    assert r.message == f"e: the FMU terminated the simulation at t = 0.35 " \
                        f"(fmi{fmi_version}DoStep)"


def test_termination_in_model_exchange_and_from_the_command_line(conformance_fmu, tmp_path,
                                                                 capsys):
    """The same end in Model Exchange (the event iteration asks to terminate), and
    ``cosim run`` exits 0 with the summary naming it."""
    from cosim.cli import main

    path = conformance_fmu("EarlyStop", 2)
    me = MEComponent("e", path, integrator={"rtol": 1e-10, "atol": 1e-12})
    r = Master([me], [], MasterOptions(stop=1.0, step=0.1)).run()
    assert r.status == "terminated" and abs(r["time"][-1] - 0.35) < 1e-12
    assert abs(r["e.x"][-1] - 0.35) < 1e-12
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.e]\n'
                        f'fmu = "{path}"\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "terminated: 5 points, t = 0 .. 0.35" in out
    assert "e: the FMU terminated the simulation at t = 0.35" in out
    from fmpy.util import read_csv

    written = read_csv(tmp_path / "out" / "result.csv")
    assert len(written) == 5 and abs(written["time"][-1] - 0.35) < 1e-12


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_start_time_off_the_step_grid_matches_fmpy(conformance_fmu, fmi_version):
    """t0 = 1e-5, H = 0.01: the points are t_n = t0 + n H, the FMU is stepped by
    t_{n+1} - t_n (as fmpy.simulate_fmu does), the run ends at the stop time; the
    bouncing ball's values are bit for bit fmpy's."""
    path = conformance_fmu("BouncingBall", fmi_version)
    t0, H, n = 1e-5, 0.01, 150
    stop = t0 + n * H
    r = Master([FMUComponent("b", path)], [],
               MasterOptions(start=t0, stop=stop, step=H)).run()
    ref = fmpy.simulate_fmu(str(path), start_time=t0, stop_time=stop, output_interval=H)
    np.testing.assert_array_equal(r["time"], t0 + np.arange(n + 1) * H)
    assert r["time"][-1] == stop
    np.testing.assert_array_equal(r["time"], ref["time"])
    for name in ("h", "v", "bounces"):
        np.testing.assert_array_equal(r[f"b.{name}"], ref[name].astype(float), err_msg=name)


def _quarter_truck_by_hand(chassis_path, wheel_path, fmi_version: int, stop: float,
                           step: float) -> dict:
    """Chassis and Wheel stepped by hand with fmpy, the loop broken at Wheel.F ->
    Chassis.F: at each t_n the chassis gets the wheel's F with the wheel's inputs as
    held over the previous step (y(t_n^-)), then the wheel gets the chassis' pos and
    vel, both step by t_{n+1} - t_n."""
    cls = FMU2Slave if fmi_version == 2 else FMU3Slave
    fmus, vr = {}, {}
    for name, path in (("c", chassis_path), ("w", wheel_path)):
        md = fmpy.read_model_description(str(path))
        fmu = cls(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        if fmi_version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        fmus[name] = fmu
        vr.update({f"{name}.{v.name}": v.valueReference for v in md.modelVariables})
    get = "getReal" if fmi_version == 2 else "getFloat64"
    set_ = "setReal" if fmi_version == 2 else "setFloat64"
    c, w = fmus["c"], fmus["w"]
    rows = []
    n_steps = int(round(stop / step))
    for n in range(n_steps + 1):
        t = n * step
        f_held = getattr(w, get)([vr["w.F"]])[0]
        getattr(c, set_)([vr["c.F"]], [f_held])
        pos, vel = getattr(c, get)([vr["c.pos"], vr["c.vel"]])
        getattr(w, set_)([vr["w.pos_s"], vr["w.vel_s"]], [pos, vel])
        f = getattr(w, get)([vr["w.F"]])[0]
        rows.append((t, pos, vel, f))
        if n == n_steps:
            break
        h = (n + 1) * step - t
        c.doStep(t, h)
        w.doStep(t, h)
    for fmu in (c, w):
        fmu.terminate()
        fmu.freeInstance()
    t, pos, vel, f = np.array(rows).T
    return {"time": t, "c.pos": pos, "c.vel": vel, "w.F": f}


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_quarter_truck_without_declared_dependencies_runs_with_a_loop_break(conformance_fmu,
                                                                            fmi_version):
    """Chassis and Wheel declare no output dependencies, so each output is taken to
    depend on every input: an algebraic loop, refused with the two choices named; with
    ``break_loop`` at Wheel.F -> Chassis.F the run is bit for bit the hand-written fmpy
    loop with the same semantics, and within the break's one-step lag of the coupled
    equations."""
    paths = conformance_fmu("Chassis", fmi_version), conformance_fmu("Wheel", fmi_version)

    def build(break_loop: bool) -> Master:
        comps = [FMUComponent("c", paths[0]), FMUComponent("w", paths[1])]
        conns = [Connection("c", "pos", "w", "pos_s"), Connection("c", "vel", "w", "vel_s"),
                 Connection("w", "F", "c", "F", break_loop=break_loop)]
        return Master(comps, conns, MasterOptions(stop=1.0, step=1e-3))

    with pytest.raises(AlgebraicLoopError) as exc:
        build(False)
    assert "break_loop" in str(exc.value) and "loop_solver" in str(exc.value)
    r = build(True).run()
    ref = _quarter_truck_by_hand(*paths, fmi_version, 1.0, 1e-3)
    for name in ("time", "c.pos", "c.vel", "w.F"):
        np.testing.assert_array_equal(r[name], ref[name], err_msg=name)
    # against the coupled quarter truck without the lag (scipy, the same equations
    # written here): the one-step lag of the break costs O(H), 0.42 mm at H = 1 ms
    ms, mu, ks, cs, kt = 400.0, 50.0, 2.0e4, 1.5e3, 2.0e5

    def rhs(t, y):
        xs, vs, xu, vu = y
        force = ks * (xu - xs) + cs * (vu - vs)
        return [vs, force / ms, vu, (-force - kt * xu) / mu]

    exact = solve_ivp(rhs, (0.0, 1.0), [0.05, 0.0, 0.0, 0.0], t_eval=r["time"], rtol=1e-11,
                      atol=1e-13)
    np.testing.assert_allclose(r["c.pos"], exact.y[0], rtol=0, atol=6e-4)
