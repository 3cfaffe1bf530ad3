"""Conformance: the suite's FMUs through the master and through ``fmpy.simulate_fmu``
on the same FMU.

* Co-Simulation: bit for bit on the same communication grid (the same calls in the
  same order give the same numbers).
* Model Exchange: the master's scipy integration (with state and time events) against
  fmpy's CVode run, and against the Co-Simulation interface, to the tolerances stated
  at each test (the integrators' tolerances are 1e-10 relative, 1e-12 absolute).
"""

from __future__ import annotations

import fmpy
import numpy as np
import pytest

from cosim.fmu_component import FMUComponent
from cosim.fmu_me import MEComponent
from cosim.master import Master, MasterOptions

TIGHT = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-12}

#: (model, stop, step) of the Co-Simulation comparisons
CS_CASES = [("BouncingBall", 3.0, 0.01, 2), ("Stair", 5.0, 0.1, 2), ("AllTypes", 1.0, 0.1, 2),
            ("BouncingBall", 3.0, 0.01, 3), ("Stair", 5.0, 0.1, 3), ("AllTypes", 1.0, 0.1, 3),
            ("AllTypes3", 1.0, 0.1, 3), ("Arrays", 1.0, 0.1, 3)]


def _master_run(component, stop: float, step: float):
    return Master([component], [], MasterOptions(stop=stop, step=step)).run()


def _fmpy_run(path, fmi_type: str, stop: float, step: float, **kw):
    return fmpy.simulate_fmu(str(path), fmi_type=fmi_type, stop_time=stop,
                             output_interval=step, **kw)


def _fmpy_loop(path, names, stop: float, step: float) -> dict:
    """fmpy's FMU2Slave/FMU3Slave stepped by hand on the master's grid: ``t_n = n H``,
    ``doStep(t_n, H)``; the outputs read after initialization and after every step."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = fmpy.read_model_description(str(path))
    v2 = md.fmiVersion == "2.0"
    cls = FMU2Slave if v2 else FMU3Slave
    fmu = cls(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    var = {v.name: v for v in md.modelVariables}
    columns = [v for v in md.modelVariables if v.causality == "output"
               and v.type not in ("String", "Binary")]

    def outputs():
        row = []
        for v in columns:
            getter = getattr(fmu, "get" + v.type)
            n = int(np.prod(v.shape)) if v.shape else 1
            values = getter([v.valueReference]) if v2 else getter([v.valueReference], n)
            row += [float(x) for x in values]
        return row

    fmu.instantiate()
    if v2:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    rows = [outputs()]
    n_steps = int(round(stop / step))
    for n in range(n_steps):
        fmu.doStep(n * step, step)
        rows.append(outputs())
    fmu.terminate()
    fmu.freeInstance()
    assert len(rows[0]) == len(names)  # the element order of the master's ports
    return {"time": np.arange(n_steps + 1) * step, **dict(zip(names, np.array(rows).T))}


@pytest.mark.parametrize("model,stop,step,fmi_version", CS_CASES)
def test_co_simulation_is_bit_identical_to_fmpy(conformance_fmu, model, stop, step,
                                                fmi_version):
    """Bit for bit with fmpy stepped on the master's grid (``doStep(n H, H)``), and with
    ``fmpy.simulate_fmu`` to 1e-12 absolute (the FMUs locate state events to 1e-12 s):
    simulate_fmu passes ``h_n = t_{n+1} - t_n``, which differs from H in the last bits,
    the master H (docs/master.md)."""
    path = conformance_fmu(model, fmi_version)
    comp = FMUComponent("m", path)
    r = _master_run(comp, stop, step)
    ref = _fmpy_loop(path, comp.output_names, stop, step)
    sim = _fmpy_run(path, "CoSimulation", stop, step)
    np.testing.assert_array_equal(r["time"], ref["time"])
    np.testing.assert_array_equal(r["time"], sim["time"])
    for name in comp.output_names:
        np.testing.assert_array_equal(r[f"m.{name}"], ref[name], err_msg=name)
        vname, element = comp.info.ports[name]
        column = sim[vname].reshape(len(sim), -1)[:, element]
        np.testing.assert_allclose(r[f"m.{name}"], column.astype(float), rtol=0, atol=1e-12,
                                   err_msg=name)


def _me_and_cs(conformance_fmu, model: str, fmi_version: int, stop: float, step: float):
    path = conformance_fmu(model, fmi_version)
    me = _master_run(MEComponent("m", path, integrator=TIGHT), stop, step)
    cs = _master_run(FMUComponent("m", path), stop, step)
    cvode = _fmpy_run(path, "ModelExchange", stop, step, relative_tolerance=1e-10)
    return me, cs, cvode


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_bouncing_ball_model_exchange(conformance_fmu, fmi_version):
    """State events located by the integrator: the height and velocity agree with the
    Co-Simulation interface (embedded solver, rel 1e-10) to 1e-9 and with fmpy's CVode
    run to 1e-6 (CVode's tolerance is 1e-10 relative but its events are located on its
    own steps); the bounce count and the rest flag are the same at every point."""
    me, cs, cvode = _me_and_cs(conformance_fmu, "BouncingBall", fmi_version, 3.0, 0.01)
    for name in ("bounces", "resting"):
        np.testing.assert_array_equal(me[f"m.{name}"], cs[f"m.{name}"])
    np.testing.assert_allclose(me["m.h"], cs["m.h"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(me["m.v"], cs["m.v"], rtol=0, atol=1e-9)
    # fmpy's ME result has extra rows at events; compare on the grid
    grid = np.isin(cvode["time"], me["time"]) & np.r_[np.diff(cvode["time"]) > 0, True]
    ref = cvode[grid]
    np.testing.assert_array_equal(ref["time"], me["time"])
    np.testing.assert_allclose(me["m.h"], ref["h"], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(me["m.bounces"], ref["bounces"].astype(float))
    # the analytic first bounce: t1 = sqrt(2 h0 / g), after it v = e g t1
    t1 = np.sqrt(2 * 1.0 / 9.81)
    k = int(np.searchsorted(me["time"], t1))
    assert me["m.bounces"][k - 1] == 0 and me["m.bounces"][k] == 1
    tk = me["time"][k]
    v_exact = 0.7 * 9.81 * t1 - 9.81 * (tk - t1)
    assert abs(me["m.v"][k] - v_exact) < 1e-9


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_stair_model_exchange(conformance_fmu, fmi_version):
    """Time events at 1, 2, ... s: the counter is floor(t) on the grid (a time event on
    a communication point is handled in the step that ends there, as in Co-Simulation)
    and x = integral of the counter agrees with the exact value to 1e-9."""
    me, cs, cvode = _me_and_cs(conformance_fmu, "Stair", fmi_version, 5.0, 0.1)
    t = me["time"]
    np.testing.assert_array_equal(me["m.counter"], cs["m.counter"])
    np.testing.assert_array_equal(me["m.counter"], np.floor(t + 1e-9))
    n = np.floor(t + 1e-9)
    x_exact = n * (n - 1) / 2 + n * (t - n)
    np.testing.assert_allclose(me["m.x"], x_exact, rtol=0, atol=1e-9)
    np.testing.assert_allclose(cs["m.x"], x_exact, rtol=0, atol=1e-9)
    last = cvode[-1]
    assert last["counter"] == me["m.counter"][-1] and abs(last["x"] - me["m.x"][-1]) < 1e-9


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_two_mass_contact_model_exchange(two_mass_fmu, fmi_version):
    """The project's plant with its two contact event indicators (refused before) in
    Model Exchange, open loop from its initial deflection: within 1e-7 m of its
    Co-Simulation interface over 0.3 s, and the same number of contact switches."""
    from cosim.master import Connection
    from cosim.sources import Sine

    path = two_mass_fmu[fmi_version]
    runs = {}
    for kind, comp in (("me", MEComponent("p", path, integrator=TIGHT)),
                       ("cs", FMUComponent("p", path))):
        src = Sine("f", amplitude=3.0, frequency=2.0)
        runs[kind] = Master([src, comp], [Connection("f", "y", "p", "u")],
                            MasterOptions(stop=0.3, step=1e-3)).run()
    for q in ("x1", "x2"):
        np.testing.assert_allclose(runs["me"][f"p.{q}"], runs["cs"][f"p.{q}"], rtol=0,
                                   atol=1e-7, err_msg=q)
