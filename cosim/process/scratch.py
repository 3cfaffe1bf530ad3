"""One temporary folder for a process tree, removed when the process that made it exits.

:func:`scratch_root` is made by the first process of a tree that needs it (``cosim-fmus-*``
in the temporary directory: the FMUs extracted by :mod:`cosim.fmi.fmu_description`);
the processes forked from it inherit its path and write there too.  Whatever they leave
in it (a supervised child that crashed or was killed by its time limit cannot clean up
after itself) goes when the process that made it exits.  A process about to fork
children that may need it calls :func:`scratch_root` first (the supervisor, a sweep's
point process, a pool's start), so that the folder is that process's and not a
child's.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

__all__ = ["scratch_root"]

#: ``(folder, pid of the process that made it)``
_root: list[tuple[str, int]] = []


def scratch_root() -> str:
    """The process tree's temporary folder, made here if there is none yet.

    Returns
    -------
    str
        Its path (``.../cosim-fmus-XXXXXXXX``).
    """
    if not _root or not os.path.isdir(_root[0][0]):
        _root[:] = [(tempfile.mkdtemp(prefix="cosim-fmus-"), os.getpid())]
    return _root[0][0]


@atexit.register
def _remove() -> None:  # pragma: no cover - process exit
    if _root and _root[0][1] == os.getpid():  # not a forked child's inherited root
        shutil.rmtree(_root[0][0], ignore_errors=True)
