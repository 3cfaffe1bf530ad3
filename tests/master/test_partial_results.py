"""The partial result is a declared field of the errors (``CosimError.result``,
``RunInterrupted.result``): ``None`` unless a run attached the rows it computed before
the failure (docs/architecture.md, "Scenarios")."""

import numpy as np
import pytest

from cosim.components.mock import MockComponent
from cosim.errors import ConfigError, CosimError, SignalNotFinite, StepFailed
from cosim.master import Connection, Master, MasterOptions
from cosim.runtime.watchdog import RunInterrupted, RunTimeout

H = 1e-3


@pytest.mark.parametrize("error", [
    CosimError("x"), ConfigError("bad", key="simulation.step", value="0"),
    StepFailed("plant", 0.5, "Error", call="fmi2DoStep"), RunInterrupted(), RunTimeout(),
])
def test_an_error_not_from_a_run_declares_no_partial_result(error):
    assert error.result is None


def test_a_failed_run_raises_with_every_row_computed_before_the_failure():
    # y = b = 1 until t = 0.005, NaN from then on; the gain doubles it: u = 2*y
    src = MockComponent("src", inputs=(), outputs=("y",), b=1.0, nan_at=0.005)
    gain = MockComponent("gain", inputs=("u",), outputs=("y",), a=2.0)
    master = Master([src, gain], [Connection("src", "y", "gain", "u")],
                    MasterOptions(stop=0.01, step=H))
    with pytest.raises(SignalNotFinite) as info:
        master.run()
    partial = info.value.result
    assert partial is not None and partial.status == "failed"
    # the points t_n = n*H before the failure at t = 0.005, exactly
    np.testing.assert_array_equal(partial.data["time"], np.arange(5) * H)
    np.testing.assert_array_equal(partial.data["src.y"], np.ones(5))
    np.testing.assert_array_equal(partial.data["gain.y"], 2.0 * np.ones(5))
    assert partial.failure_time == 0.005


def _two_runs(nan_at_in_variant):
    """A source ``y = 1`` (NaN from ``nan_at`` in the variant ``late``), doubled by a
    gain; 11 points, ``on_failure = "error"``."""
    from cosim import Scenario

    mock = "cosim.components.mock:MockComponent"
    doc = {"simulation": {"stop": 10 * H, "step": H, "on_failure": "error"},
           "components": {
               "src": {"class": mock, "parameters": {"inputs": [], "outputs": ["y"],
                                                     "b": 1.0}},
               "gain": {"class": mock, "parameters": {"inputs": ["u"], "outputs": ["y"],
                                                      "a": 2.0}}},
           "connections": ["src.y -> gain.u"],
           "variants": {"late": {"components.src.parameters.nan_at": nan_at_in_variant}}}
    return Scenario.from_dict(doc)


def test_run_all_declares_the_runs_completed_and_the_partial_one():
    """The variant fails at t = 0.007: the error's declared ``results`` is the complete
    base run, its ``result`` the variant's points before the failure."""
    from cosim.results.run_result import partial_result, partial_results

    with pytest.raises(SignalNotFinite) as info:
        _two_runs(7 * H).run_all()
    error = info.value
    assert list(error.results) == ["base"] and partial_results(error) == dict(error.results)
    base = error.results["base"]
    assert base.status == "ok"
    np.testing.assert_array_equal(base.data["time"], np.arange(11) * H)
    np.testing.assert_array_equal(base.data["gain.y"], 2.0 * np.ones(11))
    partial = partial_result(error)
    assert partial is error.result and partial.status == "failed"
    assert partial.rows == 7 and partial.failure_time == 7 * H
    np.testing.assert_array_equal(partial.data["time"], np.arange(7) * H)
    np.testing.assert_array_equal(partial.data["src.y"], np.ones(7))


def test_an_error_not_from_run_all_declares_no_runs():
    """``results`` is declared on every error, empty and read-only unless ``run_all``
    set it; one run's failure carries its own partial result only."""
    from cosim.results.run_result import partial_result, partial_results

    error = CosimError("x")
    assert dict(error.results) == {} and partial_results(error) == {}
    with pytest.raises(TypeError):
        error.results["base"] = None  # the class default is shared: never written
    assert partial_result(error) is None and partial_result(ValueError("y")) is None
    with pytest.raises(SignalNotFinite) as info:
        _two_runs(3 * H).run(variant="late")
    assert dict(info.value.results) == {} and info.value.result.rows == 3


class _Interrupting(MockComponent):
    """A mock whose ``step`` raises a plain KeyboardInterrupt at ``t >= at``: the Ctrl-C
    of a Python session without cosim's signal handlers."""

    def __init__(self, name, *, at, **kwargs):
        super().__init__(name, **kwargs)
        self.at = at

    def step(self, t, h):
        if t >= self.at - 1e-12:
            raise KeyboardInterrupt
        super().step(t, h)


def test_a_plain_ctrl_c_raises_the_run_interrupted_that_declares_the_rows(monkeypatch):
    """A plain KeyboardInterrupt stops a run after the exchange at t = 0.004: what
    reaches the caller is a RunInterrupted (a KeyboardInterrupt) whose declared
    ``result`` holds the points 0 .. 0.004, status ``interrupted``."""
    import cosim.scenario.build as build
    from cosim import Scenario

    monkeypatch.setitem(build.SOURCE_TYPES, "interrupting", _Interrupting)
    doc = {"simulation": {"stop": 10 * H, "step": H, "compiled": False},
           "components": {"src": {"source": "interrupting", "at": 4 * H, "inputs": [],
                                  "outputs": ["y"], "b": 1.0}}}
    with pytest.raises(KeyboardInterrupt) as info:
        Scenario.from_dict(doc).run()
    assert type(info.value) is RunInterrupted
    partial = info.value.result
    assert partial is not None and partial.status == "interrupted"
    np.testing.assert_array_equal(partial.data["time"], np.arange(5) * H)
    np.testing.assert_array_equal(partial.data["src.y"], np.ones(5))
