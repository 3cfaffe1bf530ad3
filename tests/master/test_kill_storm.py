"""Kill storms (tests/master/kill_storm.py): result writers killed with SIGKILL at
random moments; after each kill the folder, repaired as the next reader repairs it,
holds whole rows that numpy and fmpy read, exactly on the time grid with their exact
values, and result.json says "killed" with the rows kept.  The larger storm is
``bench/kill_storm.py``."""

import pytest

from kill_storm import run_storm, stream_storm


def check(r, kills):
    assert r.kills == kills, r.summary()
    assert (r.torn, r.unreadable, r.errors) == (0, 0, 0), f"{r.summary()}; {r.examples}"
    assert r.killed_status + r.not_running == kills and r.rows > 0, r.summary()


def test_200_stream_writers_killed_at_random(tmp_path):
    r = stream_storm(tmp_path / "out", 200, seed=7)
    check(r, 200)
    # the kills land inside writes: torn files, every one repaired (how many depends on
    # the timing, so it is reported, not asserted)
    print(r.summary())


@pytest.mark.slow
def test_2000_stream_writers_killed_at_random(tmp_path):
    r = stream_storm(tmp_path / "out", 2000, seed=11)
    check(r, 2000)
    assert r.torn_before_repair > 0, r.summary()


@pytest.mark.slow
def test_cosim_run_killed_at_random(build_test_fmu, tmp_path):
    r = run_storm(tmp_path, 30, build_test_fmu("StepCrash", 2), seed=3)
    check(r, 30)
    assert r.killed_status >= 15, r.summary()  # every other one killed while running
