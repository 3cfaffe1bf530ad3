"""One declaration of a run's state (``cosim.master.snapshot.RunVariables``): the
running state is one, a save copies every declared field and a load puts every one
back in place, whatever the run did to it in between."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

import cosim
from cosim.errors import CosimError
from cosim.master.snapshot import RunState, RunVariables, SavedRun

H = 1e-3
MOCK = "cosim.components.mock:MockComponent"


def scenario():
    """A source, a sampled gain with a computation delay, a jittered one, a transport
    delay and noise on a connection: every kind of field of the state in use."""
    doc = {"simulation": {"stop": 40 * H, "step": H, "compiled": False},
           "components": {
               "src": {"source": "sine", "amplitude": 1.0, "frequency": 3.0},
               "slow": {"class": MOCK, "sample_period": 2 * H, "computation_delay": 1,
                        "parameters": {"a": 2.0}},
               "jit": {"class": MOCK, "sample_period": 4 * H, "jitter": 2 * H,
                       "jitter_seed": 11, "parameters": {"a": -1.0}}},
           "connections": [{"from": "src.y", "to": "slow.u", "delay_steps": 3},
                           {"from": "slow.y", "to": "jit.u", "noise_std": 0.1,
                            "noise_seed": 5}]}
    return cosim.Scenario.from_dict(doc)


def scramble(state: RunVariables) -> None:
    """Change every declared field, in place where it is a container."""
    for f in fields(RunVariables):
        value = getattr(state, f.name)
        if isinstance(value, np.ndarray):
            value[:] = np.nan
        elif isinstance(value, list):
            for k, v in enumerate(value):
                if isinstance(v, np.ndarray):
                    v[:] = np.nan
                else:
                    value[k] = -7
        elif isinstance(value, dict):
            for k, v in value.items():
                if isinstance(v, np.ndarray):
                    v[:] = np.nan
                else:
                    value[k] = -7
        else:
            setattr(state, f.name, {"n": 10**6, "status": "scrambled", "message": "?",
                                    "failure_time": -1.0, "error": CosimError("x")}[f.name])


def test_load_puts_back_every_declared_field_in_place():
    reference = scenario().run().data
    master = scenario().build_master()
    master.initialize()
    master.advance(13)
    rs = master._rs
    assert isinstance(rs, RunState) and isinstance(rs, RunVariables)
    assert rs.delay_buffers and rs.jitter_rngs and rs.all_effects  # all kinds in use
    saved = rs.save()
    assert isinstance(saved, SavedRun) and saved.recorded_rows == 13
    before = {f.name: getattr(rs, f.name) for f in fields(RunVariables)}
    views = (rs.outputs, list(rs.component_outputs), list(rs.inputs))
    for f in fields(RunVariables):  # the copy shares no memory with the running state
        live, copy = getattr(rs, f.name), getattr(saved, f.name)
        if isinstance(live, np.ndarray):
            assert not np.shares_memory(live, copy)
        elif isinstance(live, (list, dict)):
            items = live.values() if isinstance(live, dict) else live
            copies = copy.values() if isinstance(copy, dict) else copy
            for a, b in zip(items, copies, strict=True):
                assert not (isinstance(a, np.ndarray) and np.shares_memory(a, b))
    master.advance(9)
    scramble(rs)
    rs.load(saved)
    for f in fields(RunVariables):
        live, copy = getattr(rs, f.name), getattr(saved, f.name)
        if isinstance(live, (np.ndarray, list, dict)):
            assert live is before[f.name], f.name  # in place: references stay valid
            if isinstance(live, dict):
                assert live.keys() == copy.keys()
                for k in live:
                    np.testing.assert_array_equal(live[k], copy[k])
            else:
                for a, b in zip(live, copy, strict=True):
                    np.testing.assert_array_equal(a, b)
        else:
            assert live == copy, f.name
    assert rs.outputs is views[0] and np.shares_memory(rs.outputs, rs.values)
    assert all(a is b for a, b in zip(rs.component_outputs, views[1], strict=True))
    assert all(a is b for a, b in zip(rs.inputs, views[2], strict=True))
    # the jitter generators, effect chains and recorder back too: the rest of the run is
    # the uninterrupted run's, bit for bit
    master.advance()
    master.terminate()
    resumed = master.result().data
    assert resumed.dtype.names == reference.dtype.names
    for name in reference.dtype.names:
        np.testing.assert_array_equal(resumed[name], reference[name])
