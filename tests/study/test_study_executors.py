"""The same sweep serially, in a process pool and on a dask LocalCluster: identical outputs."""

import json
import os
import sys
from pathlib import Path

import pytest

from cosim.study import load_sweep
from cosim.study.executors import ProcessExecutor, SerialExecutor, make_executor

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False

HERE = Path(__file__).resolve().parent

OUTPUTS = ("summary.csv", "refinement.csv", "critical.json", "critical.csv")


@pytest.fixture(scope="module")
def dask_client():
    """A real dask.distributed LocalCluster: 2 worker processes, 1 thread each, forked
    from this process (``distributed.worker.multiprocessing-method = "fork"``: a spawned
    worker imports dask, numpy and cosim anew, about 2 s of CPU each)."""
    import dask
    from dask.distributed import Client, LocalCluster

    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(HERE)] + sys.path)  # workers import helpers
    try:
        with dask.config.set({"distributed.worker.multiprocessing-method": "fork"}), \
                LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            yield client
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


def _outputs(out):
    return {name: (out / name).read_text() for name in OUTPUTS}


@pytest.mark.parametrize("kind", ["scenario", "function"])
def test_serial_pool_and_dask_give_identical_tables(kind, scenario_sweep, loop_sweep, tmp_path,
                                                    dask_client):
    # 5 sample periods (the last unstable) x 2 delays x 2 variants (one invalid): 20 rows
    sweep = load_sweep(scenario_sweep(periods="[0.01, 0.05, 0.2, 0.5, 1.25]")
                       if kind == "scenario" else loop_sweep())
    serial = sweep.run(tmp_path / "serial", workers=1)
    pool = sweep.run(tmp_path / "pool", workers=2)
    dask = sweep.run(tmp_path / "dask", client=dask_client)
    assert serial.executor == "serial"
    assert pool.executor == "2 local processes"
    assert dask.executor.startswith("dask cluster tcp://") and "(2 workers)" in dask.executor
    for name in ("pool", "dask"):  # the points really ran in other processes
        records = (tmp_path / name / "points").glob("*.json")
        pids = {json.loads(p.read_text())["pid"] for p in records}
        assert os.getpid() not in pids and pids
    ref = _outputs(tmp_path / "serial")
    assert len(ref["summary.csv"].splitlines()) == len(serial.rows) + 1 >= 17
    assert any(r["status"] == "diverged" for r in serial.rows)
    assert any(r["status"] == "failed" for r in serial.rows)
    assert _outputs(tmp_path / "pool") == ref
    assert _outputs(tmp_path / "dask") == ref
    assert serial.n_computed == pool.n_computed == dask.n_computed > 0


def test_make_executor_choices():
    assert isinstance(make_executor(1), SerialExecutor)
    ex = make_executor(3)
    assert isinstance(ex, ProcessExecutor) and ex.workers == 3
    with pytest.raises(ValueError, match="not both"):
        make_executor(2, client=object())
    with pytest.raises(ValueError, match=">= 1"):
        make_executor(0)


@pytest.mark.slow  # heavy end-to-end (seconds of CPU): python -m pytest -m slow
def test_cli_scheduler_address_runs_on_the_cluster(loop_sweep, tmp_path, dask_client, capsys):
    from test_study_cli import _main

    path = loop_sweep(num=4, gains="[2.0]")
    assert _main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler",
                  dask_client.scheduler.address]) == 0
    line = capsys.readouterr().out
    assert f"dask cluster {dask_client.scheduler.address} (2 workers)" in line
    serial = load_sweep(path).run(tmp_path / "s", workers=1)
    summary = (tmp_path / "o" / "summary.csv").read_text()
    assert summary == (tmp_path / "s" / "summary.csv").read_text()
    assert serial.n_computed > 0
