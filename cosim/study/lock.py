"""One sweep at a time per output folder: an exclusive ``flock`` on ``DIR/.sweep.lock``.

:func:`acquire` opens ``DIR/.sweep.lock`` and takes an exclusive, non-blocking
:func:`fcntl.flock` on it.  The kernel holds that lock for the open file, so it is
released when the holder closes it or dies in any way (``kill -9``, a crash, a power
loss of a client of a network file system aside): there is no stale lock to guess
about, and no check-then-remove.  The file also holds a note, ``"<PID> <host>"``,
written once the lock is held, for the message of the sweep that is refused
(:class:`OutputLocked`, a user error: ``cosim sweep`` exits 2 with one line naming the
holder's PID).  The note is only information: an empty or unreadable note of a lock
that is held still refuses, and a note left in a file nobody holds is ignored.

:func:`release` removes the file while still holding the lock, then closes it.  A
process that opened the file just before it was removed may get the lock of the
removed file; :func:`acquire` therefore checks, once it holds a lock, that the path
still names the file it locked, and starts again otherwise.  The folders locked by
this process are also kept in memory, so that a second sweep started from the same
process (another thread, or a sweep started inside a point function) is refused with
the same message, naming this process's PID.

A process forked by the sweep (a pool worker, an isolated FMU's process) closes its
copy of the descriptor at once (``os.register_at_fork``), so that the lock is released
when the sweep's process ends, not when the last of its children does (a rerun right
after ``kill -9`` of the sweep is not refused because a worker is still exiting).
"""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import threading
from pathlib import Path

from ..errors import UserError

__all__ = ["OutputLocked", "acquire", "release", "holder", "LOCK_NAME"]

LOCK_NAME = ".sweep.lock"

#: Descriptors of the lock files held by this process, by resolved path; guarded by
#: ``_HELD_GUARD``.
_HELD: dict[str, int] = {}
_HELD_GUARD = threading.Lock()
#: Attempts of :func:`acquire` when the file it locked was removed under it.
_ATTEMPTS = 100


class OutputLocked(UserError):
    """Another live sweep writes into the same output folder.

    Parameters
    ----------
    out_dir : Path
        The folder.
    pid : int or None
        The holder's process id (``None`` when it has not written its note yet).
    """

    def __init__(self, out_dir: Path, pid: int | None) -> None:
        self.out_dir, self.pid = out_dir, pid
        who = f"another sweep (PID {pid})" if pid is not None else "another sweep"
        super().__init__(f"{out_dir}: {who} is writing to this folder; "
                         f"wait for it to finish or use another --out "
                         f"(lock file {out_dir / LOCK_NAME})")


def holder(path: str | Path) -> tuple[int, str] | None:
    """The note of a lock file: ``(pid, host)`` of the process that wrote it.

    Parameters
    ----------
    path : str or Path
        The lock file.

    Returns
    -------
    tuple or None
        ``None`` when the file is missing, empty or not a note.
    """
    try:
        pid_text, _, host = Path(path).read_text(encoding="utf-8").strip().partition(" ")
        return int(pid_text), host
    except (OSError, ValueError):
        return None


def acquire(out_dir: str | Path) -> Path:
    """Take the lock of ``out_dir`` for this process.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's output folder (must exist).

    Returns
    -------
    Path
        The lock file (give it to :func:`release`).

    Raises
    ------
    OutputLocked
        Another process holds it, or this process does (a sweep started while another
        one of this process writes there).
    """
    path = Path(out_dir) / LOCK_NAME
    key = str(path.resolve())
    with _HELD_GUARD:
        if key in _HELD:    # a sweep of this process writes there
            raise OutputLocked(Path(out_dir), os.getpid())
        _HELD[key] = _lock(path, Path(out_dir))
    return path


def _lock(path: Path, out_dir: Path) -> int:
    """Open ``path`` and hold an exclusive flock on it; return the descriptor."""
    for _ in range(_ATTEMPTS):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise UserError(f"{path}: a symbolic link, not a sweep's lock file (not "
                                f"followed); remove it") from None
            raise
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            note = holder(path)
            raise OutputLocked(out_dir, note[0] if note else None) from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if not same:   # removed (released) after we opened it: lock the new file
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
        return fd
    raise OutputLocked(out_dir, None)


def _forget_in_child() -> None:
    """In a forked child: close the copies of the held locks' descriptors (the parent
    keeps the locks)."""
    for fd in _HELD.values():
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


os.register_at_fork(after_in_child=_forget_in_child)


def release(path: Path) -> None:
    """Remove the lock file and release the lock, if this process holds it.

    Parameters
    ----------
    path : Path
        As returned by :func:`acquire`.
    """
    with _HELD_GUARD:
        fd = _HELD.pop(str(path.resolve()), None)
    if fd is None:
        return
    try:
        if os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False)):
            path.unlink()   # while holding it: a process that opened it starts again
    except FileNotFoundError:   # removed by hand: nothing to remove
        pass
    finally:
        os.close(fd)
