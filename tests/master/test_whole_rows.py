"""Whole rows after kill -9 (cosim.results.whole_rows, re-exported by cosim.results.streaming): a torn
last row is cut by the next reader (cosim plot, cosim.results.run_result.read_csv, a resumed sweep,
a new run in the folder), result.json "running" of a dead run becomes "killed", and a
file still being written is never changed."""

import doctest
import json
import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv as fmpy_read_csv

import cosim.results.whole_rows
from cosim.cli import main
from cosim.results import run_result as results
from cosim.results import streaming
from cosim.results.streaming import ResultInUse, ResultStream, repair_csv, repair_run
from cosim.study.points import saved_run_whole

H = 1e-3
PAGE = 4096

# streams 1000 rows, then a second chunk whose write the "kernel" cuts at the next page
# boundary before the process is killed by SIGKILL (what kill -9 does to a large write)
TORN_WRITER = """
import os, signal, sys
import numpy as np
from cosim.results import streaming
stream = streaming.ResultStream(sys.argv[1], metadata={"scenario": "torn"})
stream.open(["a.x", "a.y"])
t = np.arange(2000) * 1e-3
block = np.column_stack([t, 2 * t, np.sin(t)])
stream.append(0, block[:1000])
write = os.write
def cut(fd, data):
    write(fd, bytes(data[:4096 - os.fstat(fd).st_size % 4096]))
    os.kill(os.getpid(), signal.SIGKILL)
os.write = cut
stream.append(1000, block[1000:])
"""

# holds the writer's lock on a stream whose file ends in a partial row, until stdin closes
LIVE_WRITER = """
import os, sys
import numpy as np
from cosim.results import streaming
stream = streaming.ResultStream(sys.argv[1], metadata={"scenario": "live"})
stream.open(["a.x"])
t = np.arange(10) * 1e-3
stream.append(0, np.column_stack([t, 2 * t]))
os.write(stream._fd, b"0.01,0.0")  # a write in progress, as a reader may see it
print("ready", flush=True)
sys.stdin.read()
"""


def expected(n):
    t = np.arange(n) * H
    return t, 2 * t, np.sin(t)


def check_whole(csv, n):
    data = fmpy_read_csv(csv)
    t, x, y = expected(n)
    np.testing.assert_array_equal(data["time"], t)
    np.testing.assert_array_equal(data["a.x"], x)
    np.testing.assert_array_equal(data["a.y"], y)
    a = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    assert a.shape == (n, 3)


@pytest.fixture
def torn_folder(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", TORN_WRITER, str(out)], capture_output=True)
    assert proc.returncode == -9, proc.stderr
    return out


def test_docstring_example():
    r = doctest.testmod(cosim.results.whole_rows)
    assert r.attempted > 0 and r.failed == 0


def test_a_write_cut_by_sigkill_is_torn_and_cosim_plot_repairs_it(torn_folder, capsys):
    csv = torn_folder / "result.csv"
    raw = csv.read_bytes()
    assert len(raw) % PAGE == 0 and not raw.endswith(b"\n")  # cut at a page boundary
    whole = raw[: raw.rfind(b"\n") + 1]
    n = whole.count(b"\n") - 1
    # the torn row, cut in its last number, reads without an error, with a wrong value
    torn = fmpy_read_csv(csv)
    assert len(torn) == n + 1 and torn["time"][-1] == n * H
    assert torn["a.y"][-1] == float(raw.rsplit(b",", 1)[1]) != np.sin(n * H)
    assert n > 1000  # the first chunk, and the whole rows of the cut one
    before = json.loads((torn_folder / "result.json").read_text())
    assert before["status"] == "running"

    assert main(["plot", str(torn_folder), "--out", str(torn_folder / "p.png")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert (f"the run's process (pid {before['pid']}) died (kill -9, a crash or a power "
            f"loss) after t = {(n - 1) * H:g} s, before the run ended: result.json status "
            f"set to 'killed', result.csv keeps its {n} whole rows; a torn last row "
            f"({len(raw) - len(whole)} bytes) cut from result.csv") in err
    # the line docs/master.md quotes, with this run's numbers
    docs = (pathlib.Path(__file__).parents[2] / "docs" / "master.md").read_text()
    quoted = re.search(r"`(WARNING cosim\.results\.whole_rows: .*?)`", docs).group(1)
    pattern = re.sub(r"\\ out:", r"\\ .*:", re.sub(r"\d+(\\\.\d+)?", r"[0-9.]+",
                                                    re.escape(quoted)))
    assert re.fullmatch(pattern, err.strip()), (quoted, err)
    assert csv.read_bytes() == whole
    check_whole(csv, n)
    meta = json.loads((torn_folder / "result.json").read_text())
    assert meta["status"] == "killed" and meta["rows"] == n
    assert meta["time_reached"] == (n - 1) * H and meta["pid"] == before["pid"]
    assert meta["scenario"] == "torn"  # the rest of the metadata is kept
    # a second reader finds nothing to repair
    assert repair_run(torn_folder) is None and repair_csv(csv) == n


def test_results_read_csv_repairs_and_a_new_run_replaces_the_folder(torn_folder, caplog):
    csv = torn_folder / "result.csv"
    data = results.read_csv(csv)
    n = len(data)
    assert "cut a torn last row" in caplog.text and f"the {n} whole rows" in caplog.text
    check_whole(csv, n)
    stream = ResultStream(torn_folder, metadata={"scenario": "new"})  # cosim run again
    stream.open(["a.x", "a.y"])
    t, x, y = expected(5)
    stream.append(0, np.column_stack([t, x, y]))
    stream.finish({"status": "ok"})
    check_whole(csv, 5)
    assert json.loads((torn_folder / "result.json").read_text())["status"] == "ok"


@pytest.mark.parametrize("extra", [0, 1, 5, 17, 18, 19, 40])
def test_every_cut_in_the_last_rows_is_cut_back_to_whole_rows(tmp_path, extra):
    """A file cut after the header + 50 rows + ``extra`` bytes of the rows after."""
    t, x, y = expected(60)
    full = (b'"time","a.x","a.y"\n'
            + streaming.format_rows(np.column_stack([t, x, y])))
    lines = full.splitlines(keepends=True)
    keep = b"".join(lines[:51])
    cut = (keep + full[len(keep):])[: len(keep) + extra]
    csv = tmp_path / "result.csv"
    csv.write_bytes(cut)
    rows = 50 + cut[len(keep):].count(b"\n")
    assert repair_csv(csv) == rows
    assert csv.read_bytes() == b"".join(lines[: rows + 1])
    check_whole(csv, rows)


def test_a_header_only_file_reads_as_no_rows(tmp_path):
    csv = tmp_path / "result.csv"
    csv.write_bytes(b'"time","a.x"\n0.001,')
    assert repair_csv(csv) == 0 and csv.read_bytes() == b'"time","a.x"\n'
    data = results.read_csv(csv)
    assert data.dtype.names == ("time", "a.x") and len(data) == 0


def test_a_file_being_written_is_never_changed(tmp_path, capsys):
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", LIVE_WRITER, str(out)], text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline() == "ready\n"
        csv = out / "result.csv"
        raw = csv.read_bytes()
        assert raw.endswith(b"0.01,0.0")
        assert repair_csv(csv) == 10 and repair_run(out) is None
        assert csv.read_bytes() == raw
        assert json.loads((out / "result.json").read_text())["status"] == "running"
        data = results.read_csv(csv)  # the whole rows only
        np.testing.assert_array_equal(data["time"], np.arange(10) * H)
        assert csv.read_bytes() == raw
        with pytest.raises(ResultInUse, match="another running process is writing it"):
            ResultStream(out).open(["a.x"])
        assert csv.read_bytes() == raw
        assert main(["plot", str(out), "--out", str(tmp_path / "p.png")]) == 0
        assert csv.read_bytes() == raw
        capsys.readouterr()
        sc = tmp_path / "s.toml"
        sc.write_text('[simulation]\nstop = 0.01\nstep = 0.001\n'
                      '[components.src]\nsource = "constant"\nvalue = 1.0\n')
        assert main(["run", str(sc), "--out", str(out), "--no-plots"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(
            f"cosim: error: cannot write {csv}: another running process is writing it"), err
        assert csv.read_bytes() == raw
    finally:
        proc.stdin.close()
        proc.wait(timeout=60)
    assert repair_csv(csv) == 10  # the writer is gone: now cut
    assert csv.read_bytes() == raw[: raw.rfind(b"\n") + 1]


def test_a_stream_of_this_process_is_never_changed(tmp_path):
    stream = ResultStream(tmp_path)
    stream.open(["a.x"])
    stream.append(0, np.array([[0.0, 1.0]]))
    os.write(stream._fd, b"0.001,")
    before = (tmp_path / "result.csv").read_bytes()
    assert repair_csv(tmp_path / "result.csv") == 0 and repair_run(tmp_path) is None
    assert (tmp_path / "result.csv").read_bytes() == before
    os.ftruncate(stream._fd, len(before) - len(b"0.001,"))
    stream.finish({"status": "ok"})


def test_a_killed_saved_run_is_not_reused_by_a_resumed_sweep(torn_folder, tmp_path):
    assert saved_run_whole(str(torn_folder)) is False  # run again
    assert json.loads((torn_folder / "result.json").read_text())["status"] == "killed"
    assert (torn_folder / "result.csv").read_bytes().endswith(b"\n")
    ok = tmp_path / "ok"
    ok.mkdir()
    (ok / "result.csv").write_text('"time"\n0\n')
    assert saved_run_whole(str(ok)) is True           # a function runner's CSV alone
    (ok / "result.json").write_text('{"status": "diverged"}')
    assert saved_run_whole(str(ok)) is True           # ended: reused
    assert saved_run_whole(str(tmp_path / "missing")) is False


def test_a_supervisor_names_the_cause(torn_folder):
    line = repair_run(torn_folder, cause="was killed by SIGKILL")
    assert line.count("\n") == 0 and "was killed by SIGKILL after t = " in line
    meta = json.loads((torn_folder / "result.json").read_text())
    assert meta["message"].startswith(f"the run's process (pid {meta['pid']}) was killed "
                                      f"by SIGKILL after t = ")
