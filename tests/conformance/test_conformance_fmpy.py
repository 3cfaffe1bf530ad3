"""Conformance: the suite's FMUs through the master and through ``fmpy.simulate_fmu``
on the same FMU.

* Co-Simulation: bit for bit on the same communication grid (the same calls with
  the same arguments in the same order give the same numbers).
* Model Exchange: the master's scipy integration (with state and time events) against
  fmpy's CVode run, and against the Co-Simulation interface, to the tolerances stated
  at each test (the integrators' tolerances are 1e-10 relative, 1e-12 absolute).
"""

from __future__ import annotations

import fmpy
import numpy as np
import pytest

from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.fmu_me import MEComponent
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


#: ... and the FMI 3.0 ones with hasEventMode once more with event_mode=False
CS_EVENT_MODE_CASES = ([c + (True,) for c in CS_CASES]
                       + [c + (False,) for c in CS_CASES
                          if c[0] in ("BouncingBall", "Stair") and c[3] == 3])


@pytest.mark.parametrize("model,stop,step,fmi_version,event_mode", CS_EVENT_MODE_CASES)
def test_co_simulation_is_bit_identical_to_fmpy(conformance_fmu, model, stop, step,
                                                fmi_version, event_mode):
    """Bit for bit with ``fmpy.simulate_fmu`` on the same grid: the same points
    ``t_n = t0 + n H`` and steps ``t_{n+1} - t_n`` (arrays element by element).  An FMI
    3.0 FMU with ``hasEventMode`` (BouncingBall, Stair) runs with Event Mode and early
    return (fmpy's ``use_event_mode``, ``early_return_allowed``; fmpy records extra rows
    at the events, left out here: the last row of each grid time is compared), and with
    ``event_mode=False`` as fmpy's default (events inside doStep)."""
    path = conformance_fmu(model, fmi_version)
    comp = FMUComponent("m", path, event_mode=event_mode)
    assert comp.event_mode_used == (event_mode and model in ("BouncingBall", "Stair")
                                    and fmi_version == 3)
    r = _master_run(comp, stop, step)
    flags = dict(use_event_mode=True, early_return_allowed=True) if comp.event_mode_used else {}
    sim = _fmpy_run(path, "CoSimulation", stop, step, **flags)
    if comp.event_mode_used:
        t = sim["time"]
        sim = sim[np.isin(t, r["time"]) & np.r_[t[1:] != t[:-1], True]]
        assert len(sim) == len(r.data)
    np.testing.assert_array_equal(r["time"], sim["time"])
    for name in comp.output_names:
        if comp.signal_types.get(name) in ("String", "Binary"):
            continue  # simulate_fmu records no texts: test_conformance_texts.py
        vname, element = comp.info.ports[name]
        column = sim[vname].reshape(len(sim), -1)[:, element]
        np.testing.assert_array_equal(r[f"m.{name}"], column.astype(float), err_msg=name)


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
    Model Exchange under a constant force that drives the masses into contact (the
    contact force is non-zero at most points): positions within 1e-8 m of the
    Co-Simulation interface and of fmpy's CVode run (rtol 1e-10) over 1.5 s."""
    path = two_mass_fmu[fmi_version]
    opts = MasterOptions(stop=1.5, step=1e-2)
    me = Master([MEComponent("p", path, start={"u": 2.0}, integrator=TIGHT)], [], opts).run()
    cs = Master([FMUComponent("p", path, start={"u": 2.0})], [], opts).run()
    cvode = _fmpy_run(path, "ModelExchange", 1.5, 1e-2, start_values={"u": 2.0},
                      relative_tolerance=1e-10)
    grid = np.isin(cvode["time"], me["time"]) & np.r_[np.diff(cvode["time"]) > 0, True]
    ref = cvode[grid]
    np.testing.assert_array_equal(ref["time"], me["time"])
    assert np.count_nonzero(me["p.f"]) > 50
    for q in ("x1", "x2", "delta"):
        np.testing.assert_allclose(me[f"p.{q}"], cs[f"p.{q}"], rtol=0, atol=1e-8, err_msg=q)
        np.testing.assert_allclose(me[f"p.{q}"], ref[q], rtol=0, atol=1e-8, err_msg=q)
