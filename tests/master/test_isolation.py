"""Process isolation (cosim.isolation.ProcessIsolated): the same results as the
component in process, and an FMU that crashes in doStep (SIGSEGV, abort, exit) becomes
a StepFailed with a one-line message and the partial result, not a dead master."""

import numpy as np
import pytest

from cosim.errors import StepFailed
from cosim.fmu_component import FMUComponent
from cosim.isolation import ProcessIsolated
from cosim.master import Connection, Master, MasterOptions
from cosim.sources import Constant, Expression

H = 1e-3


def _run(plant, stop=0.02):
    return Master([Expression("src", expression="3*sin(20*t) + 1"), plant],
                  [Connection("src", "y", "plant", "u")],
                  MasterOptions(stop=stop, step=H)).run()


@pytest.mark.parametrize("version", [2, 3])
def test_isolated_plant_gives_the_same_result_bit_for_bit(two_mass_fmu, version):
    direct = _run(FMUComponent("plant", two_mass_fmu[version]))
    isolated = _run(ProcessIsolated(FMUComponent("plant", two_mass_fmu[version])))
    assert direct.data.dtype.names == isolated.data.dtype.names
    for name in direct.data.dtype.names:
        np.testing.assert_array_equal(direct[name], isolated[name])


def test_isolated_component_with_feedthrough(build_test_fmu):
    """A direct-feedthrough FMU: its outputs follow the inputs of the same instant."""
    def run(plant):
        return Master([Constant("src", value=2.5), plant],
                      [Connection("src", "y", "plant", "u")],
                      MasterOptions(stop=0.005, step=H)).run()
    path = build_test_fmu("Feedthrough", 2)
    direct, isolated = run(FMUComponent("plant", path)), run(
        ProcessIsolated(FMUComponent("plant", path)))
    for name in direct.data.dtype.names:
        np.testing.assert_array_equal(direct[name], isolated[name])


@pytest.mark.parametrize("how,ending", [(1, "was killed by SIGSEGV"),
                                        (2, "was killed by SIGABRT"),
                                        (3, "exited with code 3")])
def test_crashing_fmu_is_a_failed_step_with_partial_results(build_test_fmu, how, ending):
    plant = ProcessIsolated(FMUComponent("plant", build_test_fmu("Crash", 2),
                                         parameters={"t_crash": 0.0105, "how": how}))
    with pytest.raises(StepFailed) as exc:
        Master([Constant("src", value=1.0), plant], [Connection("src", "y", "plant", "u")],
               MasterOptions(stop=0.02, step=H)).run()
    e = exc.value
    assert (e.component, e.status, e.call, e.time) == ("plant", "crashed", "step", 0.01)
    assert str(e) == (f"plant: step returned crashed at t = 0.01; FMU log: the component's "
                      f"process {ending} (process isolation: the master goes on)")
    # the points before the crash are kept: x = integral of u = t
    np.testing.assert_array_equal(e.result["time"], np.arange(11) * H)
    np.testing.assert_allclose(e.result["plant.x"], e.result["time"], rtol=0, atol=1e-12)


def test_isolated_state_round_trip(two_mass_fmu):
    plant = ProcessIsolated(FMUComponent("plant", two_mass_fmu[2]))
    plant.setup(0.0)
    try:
        plant.set_inputs(np.array([2.0, 0, 0, 0, 0]))
        for k in range(5):
            plant.evaluate()
            plant.step(k * H, H)
        state = plant.get_state()
        first = [(plant.step(t, H), plant.evaluate())[1] for t in np.arange(5, 10) * H]
        plant.set_state(state)
        second = [(plant.step(t, H), plant.evaluate())[1] for t in np.arange(5, 10) * H]
        np.testing.assert_array_equal(first, second)
        plant.free_state(state)
    finally:
        plant.terminate()
        plant.terminate()   # idempotent


def test_scenario_isolation_keeps_partial_results_of_a_crash(tmp_path, build_test_fmu, capsys):
    """``isolation = "process"`` in a scenario: ``cosim run`` with an FMU that aborts at
    t = 0.0105 writes the points before, exits 1 with a one-line message (it died with
    exit 134 and wrote nothing)."""
    import json

    from cosim.cli import main

    path = tmp_path / "s.toml"
    path.write_text(f"""connections = ["src.y -> plant.u"]
[simulation]
stop = 0.02
step = 0.001
[components.src]
source = "constant"
value = 1.0
[components.plant]
fmu = "{build_test_fmu("Crash", 2)}"
isolation = "process"
parameters = {{ t_crash = 0.0105, how = 2 }}
""")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was killed by SIGABRT" in err, err
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "failed"
    lines = (out / "result.csv").read_text().splitlines()
    assert len(lines) == 1 + 11      # header and t = 0 .. 0.01


def test_isolation_setting_is_checked(tmp_path):
    from cosim import load_scenario
    from cosim.errors import ConfigError

    path = tmp_path / "s.toml"
    path.write_text('connections = []\n[simulation]\nstop = 0.01\nstep = 0.001\n'
                    '[components.plant]\nfmu = "TwoMassContact"\nisolation = "thread"\n')
    with pytest.raises(ConfigError, match=r"components.plant.isolation: .*'thread'"):
        load_scenario(path)
