"""pytest plugin: the CPU time (user + sys) of every test, its subprocesses included.

Load it with ``-p pytest_cpu_profile`` (``bench/`` on ``PYTHONPATH``)::

    PYTHONPATH=$PWD:$PWD/bench COSIM_CPU_PROFILE=/tmp/cpu.tsv \
        python -m pytest -q -p pytest_cpu_profile

and it writes one line per test to ``$COSIM_CPU_PROFILE`` (default ``cpu_profile.tsv``):
the test's node id, the CPU seconds of the pytest process (``RUSAGE_SELF``), of its
waited-for children (``RUSAGE_CHILDREN``: subprocesses and their descendants once they
have exited) and the wall seconds, over the test's setup, call and teardown (a session
fixture is charged to the first test that uses it), then the system part of each CPU
figure (``self_sys_s``, ``children_sys_s``: time in the kernel, for forks, page faults and
file writes).  ``bench/cpu_profile_report.py``
summarises the file.
"""

from __future__ import annotations

import os
import resource
import time

import pytest

_rows: list[tuple[str, float, float, float, float, float]] = []


def _cpu(who: int) -> tuple[float, float]:
    """(user + sys, sys) CPU seconds of ``who``."""
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime, usage.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    (self0, self_sys0), (child0, child_sys0) = (_cpu(resource.RUSAGE_SELF),
                                                _cpu(resource.RUSAGE_CHILDREN))
    wall0 = time.perf_counter()
    yield
    (self1, self_sys1), (child1, child_sys1) = (_cpu(resource.RUSAGE_SELF),
                                                _cpu(resource.RUSAGE_CHILDREN))
    _rows.append((item.nodeid, self1 - self0, child1 - child0, time.perf_counter() - wall0,
                  self_sys1 - self_sys0, child_sys1 - child_sys0))


def pytest_sessionfinish(session):
    path = os.environ.get("COSIM_CPU_PROFILE", "cpu_profile.tsv")
    with open(path, "w") as f:
        f.write("nodeid\tself_s\tchildren_s\twall_s\tself_sys_s\tchildren_sys_s\n")
        for nodeid, self_s, child_s, wall_s, self_sys, child_sys in _rows:
            f.write(f"{nodeid}\t{self_s:.3f}\t{child_s:.3f}\t{wall_s:.3f}"
                    f"\t{self_sys:.3f}\t{child_sys:.3f}\n")
