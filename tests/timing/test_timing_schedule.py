"""Tasks on a shared processor: the schedule against hand-computed tables of start
and response times, exactly (fixed-priority preemptive and EDF), from the scheduler and
from a scenario whose controllers share one CPU (their delays are the response times)."""

from __future__ import annotations

import numpy as np
import pytest

import cosim
from cosim.timing.schedule import schedule_jobs
from timing_components import HERE

# Three tasks (period, execution time, priority), released together at 0, over the
# hyperperiod [0, 20): the schedule worked out by hand, event by event:
#   0-1 t1 | 1-3 t2 | 3-4 t3 | 4-5 t1 (preempts t3) | 5-7 t2 | 7-8 t3 | 8-9 t1 |
#   9-10 t3 (done: R = 10) | 10-12 t2 | 12-13 t1 | 13-15 t3 | 15-16 t2 | 16-17 t1
#   (preempts t2) | 17-18 t2 (R = 3) | 18-19 t3 (done: R = 9) | idle
FP_TASKS = [(4.0, 1.0, 1), (5.0, 2.0, 2), (10.0, 3.0, 3)]
FP_START = [[0, 4, 8, 12, 16], [1, 5, 10, 15], [3, 13]]
FP_RESPONSE = [[1, 1, 1, 1, 1], [3, 2, 2, 3], [10, 9]]

# EDF, two tasks (period = deadline, execution time) with U = 0.971 over [0, 30); a tie
# of deadlines (t = 30: both 35) goes to the earlier release:
#   0-2 t1 | 2-6 t2 (dl 7 < 10) | 6-8 t1 | 8-12 t2 (dl 14 < 15) | 12-14 t1 | 14-15 t2 |
#   15-17 t1 (dl 20 < 21: preempts) | 17-20 t2 | 20-22 t1 | 22-26 t2 (dl 28 < 30) |
#   26-28 t1 | 28-32 t2 (dl 35 = 35, released first) | 32-34 t1
EDF_TASKS = [(5.0, 2.0), (7.0, 4.0)]
EDF_START = [[0, 6, 12, 15, 20, 26], [2, 8, 14, 22, 28]]
EDF_RESPONSE = [[2, 3, 4, 2, 2, 3], [6, 5, 6, 5, 4]]


def periodic(tasks, horizon):
    releases = [np.arange(0.0, horizon, t[0]) for t in tasks]
    return releases, [np.full(len(r), t[1]) for r, t in zip(releases, tasks, strict=True)]


def test_fixed_priority_schedule_equals_the_hand_computed_table():
    releases, execution = periodic(FP_TASKS, 20.0)
    jobs = schedule_jobs(releases, execution, "fixed-priority",
                         priorities=[t[2] for t in FP_TASKS])
    for j, start, response in zip(jobs, FP_START, FP_RESPONSE, strict=True):
        assert j.start.tolist() == start
        assert j.response.tolist() == response


def test_edf_schedule_equals_the_hand_computed_table_and_differs_from_rate_monotonic():
    releases, execution = periodic(EDF_TASKS, 30.0)
    jobs = schedule_jobs(releases, execution, "edf", deadlines=[t[0] for t in EDF_TASKS])
    for j, start, response in zip(jobs, EDF_START, EDF_RESPONSE, strict=True):
        assert j.start.tolist() == start
        assert j.response.tolist() == response
    # every deadline met under EDF; rate-monotonic priorities miss t2's first one:
    # 0-2 t1, 2-5 t2, 5-7 t1, 7-8 t2: finished at 8 > 7
    assert all((j.response <= t[0]).all() for j, t in zip(jobs, EDF_TASKS, strict=True))
    rm = schedule_jobs(releases, execution, "fixed-priority", priorities=[1, 2])
    assert rm[1].finish[0] == 8.0


def test_offsets_and_idle_time():
    jobs = schedule_jobs([np.array([1.0, 6.0]), np.array([0.5])],
                         [np.array([1.0, 1.0]), np.array([2.0])], "fixed-priority",
                         priorities=[0, 1])
    assert jobs[0].start.tolist() == [1.0, 6.0] and jobs[0].finish.tolist() == [2.0, 7.0]
    assert jobs[1].start.tolist() == [0.5] and jobs[1].finish.tolist() == [3.5]


def shared_cpu_scenario(tmp_path, policy: str, tasks, stop: float):
    lines = ["[simulation]", f"stop = {stop!r}", "step = 0.5",
             f'[processors.cpu]\npolicy = "{policy}"']
    conns = []
    for i, task in enumerate(tasks, 1):
        module = HERE / "timing_components.py"
        lines += [f'[components.plant{i}]\nclass = "{module}:FirstOrderPlant"',
                  f'[components.ctrl{i}]\nclass = "{module}:Proportional"',
                  f"sample_period = {task[0]!r}", 'timing.cpu = "cpu"',
                  f'timing.execution_time = {{distribution = "constant", value = {task[1]!r}}}']
        if policy == "fixed-priority":
            lines.append(f"timing.priority = {task[2]}")
        conns += [f'"plant{i}.x -> ctrl{i}.x"', f'"ctrl{i}.u -> plant{i}.u"']
    path = tmp_path / "cpu.toml"
    path.write_text(f"connections = [{', '.join(conns)}]\n" + "\n".join(lines) + "\n")
    return cosim.load_scenario(path)


@pytest.mark.parametrize("policy, tasks, starts, responses, stop", [
    ("fixed-priority", FP_TASKS, FP_START, FP_RESPONSE, 19.5),
    ("edf", EDF_TASKS, EDF_START, EDF_RESPONSE, 29.5)])
def test_shared_cpu_scenario_delays_are_the_hand_computed_response_times(
        tmp_path, policy, tasks, starts, responses, stop):
    sc = shared_cpu_scenario(tmp_path, policy, tasks, stop)
    master = sc.build_master()
    result = master.run()
    assert result.status == "ok"
    for i, (start, response) in enumerate(zip(starts, responses, strict=True), 1):
        s = master.timing_schedules[f"ctrl{i}"]
        assert s.sample_time.tolist() == list(np.arange(0.0, stop + 0.5, tasks[i - 1][0]))
        assert s.start.tolist() == start
        assert (s.finish - s.sample_time).tolist() == response
        assert s.delay.tolist() == response          # the loop's delay is the response time
        # the plant gets each output from its job's finish on: u = -2 x(release)
        t, u, x = result.data["time"], result.data[f"ctrl{i}.u"], result.data[f"plant{i}.x"]
        expected = np.zeros(len(t))
        for k, finish in enumerate(s.finish):
            expected[t >= finish] = -2.0 * x[s.sample_point[k]]
        np.testing.assert_array_equal(u, expected)


def test_edf_relative_deadline_key_decides_the_order(tmp_path):
    # two tasks released together (period 10, execution 2): by default the deadlines tie
    # and declaration order wins; ctrl2's deadline = 3 puts it first
    sc = shared_cpu_scenario(tmp_path, "edf", [(10.0, 2.0), (10.0, 2.0)], 9.5)
    first = sc.build_master().timing_schedules
    assert first["ctrl1"].start.tolist() == [0.0] and first["ctrl2"].start.tolist() == [2.0]
    later = sc.with_overrides({"components.ctrl2.timing.deadline": 3.0}).build_master() \
        .timing_schedules
    assert later["ctrl2"].start.tolist() == [0.0] and later["ctrl2"].delay.tolist() == [2.0]
    assert later["ctrl1"].start.tolist() == [2.0] and later["ctrl1"].delay.tolist() == [4.0]


def test_equal_priorities_run_in_declaration_order_without_preempting_each_other():
    # a runs first (declared first); b, released while a runs, waits: same priority
    jobs = schedule_jobs([np.array([0.0]), np.array([0.0, 1.5])],
                         [np.array([2.0]), np.array([1.0, 1.0])], "fixed-priority",
                         priorities=[1, 1])
    assert jobs[0].start.tolist() == [0.0] and jobs[0].finish.tolist() == [2.0]
    assert jobs[1].start.tolist() == [2.0, 3.0] and jobs[1].finish.tolist() == [3.0, 4.0]
