"""Files replaced whole: written beside their final name, then renamed into place.

:func:`atomic_path` is the one way this package replaces a result or store file: a
reader sees the old file or the new one, never half of one, and a failed write (a full
disk, an exception while formatting) leaves the old file as it was and no temporary
file behind.

No symlink is followed when a file is written (the ``mv`` behaviour): a symlink at the
final name is replaced by the new file, its target is left as it was; the temporary
file is created new (``O_CREAT | O_EXCL | O_NOFOLLOW``), so a symlink planted at a
temporary name is never written through either.  :func:`open_append` does the same
for the files that grow by appending (a sweep's log).
"""

from __future__ import annotations

import contextlib
import errno
import os
import pathlib
import secrets
from collections.abc import Iterator

__all__ = ["atomic_path", "create_new", "open_append"]

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)


def create_new(path: str | os.PathLike, mode: int = 0o666, flags: int = os.O_WRONLY) -> int:
    """Create ``path`` as a new file and return its descriptor; never follows a symlink.

    Parameters
    ----------
    path : str or os.PathLike
        A name that must not exist (not even as a symlink).
    mode : int
        Permissions, before the umask.
    flags : int
        Access flags added to ``O_CREAT | O_EXCL | O_NOFOLLOW`` (``os.O_RDWR`` ...).

    Returns
    -------
    int
        The open descriptor (not inheritable).

    Raises
    ------
    FileExistsError
        ``path`` exists.
    """
    return os.open(path, flags | os.O_CREAT | os.O_EXCL | _NOFOLLOW, mode)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    The temporary file exists (new and empty) when the block starts; writing it by
    name (``open(tmp, "w")``) writes that file.  Its hidden name ends in ``.tmp``, not
    in the final name's suffix, so that a reader listing ``*.json`` or ``*.csv`` (a
    sweep's stored points, a user's script) never takes a write in progress, or one a
    kill cut short, for a result.  A symlink at ``path`` is replaced, not followed.

    Parameters
    ----------
    path : str or os.PathLike
        The file to replace.

    Yields
    ------
    pathlib.Path
        Where to write the new content (same folder, hidden name with the process id).
        If the block raises, the temporary file is removed and the exception propagates.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_path(target) as tmp:
    ...     _ = tmp.write_text("new")
    >>> target.read_text(), sorted(p.name for p in target.parent.iterdir())
    ('new', ['a.txt'])
    """
    final = pathlib.Path(path)
    while True:
        tmp = final.with_name(f".{final.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
        try:
            os.close(create_new(tmp))
            break
        except FileExistsError:  # taken (or a symlink planted there): another name
            continue
    try:
        yield tmp
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def open_append(path: str | os.PathLike, encoding: str = "utf-8"):
    """Open ``path`` for appending text; a symlink there is replaced by a new file.

    Parameters
    ----------
    path : str or os.PathLike
        The file (created when missing).
    encoding : str
        Text encoding.

    Returns
    -------
    io.TextIOWrapper
        Open for appending; close it (``with open_append(p) as f:``).
    """
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | _NOFOLLOW
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        if exc.errno != errno.ELOOP:
            raise
        os.unlink(path)  # a symlink: remove the link itself, its target stays as it was
        fd = os.open(path, flags | os.O_EXCL, 0o666)
    return os.fdopen(fd, "a", encoding=encoding)
