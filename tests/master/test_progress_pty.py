"""``cosim run`` draws its progress bar on a pseudo-terminal, sized or not (the run is
supervised: the bar is drawn by the forked child, which shares the terminal).

The command runs in a fork of this process (``cosim.cli.main`` with its standard
streams on the terminal, in a session of its own, as a new ``cosim`` process would): what
decides the bar is the terminal behind file descriptor 2 and ``CI``, both the child's
own, not an interpreter's start-up (about 2 s of CPU a ``cosim`` process)."""

from __future__ import annotations

import fcntl
import os
import pathlib
import pty
import select
import signal
import struct
import sys
import termios
import time

import pytest

from forked_cli import exit_with_cli

ROOT = pathlib.Path(__file__).parents[2]

#: Holds its first call until 1.5 s have passed: the bar (shown after 1 s,
#: cosim.results.run_progress.DELAY_S) is then due at the next update, however fast the machine.
CONTROLLER = '''\
import time

import cosim

_first = []


@cosim.sampled_controller(inputs=["e"], outputs=["u"])
def Slow(t, y, p):
    if not _first:
        _first.append(time.monotonic())
    while time.monotonic() - _first[0] < 1.5:
        time.sleep(0.01)
    return y.e
'''

SCENARIO = '''
connections = ["src.y -> ctrl.e"]
[simulation]
stop = 1.0
step = 0.001
[components.src]
source = "ramp"
[components.ctrl]
class = "slow:Slow"
'''


def run_on_a_pty(argv, env, size=None, hang_limit=300.0):
    """``cosim ARGV`` (``cosim.cli.main``) in a fork of this process with stdin, stdout
    and stderr on a new pseudo-terminal, in a new session, with environment ``env`` and
    the repository as its working folder; its exit code and everything it wrote, read
    until the terminal closes (the process and its children ended)."""
    import cosim.master.compiled_points  # noqa: F401 - numba and the compiled loop, once
    from cosim.cli import build_parser

    build_parser()  # imports every sub-command's module: inherited, not imported anew
    controller, terminal = pty.openpty()
    if size is not None:
        fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", size[1], size[0], 0, 0))
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child ends with os._exit
        def prepare():
            os.close(controller)
            os.setsid()
            for fd in (0, 1, 2):
                os.dup2(terminal, fd)
            os.close(terminal)
            os.chdir(ROOT)
            os.environ.clear()
            os.environ.update(env)
            sys.stdin = open(0, closefd=False)

        exit_with_cli(argv, prepare)
    os.close(terminal)
    out = bytearray()
    deadline = time.monotonic() + hang_limit          # only to catch a hang
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([controller], [], [], 5.0)
            if not ready:
                continue
            try:
                chunk = os.read(controller, 65536)
            except OSError:                            # EIO: every writer closed it
                break
            if not chunk:
                break
            out += chunk
        else:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            pytest.fail(f"no end within {hang_limit} s; output so far: {bytes(out)!r}")
    finally:
        os.close(controller)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), out.decode("utf-8", "replace")


@pytest.fixture
def scenario(tmp_path):
    (tmp_path / "slow.py").write_text(CONTROLLER)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    return path


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k != "CI"}   # the tests run with CI=true
    return {**env, **extra}


@pytest.mark.parametrize("size", [None, (100, 30)], ids=["unsized", "sized"])
def test_bar_on_a_pseudo_terminal(scenario, tmp_path, size):
    args = ["run", str(scenario), "--trust", "--out", str(tmp_path / "out"), "--no-plots",
            "--no-report"]
    code, text = run_on_a_pty(args, _env(), size)
    assert code == 0, text
    assert "ok: 1001 points, t = 0 .. 1" in text
    bars = [ln for ln in text.split("\r") if ln.startswith("base: ") and "step/s]" in ln]
    assert bars, text
    assert "/1000 |" in bars[-1] and "\u2588" in "".join(bars)   # count, total, bar blocks
    width = size[0] if size is not None else 80   # unsized: cosim.results.progress_bar.FALLBACK_SIZE
    assert width - 1 <= max(len(b) for b in bars) <= width      # tqdm keeps 1 column free


def test_no_bar_under_ci_on_a_pseudo_terminal(scenario, tmp_path):
    args = ["run", str(scenario), "--trust", "--out", str(tmp_path / "out"), "--no-plots",
            "--no-report"]
    code, text = run_on_a_pty(args, _env(CI="true"))
    assert code == 0, text
    assert "ok: 1001 points" in text
    assert "step/s]" not in text and "\u2588" not in text


def test_docs_promise_the_bar_on_an_unsized_terminal():
    from cosim.results.progress_bar import FALLBACK_SIZE

    doc = " ".join((ROOT / "docs" / "master.md").read_text().split())
    assert ("A pseudo-terminal that reports no size (0 x 0: `pty.openpty()`, `docker exec -t`, "
            f"some CI runners) gets the bar too, {FALLBACK_SIZE[0]} columns wide") in doc
