"""Tasks on one processor: each job's release, start and finish, event by event.

Every task is a sequence of jobs with release times and execution times; the processor
runs one job at a time and preempts: at every release and every finish the ready job of
highest precedence runs.  Two policies:

* ``"fixed-priority"``: precedence by the task's priority (the smaller number first, as
  in TrueTime), ties by the earlier release, then the task's order (a job never
  preempts one of equal priority);
* ``"edf"``: earliest absolute deadline first (release + the task's relative deadline),
  ties by the earlier release, then the task's order.

The schedule is computed exactly from the events (no time step): the finish of a job is
its start plus its execution time plus the time of the jobs that preempted it.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["POLICIES", "Jobs", "schedule_jobs"]

#: The scheduling policies.
POLICIES = ("fixed-priority", "edf")


@dataclass(frozen=True)
class Jobs:
    """The jobs of one task: arrays of one entry per job."""

    release: np.ndarray   #: when the job becomes ready
    start: np.ndarray     #: when it first runs
    finish: np.ndarray    #: when it completes

    @property
    def response(self) -> np.ndarray:
        """The response times ``finish - release``."""
        return self.finish - self.release


def schedule_jobs(releases: Sequence[np.ndarray], execution: Sequence[np.ndarray],
                  policy: str, *, priorities: Sequence[float] | None = None,
                  deadlines: Sequence[float] | None = None) -> list[Jobs]:
    """The preemptive schedule of several tasks' jobs on one processor.

    Parameters
    ----------
    releases : sequence of numpy.ndarray
        Per task, its jobs' release times (nondecreasing).
    execution : sequence of numpy.ndarray
        Per task, its jobs' execution times (>= 0), as many as releases.
    policy : {"fixed-priority", "edf"}
        The scheduling policy.
    priorities : sequence of float, optional
        Per task (``"fixed-priority"``): the smaller, the earlier.
    deadlines : sequence of float, optional
        Per task (``"edf"``): the relative deadline.

    Returns
    -------
    list of Jobs
        Per task.

    Raises
    ------
    ValueError
        An unknown policy, or a policy's per-task values missing.

    Examples
    --------
    >>> jobs = schedule_jobs([np.array([0.0]), np.array([0.0])],
    ...                      [np.array([1.0]), np.array([2.0])], "fixed-priority",
    ...                      priorities=[1, 2])
    >>> [float(j.finish[0]) for j in jobs]
    [1.0, 3.0]
    """
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; expected one of {', '.join(POLICIES)}")
    n_tasks = len(releases)
    if policy == "fixed-priority":
        if priorities is None:
            raise ValueError("fixed-priority scheduling needs the tasks' priorities")
    elif deadlines is None:
        raise ValueError("EDF scheduling needs the tasks' relative deadlines")
    # every job, by release time (stable: task order, then job order)
    task_of = np.concatenate([np.full(len(r), i) for i, r in enumerate(releases)]) \
        if n_tasks else np.zeros(0, dtype=int)
    job_of = np.concatenate([np.arange(len(r)) for r in releases]) if n_tasks else task_of
    rel = np.concatenate([np.asarray(r, dtype=float) for r in releases]) if n_tasks \
        else np.zeros(0)
    order = np.lexsort((job_of, task_of, rel))
    start = [np.full(len(r), np.nan) for r in releases]
    finish = [np.full(len(r), np.nan) for r in releases]
    remaining = [np.asarray(e, dtype=float).copy() for e in execution]
    ready: list[tuple[float, float, int, int]] = []   # (precedence, release, task, job)
    t = -np.inf
    nxt = 0
    total = len(order)
    done = 0

    def precedence(i: int, r: float) -> float:
        if policy == "fixed-priority":
            assert priorities is not None
            return float(priorities[i])
        assert deadlines is not None
        return r + float(deadlines[i])

    while done < total:
        if not ready:                        # idle until the next release
            t = max(t, float(rel[order[nxt]]))
        while nxt < total and rel[order[nxt]] <= t:
            j = order[nxt]
            i, k = int(task_of[j]), int(job_of[j])
            heapq.heappush(ready, (precedence(i, float(rel[j])), float(rel[j]), i, k))
            nxt += 1
        _, _, i, k = ready[0]
        if np.isnan(start[i][k]):
            start[i][k] = t
        next_release = float(rel[order[nxt]]) if nxt < total else np.inf
        end = t + remaining[i][k]
        if end <= next_release:              # runs to completion
            t = end
            remaining[i][k] = 0.0
            finish[i][k] = t
            heapq.heappop(ready)
            done += 1
        else:                                # runs until the next release, which may preempt
            remaining[i][k] -= next_release - t
            t = next_release
    return [Jobs(np.asarray(releases[i], dtype=float), start[i], finish[i])
            for i in range(n_tasks)]
