"""Files replaced whole: written beside their final name, then renamed into place.

:func:`atomic_path` is the one way this package replaces a result or store file: a
reader sees the old file or the new one, never half of one, and a failed write (a full
disk, an exception while formatting) leaves the old file as it was and no temporary
file behind.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
from collections.abc import Iterator

__all__ = ["atomic_path"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[pathlib.Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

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
    tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
