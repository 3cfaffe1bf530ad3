"""Which engine runs, and how each component reaches it: every run is the engine
(compiled by numba, or interpreted where numba is not enabled or
``simulation.compiled = false``); a component without a native interface or a
kernel is called back in Python; ``cosim -v run`` says which and why.  The results of
components called back are the Python loop's, bit for bit
(tests/master/test_compiled_callback.py, test_interpreted_engine.py); here: that
those the old refusal list sent to the Python loop run in the engine, with the same
numbers."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from cosim.components.mock import MockComponent
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.fmu_me import MEComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.compiled import CompiledStepper
from test_compiled_loop import H, kernel_loop, pd_fmu, pd_loop  # noqa: F401

numba = pytest.importorskip("numba")


def engine_of(build, caplog, **options):
    """The stepper ``build()``'s master makes, and the INFO line that says so."""
    comps, conns, kwargs, _ = build()
    m = Master(comps, conns, MasterOptions(stop=0.01, step=H, **options), **kwargs)
    with caplog.at_level(logging.INFO, logger="cosim.master.compiled"):
        caplog.clear()
        m.initialize()
    m.terminate()
    stepper = m._stepper
    assert type(stepper) is CompiledStepper
    return stepper.interpreted, caplog.records[-1].getMessage()


def test_the_engine_runs_every_run_and_says_why(two_mass_fmu, pd_fmu, caplog,  # noqa: F811
                                                 monkeypatch):
    mock = lambda: ([MockComponent("m", inputs=())], [], {}, {})  # noqa: E731
    kernel = lambda: kernel_loop(two_mass_fmu[2])  # noqa: E731
    no_kernel = lambda: kernel_loop(two_mass_fmu[2], with_kernel=False)  # noqa: E731
    pd = lambda: pd_loop(two_mass_fmu[2], pd_fmu[2])  # noqa: E731
    assert engine_of(mock, caplog) == (
        False, "master loop: compiled; called back in Python: 'm' (no compiled kernel)")
    assert engine_of(kernel, caplog) == (False, "master loop: compiled")
    assert engine_of(kernel, caplog, ordering="jacobi") == (False, "master loop: compiled")
    assert engine_of(pd, caplog) == (False, "master loop: compiled")
    assert engine_of(no_kernel, caplog) == (
        False, "master loop: compiled; called back in Python: 'ctrl' (no compiled kernel)")
    assert engine_of(kernel, caplog, compiled=False) == (
        True, "master loop: interpreted (simulation.compiled = false); called back in "
              "Python: 'ctrl' (the interpreted engine calls no kernel)")
    assert engine_of(pd, caplog, compiled=False) == (
        True, "master loop: interpreted (simulation.compiled = false)")
    monkeypatch.setenv("COSIM_NUMBA", "0")
    assert engine_of(pd, caplog, compiled=True) == (
        True, "master loop: interpreted (numba is not installed, or COSIM_NUMBA=0)")


def linear_ode_loop(plant):
    """A LinearODE plant (dx/dt = -x + u) under u = 1 from a source."""
    from cosim.components.sources import Expression

    return ([Expression("u", expression="1.0"), plant],
            [Connection("u", "y", "plant", "u")], {}, {})


class CountingFMU(FMUComponent):
    """A Co-Simulation FMU component whose ``step`` counts its calls (other calls than
    the plain adapter's: no native interface)."""

    steps = 0

    def step(self, time, step_size):
        self.steps += 1
        super().step(time, step_size)


def test_fmus_that_refuse_a_native_interface_are_called_back(build_test_fmu, caplog):
    """A Model Exchange FMU and a subclass of the Co-Simulation adapter: called back
    (their own Python calls, every step), the reason in the log; their numbers are
    those of the analytic solution x(t) = 1 - exp(-t) within the integrators'
    accuracy, and the subclass's bit for bit those of the plain adapter."""
    path = build_test_fmu("LinearODE", 2)
    me = lambda: linear_ode_loop(MEComponent("plant", path))  # noqa: E731
    sub = lambda: linear_ode_loop(CountingFMU("plant", path))  # noqa: E731
    interpreted, line = engine_of(me, caplog)
    assert not interpreted and line == (
        "master loop: compiled; called back in Python: 'plant' (component 'plant' "
        "(MEComponent) is not a plain Co-Simulation FMU component (its calls differ))")
    assert engine_of(sub, caplog)[1] == (
        "master loop: compiled; called back in Python: 'plant' (component 'plant' "
        "(CountingFMU) is not a plain Co-Simulation FMU component (its calls differ))")
    results = []
    for build in (me, sub, lambda: linear_ode_loop(FMUComponent("plant", path))):
        comps, conns, _, _ = build()
        result = Master(comps, conns, MasterOptions(stop=1.0, step=0.01)).run()
        assert result.status == "ok"
        t = result["time"]
        np.testing.assert_allclose(result["plant.x"], 1 - np.exp(-t), rtol=0, atol=1e-7)
        results.append((comps[1], result))
    assert results[1][0].steps == 100
    assert results[1][1].data.tobytes() == results[2][1].data.tobytes()
