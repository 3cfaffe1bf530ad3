"""Process isolation (cosim.fmi.isolation.ProcessIsolated): the same results as the
component in process, and an FMU that crashes in doStep (SIGSEGV, abort, exit) becomes
a StepFailed with a one-line message and the partial result, not a dead master."""

import os
import time

import numpy as np
import pytest

from cosim.components.sources import Constant, Expression
from cosim.errors import CallTimedOut, StepFailed
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.isolation import ProcessIsolated
from cosim.master import Connection, Master, MasterOptions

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


def test_hanging_fmu_is_killed_after_the_call_timeout(build_test_fmu):
    """A doStep that never returns (the FMU sleeps forever from t = 0.0105 on) is
    bounded by the proxy: after call_timeout the child is killed and the step fails
    with one line; the points before are kept, the master's other work goes on."""
    plant = ProcessIsolated(FMUComponent("plant", build_test_fmu("Crash", 2),
                                         parameters={"t_crash": 0.0105, "how": 4}),
                            call_timeout=0.5)
    began = time.monotonic()
    with pytest.raises(CallTimedOut) as exc:
        Master([Constant("src", value=1.0), plant], [Connection("src", "y", "plant", "u")],
               MasterOptions(stop=0.02, step=H)).run()
    waited = time.monotonic() - began
    assert 0.5 <= waited < 10, waited
    e = exc.value
    assert isinstance(e, StepFailed)
    assert (e.component, e.status, e.call, e.time, e.seconds) == (
        "plant", "did not return", "step", 0.01, 0.5)
    assert str(e) == ("plant: doStep did not return within 0.5 s at t = 0.01; the isolated "
                      "FMU process was killed (isolation_timeout)")
    assert e.result.status == "failed" and e.result.message == str(e)
    np.testing.assert_array_equal(e.result["time"], np.arange(11) * H)
    np.testing.assert_allclose(e.result["plant.x"], e.result["time"], rtol=0, atol=1e-12)
    assert plant._process is None     # killed and reaped: no child left behind


def test_run_deadline_stops_a_hanging_isolated_fmu_at_once(build_test_fmu):
    """Without a call limit, the run's own wall-clock limit still ends the wait for
    the hung child within a poll slice (not after the watchdog's grace), and the
    busy child is killed by terminate."""
    from cosim.fmi.isolation import POLL_SLICE
    from cosim.runtime.watchdog import GRACE, Deadline, RunTimeout

    plant = ProcessIsolated(FMUComponent("plant", build_test_fmu("Crash", 2),
                                         parameters={"t_crash": 0.0105, "how": 4}),
                            call_timeout=None)
    hangs: list[str] = []   # the watchdog's on_hang: called if the wait outlived GRACE
    with pytest.raises(RunTimeout, match="timeout after 0.5 s"):
        with Deadline(0.5, on_hang=hangs.append):
            Master([Constant("src", value=1.0), plant],
                   [Connection("src", "y", "plant", "u")],
                   MasterOptions(stop=0.02, step=H)).run()
    # the wait ended within a poll slice of the limit (POLL_SLICE), long before the
    # watchdog's GRACE: the block had ended when the watchdog looked again
    assert POLL_SLICE < GRACE and hangs == []
    assert plant._process is None


def test_call_timeout_is_checked():
    with pytest.raises(ValueError, match=r"call_timeout must be a number of seconds > 0 "
                                         r"or None \(got 0\)"):
        ProcessIsolated(Constant("src", value=1.0), call_timeout=0)
    assert ProcessIsolated(Constant("src", value=1.0), call_timeout=None).call_timeout is None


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


def test_scenario_isolation_timeout_ends_a_hang_as_a_failed_run(tmp_path, build_test_fmu,
                                                                capsys):
    """``isolation_timeout = 0.5``: ``cosim run`` with an FMU that hangs in doStep at
    t = 0.0105 exits 1 (failed) after about 0.5 s, with the rows before the hang."""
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
isolation_timeout = 0.5
parameters = {{ t_crash = 0.0105, how = 4 }}
""")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-report"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ("plant: doStep did not return within 0.5 s at "
                                     "t = 0.01; the isolated FMU process was killed") in err
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "failed" and "did not return within 0.5 s" in meta["message"]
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
    path.write_text('connections = []\n[simulation]\nstop = 0.01\nstep = 0.001\n'
                    '[components.plant]\nfmu = "TwoMassContact"\nisolation_timeout = 5\n')
    with pytest.raises(ConfigError, match=r"components.plant.isolation_timeout: "
                                          r"isolation_timeout needs isolation = \"process\""):
        load_scenario(path)


# ---------------------------------------------------------------- misbehaving FMUs
# tests/master/models/Misbehave: from t_bad = 0.0105 on, doStep writes garbage to the
# descriptors 0-20 and stdout (how = 1), stops its process (2), forks and both hang (3),
# forks, the copy hangs and the FMU exits (4), or busy-loops (5).

def _misbehaving_scenario(tmp_path, fmu, how, timeout=None):
    path = tmp_path / "s.toml"
    limit = "" if timeout is None else f"isolation_timeout = {timeout}\n"
    path.write_text(f"""connections = ["src.y -> plant.u"]
[simulation]
stop = 0.02
step = 0.001
[components.src]
source = "constant"
value = 1.0
[components.plant]
fmu = "{fmu}"
isolation = "process"
{limit}parameters = {{ t_bad = 0.0105, how = {how} }}
""")
    return path


def _live_members(group: int) -> list[int]:
    """The processes of process group ``group`` that are not zombies."""
    import pathlib

    members = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            members.append(int(stat.parent.name))
    return members


def _wait_group_gone(group: int, limit: float = 30.0) -> list[int]:
    """Wait (event: the last member gone; ``limit`` only catches a hang)."""
    end = time.monotonic() + limit
    while (left := _live_members(group)) and time.monotonic() < end:
        time.sleep(0.01)
    return left


class _Watched(ProcessIsolated):
    """Remembers the child's process group (its pid)."""

    def setup(self, start_time):
        super().setup(start_time)
        self.group = self._process.pid


def test_fmu_writing_garbage_to_every_descriptor_leaves_result_csv_clean(
        tmp_path, build_test_fmu, capfd):
    """An FMU that writes bytes to the descriptors 0-20 and printf's at every step:
    the child inherits none of the master's descriptors (result.csv is closed there)
    and its stdout/stderr go to a pipe relayed to the log (logger cosim.fmi.isolation,
    INFO), so the run completes, result.csv is what the master wrote and the terminal
    shows the bytes only as log lines (with -v)."""
    from fmpy.util import read_csv

    from cosim.cli import main

    path = _misbehaving_scenario(tmp_path, build_test_fmu("Misbehave", 2), how=1)
    out = tmp_path / "out"
    assert main(["-v", "run", str(path), "--out", str(out), "--no-report"]) == 0
    captured = capfd.readouterr()
    relayed = "INFO cosim.fmi.isolation: plant (isolated process) printed: "
    lines = (captured.out + captured.err).splitlines()
    stray = [line[:80] for line in lines if "garbage" in line.replace(
        str(tmp_path), "") and not line.startswith(relayed)]
    assert stray == []
    shown = [line[len(relayed):] for line in lines if line.startswith(relayed)]
    printed = shown.count("garbage from printf")     # once per model evaluation
    written = shown.count("\\xff\\xfe garbage \\x00\\x01\\x1e")   # to fds 1 and 2 each
    assert printed >= 10 and written == 2 * printed and len(shown) == 3 * printed, shown[:6]
    rows = read_csv(out / "result.csv")
    np.testing.assert_allclose(rows["time"], np.arange(21) * H, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rows["plant.x"], rows["time"], rtol=0, atol=1e-12)
    assert (b" garbage " in (out / "result.csv").read_bytes()) is False


@pytest.mark.parametrize("how,what", [(2, "stops itself (SIGSTOP)"),
                                      (3, "forks and both hang"),
                                      (5, "busy-loops")])
def test_misbehaving_fmu_ends_within_the_call_timeout(build_test_fmu, how, what):
    """Whatever the hang (a stopped process, a process that forked and waits with a
    copy holding every descriptor, a busy loop), the call ends after call_timeout: the
    child's whole process group is killed and reaped, the step fails in one line and
    the points before are kept."""
    plant = _Watched(FMUComponent("plant", build_test_fmu("Misbehave", 2),
                                  parameters={"t_bad": 0.0105, "how": how}),
                     call_timeout=0.5)
    began = time.monotonic()
    with pytest.raises(CallTimedOut) as exc:
        Master([Constant("src", value=1.0), plant], [Connection("src", "y", "plant", "u")],
               MasterOptions(stop=0.02, step=H)).run()
    waited = time.monotonic() - began
    assert 0.5 <= waited < 10, (what, waited)
    e = exc.value
    assert str(e) == ("plant: doStep did not return within 0.5 s at t = 0.01; the isolated "
                      "FMU process was killed (isolation_timeout)")
    np.testing.assert_array_equal(e.result["time"], np.arange(11) * H)
    np.testing.assert_allclose(e.result["plant.x"], e.result["time"], rtol=0, atol=1e-12)
    assert plant._process is None
    assert _wait_group_gone(plant.group) == [], what


def test_fmu_that_forks_and_exits_is_a_crash_at_once(build_test_fmu):
    """The FMU forks and exits(3) while its copy hangs holding the channel: the end of
    the child is seen at once (not after call_timeout = 30 s), the copy is killed with
    the group."""
    plant = _Watched(FMUComponent("plant", build_test_fmu("Misbehave", 2),
                                  parameters={"t_bad": 0.0105, "how": 4}),
                     call_timeout=30)
    with pytest.raises(StepFailed) as exc:
        Master([Constant("src", value=1.0), plant], [Connection("src", "y", "plant", "u")],
               MasterOptions(stop=0.02, step=H)).run()
    e = exc.value
    assert not isinstance(e, CallTimedOut)
    assert str(e) == ("plant: step returned crashed at t = 0.01; FMU log: the component's "
                      "process exited with code 3 (process isolation: the master goes on)")
    np.testing.assert_array_equal(e.result["time"], np.arange(11) * H)
    assert _wait_group_gone(plant.group) == []


@pytest.mark.parametrize("how", [2, 3, 4, 5])
def test_cli_run_with_a_misbehaving_fmu_fails_cleanly(tmp_path, build_test_fmu, capsys, how):
    """``cosim run``: exit 1, one line, result.json failed, result.csv readable with the
    rows before the misbehaviour."""
    import json

    from fmpy.util import read_csv

    from cosim.cli import main

    path = _misbehaving_scenario(tmp_path, build_test_fmu("Misbehave", 2), how, timeout=0.5)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-report"]) == 1
    err = capsys.readouterr().err
    expected = ("the component's process exited with code 3" if how == 4 else
                "plant: doStep did not return within 0.5 s at t = 0.01; the isolated FMU "
                "process was killed (isolation_timeout)")
    assert err.count("\n") == 1 and expected in err, err
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "failed" and expected in meta["message"]
    rows = read_csv(out / "result.csv")
    np.testing.assert_allclose(rows["time"], np.arange(11) * H, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rows["plant.x"], rows["time"], rtol=0, atol=1e-12)


def test_spinning_channel_gives_the_same_result(two_mass_fmu):
    """spin > 0 (spin-then-block on the shared memory): the same numbers bit for bit."""
    blocking = _run(ProcessIsolated(FMUComponent("plant", two_mass_fmu[2])))
    spinning = _run(ProcessIsolated(FMUComponent("plant", two_mass_fmu[2]), spin=1e-4))
    for name in blocking.data.dtype.names:
        np.testing.assert_array_equal(blocking[name], spinning[name])
    with pytest.raises(ValueError, match=r"spin must be a number of seconds in \[0, 1\), "
                                         r"'adaptive' or None \(got -1\)"):
        ProcessIsolated(FMUComponent("plant", two_mass_fmu[2]), spin=-1)


def test_fmu_log_records_reach_the_master_log(build_test_fmu, caplog):
    """The child's Python log records (cosim.fmu.<name>, the FMU's messages) are
    re-logged in the master under their logger and level."""
    import logging

    from cosim.fmi.isolation_child import LOG_MARK
    from cosim.fmi.isolation_process import ChildOutput

    r, w = os.pipe()
    relay = ChildOutput(r, "plant")
    os.write(w, f"{LOG_MARK}30\tcosim.fmu.plant\tfmi2DoStep: step size too large\n"
                f"plain output\n".encode())
    os.close(w)
    with caplog.at_level(logging.DEBUG, logger="cosim.fmu.plant"), \
            caplog.at_level(logging.DEBUG, logger="cosim.fmi.isolation"):
        assert relay.drain() is False     # the writer closed: the end of the output
    relay.close()
    got = [(rec.name, rec.levelno, rec.getMessage()) for rec in caplog.records]
    assert got == [("cosim.fmu.plant", 30, "fmi2DoStep: step size too large"),
                   ("cosim.fmi.isolation", 20, "plant (isolated process) printed: plain output")]


# ---------------------------------------------------------------- the spin policy
# cosim.fmi.isolation_spin: the adaptive policy is a state machine fed with the outcome of
# each wait (it reads no clock), so these tests drive it by hand.

def _adaptive(**kw):
    from cosim.fmi.isolation_spin import AdaptiveSpin

    return AdaptiveSpin(**kw)


def test_adaptive_spin_window_follows_the_recent_hits():
    policy = _adaptive()
    assert policy.window() == 1e-4          # nothing known yet: the longest window
    policy.record(1e-4, True, 5e-6)
    assert policy.window() == pytest.approx(2e-5)     # 4 x the longest recent hit
    policy.record(2e-5, True, 1e-6)
    assert policy.window() == pytest.approx(2e-5)     # still the 5 us hit of the history
    for _ in range(8):                                # it leaves the history of 8
        policy.record(policy.window(), True, 1e-6)
    assert policy.window() == 1e-5                    # 4 us, raised to the shortest
    policy.record(1e-5, True, 9e-5)
    assert policy.window() == 1e-4                    # 360 us, cut to the longest
    assert (policy.hits, policy.misses, policy.blocked) == (11, 0, 0)


def test_adaptive_spin_window_is_no_longer_than_blocking_takes():
    policy = _adaptive(first_pause=2)
    policy.record(1e-4, False, 3e-4)
    policy.record(1e-4, False, 3e-4)            # back off: two waits that block
    policy.record(0.0, False, 3e-5)
    policy.record(0.0, False, 5e-5)
    assert policy.spinning and policy.window() == pytest.approx(5e-5)  # their median
    policy.record(policy.window(), True, 2e-6)  # the probe hits
    assert policy.window() == pytest.approx(1e-5)    # 8 us, raised to the shortest


def test_adaptive_spin_backs_off_after_two_misses_and_probes_again():
    policy = _adaptive()
    policy.record(1e-4, True, 5e-6)
    policy.record(2e-5, False, 3e-4)        # one miss: it keeps spinning
    assert policy.spinning and policy.window() == pytest.approx(2e-5)
    policy.record(2e-5, True, 5e-6)
    policy.record(2e-5, False, 3e-4)        # the second among the last 8: back off
    assert not policy.spinning
    pattern = []
    for _ in range(4 + 1 + 8 + 1 + 16 + 1):  # every wait misses or blocks
        window = policy.window()
        pattern.append(window > 0)
        policy.record(window, False, 3e-4)
    # blocked 4 waits, one probe (the longest window: the history was forgotten),
    # then twice the pause after each probe that misses
    assert pattern == [False] * 4 + [True] + [False] * 8 + [True] + [False] * 16 + [True]
    assert (policy.hits, policy.misses, policy.blocked) == (2, 5, 28)


def test_adaptive_spin_pause_is_bounded_and_a_probe_that_hits_resumes_spinning():
    policy = _adaptive(first_pause=4, longest_pause=16)
    policy.record(1e-4, False, 1.0)
    policy.record(1e-4, False, 1.0)
    pauses, run = [], 0
    for _ in range(200):
        window = policy.window()
        if window:
            pauses.append(run)
            run = 0
        else:
            run += 1
        policy.record(window, False, 1.0)
    assert pauses[:5] == [4, 8, 16, 16, 16] and set(pauses[2:]) == {16}
    while policy.window() == 0:
        policy.record(0.0, False, 1.0)
    policy.record(policy.window(), True, 5e-6)   # the probe hits: spinning again
    assert policy.spinning
    for _ in range(3):
        policy.record(policy.window(), True, 5e-6)
    policy.record(policy.window(), False, 1.0)
    policy.record(policy.window(), False, 1.0)   # backs off for the doubled pause
    waits = 0
    while policy.window() == 0:
        policy.record(0.0, False, 1.0)
        waits += 1
    assert waits == 16
    policy.record(policy.window(), True, 5e-6)
    for _ in range(8):                           # a whole history of hits: forgiven
        policy.record(policy.window(), True, 5e-6)
    policy.record(policy.window(), False, 1.0)
    policy.record(policy.window(), False, 1.0)
    waits = 0
    while policy.window() == 0:
        policy.record(0.0, False, 1.0)
        waits += 1
    assert waits == 4


def test_adaptive_spin_parameters_are_checked():
    with pytest.raises(ValueError, match=r"0 < shortest <= longest \(got 0.001, 0.0001\)"):
        _adaptive(shortest=1e-3)
    with pytest.raises(ValueError, match=r"misses_to_back_off must be in \[1, history = 8\] "
                                         r"\(got 9\)"):
        _adaptive(misses_to_back_off=9)
    with pytest.raises(ValueError, match=r"1 <= first_pause <= longest_pause \(got 8, 4\)"):
        _adaptive(first_pause=8, longest_pause=4)


def test_spin_settings_make_their_policies(monkeypatch):
    from cosim.fmi import isolation_spin
    from cosim.fmi.isolation_spin import AdaptiveSpin, FixedSpin, NeverSpin, make_spin_policy

    monkeypatch.setattr(isolation_spin, "cores_available", lambda: 2)
    assert isinstance(make_spin_policy(None), AdaptiveSpin)
    assert isinstance(make_spin_policy("adaptive"), AdaptiveSpin)
    never = make_spin_policy(0)
    assert isinstance(never, NeverSpin) and never.window() == 0 and never.always_wake
    fixed = make_spin_policy(1e-4)
    assert isinstance(fixed, FixedSpin) and fixed.window() == 1e-4
    assert not fixed.always_wake
    fixed.record(1e-4, False, 1.0)
    assert fixed.window() == 1e-4                 # a fixed window learns nothing
    monkeypatch.setattr(isolation_spin, "cores_available", lambda: 1)
    assert isinstance(make_spin_policy(None), NeverSpin)   # one core: spinning never pays
    assert isinstance(make_spin_policy(1e-4), FixedSpin)   # unless asked for


class _Clock:
    """A clock that advances ``tick`` seconds at each reading (``jump`` at reading
    ``at``), and flips a control word at reading ``flip``."""

    def __init__(self, control, tick=2.0 ** -24, flip=None, at=None, jump=0.0):
        self.control, self.tick, self.flip, self.at, self.jump = control, tick, flip, at, jump
        self.now, self.readings = 0.0, 0

    def __call__(self):
        self.readings += 1
        self.now += self.jump if self.readings == self.at else self.tick
        if self.readings == self.flip:
            self.control[0] = 1
        return self.now


@pytest.mark.parametrize("flip,at,expected", [(None, None, "MISS"), (50, None, "HIT"),
                                              (None, 30, "PREEMPTED"), (50, 30, "PREEMPTED"),
                                              (50, 51, "PREEMPTED")])
def test_spin_until_changed_outcomes(flip, at, expected):
    from cosim.fmi import isolation_spin

    control = [0]
    clock = _Clock(control, flip=flip, at=at, jump=1e-3)   # ticks of 60 ns, exact
    outcome = isolation_spin.spin_until_changed(control, 0, 0, 100 * clock.tick,
                                                clock=clock)
    assert outcome == getattr(isolation_spin, expected)
    if expected == "MISS":
        assert clock.readings == 1 + 100      # the start, 100 ticks, then given up
    if expected == "HIT":
        assert control[0] == 1 and clock.readings == 51
    assert isolation_spin.spin_until_changed([1], 0, 0, 1e-5, clock=clock) == isolation_spin.HIT


@pytest.mark.parametrize("spin", [None, 0, 1e-4, 1e-6])
def test_results_are_bit_identical_whatever_the_spin(two_mass_fmu, build_test_fmu, spin):
    """The plant (no feedthrough, one round trip a step) and a feedthrough FMU (two),
    with the default adaptive policy, no spin, a fixed window and a window so short
    that every wait blocks: the same numbers bit for bit as in process; every wait of
    the parent is counted once by its policy."""
    class Counted(ProcessIsolated):
        exchanges = 0

        def _exchange(self, op, call):
            Counted.exchanges += 1
            return super()._exchange(op, call)

    direct = _run(FMUComponent("plant", two_mass_fmu[2]), stop=0.2)
    plant = Counted(FMUComponent("plant", two_mass_fmu[2]), spin=spin)
    isolated = _run(plant, stop=0.2)
    for name in direct.data.dtype.names:
        np.testing.assert_array_equal(direct[name], isolated[name])
    # setup, the outputs at t = 0, 200 steps (their outputs come with the reply), terminate
    assert Counted.exchanges == 1 + 1 + 200 + 1
    if spin is None:
        policy = plant._policy
        assert policy.hits + policy.misses + policy.blocked == Counted.exchanges

    def run(component):
        return Master([Expression("src", expression="3*sin(20*t) + 1"), component],
                      [Connection("src", "y", "plant", "u")],
                      MasterOptions(stop=0.05, step=H)).run()
    path = build_test_fmu("Feedthrough", 2)
    direct = run(FMUComponent("plant", path))
    isolated = run(ProcessIsolated(FMUComponent("plant", path), spin=spin))
    for name in direct.data.dtype.names:
        np.testing.assert_array_equal(direct[name], isolated[name])


@pytest.mark.parametrize("spin", [None, 0, 1e-4])
def test_a_stopped_child_is_bounded_by_the_call_timeout_whatever_the_spin(two_mass_fmu,
                                                                          spin):
    """The child SIGSTOPped from outside between two calls (while it waits for the
    next request, spinning or blocked): the next call neither hangs nor spins
    forever; it fails after call_timeout, the child's group killed and reaped."""
    import signal

    plant = _Watched(FMUComponent("plant", two_mass_fmu[2]), call_timeout=0.5, spin=spin)
    plant.setup(0.0)
    try:
        plant.set_inputs(np.array([2.0, 0, 0, 0, 0]))
        for k in range(20):
            plant.step(k * H, H)
        os.kill(plant.group, signal.SIGSTOP)
        began = time.monotonic()
        with pytest.raises(CallTimedOut) as exc:
            plant.step(20 * H, H)
        waited = time.monotonic() - began
    finally:
        plant.terminate()
    assert 0.5 <= waited < 10, waited
    assert (exc.value.call, exc.value.time, exc.value.seconds) == ("step", 20 * H, 0.5)
    assert plant._process is None
    assert _wait_group_gone(plant.group) == []
