"""Streamed results (issue 12, "data lost"): the CSV grows in chunks as the run goes,
memory is bounded, a recording too large for memory is refused before the run with
its estimate, a full disk is a one-line error that keeps what was written, and the
scenario key ``simulation.timeout`` ends a run with its partial result."""

import errno
import json
import os

import numpy as np
import pytest
from fmpy.util import read_csv

import cosim
from cosim.cli import main
from cosim.components.sources import Constant, Expression
from cosim.errors import ConfigError
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.results import recording, streaming
from cosim.results.recording import RecordingTooLarge
from cosim.results.run_result import write_csv
from cosim.results.streaming import ResultStream
from cosim.runtime.watchdog import RunTimeout

H = 1e-3


@pytest.fixture
def ramp(build_test_fmu, tmp_path):
    fmu = build_test_fmu("StepCrash", 2)

    def make(stop=0.2, mode=0, **sim):
        return cosim.Scenario.from_dict({
            "simulation": {"stop": stop, "step": H, **sim},
            "components": {"src": {"source": "constant", "value": 2.0},
                           "w": {"source": "expression", "expression": "sin(3*t)"},
                           "plant": {"fmu": str(fmu), "parameters": {"mode": mode}}},
            "connections": ["src.y -> plant.u"],
        }, base_dir=tmp_path)

    return make


def check_ramp(data, n):
    t = np.arange(n) * H
    np.testing.assert_array_equal(data["time"], t)
    # x is the sum of n increments: its round-off grows like n * eps
    rtol = max(1e-12, 4 * len(t) * np.finfo(float).eps)
    np.testing.assert_allclose(data["plant.x"], 2 * t, rtol=rtol, atol=1e-14)
    np.testing.assert_allclose(data["w.y"], np.sin(3 * t), rtol=0, atol=1e-15)


@pytest.mark.parametrize("chunk", [3, 8192])
def test_streamed_csv_is_the_file_written_at_the_end(ramp, tmp_path, monkeypatch, chunk):
    monkeypatch.setattr(streaming, "MAX_CHUNK_ROWS", chunk)
    r = ramp().run(tmp_path / "out")
    csv = (tmp_path / "out" / "result.csv")
    write_csv(tmp_path / "ref.csv", r.data)
    assert csv.read_bytes() == (tmp_path / "ref.csv").read_bytes()
    check_ramp(read_csv(csv), 201)
    meta = json.loads((tmp_path / "out" / "result.json").read_text())
    assert meta["status"] == "ok" and meta["rows"] == 201 and meta["time_reached"] == 0.2
    assert "pid" not in meta and not [p for p in os.listdir(tmp_path / "out") if "tmp" in p]


def test_recording_larger_than_memory_streams_without_keeping_rows(ramp, tmp_path,
                                                                   monkeypatch, caplog):
    monkeypatch.setattr(recording, "MEMORY_LIMIT", 1000)     # bytes: 201 x 4 x 8 is over
    monkeypatch.setattr(streaming, "MAX_CHUNK_ROWS", 16)      # the buffer: 16 rows
    r = ramp().run(tmp_path / "out")
    assert "not kept in memory" in caplog.text
    assert len(r.data) == 0 and r.rows == 201 and r.data.dtype.names == (
        "time", "src.y", "w.y", "plant.x")
    assert "201 points" in r.summary()
    check_ramp(read_csv(tmp_path / "out" / "result.csv"), 201)


def test_in_memory_recording_over_the_limit_is_refused_with_the_estimate(ramp):
    """stop = 1e6 s at H = 1 ms: 1e9 + 1 points x 4 columns x 8 bytes = 29.8 GiB."""
    with pytest.raises(RecordingTooLarge) as exc:
        ramp(stop=1e6).build_master().run()
    msg = str(exc.value)
    rows = 10**9 + 1
    assert f"{rows * 4 * 8 / 2**30:.3g} GiB" in msg == msg.strip()  # 29.8 GiB
    assert f"{rows} points x 4 columns x 8 bytes" in msg
    for fix in ("recording.every", "recording.signals", "--out"):
        assert fix in msg
    assert "\n" not in msg and isinstance(exc.value, ConfigError)


@pytest.mark.parametrize("kept", [True, False])
def test_rollback_cuts_the_streamed_csv_back(build_test_fmu, tmp_path, monkeypatch, kept):
    """snapshot / restore with a stream: the CSV equals the straight run's."""
    monkeypatch.setattr(streaming, "MAX_CHUNK_ROWS", 7)
    if not kept:
        monkeypatch.setattr(recording, "MEMORY_LIMIT", 100)

    def master():
        return Master([Constant("src", value=2.0), Expression("w", expression="sin(3*t)"),
                       FMUComponent("plant", build_test_fmu("StepCrash", 2))],
                      [Connection("src", "y", "plant", "u")], MasterOptions(stop=0.1, step=H))

    m = master()
    stream = ResultStream(tmp_path / "a")
    m.stream_results(stream)
    m.initialize()
    m.advance(23)
    snap = m.snapshot()
    m.advance(50)
    m.restore(snap)           # back into rows already on disk
    m.advance(9)
    m.restore(snap)
    m.advance()
    m.terminate()
    stream.finish({"status": "ok"})
    check_ramp(read_csv(tmp_path / "a" / "result.csv"), 101)
    assert stream.rows == 101


def test_full_disk_is_one_line_exit_2_and_keeps_the_rows(ramp, build_test_fmu, tmp_path,
                                                         write_scenario, monkeypatch, capsys):
    """ENOSPC on the chunk of 8 rows (chunks grow 1, 2, 4, 8, ... rows): the 7 rows
    written before stay, whole lines only."""
    sc = write_scenario(f"""
connections = ["src.y -> plant.u"]
[simulation]
stop = 0.2
step = 0.001
[components.src]
source = "constant"
value = 2.0
[components.w]
source = "expression"
expression = "sin(3*t)"
[components.plant]
fmu = "{build_test_fmu('StepCrash', 2)}"
""")
    monkeypatch.setattr(streaming, "MAX_CHUNK_ROWS", 10)
    real_write = os.write

    def write(fd, data):
        if bytes(data).count(b"\n") == 8:  # the disk fills up during this chunk
            n = real_write(fd, bytes(data)[:7])  # a partial line first
            assert n == 7
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(streaming.os, "write", write)
    out = tmp_path / "out"
    assert main(["run", str(sc), "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"cannot write {out / 'result.csv'}: No space left on device (errno 28 ENOSPC)" in err
    data = read_csv(out / "result.csv")
    check_ramp(data, len(data))
    assert len(data) == 1 + 2 + 4
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "failed" and "No space left" in meta["message"]
    assert meta["rows"] == len(data)
    assert sorted(os.listdir(out)) == ["result.csv", "result.json"]  # no .tmp left


def test_full_disk_for_the_json_leaves_no_tmp(tmp_path, monkeypatch):
    def dump(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(streaming.json, "dump", dump)
    with pytest.raises(streaming.ResultWriteError, match="result.json: No space left"):
        streaming.write_json_atomic(tmp_path / "result.json", {"a": 1})
    assert os.listdir(tmp_path) == []


def test_scenario_timeout_ends_the_run_with_its_partial_result(ramp, tmp_path):
    """A run of 1e4 s (1e7 points) under simulation.timeout = 2 s (StepCrash mode 8: from
    t = 0.5 every evaluation sleeps 1 ms, so that the 2 s are wall-clock time, not CPU)."""
    with pytest.raises(RunTimeout) as exc:
        # the Python loop: no numba load inside the 2 s on a loaded machine
        ramp(stop=1e4, mode=8, timeout=2.0, compiled=False).run(tmp_path / "out")
    r = exc.value.result
    assert r.status == "timeout" and r.message.startswith("timeout after 2 s at t = ")
    data = read_csv(tmp_path / "out" / "result.csv")
    assert 10 < len(data) == r.rows < 10**7
    check_ramp(data, len(data))
    meta = json.loads((tmp_path / "out" / "result.json").read_text())
    assert meta["status"] == "timeout" and meta["time_reached"] == data["time"][-1]
    assert meta["message"] == r.message


def test_timeout_key_checked_and_not_part_of_the_key(ramp):
    assert ramp(timeout=3.0).key() == ramp().key()
    for bad in (0, -1, "soon", True):
        with pytest.raises(ConfigError, match="simulation.timeout"):
            ramp(timeout=bad)


def test_docs_show_the_refusal_message_as_raised():
    """docs/master.md quotes the message for stop = 1e6 s at H = 1 ms, 9 signals."""
    import pathlib
    docs = (pathlib.Path(__file__).parents[2] / "docs" / "master.md").read_text()
    exc = RecordingTooLarge(10**9 + 1, 10, recording.MEMORY_LIMIT)
    assert f"\n{exc}\n" in docs and "74.5 GiB" in str(exc)


def test_writing_a_result_in_memory_on_a_full_disk(ramp, tmp_path, monkeypatch):
    """RunResult.write: a one-line ResultWriteError naming the file, no .tmp left."""
    r = ramp().run()

    def savetxt(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savetxt", savetxt)
    with pytest.raises(streaming.ResultWriteError) as exc:
        r.write(tmp_path / "out")
    assert str(exc.value) == (f"cannot write {tmp_path / 'out' / 'result.csv'}: No space "
                              f"left on device (errno 28 ENOSPC)")
    assert [p for p in os.listdir(tmp_path / "out") if "tmp" in p] == []


@pytest.mark.parametrize("written", [True, False])
def test_an_append_interrupted_around_its_write_is_settled(tmp_path, written):
    """A signal (KeyboardInterrupt) arriving just after, or instead of, a chunk's
    write: the next append and finish neither repeat nor lose a row."""
    stream = ResultStream(tmp_path)
    stream.open(["x"])
    block = np.column_stack([np.arange(6) * H, np.arange(6) * 2.0])
    stream.append(0, block[:2])
    real = stream._write_all

    def interrupted(data):
        if written:
            real(data)
        raise KeyboardInterrupt

    stream._write_all = interrupted
    with pytest.raises(KeyboardInterrupt):
        stream.append(2, block[2:4])
    stream._write_all = real
    done = stream.committed_rows()
    assert done == (4 if written else 2)
    stream.append(done, block[done:])
    stream.finish({"status": "interrupted"})
    data = read_csv(tmp_path / "result.csv")
    np.testing.assert_array_equal(data["time"], block[:, 0])
    np.testing.assert_array_equal(data["x"], block[:, 1])
