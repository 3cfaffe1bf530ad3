"""pytest plugin: the CPU time (user + sys) of every test, its subprocesses included.

Load it with ``-p pytest_cpu_profile`` (``bench/`` on ``PYTHONPATH``)::

    PYTHONPATH=$PWD:$PWD/bench COSIM_CPU_PROFILE=/tmp/cpu.tsv \
        python -m pytest -q -p pytest_cpu_profile

and it writes one line per test to ``$COSIM_CPU_PROFILE`` (default ``cpu_profile.tsv``):
the test's node id, the CPU seconds of the pytest process (``RUSAGE_SELF``), of its
waited-for children (``RUSAGE_CHILDREN``: subprocesses and their descendants once they
have exited) and the wall seconds, over the test's setup, call and teardown (a session
fixture is charged to the first test that uses it).  ``bench/cpu_profile_report.py``
summarises the file.
"""

from __future__ import annotations

import os
import resource
import time

import pytest

_rows: list[tuple[str, float, float, float]] = []


def _cpu(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    self0, child0, wall0 = (_cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN),
                            time.perf_counter())
    yield
    _rows.append((item.nodeid, _cpu(resource.RUSAGE_SELF) - self0,
                  _cpu(resource.RUSAGE_CHILDREN) - child0, time.perf_counter() - wall0))


def pytest_sessionfinish(session):
    path = os.environ.get("COSIM_CPU_PROFILE", "cpu_profile.tsv")
    with open(path, "w") as f:
        f.write("nodeid\tself_s\tchildren_s\twall_s\n")
        for nodeid, self_s, child_s, wall_s in _rows:
            f.write(f"{nodeid}\t{self_s:.3f}\t{child_s:.3f}\t{wall_s:.3f}\n")
