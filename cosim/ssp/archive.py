"""Unpacking an ``.ssp`` archive.

An ``.ssp`` is a zip with ``SystemStructure.ssd`` at its root and the FMUs and parameter
files it references (usually under ``resources/``).  It is unpacked once into a folder
named by the SHA-256 of its bytes, under ``$COSIM_SSP_CACHE`` (default: ``ssp/`` in the
FMU cache, :func:`fmus.build.cache_dir`): the same archive always gives the same FMU
paths (so :meth:`cosim.Scenario.key` is stable), an edited archive a new folder.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import shutil
import tempfile
import zipfile

from cosim.errors import SSPError
from fmus.build import cache_dir

__all__ = ["unpack", "unpack_root", "SSD_NAME"]

#: The system structure description at the root of every ``.ssp``.
SSD_NAME = "SystemStructure.ssd"


def _digest(path: pathlib.Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def unpack_root() -> pathlib.Path:
    """Where archives are unpacked: ``$COSIM_SSP_CACHE``, else ``<FMU cache>/ssp``.

    Returns
    -------
    pathlib.Path
    """
    env = os.environ.get("COSIM_SSP_CACHE")
    return pathlib.Path(env).expanduser() if env else cache_dir() / "ssp"


def unpack(path: str | os.PathLike) -> pathlib.Path:
    """Unpack an ``.ssp`` (once); return the folder holding its ``SystemStructure.ssd``.

    Parameters
    ----------
    path : path
        The ``.ssp`` archive.

    Returns
    -------
    pathlib.Path
        The folder (``<unpack_root()>/<sha256>``).

    Raises
    ------
    SSPError
        No such file, not a zip archive, no ``SystemStructure.ssd`` in it, or a member
        that would be written outside the folder.
    """
    p = pathlib.Path(path)
    if not p.is_file():
        raise SSPError("no such SSP file", file=str(p))
    if not zipfile.is_zipfile(p):
        raise SSPError("not an SSP archive (not a zip file)", file=str(p))
    target = unpack_root() / _digest(p)
    if (target / SSD_NAME).is_file():
        return target
    with zipfile.ZipFile(p) as zf:
        names = zf.namelist()
        if SSD_NAME not in names:
            raise SSPError(f"no {SSD_NAME} at the root of the archive (it has: "
                           f"{', '.join(sorted(names)[:8]) or 'nothing'})", file=str(p))
        for name in names:
            parts = pathlib.PurePosixPath(name).parts
            if name.startswith("/") or ".." in parts:
                raise SSPError(f"archive member {name!r} points outside the archive", file=str(p))
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = pathlib.Path(tempfile.mkdtemp(dir=target.parent, prefix=".unpack-"))
        try:
            zf.extractall(tmp)
            try:
                os.replace(tmp, target)  # atomic; another process may have won the race
            except OSError:
                if not (target / SSD_NAME).is_file():
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return target
