"""FMUs shipped as C sources: a binary for this platform, built once and cached.

An FMU may carry its C sources (``sources/``) instead of, or beside, binaries: FMI 2.0
lists them in ``<SourceFiles>`` of each interface, FMI 3.0 in
``sources/buildDescription.xml`` (with preprocessor definitions and include
directories).  :func:`with_platform_binary` compiles those sources with the compiler
:func:`fmus.build.find_compiler` finds, one shared library per model identifier, and
writes a copy of the FMU with the binary added into the FMU cache
(``<cache>/from-sources/<name>-<key>/``, the key a hash of the FMU file, the compiler
and the machine): the original file is never changed, and the next load of the same
FMU is a file look-up.

Compiler flags: ``-O2 -fPIC -shared`` (and ``-std=`` from the build description's
``language``), the FMU's own ``sources/`` and include directories first, then the FMI
headers that fmpy ships (for sources that do not bring their own).  No warnings are
turned into errors: the sources are someone else's.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shlex
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

from .build import _INSTALL_HINT, _fmi_headers, _platform, cache_dir, find_compiler
from .errors import BuildError, FMULoadError

__all__ = ["has_sources", "with_platform_binary", "SOURCE_CFLAGS"]

#: The flags of every compile of an FMU's sources (language standard added per file set).
SOURCE_CFLAGS = ("-O2", "-fPIC", "-shared")
_LANGUAGE_STD = {"C89": "c89", "C90": "c90", "C99": "c99", "C11": "c11", "C17": "c17",
                 "C23": "c2x"}
_notice = logging.getLogger("fmus.build.notice")


def has_sources(path: str | os.PathLike) -> bool:
    """Whether the FMU file carries C sources listed by its model or build description.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.fmu`` file.

    Returns
    -------
    bool
    """
    from fmpy import read_model_description

    try:
        md = read_model_description(str(path), validate=False)
    except Exception:  # noqa: BLE001 - fmpy raises bare Exceptions; the caller reports
        return False
    return any(s.sourceFiles for b in md.buildConfigurations for s in b.sourceFileSets)


def _key(path: Path, compiler_identity: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    h.update(b"\0" + compiler_identity.encode() + b"\0" + os.uname().machine.encode())
    h.update(Path(__file__).read_bytes())  # the way it is built is part of the key
    return h.hexdigest()[:20]


def with_platform_binary(path: str | os.PathLike) -> Path:
    """A copy of the FMU with a binary for this platform compiled from its sources.

    Parameters
    ----------
    path : str or os.PathLike
        An FMU that ships C sources (:func:`has_sources`).

    Returns
    -------
    pathlib.Path
        The cached copy (built on the first call, found on the next ones; several
        processes may build at once: each writes a temporary file and renames it).

    Raises
    ------
    cosim.errors.FMULoadError
        The FMU lists no sources, or lists a source file it does not contain.
    cosim.errors.BuildError
        No C compiler, or the compiler failed (its first lines are included).
    """
    from fmpy import read_model_description

    src = Path(path)
    md = read_model_description(str(src), validate=False)
    fmi_version = 2 if md.fmiVersion == "2.0" else 3
    configurations = [b for b in md.buildConfigurations
                      if any(s.sourceFiles for s in b.sourceFileSets)]
    if not configurations:
        raise FMULoadError(f"{src}: the FMU has no binary for this platform and lists no "
                           f"C sources to build one from")
    try:
        compiler = find_compiler()
    except BuildError as exc:
        raise BuildError(f"{src}: the FMU ships C sources but no binary for this platform, "
                         f"and {exc}") from None
    target_dir = cache_dir() / "from-sources" / f"{src.stem}-{_key(src, compiler.identity)}"
    target = target_dir / src.name
    if target.is_file():
        return target
    _notice.info("building %s for this platform from the C sources it ships, first use ...",
                 src.name)
    started = time.perf_counter()
    folder, suffix = _platform(fmi_version)
    target_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{src.stem}-", dir=target_dir) as tmp_name:
        tmp = Path(tmp_name)
        with zipfile.ZipFile(src) as z:
            z.extractall(tmp / "fmu")
        libraries = {}
        identifiers = {i.modelIdentifier for i in (md.coSimulation, md.modelExchange)
                       if i is not None}
        for config in configurations:
            ids = [config.modelIdentifier] if config.modelIdentifier else sorted(identifiers)
            for ident in ids:
                lib = tmp / f"{ident}{suffix}"
                _compile_sets(compiler.command, src, tmp / "fmu" / "sources",
                              config.sourceFileSets, lib)
                libraries[ident] = lib
        missing = identifiers - set(libraries)
        if missing:  # FMI 2: one source list serves both interfaces' identifiers
            first = next(iter(libraries.values()))
            for ident in missing:
                libraries[ident] = first
        staged = tmp / src.name
        with zipfile.ZipFile(src) as z_in, \
                zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as z_out:
            for item in z_in.infolist():
                z_out.writestr(item, z_in.read(item.filename))
            for ident, lib in libraries.items():
                z_out.write(lib, f"binaries/{folder}/{ident}{suffix}")
        os.replace(staged, target)
    _notice.info("built %s in %.1f s", src.name, time.perf_counter() - started)
    return target


def _compile_sets(command: tuple[str, ...], fmu: Path, sources: Path, sets, output: Path) -> None:
    """Compile every source file set into one shared library ``output``."""
    objects = []
    for k, file_set in enumerate(sets):
        files = [sources / f for f in file_set.sourceFiles]
        absent = [f.name for f in files if not f.is_file()]
        if absent:
            raise FMULoadError(f"{fmu}: it lists the source file(s) {', '.join(absent)} "
                               f"but does not contain them under sources/")
        flags = list(SOURCE_CFLAGS[:2])
        std = _LANGUAGE_STD.get((file_set.language or "").upper())
        if std:
            flags.append(f"-std={std}")
        includes = [f"-I{sources}"] + [f"-I{sources / d}" for d in file_set.includeDirectories]
        defines = [f"-D{d.name}" + ("" if d.value is None else f"={d.value}")
                   for d in file_set.preprocessorDefinitions]
        for n, f in enumerate(files):
            obj = output.with_name(f"set{k}-{n}-{f.stem}.o")
            _run([*command, *flags, *includes, f"-I{_fmi_headers()}", *defines, "-c", str(f),
                  "-o", str(obj)], fmu)
            objects.append(str(obj))
    _run([*command, *SOURCE_CFLAGS, *objects, "-o", str(output), "-lm"], fmu)


def _run(cmd: list[str], fmu: Path) -> None:
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except OSError as exc:
        raise BuildError(f"{fmu}: cannot run the C compiler {cmd[0]}: {exc}; "
                         f"{_INSTALL_HINT}") from None
    if res.returncode != 0:
        first = "\n".join(res.stderr.strip().splitlines()[:10])
        raise BuildError(f"{fmu}: building the binary from its sources failed "
                         f"({shlex.join(cmd)}):\n{first}")
