"""Build plant FMUs from C source.

A model folder holds ``variables.toml`` (the single source of truth of the variables)
and the C sources of the neutral model API (``model.c``, see ``fmus/README.md``).
:func:`build_fmu` generates the variable table and the model description from
``variables.toml``, compiles the model with the shared glue of ``fmus/common``
(strict warnings, hidden visibility, FMI headers from the installed fmpy) and packs an
FMU offering Co-Simulation and Model Exchange, with its sources (FMI 1.0, whose FMUs
offer one interface: one FMU per ``interface``).  :func:`locate` returns a cached build,
rebuilt when the sources or the compiler change.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import logging
import os
import platform
import re
import resource
import shlex
import shutil
import subprocess
import tempfile
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path

from . import codegen
from .errors import BuildError, ConfigError, FMULoadError
from .spec import load_spec

__all__ = ["build_fmu", "build_all", "build_cached", "locate", "list_models", "find_compiler",
           "cache_dir", "object_cache_dir", "Compiler", "FMUS_DIR", "COMMON_DIR", "CFLAGS",
           "INTERFACES", "build_folder", "describe_cached", "locate_description"]

_PACKAGE_DIR = Path(__file__).resolve().parent
#: Where the plant model folders live (``fmus/<Model>/variables.toml``).
FMUS_DIR = _PACKAGE_DIR
#: The shared glue written once for all models.
COMMON_DIR = _PACKAGE_DIR / "common"
_COMMON_SOURCES = ("core.c", "solver.c")
_COMMON_HEADERS = ("core.h", "solver.h", "model_api.h", "model_info.h")
#: The glue of each build: FMI 2.0 and 3.0 FMUs offer both interfaces, an FMI 1.0 FMU one.
_GLUE = {(2, None): ("fmi2_glue.c",), (3, None): ("fmi3_glue.c",),
         (1, "co-simulation"): ("fmi1_glue.h", "fmi1_common.c", "fmi1_cs_glue.c"),
         (1, "model-exchange"): ("fmi1_glue.h", "fmi1_common.c", "fmi1_me_glue.c")}
_GLUE_FILES = {name for files in _GLUE.values() for name in files}
#: The interfaces of an FMI 1.0 build (``interface``), the first the default.
INTERFACES = ("co-simulation", "model-exchange")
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
    if not all((path / f"fmi{v}Functions.h").is_file() for v in (1, 2, 3)):
        raise BuildError(f"FMI headers not found in {path}: reinstall fmpy")
    return path


def _platform(fmi_version: int) -> tuple[str, str]:
    """Return (binaries/ folder name, shared library suffix) for this machine."""
    system, machine = platform.system(), platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if system == "Linux":
        if fmi_version in (1, 2):
            return ("linux64" if arch == "x86_64" else f"linux-{arch}"), ".so"
        return f"{arch}-linux", ".so"
    if system == "Darwin":
        return ("darwin64" if fmi_version in (1, 2) else f"{arch}-darwin"), ".dylib"
    raise BuildError(f"building FMUs on {system} is not supported (Linux and macOS are)")


def _check_version(fmi_version: object) -> int:
    if fmi_version not in (1, 2, 3) or isinstance(fmi_version, bool):
        raise ConfigError("expected FMI version 1, 2 or 3", key="fmi_version",
                          value=fmi_version)
    return int(fmi_version)


def _glue_key(fmi_version: int, interface: str | None) -> tuple[int, str | None]:
    """The key of :data:`_GLUE`: FMI 1.0 builds one interface (default Co-Simulation),
    FMI 2.0 and 3.0 both (``interface`` is then any of them or None)."""
    if interface is not None and interface not in INTERFACES:
        raise ConfigError(f"expected one of {', '.join(INTERFACES)}", key="interface",
                          value=interface)
    if fmi_version == 1:
        return 1, interface or INTERFACES[0]
    return fmi_version, None


def build_folder(fmi_version: int, interface: str | None = None) -> str:
    """The folder name of a build under ``out_dir`` of :func:`build_all` and ``cosim fmus
    build``: ``fmi2``, ``fmi3``, ``fmi1-cs`` (Co-Simulation) or ``fmi1-me``.

    Parameters
    ----------
    fmi_version : {1, 2, 3}
        FMI version.
    interface : {"co-simulation", "model-exchange"}, optional
        FMI 1.0: the interface (default Co-Simulation).

    Returns
    -------
    str
    """
    version, iface = _glue_key(_check_version(fmi_version), interface)
    if version != 1:
        return f"fmi{version}"
    return "fmi1-cs" if iface == "co-simulation" else "fmi1-me"


def _model_sources(model_dir: Path) -> list[Path]:
    files = sorted(p for p in model_dir.iterdir() if p.suffix in (".c", ".h") and p.is_file())
    if not any(p.suffix == ".c" for p in files):
        raise ConfigError("a model folder needs C sources (model.c)", file=str(model_dir))
    clash = {p.name for p in files} & (set(_COMMON_SOURCES) | set(_COMMON_HEADERS)
                                       | _GLUE_FILES | {"model_vars.c", "model_vars.h"})
    if clash:
        raise ConfigError("model source names clash with the shared glue",
                          file=str(model_dir), value=sorted(clash))
    return files


def _stage_sources(model_dir: Path, spec, glue: tuple[int, str | None], dest: Path) -> list[str]:
    """Copy model and glue sources and the generated table into dest; return file names."""
    dest.mkdir(parents=True)
    fmi_version = glue[0]
    for p in _model_sources(model_dir):
        shutil.copy2(p, dest / p.name)
    for name in _COMMON_SOURCES + _COMMON_HEADERS + _GLUE[glue]:
        shutil.copy2(COMMON_DIR / name, dest / name)
    (dest / "model_vars.h").write_text(codegen.c_header(spec, fmi_version))
    (dest / "model_vars.c").write_text(codegen.c_source(spec, fmi_version))
    return sorted(p.name for p in dest.iterdir())


def _compile(compiler: Compiler, src: Path, files: list[str], output: Path) -> None:
    """Compile each C file of ``src`` into an object (taken from :func:`object_cache_dir`
    when the same source was compiled there before) and link them into ``output``."""
    headers = _fmi_headers()
    compile_flags = [f for f in CFLAGS if f != "-shared"]
    fmi_digest = _digest(sorted(headers.glob("*.h")))
    store = object_cache_dir()
    objects = []
    for name in files:
        if not name.endswith(".c"):
            continue
        h = hashlib.sha256()
        for part in (compiler.identity, *compile_flags, fmi_digest,
                     _digest(_local_headers(src, name)), name):
            h.update(part.encode() + b"\0")
        h.update((src / name).read_bytes())
        obj = store / f"{Path(name).stem}-{h.hexdigest()[:24]}.o"
        if not obj.is_file():
            store.mkdir(parents=True, exist_ok=True)
            with _object_lock(obj):
                if not obj.is_file():  # not compiled by a concurrent build meanwhile
                    _compile_object(compiler, [*compile_flags, f"-I{src}", f"-I{headers}"],
                                    src / name, obj, output.name)
        objects.append(str(obj))
    _run_compiler(compiler, ["-shared", "-fPIC", *objects, "-o", str(output), "-lm"],
                  output.name, ("link", output.name, ""))


@contextlib.contextmanager
def _object_lock(obj: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``obj``'s lock file (``.<name>.lock`` beside it) while
    compiling it: a concurrent build of the same object (another thread or process: the
    FMI 2.0 and 3.0 builds of one model share ``core.o``) waits for it instead of
    compiling it again."""
    with open(obj.with_name(f".{obj.name}.lock"), "a") as lock:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock.fileno(), fcntl.LOCK_UN)


def _compile_object(compiler: Compiler, flags: list[str], source: Path, obj: Path,
                    what: str) -> None:
    """Compile ``source`` into ``obj`` through a temporary file renamed into place."""
    fd, partial = tempfile.mkstemp(prefix=f".{obj.stem}-", suffix=".o", dir=obj.parent)
    os.close(fd)
    try:
        _run_compiler(compiler, [*flags, "-c", str(source), "-o", partial], what,
                      ("compile", source.name, obj.name))
        os.replace(partial, obj)   # atomic: a concurrent build sees all or nothing
    finally:
        if os.path.exists(partial):
            os.unlink(partial)


#: An ``#include`` line: its operand (``"file"``, ``<file>`` or a macro).
_INCLUDE = re.compile(r"^[ \t]*#[ \t]*include[ \t]*(.*?)[ \t\r]*(?:/[*/].*)?$", re.M)


def _local_headers(src: Path, name: str) -> list[Path]:
    """The files of ``src`` (the staged sources: the model's, the glue's, the generated
    ``model_vars.h``) that the C file ``src/name`` may include, directly or through other
    files of ``src``, in sorted order: part of its object's name.

    Every ``#include`` line counts, inside a false ``#if`` too (a superset, never fewer
    than the preprocessor reads).  An include of a macro (``#include HEADER``) or a file
    using ``__has_include`` may read any file: then every C file and header of ``src``
    counts.
    """
    every = sorted(p for p in src.iterdir() if p.suffix in (".c", ".h"))
    reached: set[str] = set()
    todo = [src / name]
    while todo:
        text = todo.pop().read_text(encoding="utf-8", errors="replace")
        if "__has_include" in text:
            return every
        for operand in _INCLUDE.findall(text):
            if len(operand) < 2 or (operand[0], operand[-1]) not in (('"', '"'), ("<", ">")):
                return every
            header = operand[1:-1]
            if (src / header).is_file() and header not in reached:
                reached.add(header)
                todo.append(src / header)
    return sorted(src / header for header in reached)


def _digest(paths: list[Path]) -> str:
    """A hash of the names and contents of ``paths``."""
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _log_compiler_run(record: tuple[str, str, str], cpu: float) -> None:
    """Append one line to ``$COSIM_BUILD_LOG`` when set: what the compiler ran
    (``compile`` or ``link``), the file, the object's name and the CPU seconds (user +
    sys of the compiler's processes), tab-separated."""
    path = os.environ.get("COSIM_BUILD_LOG")
    if not path:
        return
    line = "\t".join((*record, f"{cpu:.3f}")) + "\n"
    with open(path, "a", encoding="utf-8") as f:  # one write: lines of processes do not mix
        f.write(line)


def _run_compiler(compiler: Compiler, args: list[str], what: str,
                  record: tuple[str, str, str]) -> None:
    cmd = [*compiler.command, *args]
    started = _children_cpu()
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except OSError as exc:
        raise BuildError(f"cannot run the C compiler {compiler.command[0]}: {exc}; "
                         f"{_INSTALL_HINT}") from None
    _log_compiler_run(record, _children_cpu() - started)
    if res.returncode != 0:
        raise BuildError(f"compiling {what} failed ({shlex.join(cmd)}):\n"
                         f"{res.stderr.strip()}")


def build_fmu(model_dir: str | Path, out_dir: str | Path, fmi_version: int = 2,
              interface: str | None = None) -> Path:
    """Build ``out_dir/<Model>.fmu`` (Co-Simulation and Model Exchange) from a model folder.

    Parameters
    ----------
    model_dir : str or pathlib.Path
        Folder with ``variables.toml`` and ``model.c`` (the neutral model API of
        ``fmus/README.md``).
    out_dir : str or pathlib.Path
        Where to write the FMU (created if missing).
    fmi_version : {1, 2, 3}
        FMI version of the FMU.
    interface : {"co-simulation", "model-exchange"}, optional
        FMI 1.0, whose FMU offers one interface: which (default Co-Simulation).  FMI 2.0
        and 3.0 FMUs offer both, whatever ``interface`` says.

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
    glue = _glue_key(fmi_version, interface)
    model_dir = Path(model_dir)
    spec = load_spec(model_dir)
    compiler = find_compiler()
    return _pack(model_dir, spec, glue, Path(out_dir), compiler)


def _pack(model_dir: Path, spec, glue: tuple[int, str | None], out_dir: Path,
          compiler: Compiler | None) -> Path:
    """Write ``out_dir/<Model>.fmu``: the model description and the sources, and the
    binary compiled with ``compiler`` (``None``: no binary, nothing compiled)."""
    fmi_version = glue[0]
    binaries, suffix = _platform(fmi_version) if compiler is not None else ("", "")
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{spec.name}-", dir=out_dir) as tmp_name:
        tmp = Path(tmp_name)
        files = _stage_sources(model_dir, spec, glue, tmp / "sources")
        md = codegen.model_description(spec, fmi_version, files, glue[1] or INTERFACES[0])
        lib = None
        if compiler is not None:
            lib = tmp / f"{spec.name}{suffix}"
            _compile(compiler, tmp / "sources", files, lib)
        staged = tmp / f"{spec.name}.fmu"
        with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            if lib is not None:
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
    """Build every plant of ``fmus/`` into ``out_dir/<folder>/<Model>.fmu``.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Output folder.
    fmi_versions : tuple of int
        FMI versions to build (default 2 and 3); 1 builds both FMI 1.0 interfaces.

    Returns
    -------
    list of pathlib.Path
        The FMUs written, in ``<folder>`` :func:`build_folder` (``fmi2``, ``fmi3``,
        ``fmi1-cs``, ``fmi1-me``).
    """
    out = []
    for version in fmi_versions:
        for interface in (INTERFACES if version == 1 else (None,)):
            folder = Path(out_dir) / build_folder(version, interface)
            for name in list_models():
                out.append(build_fmu(FMUS_DIR / name, folder, version, interface))
    return out


def _source_parts(model_dir: Path, glue: tuple[int, str | None]) -> list[Path]:
    """Every file a build of ``model_dir`` with ``glue`` depends on, compiler aside."""
    parts = [model_dir / "variables.toml", *_model_sources(model_dir)]
    if (model_dir / "readme.md").is_file():  # packaged as documentation/readme.md
        parts.append(model_dir / "readme.md")
    fmi_version = glue[0]
    parts += [COMMON_DIR / n for n in _COMMON_SOURCES + _COMMON_HEADERS + _GLUE[glue]]
    parts += [_PACKAGE_DIR / n for n in ("build.py", "codegen.py", "spec.py")]
    parts += sorted(_fmi_headers().glob(f"fmi{fmi_version}*.h"))
    return parts


def _source_hash(model_dir: Path, compiler: Compiler, glue: tuple[int, str | None]) -> str:
    h = hashlib.sha256()
    for p in _source_parts(model_dir, glue):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(compiler.identity.encode() + str(glue[0]).encode() + platform.machine().encode()
             + (glue[1] or "").encode())
    return h.hexdigest()[:20]


def _description_hash(model_dir: Path, glue: tuple[int, str | None]) -> str:
    """The key of a description (:func:`describe_cached`): the sources and the
    generator, not the compiler (nothing is compiled)."""
    h = hashlib.sha256()
    for p in _source_parts(model_dir, glue):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    h.update(f"description {glue[0]} {glue[1] or ''}".encode())
    return h.hexdigest()[:20]


#: INFO records of :func:`build_cached` when it compiles (a cache miss, not a hit): the
#: command line prints them (``cosim: building ...``), the Python API leaves them to
#: the caller's logging configuration.
_notice = logging.getLogger("fmus.build.notice")


def cache_dir() -> Path:
    """The FMU cache: ``$COSIM_FMU_CACHE`` or ``~/.cache/cosim/fmus``."""
    env = os.environ.get("COSIM_FMU_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "cosim" / "fmus"


def object_cache_dir() -> Path:
    """The compiled objects of every build (:func:`build_fmu`): ``$COSIM_FMU_OBJECTS`` or
    ``objects/`` in :func:`cache_dir`.

    An object is named by a hash of its C file, the headers beside it that it includes
    (directly or through another of them: the generated ``model_vars.h`` too), the FMI
    headers, the compiler's identity and the flags:
    a build of the same model for the same FMI version (into another folder, or after
    a change of the model's other files, its readme or ``build.py``) compiles only what
    changed and links.  Several processes may build at once (each object is written
    to a temporary file and renamed into place).
    """
    env = os.environ.get("COSIM_FMU_OBJECTS")
    return Path(env).expanduser() if env else cache_dir() / "objects"


def locate(model_name: str, fmi_version: int = 2, interface: str | None = None) -> Path:
    """Return a built FMU of the plant ``fmus/<model_name>``, building it when needed.

    The FMU is cached under :func:`cache_dir`, keyed by a hash of the sources, the
    generator and the compiler; a change to any of them triggers a rebuild.  Several
    processes may call it at once: each builds into a temporary file and renames it
    into place atomically.

    Parameters
    ----------
    model_name : str
        A plant of ``fmus/`` (see :func:`list_models`), e.g. ``"TwoMassContact"``.
    fmi_version : {1, 2, 3}
        FMI version.
    interface : {"co-simulation", "model-exchange"}, optional
        FMI 1.0: the interface of the FMU (default Co-Simulation); see :func:`build_fmu`.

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
    return build_cached(_model_dir(model_name), fmi_version, interface)


def build_cached(model_dir: str | Path, fmi_version: int = 2,
                 interface: str | None = None) -> Path:
    """Return the FMU of any model folder, built with :func:`build_fmu` when its
    sources, the generator or the compiler changed, else the cached build.

    The cache is :func:`cache_dir`, keyed as in :func:`locate` (which uses this for the
    plants of ``fmus/``); the test suites use it for their test models.

    Parameters
    ----------
    model_dir : str or pathlib.Path
        A folder with ``variables.toml`` and the model's C sources.
    fmi_version : {1, 2, 3}
        FMI version.
    interface : {"co-simulation", "model-exchange"}, optional
        FMI 1.0: the interface of the FMU (default Co-Simulation); see :func:`build_fmu`.

    Returns
    -------
    pathlib.Path
        Path of the ``.fmu``.

    Raises
    ------
    cosim.errors.ConfigError
        Invalid ``variables.toml``, FMI version or interface.
    cosim.errors.BuildError
        No compiler or a failed compilation.
    """
    fmi_version = _check_version(fmi_version)
    glue = _glue_key(fmi_version, interface)
    model_dir = Path(model_dir)
    name = load_spec(model_dir).name
    key = _source_hash(model_dir, find_compiler(), glue)
    target_dir = cache_dir() / f"{name}-{build_folder(*glue)}-{key}"
    target = target_dir / f"{name}.fmu"
    if target.is_file():
        return target
    _notice.info("building %s (FMI %d) from source, first use ...", name, fmi_version)
    started = time.perf_counter()
    built = build_fmu(model_dir, target_dir, fmi_version, glue[1])
    _notice.info("built %s (FMI %d) in %.1f s", name, fmi_version, time.perf_counter() - started)
    return built


def describe_cached(model_dir: str | Path, fmi_version: int = 2,
                    interface: str | None = None) -> Path:
    """The source FMU of a model folder: its model description and C sources, no
    binary, as :func:`build_fmu` packs them, written without compiling anything (no
    compiler is needed); cached under ``described/`` in :func:`cache_dir`, keyed by a
    hash of the sources and the generator.

    What a configuration is checked against (``cosim.load_scenario`` reads the ports,
    types and dependencies from it); the model description is the one of the build
    (:func:`build_cached`) of the same sources, byte for byte.

    Parameters
    ----------
    model_dir : str or pathlib.Path
        A folder with ``variables.toml`` and the model's C sources.
    fmi_version : {1, 2, 3}
        FMI version.
    interface : {"co-simulation", "model-exchange"}, optional
        FMI 1.0: the interface (default Co-Simulation); see :func:`build_fmu`.

    Returns
    -------
    pathlib.Path
        Path of the ``.fmu`` (named as the build's: ``<Model>.fmu``).

    Raises
    ------
    cosim.errors.ConfigError
        Invalid ``variables.toml``, FMI version or interface.
    """
    fmi_version = _check_version(fmi_version)
    glue = _glue_key(fmi_version, interface)
    model_dir = Path(model_dir)
    spec = load_spec(model_dir)
    key = _description_hash(model_dir, glue)
    target_dir = cache_dir() / "described" / f"{spec.name}-{build_folder(*glue)}-{key}"
    target = target_dir / f"{spec.name}.fmu"
    if target.is_file():
        return target
    return _pack(model_dir, spec, glue, target_dir, None)


def locate_description(model_name: str, fmi_version: int = 2,
                       interface: str | None = None) -> Path:
    """The source FMU (model description and sources, no binary) of the plant
    ``fmus/<model_name>``: :func:`describe_cached`; never compiles.

    Parameters
    ----------
    model_name : str
        A plant of ``fmus/`` (see :func:`list_models`).
    fmi_version : {1, 2, 3}
        FMI version.
    interface : {"co-simulation", "model-exchange"}, optional
        FMI 1.0: the interface (default Co-Simulation).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    cosim.errors.FMULoadError
        Unknown model name (the message of :func:`locate`).
    """
    fmi_version = _check_version(fmi_version)
    return describe_cached(_model_dir(model_name), fmi_version, interface)


def _model_dir(model_name: str) -> Path:
    model_dir = FMUS_DIR / str(model_name)
    if not (model_dir / "variables.toml").is_file():
        raise FMULoadError(f"unknown plant model {model_name!r}: expected one of "
                           f"{', '.join(list_models())}")
    return model_dir
