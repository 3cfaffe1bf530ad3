"""Parameters a Python component shares with the FMUs it is connected to
(``matched_parameters``): a disagreement is a one-line ConfigError at load time."""

import pytest

import cosim
from controllers.smc import SlidingModeController
from cosim.components.component import Component

SCENARIO = """
connections = ["plant.x1 -> ctrl.x1", "plant.v1 -> ctrl.v1", "plant.Fd1 -> ctrl.Fd1",
               "plant.x2 -> ctrl.x2", "plant.v2 -> ctrl.v2", "plant.Fd2 -> ctrl.Fd2",
               "ctrl.u -> plant.u"]
[simulation]
stop = 0.002
step = 1e-3
[components.plant]
fmu = "TwoMassContact"
parameters = {PLANT}
[components.ctrl]
class = "controllers.smc:SlidingModeController"
parameters = {CTRL}
"""


def _load(tmp_path, plant="{}", ctrl="{}"):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.replace("{PLANT}", plant).replace("{CTRL}", ctrl))
    return cosim.load_scenario(path)


def test_nothing_is_matched_by_default():
    assert Component.matched_parameters == ()
    assert SlidingModeController.matched_parameters == ()


@pytest.fixture
def matched(monkeypatch):
    # the Rascon SMC carries its own model of the plant's m1 and k (both also FMU
    # parameters): declare them matched for this test
    monkeypatch.setattr(SlidingModeController, "matched_parameters", ("m1", "k", "nope"))


def test_agreeing_values_load(tmp_path, matched):
    _load(tmp_path)                                    # both at their defaults
    _load(tmp_path, plant="{m1 = 1.5}", ctrl="{m1 = 1.5}")


def test_a_disagreement_names_the_parameter_the_fmu_and_both_values(tmp_path, matched):
    with pytest.raises(cosim.errors.ConfigError) as info:
        _load(tmp_path, plant="{m1 = 1.5}")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(tmp_path / "s.toml"))
    assert "components.ctrl.parameters.m1: must equal parameter 'm1' of the connected " \
           "FMU 'plant' (1.5) (got" in msg


def test_the_fmu_start_value_counts_when_the_scenario_sets_none(tmp_path, matched):
    with pytest.raises(cosim.errors.ConfigError, match=r"parameters\.k: .*'k'"):
        _load(tmp_path, ctrl="{k = 1.0}")


def test_without_the_declaration_a_disagreement_is_allowed(tmp_path):
    _load(tmp_path, plant="{m1 = 1.5}")
