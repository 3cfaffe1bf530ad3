"""Build plant FMUs from C source.

A model folder holds ``variables.toml`` (the single source of truth of the variables)
and the C sources of the neutral model API (``model.c``, see ``fmus/README.md``).
:func:`build_fmu` generates the variable table and the model description from
``variables.toml``, compiles the model with the shared glue of ``fmus/common``
(strict warnings, hidden visibility, FMI headers from the installed fmpy) and packs an
FMU offering Co-Simulation and Model Exchange, with its sources.  :func:`locate`
returns a cached build, rebuilt when the sources or the compiler change.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import logging
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

from . import codegen
from .errors import BuildError, ConfigError, FMULoadError
from .spec import load_spec

__all__ = ["build_fmu", "build_all", "build_cached", "locate", "list_models", "find_compiler",
           "cache_dir", "Compiler", "FMUS_DIR", "COMMON_DIR", "CFLAGS"]

_PACKAGE_DIR = Path(__file__).resolve().parent
#: Where the plant model folders live (``fmus/<Model>/variables.toml``).
FMUS_DIR = _PACKAGE_DIR
#: The shared glue written once for all models.
COMMON_DIR = _PACKAGE_DIR / "common"
_COMMON_SOURCES = ("core.c", "solver.c")
_COMMON_HEADERS = ("core.h", "solver.h", "model_api.h")
_GLUE = {2: "fmi2_glue.c", 3: "fmi3_glue.c"}
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
          "-fvisibility=hidden")
_INSTALL_HINT = "install gcc, e.g. apt-get install gcc (or set CC to a C compiler)"


@dataclasses.dataclass(frozen=True)
class Compiler:
    """A C compiler found on this machine.

    Attributes
    ----------
    command : tuple of str
        The command (``$CC`` may carry arguments).
    identity : str
        Resolved path and first line of ``--version`` (part of the cache key).
    """

    command: tuple[str, ...]
    identity: str


def find_compiler() -> Compiler:
    """Return the C compiler: ``$CC`` if set and found, else ``cc``, ``gcc``, ``clang``.

    The identification (``--version``, a subprocess) runs once per process for each
    value of ``$CC`` and ``PATH`` (and of the working directory, if either is relative):
    :func:`locate` asks for it on every call, for its cache key.  A compiler replaced in
    place under the same path while the process runs keeps its old identity until
    ``find_compiler.cache_clear()``.  A failed search is not cached.

    Raises
    ------
    cosim.errors.BuildError
        No compiler was found; the message says what was looked for and what to install.
    """
    env_cc = os.environ.get("CC", "").strip()
    search_path = os.environ.get("PATH")
    cwd = os.getcwd() if _depends_on_cwd(env_cc, search_path) else ""
    return _identify_compiler(env_cc, search_path, cwd)


def _depends_on_cwd(env_cc: str, search_path: str | None) -> bool:
    """A relative ``$CC`` path or ``PATH`` entry (``""`` is ``.``) resolves against the
    working directory, which then belongs to the key of the identification cache."""
    cc = shlex.split(env_cc)[0] if env_cc else ""
    if os.sep in cc and not os.path.isabs(cc):
        return True
    if not search_path:
        return False
    return any(not os.path.isabs(e) for e in search_path.split(os.pathsep))


@functools.lru_cache(maxsize=16)
def _identify_compiler(env_cc: str, search_path: str | None, cwd: str) -> Compiler:
    del cwd  # only part of the cache key
    looked = []
    candidates = []
    if env_cc:
        candidates.append(tuple(shlex.split(env_cc)))
        looked.append(f"$CC={env_cc!r}")
    for name in ("cc", "gcc", "clang"):
        candidates.append((name,))
        looked.append(name)
    for cmd in candidates:
        path = shutil.which(cmd[0], path=search_path)
        if not path:
            continue
        try:
            out = subprocess.run([path, "--version"], capture_output=True, text=True,
                                 timeout=60)
        except OSError:
            continue
        if out.returncode == 0:
            first = (out.stdout.splitlines() or [""])[0]
            return Compiler(command=(path,) + cmd[1:], identity=f"{path} {first}")
    raise BuildError(f"no C compiler found (looked for {', '.join(looked)}): {_INSTALL_HINT}")


#: Forget the compiler identifications (tests that replace the compiler or subprocess).
find_compiler.cache_clear = _identify_compiler.cache_clear  # type: ignore[attr-defined]


def _fmi_headers() -> Path:
    try:
        import fmpy
    except ImportError:  # pragma: no cover - fmpy is a core dependency
        raise BuildError("the FMI headers come from fmpy: pip install fmpy") from None
    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file() or not (path / "fmi3Functions.h").is_file():
        raise BuildError(f"FMI headers not found in {path}: reinstall fmpy")
    return path


def _platform(fmi_version: int) -> tuple[str, str]:
    """Return (binaries/ folder name, shared library suffix) for this machine."""
    system, machine = platform.system(), platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if system == "Linux":
        if fmi_version == 2:
            return ("linux64" if arch == "x86_64" else f"linux-{arch}"), ".so"
        return f"{arch}-linux", ".so"
    if system == "Darwin":
        return ("darwin64" if fmi_version == 2 else f"{arch}-darwin"), ".dylib"
    raise BuildError(f"building FMUs on {system} is not supported (Linux and macOS are)")


def _check_version(fmi_version: object) -> int:
    if fmi_version not in (2, 3) or isinstance(fmi_version, bool):
        raise ConfigError("expected FMI version 2 or 3", key="fmi_version", value=fmi_version)
    return int(fmi_version)


def _model_sources(model_dir: Path) -> list[Path]:
    files = sorted(p for p in model_dir.iterdir() if p.suffix in (".c", ".h") and p.is_file())
    if not any(p.suffix == ".c" for p in files):
        raise ConfigError("a model folder needs C sources (model.c)", file=str(model_dir))
    clash = {p.name for p in files} & (set(_COMMON_SOURCES) | set(_COMMON_HEADERS)
                                       | set(_GLUE.values()) | {"model_vars.c", "model_vars.h"})
    if clash:
        raise ConfigError("model source names clash with the shared glue",
                          file=str(model_dir), value=sorted(clash))
    return files


def _stage_sources(model_dir: Path, spec, fmi_version: int, dest: Path) -> list[str]:
    """Copy model and glue sources and the generated table into dest; return file names."""
    dest.mkdir(parents=True)
    for p in _model_sources(model_dir):
        shutil.copy2(p, dest / p.name)
    for name in _COMMON_SOURCES + _COMMON_HEADERS + (_GLUE[fmi_version],):
        shutil.copy2(COMMON_DIR / name, dest / name)
    (dest / "model_vars.h").write_text(codegen.c_header(spec, fmi_version))
    (dest / "model_vars.c").write_text(codegen.c_source(spec, fmi_version))
    return sorted(p.name for p in dest.iterdir())


def _compile(compiler: Compiler, src: Path, files: list[str], output: Path) -> None:
    cmd = [*compiler.command, *CFLAGS, f"-I{src}", f"-I{_fmi_headers()}",
           *[str(src / f) for f in files if f.endswith(".c")], "-o", str(output), "-lm"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except OSError as exc:
        raise BuildError(f"cannot run the C compiler {compiler.command[0]}: {exc}; "
                         f"{_INSTALL_HINT}") from None
    if res.returncode != 0:
        raise BuildError(f"compiling {output.name} failed ({shlex.join(cmd)}):\n"
                         f"{res.stderr.strip()}")


def build_fmu(model_dir: str | Path, out_dir: str | Path, fmi_version: int = 2) -> Path:
    """Build ``out_dir/<Model>.fmu`` (Co-Simulation and Model Exchange) from a model folder.

    Parameters
    ----------
    model_dir : str or pathlib.Path
        Folder with ``variables.toml`` and ``model.c`` (the neutral model API of
        ``fmus/README.md``).
    out_dir : str or pathlib.Path
        Where to write the FMU (created if missing).
    fmi_version : {2, 3}
        FMI version of the FMU.

    Returns
    -------
    pathlib.Path
        The FMU written (replaced atomically if it existed).

    Raises
    ------
    cosim.errors.ConfigError
        Invalid ``variables.toml`` or FMI version.
    cosim.errors.BuildError
        No C compiler, or the compiler failed (its messages are included).

    Examples
    --------
    >>> from fmus.build import build_fmu, FMUS_DIR
    >>> build_fmu(FMUS_DIR / "TwoMassContact", tmp_path, 3).name   # doctest: +SKIP
    'TwoMassContact.fmu'
    """
    fmi_version = _check_version(fmi_version)
    model_dir = Path(model_dir)
    spec = load_spec(model_dir)
    compiler = find_compiler()
    binaries, suffix = _platform(fmi_version)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{spec.name}-", dir=out_dir) as tmp_name:
        tmp = Path(tmp_name)
        files = _stage_sources(model_dir, spec, fmi_version, tmp / "sources")
        lib = tmp / f"{spec.name}{suffix}"
        _compile(compiler, tmp / "sources", files, lib)
        md = codegen.model_description(spec, fmi_version, files)
        staged = tmp / f"{spec.name}.fmu"
        with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            z.write(lib, f"binaries/{binaries}/{lib.name}")
            for f in files:
                z.write(tmp / "sources" / f, f"sources/{f}")
            if fmi_version == 3:
                z.writestr("sources/buildDescription.xml", codegen.build_description(spec, files))
            readme = model_dir / "readme.md"
            if readme.is_file():
                z.write(readme, "documentation/readme.md")
        target = out_dir / f"{spec.name}.fmu"
        os.replace(staged, target)
    return target


def list_models() -> list[str]:
    """Names of the plant models of ``fmus/`` (folders with a ``variables.toml``)."""
    return sorted(p.parent.name for p in FMUS_DIR.glob("*/variables.toml"))


def build_all(out_dir: str | Path, fmi_versions: tuple[int, ...] = (2, 3)) -> list[Path]:
    """Build every plant of ``fmus/`` into ``out_dir/fmi<N>/<Model>.fmu``.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Output folder.
    fmi_versions : tuple of int
        FMI versions to build (default both).

    Returns
    -------
    list of pathlib.Path
        The FMUs written.
    """
    out = []
    for version in fmi_versions:
        for name in list_models():
            out.append(build_fmu(FMUS_DIR / name, Path(out_dir) / f"fmi{version}", version))
    return out


def _source_hash(model_dir: Path, compiler: Compiler, fmi_version: int) -> str:
    h = hashlib.sha256()
    parts = [model_dir / "variables.toml", *_model_sources(model_dir)]
    if (model_dir / "readme.md").is_file():  # packaged as documentation/readme.md
        parts.append(model_dir / "readme.md")
    parts += [COMMON_DIR / n for n in _COMMON_SOURCES + _COMMON_HEADERS + (_GLUE[fmi_version],)]
    parts += [_PACKAGE_DIR / n for n in ("build.py", "codegen.py", "spec.py")]
    headers = _fmi_headers()
    parts += sorted(headers.glob(f"fmi{fmi_version}*.h"))
    for p in parts:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(compiler.identity.encode() + str(fmi_version).encode() + platform.machine().encode())
    return h.hexdigest()[:20]


#: INFO records of :func:`build_cached` when it compiles (a cache miss, not a hit): the
#: command line prints them (``cosim: building ...``), the Python API leaves them to
#: the caller's logging configuration.
_notice = logging.getLogger("fmus.build.notice")


def cache_dir() -> Path:
    """The FMU cache: ``$COSIM_FMU_CACHE`` or ``~/.cache/cosim/fmus``."""
    env = os.environ.get("COSIM_FMU_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "cosim" / "fmus"


def locate(model_name: str, fmi_version: int = 2) -> Path:
    """Return a built FMU of the plant ``fmus/<model_name>``, building it when needed.

    The FMU is cached under :func:`cache_dir`, keyed by a hash of the sources, the
    generator and the compiler; a change to any of them triggers a rebuild.  Several
    processes may call it at once: each builds into a temporary file and renames it
    into place atomically.

    Parameters
    ----------
    model_name : str
        A plant of ``fmus/`` (see :func:`list_models`), e.g. ``"TwoMassContact"``.
    fmi_version : {2, 3}
        FMI version.

    Returns
    -------
    pathlib.Path
        Path of the ``.fmu``.

    Raises
    ------
    cosim.errors.FMULoadError
        Unknown model name.
    cosim.errors.BuildError
        No compiler or a failed compilation.
    """
    fmi_version = _check_version(fmi_version)
    model_dir = FMUS_DIR / str(model_name)
    if not (model_dir / "variables.toml").is_file():
        raise FMULoadError(f"unknown plant model {model_name!r}: expected one of "
                           f"{', '.join(list_models())}")
    return build_cached(model_dir, fmi_version)


def build_cached(model_dir: str | Path, fmi_version: int = 2) -> Path:
    """Return the FMU of any model folder, built with :func:`build_fmu` when its
    sources, the generator or the compiler changed, else the cached build.

    The cache is :func:`cache_dir`, keyed as in :func:`locate` (which uses this for the
    plants of ``fmus/``); the test suites use it for their test models.

    Parameters
    ----------
    model_dir : str or pathlib.Path
        A folder with ``variables.toml`` and the model's C sources.
    fmi_version : {2, 3}
        FMI version.

    Returns
    -------
    pathlib.Path
        Path of the ``.fmu``.

    Raises
    ------
    cosim.errors.ConfigError
        Invalid ``variables.toml`` or FMI version.
    cosim.errors.BuildError
        No compiler or a failed compilation.
    """
    fmi_version = _check_version(fmi_version)
    model_dir = Path(model_dir)
    name = load_spec(model_dir).name
    key = _source_hash(model_dir, find_compiler(), fmi_version)
    target_dir = cache_dir() / f"{name}-fmi{fmi_version}-{key}"
    target = target_dir / f"{name}.fmu"
    if target.is_file():
        return target
    _notice.info("building %s (FMI %d) from source, first use ...", name, fmi_version)
    started = time.perf_counter()
    built = build_fmu(model_dir, target_dir, fmi_version)
    _notice.info("built %s (FMI %d) in %.1f s", name, fmi_version, time.perf_counter() - started)
    return built
