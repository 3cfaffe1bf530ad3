"""The output-folder lock (cosim.study.lock): an exclusive flock, held by at most one
process at any time, released by the kernel when its holder dies."""

import multiprocessing
import os
import signal
import subprocess
import sys

import pytest

from cosim.errors import UserError
from cosim.study import OutputLocked
from cosim.study.lock import LOCK_NAME, acquire, holder, release

ROUNDS = 200
RACERS = 4
#: A process that takes the lock of argv[1], says so on stdout, and holds it until its
#: stdin closes (or it is killed).
HOLDER = ("import sys; from cosim.study.lock import acquire; acquire(sys.argv[1]); "
          "print('held', flush=True); sys.stdin.read()")


def _race_rounds(folder, log, barrier, results):
    """ROUNDS rounds: all racers try at once; the holder keeps the lock until every
    racer has tried, writing 'start' and 'end' lines into the shared log under it."""
    won = []
    for r in range(ROUNDS):
        barrier.wait()
        try:
            path = acquire(folder)
        except OutputLocked:
            path = None
        if path is not None:
            _log(log, f"{r} {os.getpid()} start\n")
        barrier.wait()   # every racer has tried
        if path is not None:
            _log(log, f"{r} {os.getpid()} end\n")
            release(path)
            won.append(r)
        barrier.wait()   # released before the next round
    results.put((os.getpid(), won))


def _race_free(folder, log, attempts, results):
    """Take and release the lock as fast as possible, logging under it."""
    n = 0
    for _ in range(attempts):
        try:
            path = acquire(folder)
        except OutputLocked:
            continue
        _log(log, f"{os.getpid()} start\n")
        _log(log, f"{os.getpid()} end\n")
        release(path)
        n += 1
    results.put(n)


def _log(path, line):
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
    os.write(fd, line.encode())
    os.close(fd)


def _start(ctx, target, *args):
    procs = [ctx.Process(target=target, args=args) for _ in range(RACERS)]
    for p in procs:
        p.start()
    return procs


def _join(procs, results):
    out = [results.get(timeout=300) for _ in procs]   # a hang, not the speed
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    return out


def test_racing_processes_exactly_one_holds_each_round(tmp_path):
    ctx = multiprocessing.get_context("fork")
    log = tmp_path / "log"
    barrier, results = ctx.Barrier(RACERS), ctx.Queue()
    procs = _start(ctx, _race_rounds, str(tmp_path), str(log), barrier, results)
    won = [r for _, rounds in _join(procs, results) for r in rounds]
    assert sorted(won) == list(range(ROUNDS))   # exactly one winner per round
    lines = log.read_text().splitlines()
    assert len(lines) == 2 * ROUNDS
    for i in range(0, len(lines), 2):      # start and end of the same holder, in a row
        r, pid, what = lines[i].split()
        assert lines[i + 1] == f"{r} {pid} end" and what == "start"
    assert not (tmp_path / LOCK_NAME).exists()


def test_racing_processes_taking_and_releasing_never_overlap(tmp_path):
    ctx = multiprocessing.get_context("fork")
    log = tmp_path / "log"
    results = ctx.Queue()
    procs = _start(ctx, _race_free, str(tmp_path), str(log), ROUNDS, results)
    held = sum(_join(procs, results))
    lines = log.read_text().splitlines()
    assert 0 < held < RACERS * ROUNDS and len(lines) == 2 * held   # with contention
    for start, end in zip(lines[::2], lines[1::2], strict=True):
        pid, what = start.split()
        assert what == "start" and end == f"{pid} end", "two processes held the lock"


@pytest.fixture
def hold(tmp_path):
    """``hold(folder) -> Popen``: a process holding the lock of ``folder``."""
    procs = []

    def start(folder):
        proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        procs.append(proc)
        assert proc.stdout.readline() == "held\n"   # waits for it
        return proc

    yield start
    for proc in procs:
        proc.kill()
        proc.wait()


def test_a_held_lock_names_its_holder_and_is_freed_when_it_is_killed(tmp_path, hold):
    proc = hold(tmp_path)
    assert holder(tmp_path / LOCK_NAME) == (proc.pid, os.uname().nodename)
    with pytest.raises(OutputLocked, match=f"another sweep \\(PID {proc.pid}\\) is writing"):
        acquire(tmp_path)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    path = acquire(tmp_path)            # the kernel released it: no stale-lock guessing
    assert holder(path) == (os.getpid(), os.uname().nodename)
    release(path)
    assert not path.exists()


def test_a_held_lock_with_an_empty_note_is_refused(tmp_path, hold):
    hold(tmp_path)
    (tmp_path / LOCK_NAME).write_text("")   # the note is lost: the lock is still held
    with pytest.raises(OutputLocked) as info:
        acquire(tmp_path)
    assert info.value.pid is None
    assert str(info.value) == (f"{tmp_path}: another sweep is writing to this folder; wait "
                               f"for it to finish or use another --out (lock file "
                               f"{tmp_path / LOCK_NAME})")


@pytest.mark.parametrize("note", ["", "not a note", "1 elsewhere\n", "{pid} {host}\n"])
def test_a_lock_file_nobody_holds_is_taken_whatever_it_says(tmp_path, note):
    """An empty file, garbage, another host's PID, even a live process's PID (this
    one's parent): only the flock counts."""
    note = note.format(pid=os.getppid(), host=os.uname().nodename)
    (tmp_path / LOCK_NAME).write_text(note)
    path = acquire(tmp_path)
    assert holder(path) == (os.getpid(), os.uname().nodename)
    release(path)


def test_a_second_acquire_from_this_process_is_refused_with_its_pid(tmp_path):
    path = acquire(tmp_path)
    try:
        with pytest.raises(OutputLocked, match=f"PID {os.getpid()}"):
            acquire(tmp_path)
    finally:
        release(path)
    release(acquire(tmp_path))   # free again


def test_a_symlink_in_place_of_the_lock_file_is_not_followed(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_text("keep me\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).symlink_to(target)
    with pytest.raises(UserError) as info:
        acquire(out)
    assert str(info.value) == (f"{out / LOCK_NAME}: a symbolic link, not a sweep's lock "
                               f"file (not followed); remove it")
    assert target.read_text() == "keep me\n"


def test_a_forked_child_does_not_keep_the_lock(tmp_path):
    """A pool worker forked while the sweep holds the lock closes its copy: when the
    sweep's process dies (here: its descriptor closed, the file left, as by kill -9),
    the lock is free even while the child still lives."""
    from cosim.study import lock

    path = acquire(tmp_path)
    ctx = multiprocessing.get_context("fork")
    parent_end, child_end = ctx.Pipe()
    child = ctx.Process(target=_hold_the_line, args=(child_end,))
    child.start()
    try:
        assert parent_end.recv() == "forked"
        os.close(lock._HELD.pop(str(path.resolve())))   # the sweep's end, not a release
        assert path.exists()
        other = subprocess.run([sys.executable, "-c", HOLDER.replace("sys.stdin.read()", ""),
                                str(tmp_path)], capture_output=True, text=True, timeout=120)
        assert other.stdout == "held\n", other.stderr   # not refused: the child holds none
    finally:
        parent_end.send("done")
        child.join(timeout=60)


def _hold_the_line(conn):
    conn.send("forked")
    conn.recv()
