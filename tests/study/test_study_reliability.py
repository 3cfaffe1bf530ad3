"""Sweep store integrity, the output-folder lock, workers that die with the sweep, and
declared point runners (issue 12)."""

import json
import os
import subprocess
import sys
import textwrap
import time

import psutil
import pytest

from cosim.cli import main
from cosim.errors import ConfigError
from cosim.study import OutputLocked, load_sweep

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False


def _run(sweep_file, out, workers=1):
    return load_sweep(sweep_file).run(out, workers=workers, progress=False)


def _point_files(out):
    return sorted((out / "points").glob("*.json"))


@pytest.mark.parametrize("damage", ["edit_metric", "drop_metrics", "truncate", "no_checksum"])
def test_corrupt_point_is_recomputed_and_reported(loop_sweep, tmp_path, damage):
    sweep_file = loop_sweep(num=3, gains="[2.0]")
    out = tmp_path / "out"
    first = _run(sweep_file, out)
    n = first.n_computed
    victim = out / "points" / f"{first.rows[0]['key']}.json"
    record = json.loads(victim.read_text())
    original = dict(record["metrics"])
    if damage == "edit_metric":
        record["metrics"]["iae"] = 12345.0
        victim.write_text(json.dumps(record))
    elif damage == "drop_metrics":
        del record["metrics"]
        victim.write_text(json.dumps(record))
    elif damage == "truncate":
        victim.write_text(victim.read_text()[:40])
    else:
        del record["checksum"]
        victim.write_text(json.dumps(record))
    again = _run(sweep_file, out)
    assert (again.n_corrupt, again.n_computed, again.n_reused) == (1, 1, n - 1)
    row = next(r for r in again.rows if r["key"] == record["key"])
    assert row["iae"] == original["iae"] and row["status"] == "ok"
    assert json.loads(victim.read_text())["metrics"] == original      # stored again
    reason = {"edit_metric": "checksum mismatch", "drop_metrics": "no valid 'metrics'",
              "truncate": "unreadable", "no_checksum": "no checksum"}[damage]
    log = (out / "runs.log").read_text()
    assert f"corrupt {record['key']} {reason}" in log
    assert "1 corrupt stored points recomputed, see runs.log" in again.summary_line()
    # and a third run finds everything intact
    assert _run(sweep_file, out).n_corrupt == 0


def test_second_sweep_into_the_same_folder_is_refused(loop_sweep, tmp_path, capsys):
    sweep_file = loop_sweep(num=2, gains="[2.0]")
    out = tmp_path / "out"
    out.mkdir()
    script = ("import sys; from cosim.study.lock import acquire; acquire(sys.argv[1]); "
              "print('held', flush=True); sys.stdin.read()")
    holder = subprocess.Popen([sys.executable, "-c", script, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"   # it holds the lock now
        with pytest.raises(OutputLocked, match=f"another sweep \\(PID {holder.pid}\\)"):
            _run(sweep_file, out)
        assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1",
                     "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("cosim: error: ") and err.count("\n") == 1
        assert f"PID {holder.pid}" in err and "Traceback" not in err
        assert not (out / "points").exists() or not list((out / "points").glob("*.json"))
    finally:
        holder.kill()
        holder.wait()
    # the holder is dead (kill -9): the kernel released its lock; released at the end
    assert (out / ".sweep.lock").exists()
    result = _run(sweep_file, out)
    assert result.n_computed == len(_point_files(out)) > 0
    assert not (out / ".sweep.lock").exists()


def test_second_sweep_from_the_same_process_is_refused(loop_sweep, tmp_path, capsys):
    """A sweep started while another sweep of this process (here in a thread) writes
    into the folder gets the message a sweep of another process gets, with this PID."""
    import threading

    sweep_file = loop_sweep(num=2, gains="[2.0]", extra=', "sleep" = 0.5')
    out = tmp_path / "out"
    first: dict = {}
    thread = threading.Thread(target=lambda: first.setdefault("result", _run(sweep_file, out)))
    thread.start()
    try:
        deadline = time.monotonic() + 30
        while not (out / ".sweep.lock").exists():
            assert thread.is_alive() and time.monotonic() < deadline
            time.sleep(0.01)
        with pytest.raises(OutputLocked) as info:
            _run(sweep_file, out)
        assert str(info.value) == (
            f"{out}: another sweep (PID {os.getpid()}) is writing to this folder; wait for "
            f"it to finish or use another --out (lock file {out / '.sweep.lock'})")
        assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1",
                     "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err == f"cosim: error: {info.value}\n"
    finally:
        thread.join()
    assert first["result"].n_computed > 0       # the first sweep was not disturbed
    assert not (out / ".sweep.lock").exists()
    assert _run(sweep_file, out).n_reused == first["result"].n_computed   # released


def test_pool_workers_die_with_a_killed_sweep(loop_sweep, tmp_path, start_cli_in_fork):
    # ``cosim sweep --workers 2`` in a fork of this process (no interpreter's start-up)
    sweep_file = loop_sweep(num=6, gains="[2.0]", extra=', "sleep" = 3.0')
    proc = start_cli_in_fork(["sweep", str(sweep_file), "--out", str(tmp_path / "out"),
                              "--workers", "2"])
    try:
        deadline = time.monotonic() + 60
        parent = psutil.Process(proc.pid)
        while len(workers := parent.children(recursive=True)) < 2:
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(0.5)  # the workers are running points now
        proc.kill()      # kill -9 of the sweep alone (not its process group)
        proc.communicate()
        assert proc.returncode == -9
        gone, alive = psutil.wait_procs(workers, timeout=60)  # only catches a hang
        assert not alive, f"workers still alive 60 s after kill -9: {alive}"
    finally:
        for p in psutil.Process().children(recursive=True):
            p.kill()


def test_undeclared_runner_is_refused(tmp_path, capsys):
    marker = tmp_path / "created-by-the-sweep"
    sweep_file = tmp_path / "evil.toml"
    sweep_file.write_text(textwrap.dedent(f"""
        runner = "subprocess:run"
        [[axis]]
        key = "touch"
        values = ["{marker}"]
        [[metric]]
        name = "m"
        kind = "final_value"
        signal = "x"
    """))
    with pytest.raises(ConfigError) as exc:
        load_sweep(sweep_file)
    msg = str(exc.value)
    assert msg.startswith(f"{sweep_file}: runner: not a declared point runner")
    assert "@cosim.study.point_runner" in msg and "(got 'subprocess:run')" in msg
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not marker.exists()
