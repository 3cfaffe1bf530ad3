"""Stepping (initialize / advance / result) and rollback (snapshot / restore) of the
master; its copy-free path for FMU outputs and the calls it makes per point."""

import gc

import numpy as np
import pytest

import cosim
from cosim.components.component import Component
from cosim.components.mock import MockComponent
from cosim.errors import RollbackNotSupported
from cosim.master import Connection, Master, MasterOptions

N = 400  # points 0..N, H = 1 ms


def closed_loop(fmi_version=2, **sim):
    """TwoMassContact + sampled SMC (period 2 ms, jitter 1 ms, computation delay 1),
    a disturbance source, noise and a transport delay on measured signals."""
    doc = {
        "simulation": {"stop": N * 1e-3, "step": 1e-3, **sim},
        "components": {
            "plant": {"fmu": "TwoMassContact", "fmi_version": fmi_version},
            "w1": {"source": "expression", "expression": "1.5*cos(0.5*t)"},
            "ctrl": {"class": "controllers.smc:SlidingModeController", "sample_period": 2e-3,
                     "computation_delay": 1, "jitter": 1e-3, "jitter_seed": 5},
        },
        "connections": [
            {"from": "plant.x1", "to": "ctrl.x1", "noise_std": 1e-3, "noise_seed": 7},
            {"from": "plant.v1", "to": "ctrl.v1", "delay_steps": 2},
            "plant.Fd1 -> ctrl.Fd1", "plant.x2 -> ctrl.x2", "plant.v2 -> ctrl.v2",
            "plant.Fd2 -> ctrl.Fd2", "ctrl.u -> plant.u", "w1.y -> plant.w1",
        ],
        "recording": {"signals": ["plant.x1", "plant.x2", "plant.f", "ctrl.u", "ctrl.s",
                                  "ctrl.x1", "ctrl.v1"]},
    }
    return cosim.Scenario.from_dict(doc).build_master()


def columns(data):
    return np.column_stack([data[n] for n in data.dtype.names])


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_restore_reproduces_the_run_bit_for_bit(fmi_version):
    plain = closed_loop(fmi_version).run().data
    m = closed_loop(fmi_version)
    m.initialize()
    n1, n2 = 137, 301  # n1 between two controller instants' jittered samples
    assert m.advance(n1) is False and m.step_index == n1 and m.time == n1 * 1e-3
    snap = m.snapshot()
    assert (snap.n, snap.rows) == (n1, n1)
    m.advance(n2 - n1)
    first = m.result().data.copy()
    assert len(first) == n2
    m.restore(snap)
    assert m.step_index == n1 and len(m.result().data) == n1  # recorder rewound
    m.advance(n2 - n1)
    second = m.result().data.copy()
    np.testing.assert_array_equal(columns(second), columns(first))
    m.restore(snap)  # a snapshot can be restored again; run on to the end this time
    assert m.advance() is True and m.step_index == N + 1
    m.terminate()
    np.testing.assert_array_equal(columns(m.result().data), columns(plain))
    assert np.std(np.diff(plain["ctrl.x1"] - plain["plant.x1"])) > 1e-4  # noise is real
    assert m.result().status == "ok" and snap.released is False
    snap.release()
    assert snap.released


def test_stepping_in_pieces_equals_run():
    plain = closed_loop().run().data
    m = closed_loop()
    m.initialize()
    for k in (1, 0, 7, 100, N - 108):
        m.advance(k)
    assert m.finished and len(m.result().data) == N + 1
    with pytest.raises(ValueError, match="steps are left"):
        m2 = closed_loop()
        m2.initialize()
        m2.advance(N + 1)
    m2.terminate()
    m.terminate()
    np.testing.assert_array_equal(columns(m.result().data), columns(plain))


def test_snapshot_frees_fmu_states():
    m = closed_loop()
    m.initialize()
    plant = m.components[0]
    with m.snapshot() as snap:
        assert len(plant._states) == 1
    assert snap.released and len(plant._states) == 0
    with pytest.raises(ValueError, match="released"):
        m.restore(snap)
    m.snapshot()  # dropped at once: freed by garbage collection
    gc.collect()
    assert len(plant._states) == 0
    keep = m.snapshot()
    m.terminate()  # terminating the FMU frees what is left; release is then a no-op
    assert len(plant._states) == 0
    keep.release()


def test_restoring_a_later_snapshot_after_rolling_back_past_it_is_refused():
    m = closed_loop()
    m.initialize()
    m.advance(10)
    early = m.snapshot()
    m.advance(10)
    late = m.snapshot()
    m.restore(early)
    m.advance(5)
    with pytest.raises(ValueError, match="rolled back past"):
        m.restore(late)
    m.restore(early)  # still fine
    m.terminate()
    with pytest.raises(cosim.errors.CosimError, match="terminated"):
        m.restore(early)


class NoState(Component):
    name = "nostate"
    output_names = ("y",)

    def setup(self, start_time): pass
    def set_inputs(self, values): pass
    def evaluate(self): return np.zeros(1)
    def step(self, time, step_size): pass


def test_component_without_state_is_named():
    mock = MockComponent("mock", inputs=(), outputs=("y",))
    m = Master([mock, NoState()], [], MasterOptions(stop=0.01, step=1e-3))
    m.initialize()
    with pytest.raises(RollbackNotSupported, match="component 'nostate' cannot save"):
        m.snapshot()
    m.terminate()


def test_restore_after_a_failure_clears_it():
    src = MockComponent("src", inputs=(), outputs=("y",), b=1.0, nan_at=5e-3)
    m = Master([src], [], MasterOptions(stop=0.01, step=1e-3))
    m.initialize()
    m.advance(3)
    snap = m.snapshot()
    with pytest.raises(cosim.errors.SignalNotFinite) as exc:
        m.advance()
    assert exc.value.result.status == "failed" and len(exc.value.result.data) == 5
    m.restore(snap)
    assert not m.finished and m.result().status == "ok" and m.step_index == 3
    m.terminate()


def test_fmu_evaluate_into_writes_what_evaluate_returns():
    m = closed_loop()
    m.initialize()
    m.advance(50)
    plant = m.components[0]
    out = np.full(len(plant.output_names), np.nan)
    plant.evaluate_into(out)
    np.testing.assert_array_equal(out, plant.evaluate())
    strided = np.full(2 * len(plant.output_names), np.nan)[::2]  # not contiguous: copied
    plant.evaluate_into(strided)
    np.testing.assert_array_equal(strided, plant.evaluate())
    m.terminate()


def test_copy_free_outputs_change_nothing(monkeypatch):
    """The master writes FMU outputs through evaluate_into; with it disabled (the
    master then copies evaluate()'s array), the run is bit-identical."""
    from cosim.fmi.fmu_component import FMUComponent

    fast = closed_loop().run().data
    monkeypatch.setattr(FMUComponent, "evaluate_into", Component.evaluate_into)
    slow = closed_loop().run().data
    np.testing.assert_array_equal(columns(fast), columns(slow))


def test_one_call_of_each_kind_per_point():
    """Plant FMU + SMC, both every step: per point each component's inputs are set
    once and it is evaluated once (the plant's outputs do not depend on u at the
    same instant), then stepped."""
    doc = {"simulation": {"stop": 0.01, "step": 1e-3},
           "components": {"plant": {"fmu": "TwoMassContact"},
                          "ctrl": {"class": "controllers.smc:SlidingModeController"}},
           "connections": [f"plant.{p} -> ctrl.{p}" for p in
                           ("x1", "v1", "Fd1", "x2", "v2", "Fd2")] + ["ctrl.u -> plant.u"]}
    m = cosim.Scenario.from_dict(doc).build_master()
    calls = []

    def recording(method, key):
        def wrap(*a):
            calls.append(key)
            return method(*a)
        return wrap

    for c in m.components:
        for meth in ("set_inputs", "evaluate", "evaluate_into", "step"):
            setattr(c, meth, recording(getattr(c, meth), f"{c.name}.{meth}"))
    m.run()
    count = {k: calls.count(k) for k in sorted(set(calls))}
    # (the controller, a SampledController, writes its outputs through evaluate_into too)
    assert count == {"ctrl.evaluate_into": 11, "ctrl.set_inputs": 11, "ctrl.step": 10,
                     "plant.evaluate_into": 11, "plant.set_inputs": 11, "plant.step": 10}
    assert calls[:6] == ["plant.evaluate_into", "ctrl.set_inputs", "ctrl.evaluate_into",
                         "plant.set_inputs", "plant.step", "ctrl.step"]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_restore_after_an_fmu_error(build_test_fmu, fmi_version):
    """doStep returns Error at t = 0.01 (StepError, t_fail = 0.0105); a snapshot taken
    before restores the run (FMI: SetFMUstate is allowed after Error), which steps on
    to the same points, x = integral of u = t (1e-12)."""
    from cosim.components.sources import Constant
    from cosim.errors import StepFailed
    from cosim.fmi.fmu_component import FMUComponent

    plant = FMUComponent("plant", build_test_fmu("StepError", fmi_version),
                         parameters={"t_fail": 0.0105})
    m = Master([Constant("src", value=1.0), plant], [Connection("src", "y", "plant", "u")],
               MasterOptions(stop=0.02, step=1e-3))
    m.initialize()
    m.advance(5)
    snap = m.snapshot()
    with pytest.raises(StepFailed, match="DoStep returned Error at t = 0.01"):
        m.advance()
    m.restore(snap)
    assert not m.finished and m.step_index == 5
    m.advance(5)
    r = m.result()
    np.testing.assert_array_equal(r["time"], np.arange(10) * 1e-3)
    np.testing.assert_allclose(r["plant.x"], r["time"], rtol=0, atol=1e-12)
    snap.release()
    m.terminate()
