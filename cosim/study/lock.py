"""One sweep at a time per output folder: ``DIR/.sweep.lock`` holds the PID.

:func:`acquire` creates the lock file exclusively; if it exists and names a process
that is alive, the sweep is refused (:class:`OutputLocked`, a user error: ``cosim sweep``
exits 2 with one line naming the holder's PID); a lock left by a process that died
(``kill -9``, a crash) is taken over.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

from ..errors import UserError

__all__ = ["OutputLocked", "acquire", "release", "LOCK_NAME"]

LOCK_NAME = ".sweep.lock"


class OutputLocked(UserError):
    """Another live sweep writes into the same output folder.

    Parameters
    ----------
    out_dir : Path
        The folder.
    pid : int
        The holder's process id.
    """

    def __init__(self, out_dir: Path, pid: int) -> None:
        self.out_dir, self.pid = out_dir, pid
        super().__init__(f"{out_dir}: another sweep (PID {pid}) is writing to this folder; "
                         f"wait for it to finish or use another --out "
                         f"(lock file {out_dir / LOCK_NAME})")


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # exists, another user's
        return True
    return True


def _holder(path: Path) -> tuple[int, str] | None:
    try:
        pid_text, _, host = path.read_text(encoding="utf-8").strip().partition(" ")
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
        A live process on this host holds it.
    """
    path = Path(out_dir) / LOCK_NAME
    me = f"{os.getpid()} {socket.gethostname()}"
    for _ in range(3):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            holder = _holder(path)
            if holder is not None and holder[0] != os.getpid() and \
                    (holder[1] != socket.gethostname() or _alive(holder[0])):
                raise OutputLocked(Path(out_dir), holder[0]) from None
            # stale (dead holder, unreadable, or ours): take it over
            try:
                path.unlink()
            except FileNotFoundError:
                pass
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(me + "\n")
        return path
    holder = _holder(path)
    raise OutputLocked(Path(out_dir), holder[0] if holder else -1)


def release(path: Path) -> None:
    """Remove the lock file if this process still holds it.

    Parameters
    ----------
    path : Path
        As returned by :func:`acquire`.
    """
    holder = _holder(path)
    if holder is not None and holder[0] == os.getpid():
        try:
            path.unlink()
        except FileNotFoundError:
            pass
