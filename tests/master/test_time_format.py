"""Times in messages to the resolution of the communication step (``t = 1000.499`` for a
step of 1 ms, not ``t = 1000.5`` nor ``t = 5.372945638429999``)."""

from __future__ import annotations

import json
import os

import pytest

import cosim
from cosim.errors import ComponentRaised, StepFailed
from cosim.time_format import decimals_for, format_time, step_resolution

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.mark.parametrize("t,step,text", [
    (5.373000000000001, 1e-3, "5.373"), (0.5, 1e-3, "0.5"), (2.0, 1e-3, "2"),
    # off the step's resolution (an event, an early end): to a thousandth of the step
    (5.372945638429999, 1e-3, "5.372946"), (0.35, 0.1, "0.35"),
    (0.0, 1e-3, "0"), (-1e-9, 1e-3, "0"), (1.2525, 0.0025, "1.2525"), (1.25, 0.0025, "1.25"),
    (12.3, 0.1, "12.3"), (7.0, 5.0, "7"), (1000.499, 1e-3, "1000.499"),
    (1234.5678, 1e-4, "1234.5678"), (0.30000000000000004, None, "0.3"),
])
def test_format_time(t, step, text):
    assert format_time(t, step) == text


def test_decimals_and_the_context():
    assert [decimals_for(h) for h in (1.0, 0.5, 0.1, 1e-3, 0.0025, 2e-5)] == [0, 1, 1, 3, 4, 5]
    assert format_time(5.372945638429999) == "5.37294563843"   # no step: 12 digits
    with step_resolution(1e-2):
        assert format_time(5.370000000000001) == "5.37"
        assert format_time(5.372945638429999) == "5.37295"
        assert str(StepFailed("plant", 5.370000000000001, "Error")) == (
            "plant: doStep returned Error at t = 5.37")
    assert format_time(5.372945638429999) == "5.37294563843"


KILLER = '''\
import os
import signal
import time

import cosim


@cosim.sampled_controller(inputs=["e"], outputs=["u"], parameters={"how": "signal"})
def Stop(t, y, p):
    if t >= 1000.5:
        if p.how == "signal":
            os.kill(os.getpid(), signal.SIGINT)
        elif p.how == "hang":
            while True:
                time.sleep(0.05)
        elif p.how == "raise":
            raise ValueError("no")
    return y.e
'''

SCENARIO = '''
connections = ["src.y -> ctrl.e"]
[simulation]
start = 1000.0
stop = 1001.0
step = 0.001
[components.src]
source = "ramp"
[components.ctrl]
class = "stop:Stop"
parameters = {{ how = "{how}" }}
'''


def scenario(tmp_path, how):
    (tmp_path / "stop.py").write_text(KILLER)
    path = tmp_path / f"{how}.toml"
    path.write_text(SCENARIO.format(how=how))
    return path


def cosim_run(cli, path, out, *args, timeout=300):
    """``cosim run`` of ``path`` through ``cli`` (the ``cli_in_fork`` fixture: what the
    command prints; the signal and timeout handling of a real ``cosim`` process:
    tests/master/test_run_process.py)."""
    return cli(["run", str(path), "--trust", "--out", str(out), "--no-plots", "--no-report",
                *args], timeout=timeout)


def test_interrupted_message(tmp_path, cli_in_fork):
    out = tmp_path / "out"
    proc = cosim_run(cli_in_fork, scenario(tmp_path, "signal"), out)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr == (f"cosim: interrupted by SIGINT at t = 1000.499 s; partial result "
                           f"(500 points) written to {out}\n")        # :g said 1000.5
    assert json.loads((out / "result.json").read_text())["message"] == (
        "interrupted by SIGINT at t = 1000.499 s")


def test_timeout_message(tmp_path, cli_in_fork):
    out = tmp_path / "out"
    proc = cosim_run(cli_in_fork, scenario(tmp_path, "hang"), out, "--timeout", "3")
    assert proc.returncode == 124, proc.stderr
    assert proc.stderr.startswith("cosim: timeout after 3 s at t = 1000.499 s; ")


def test_failure_and_summary_lines(tmp_path):
    path = scenario(tmp_path, "raise")
    with pytest.raises(ComponentRaised) as info:
        cosim.load_scenario(path).run()
    assert str(info.value).startswith("ctrl: evaluate raised ValueError at t = 1000.5 (")
    result = cosim.load_scenario(path, {"simulation.on_failure": "diverged"}).run()
    assert result.summary().startswith("diverged: 500 points, t = 1000 .. 1000.499")
    ok = cosim.load_scenario(path, {"components.ctrl.parameters.how": "none",
                                    "simulation.start": 1234.5678, "simulation.stop": 1234.6,
                                    "simulation.step": 1e-4}).run()
    assert ok.summary().startswith("ok: 323 points, t = 1234.5678 .. 1234.6")  # :g 1234.57


def test_docs_describe_the_format():
    doc = " ".join(open(os.path.join(ROOT, "docs", "master.md")).read().split())
    assert ("as many decimals as the step needs, trailing zeros dropped: `interrupted by SIGINT "
            "at t = 1000.499 s` for a step of 1 ms") in doc
    assert format_time(1000.499, 1e-3) == "1000.499" and format_time(0.5, 1e-3) == "0.5"
    assert format_time(2.0, 1e-3) == "2"
    assert "to a thousandth of the step (`t = 0.35` with a step of 0.1, `t = 5.372946`" in doc
    assert format_time(0.35, 0.1) == "0.35" and format_time(5.372945638429999, 1e-3) == "5.372946"
