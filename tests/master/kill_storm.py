"""A kill storm: result writers killed with SIGKILL at random moments, the folder checked
after each kill.

Used by ``tests/master/test_kill_storm.py`` (bounded, seeded) and by the larger storm
``bench/kill_storm.py``.

Two kinds of writer:

* ``"stream"`` (cheap, hundreds of kills in seconds): a fork server
  (``python kill_storm.py --server ROWS``) imports cosim once and, for each kill, forks
  a child that streams ``ROWS`` rows into the folder with
  :class:`cosim.results.streaming.ResultStream` (the writer of ``cosim run``) in chunks of 1 to
  8192 rows; the text of the rows is formatted once in the server, so that the child
  spends its time in ``write`` (where a kill can cut a chunk short), and the parent
  kills the child a random 0 .. ``max_delay`` s after it has opened its stream;
* ``"run"`` (slow, about a second a kill): ``cosim run`` of a long scenario, killed a
  random time after its start (from before the stream opens to well into the run).

After each kill the folder is repaired as a reader does it
(:func:`cosim.results.streaming.repair_run`) and checked: ``result.csv`` ends with a whole row,
:func:`fmpy.util.read_csv` and :func:`numpy.loadtxt` read it, every row is complete and
exactly on the time grid with its exact values, and ``result.json`` says how the run
ended (``"killed"`` with the number of rows, or the status of a run that had ended).
The same folder is used for every kill: each writer starts in the folder its killed
predecessor left.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import random
import signal
import subprocess
import sys
import time
import warnings

import numpy as np

H = 1e-3
COLUMNS = ("a.sin", "a.cos", "a.ramp")
#: chunk sizes in rows, cycled (the recorder's 1, 2, 4, ... then up to 8192)
CHUNKS = (1, 2, 4, 8, 100, 8192, 3000, 8192, 8192, 5000)
#: times a child writes its rows over (rolled back in between), at most
LOOPS = 40


def expected_block(rows: int) -> np.ndarray:
    """The rows the stream writer writes: time, sin, cos, 2 t on the grid t = n H."""
    t = np.arange(rows) * H
    return np.column_stack([t, np.sin(t), np.cos(t), 2 * t])


@dataclasses.dataclass
class StormResult:
    """Counts of a storm."""

    kills: int = 0
    torn_before_repair: int = 0   #: kills that left a CSV not ending with a whole row
    torn: int = 0                 #: ... still so after the repair (must be 0)
    unreadable: int = 0           #: CSVs numpy or fmpy could not read, or wrong rows
    killed_status: int = 0        #: result.json "running" made "killed" by the repair
    not_running: int = 0          #: no run going when killed: it had ended, or had not
                                  #: opened its stream yet (the folder as it was)
    no_csv: int = 0               #: killed before its CSV existed (JSON: no CSV written)
    empty: int = 0                #: a CSV with its header only
    rows: int = 0                 #: whole rows found, over every kill
    errors: int = 0               #: the harness's own failures (a writer that failed)
    examples: list[str] = dataclasses.field(default_factory=list)

    def summary(self) -> str:
        return (f"{self.kills} kills, {self.torn} torn files (after repair), "
                f"{self.unreadable} unreadable; {self.torn_before_repair} torn before "
                f"the repair, {self.killed_status} 'running' made 'killed', "
                f"{self.not_running} not running when killed, {self.no_csv} without a CSV, "
                f"{self.empty} header only, {self.rows} rows checked, {self.errors} harness errors")

    def fail(self, text: str) -> None:
        if len(self.examples) < 10:
            self.examples.append(text)


# ------------------------------------------------------------------ the checks
def check_folder(out: pathlib.Path, result: StormResult, grid_values) -> np.ndarray | None:
    """Repair the folder as a reader does and check it (see the module docstring).

    ``grid_values(t) -> 2-D array`` gives the exact columns after ``time`` at times
    ``t`` (None: the values are not checked, only the grid).  Returns the rows as
    :func:`fmpy.util.read_csv` read them (None: no rows)."""
    from fmpy.util import read_csv

    from cosim.results.streaming import repair_run

    csv, js = out / "result.csv", out / "result.json"
    k = result.kills
    if csv.exists() and csv.stat().st_size and not csv.read_bytes().endswith(b"\n"):
        result.torn_before_repair += 1
    before = json.loads(js.read_text()) if js.exists() else {}
    line = repair_run(out)
    meta = json.loads(js.read_text()) if js.exists() else {}
    status = meta.get("status")
    if before.get("status") == "running":
        said = "no result.csv was written" if not csv.exists() else \
            f"result.csv keeps its {meta.get('rows')} whole rows"
        if status != "killed" or line is None or "\n" in line or said not in line:
            result.fail(f"kill {k}: status {status!r} after the repair, expected 'killed'; "
                        f"the repair said {line!r}")
            result.unreadable += 1
        result.killed_status += 1
    else:
        result.not_running += 1
    if not csv.exists():
        result.no_csv += 1
        return None
    data = csv.read_bytes()
    if not data.endswith(b"\n"):
        result.torn += 1
        result.fail(f"kill {k}: the CSV ends in a partial row after the repair: {data[-60:]!r}")
        return None
    lines = data.count(b"\n") - 1
    if status == "killed" and meta.get("rows") != lines:
        result.unreadable += 1
        result.fail(f"kill {k}: result.json rows {meta.get('rows')} != {lines} rows in the CSV")
    if lines == 0:
        result.empty += 1
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            a = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
        f = read_csv(csv)
    except Exception as exc:  # noqa: BLE001 - counted, with the reason
        result.unreadable += 1
        result.fail(f"kill {k}: unreadable ({type(exc).__name__}: {exc})")
        return None
    n = len(a)
    t = np.arange(n) * H
    ok = (a.shape == (lines, len(f.dtype.names)) and len(f) == n
          and np.array_equal(a[:, 0], t) and np.array_equal(f["time"], t))
    if ok and grid_values is not None:
        ok = np.array_equal(a[:, 1:], grid_values(t))
    if ok and status == "killed" and n and meta.get("time_reached") != t[-1]:
        ok = False
    if not ok:
        result.unreadable += 1
        result.fail(f"kill {k}: rows not whole or off the grid ({n} rows, last {a[-1]!r})")
    result.rows += n
    return f


# ------------------------------------------------------------------ stream writers
def _server(rows: int) -> None:
    """The fork server: one line ``DIR`` on stdin -> a child streaming into DIR; prints
    ``open PID`` (the child, its stream open) then ``dead STATUS`` (reaped)."""
    from cosim.results import streaming

    block = expected_block(rows)
    text = streaming.format_rows(block)
    ends = np.flatnonzero(np.frombuffer(text, dtype=np.uint8) == ord("\n")) + 1
    offsets = np.concatenate([[0], ends])
    for line in sys.stdin:
        out, seed = line.split()
        pid = os.fork()
        if pid == 0:
            code = 0
            try:
                _stream_child(pathlib.Path(out), int(seed), block, text, offsets, streaming)
            except BaseException:  # noqa: BLE001 - said on stderr, the parent sees "dead"
                import traceback

                traceback.print_exc()
                code = 3
            finally:
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        print(f"dead {status}", flush=True)


def _stream_child(out, seed, block, text, offsets, streaming) -> None:
    """Stream the rows; a few times over (rolled back to a random row in between, as
    a rollback of the run does), then finish."""
    rng = random.Random(seed)
    first = 0
    # the rows' text comes from the server's cache: the child's time goes to write
    streaming.format_rows = lambda b, tc=None: text[offsets[first]:offsets[first + len(b)]]
    stream = streaming.ResultStream(out, metadata={"storm": True})
    stream.open(list(COLUMNS))
    print(f"open {os.getpid()}", flush=True)
    for again in range(rng.randrange(LOOPS), -1, -1):
        k = 0
        while first < len(block):
            n = min(CHUNKS[k % len(CHUNKS)], len(block) - first)
            stream.append(first, block[first:first + n])
            first += n
            k += 1
        if again:
            first, _ = stream.rewind(rng.randrange(len(block)), read_back=False)
    stream.finish({"status": "ok"})
    while True:  # ended: wait for the kill
        signal.pause()


def stream_storm(folder, kills: int, seed: int = 0, rows: int = 2000,
                 max_delay: float = 0.008, report=None) -> StormResult:
    """``kills`` stream writers (``ResultStream``) killed at random in ``folder``."""
    rng = random.Random(seed)
    out = pathlib.Path(folder)
    result = StormResult()
    server = subprocess.Popen([sys.executable, __file__, "--server", str(rows)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    values = lambda t: expected_block(len(t))[:, 1:]  # noqa: E731 - t is the grid from 0
    try:
        for k in range(kills):
            server.stdin.write(f"{out} {rng.randrange(1 << 30)}\n")
            server.stdin.flush()
            line = server.stdout.readline().split()
            if not line:
                raise RuntimeError(f"the fork server ended (code {server.wait()})")
            if line[0] == "dead":  # the child failed before opening its stream
                result.kills += 1
                result.errors += 1
                result.fail(f"kill {k}: the writer failed before its stream opened "
                            f"(status {line[1]}; its traceback is on stderr)")
                continue
            pid = int(line[1])
            time.sleep(rng.uniform(0.0, max_delay) if rng.random() > 0.05 else 0.0)
            os.kill(pid, signal.SIGKILL)
            line = server.stdout.readline().split()
            if not line or line[0] != "dead":
                raise RuntimeError(f"the fork server said {line!r}, expected 'dead'")
            result.kills += 1
            check_folder(out, result, values)
            if report is not None and result.kills % 500 == 0:
                report(result)
    finally:
        server.stdin.close()
        server.wait(timeout=60)
    return result


# ------------------------------------------------------------------ cosim run
RUN_SCENARIO = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 1e4
step = 0.001
[components.src]
source = "constant"
value = 2.0
[components.plant]
fmu = "{fmu}"
parameters = {{ mode = 0 }}
"""


def run_storm(folder, kills: int, fmu, seed: int = 0, max_delay: float = 3.0,
              report=None) -> StormResult:
    """``kills`` ``cosim run`` processes (the StepCrash test FMU, x = 2 t) killed at
    random in ``folder``: every other one 0 .. ``max_delay`` s after its start (most
    often before its stream opens), the others 0 .. ``max_delay`` s after its
    ``result.json`` says it is running (its stream open)."""
    rng = random.Random(seed)
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scenario = folder / "storm.toml"
    scenario.write_text(RUN_SCENARIO.format(fmu=fmu))
    out = folder / "out"
    result = StormResult()
    for k in range(kills):
        proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", str(scenario),
                                 "--out", str(out), "--no-plots"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if k % 2:
            _wait_running(out, proc)
        time.sleep(rng.uniform(0.0, max_delay))
        proc.kill()
        _, err = proc.communicate(timeout=60)
        if proc.returncode != -signal.SIGKILL:
            result.errors += 1
            result.fail(f"kill {k}: cosim run ended by itself ({proc.returncode}): "
                        f"{err.decode()[-300:]}")
        result.kills += 1
        data = check_folder(out, result, None)
        if data is not None and not (
                np.array_equal(data["src.y"], np.full(len(data), 2.0))
                and np.allclose(data["plant.x"], 2 * data["time"], rtol=1e-9, atol=1e-12)):
            result.unreadable += 1
            result.fail(f"kill {k}: plant.x is not 2 t")
        if report is not None and result.kills % 10 == 0:
            report(result)
    return result


def _wait_running(out: pathlib.Path, proc, limit: float = 120.0) -> None:
    """Until ``out/result.json`` names ``proc`` as its running process (a file
    appearing; ``limit`` only catches a hang)."""
    end = time.monotonic() + limit
    while time.monotonic() < end and proc.poll() is None:
        try:
            if json.loads((out / "result.json").read_text()).get("pid") == proc.pid:
                return
        except (OSError, ValueError):
            pass
        time.sleep(0.01)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--server"]:
        _server(int(sys.argv[2]))
