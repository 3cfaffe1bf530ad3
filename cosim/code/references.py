"""References ``module:Name`` in scenario and sweep files, resolved against the file's folder.

A scenario names a Python component class as ``class = "module:Class"`` and a sweep
may name a point function as ``runner = "module:function"``.  The module is looked
up in this order:

1. a file path (the module part ends in ``.py`` or contains a ``/``):
   ``"./mypd.py:PD"``, ``"lib/mypd.py:PD"``, relative to the folder of the file
   that names it (or absolute);
2. a module beside that file: ``"mypd:PD"`` loads ``FOLDER/mypd.py``;
   ``"mylib.ctrl:PD"`` loads the package ``FOLDER/mylib/`` (its ``__init__.py``) and
   its submodule ``ctrl`` (relative imports inside the package work);
3. an installed module: ``"controllers.smc:SlidingModeController"``.

The bundle's own packages (``cosim``, ``controllers``, ``fmus``) are always the installed
ones (a second copy would not share :class:`cosim.components.component.Component`).  A module
beside the file is loaded by path even when that folder is also on ``sys.path`` (the
working directory of ``python -c`` or of a notebook): the same key, and a reload after
an edit, wherever the scenario is run from.

A module found beside the file is loaded with :mod:`importlib` under a private name
derived from its absolute path (``_cosim_local_<hash>_mypd``): ``sys.path`` is not
changed and two scenarios in different folders may both have a ``mypd.py``.  It is
loaded once per process and loaded again when the file changes.  A process that
unpickles a :class:`cosim.Scenario` (a sweep worker, a Dask worker) resolves the
reference again from the path, so the file must be readable there.

Loading a module runs its code: a scenario or sweep file can run any code in the
files it names.  The command line therefore refuses a file that loads code from a file
(a path or a module beside it) until it is trusted (:mod:`cosim.code.trust`,
``cosim trust FILE``); :func:`local_sources` says which files a reference would load,
and :func:`set_local_code_guard` lets the command line check each one before it runs.
The Python API loads what it is given: a program is its author's own code.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import os
import pathlib
import re
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from cosim.errors import ConfigError

__all__ = ["Reference", "parse_reference", "resolve", "LocalFunction", "is_reference",
           "BUNDLE_PACKAGES", "class_label", "local_sources", "set_local_code_guard"]

_IDENT = r"[A-Za-z_]\w*"
_MODULE_RE = re.compile(rf"^{_IDENT}(\.{_IDENT})*$")
_NAME_RE = re.compile(rf"^{_IDENT}$")

#: The bundle's own packages: always imported as installed, never from a scenario's folder.
BUNDLE_PACKAGES = frozenset({"cosim", "controllers", "fmus"})

#: absolute path of a loaded local module (file or package) -> (stamp, module)
_loaded: dict[str, tuple[tuple, ModuleType]] = {}
_lock = threading.RLock()  # Dask workers may resolve from several threads at once
#: called as ``guard(sources, key, value)`` before a local module's code runs (or None)
_guard: Callable[[list[pathlib.Path], str, str], None] | None = None


@dataclass(frozen=True)
class Reference:
    """A resolved reference.

    Attributes
    ----------
    obj : object
        The object named (a class or a function).
    module : str
        The module part as written (``"mypd"``, ``"./mypd.py"``).
    name : str
        The attribute name (``"PD"``).
    file : str
        Absolute path of the local file or package folder it came from; ``""`` for an
        installed module.
    digest : str
        SHA-256 (16 hex digits) of the local source file(s); ``""`` for an installed module.
    """

    obj: Any
    module: str
    name: str
    file: str = ""
    digest: str = ""


def is_reference(text: str) -> bool:
    """Whether ``text`` has the form of a reference (``module:Name`` or ``path.py:Name``).

    Parameters
    ----------
    text : str
        The string of the scenario or sweep file.

    Returns
    -------
    bool
    """
    try:
        parse_reference(text)
    except ValueError:
        return False
    return True


def parse_reference(text: str) -> tuple[str, str, bool]:
    """Split ``text`` into ``(module part, name, is a file path)``.

    Parameters
    ----------
    text : str
        ``"package.module:Name"`` or ``"path/to/file.py:Name"``.

    Returns
    -------
    tuple of (str, str, bool)

    Raises
    ------
    ValueError
        Not of either form.
    """
    module, sep, name = str(text).rpartition(":")
    if not sep or not _NAME_RE.match(name) or not module:
        raise ValueError(text)
    is_path = module.endswith(".py") or "/" in module or "\\" in module
    if not is_path and not _MODULE_RE.match(module):
        raise ValueError(text)
    return module, name, is_path


def _stamp(paths: list[pathlib.Path]) -> tuple:
    return tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in paths)


def _sources(target: pathlib.Path) -> list[pathlib.Path]:
    if target.is_dir():
        return sorted(p for p in target.rglob("*.py") if "__pycache__" not in p.parts)
    return [target]


def _digest(paths: list[pathlib.Path]) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def class_label(cls: type) -> str:
    """How result files name a class: ``module.Qualname`` for an importable module; for
    a class of a file loaded beside a scenario (whose module has a private name), the
    file and the class, ``/abs/path/mypd.py:PD``, a reference that resolves again.

    Parameters
    ----------
    cls : type
        The class.

    Returns
    -------
    str
    """
    if cls.__module__.startswith(_PRIVATE_PREFIX):
        file = getattr(sys.modules.get(cls.__module__), "__file__", None)
        if file:
            return f"{pathlib.Path(file).as_posix()}:{cls.__qualname__}"
    return f"{cls.__module__}.{cls.__qualname__}"


_PRIVATE_PREFIX = "_cosim_local_"


def _private_name(target: pathlib.Path) -> str:
    tag = hashlib.sha256(str(target).encode()).hexdigest()[:12]
    stem = re.sub(r"\W", "_", target.stem if target.is_file() else target.name)
    return f"{_PRIVATE_PREFIX}{tag}_{stem}"


def _forget(name: str) -> None:
    for mod in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
        del sys.modules[mod]


def _exec_local(target: pathlib.Path, key: str, value: str) -> ModuleType:
    """Load the file or package ``target`` under its private name (cached by mtime)."""
    with _lock:
        return _exec_local_locked(target, key, value)


def _exec_local_locked(target: pathlib.Path, key: str, value: str) -> ModuleType:
    sources = _sources(target)
    stamp = _stamp(sources)
    cached = _loaded.get(str(target))
    if cached is not None and cached[0] == stamp:
        return cached[1]
    if _guard is not None:
        _guard(sources, key, value)
    name = _private_name(target)
    _forget(name)
    if target.is_dir():
        spec = importlib.util.spec_from_file_location(
            name, target / "__init__.py", submodule_search_locations=[str(target)])
    else:
        spec = importlib.util.spec_from_file_location(name, target)
    if spec is None or spec.loader is None:  # pragma: no cover - a .py file always has one
        raise ConfigError(f"cannot load {target}", key=key, value=value)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses, pickling and relative imports need it
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - the user's code: any error is theirs
        _forget(name)
        where = ""
        if isinstance(exc, SyntaxError) and exc.lineno:
            where = f" line {exc.lineno}"
        hint = ""
        if isinstance(exc, ModuleNotFoundError) and exc.name and not target.is_dir() and \
                (target.parent / f"{exc.name.split('.')[0]}.py").is_file():
            hint = ("; a file beside a scenario is loaded alone: make the files a package "
                    "folder (with __init__.py and relative imports) or install them")
        raise ConfigError(f"importing {target}{where} failed: {type(exc).__name__}: "
                          f"{_first_line(exc)}{hint}", key=key, value=value) from None
    _loaded[str(target)] = (stamp, module)
    return module


def _first_line(exc: BaseException) -> str:
    text = (exc.msg if isinstance(exc, SyntaxError) else str(exc)) or ""
    return text.strip().splitlines()[0] if text.strip() else "(no message)"


def _local_target(module: str, is_path: bool, base_dir: pathlib.Path | None, key: str,
                  value: str) -> tuple[pathlib.Path, str] | None:
    """``(file or package folder, submodule rest)`` for a local module, else None."""
    if is_path:
        p = pathlib.Path(module).expanduser()
        if not p.is_absolute():
            p = (base_dir or pathlib.Path.cwd()) / p
        p = p.resolve()
        if not p.is_file():
            raise ConfigError(f"no such Python file: {p}", key=key, value=value)
        return p, ""
    if base_dir is None:
        return None
    first, _, rest = module.partition(".")
    if first in BUNDLE_PACKAGES:  # a second copy of cosim would not share its Component
        return None
    package = base_dir / first
    if (package / "__init__.py").is_file():
        return package.resolve(), rest
    if not rest and (base_dir / f"{first}.py").is_file():
        return (base_dir / f"{first}.py").resolve(), ""
    return None


def local_sources(text: str,
                  base_dir: str | os.PathLike[str] | None) -> list[pathlib.Path]:
    """The Python files that resolving ``text`` against ``base_dir`` would run, other
    than installed modules: the file of a path, the module or every ``.py`` file of the
    package folder beside ``base_dir``.  Nothing is imported.

    Parameters
    ----------
    text : str
        Any string; one that is not a reference, names an installed module (or one of
        :data:`BUNDLE_PACKAGES`) or a file that does not exist loads no local file.
    base_dir : str or pathlib.Path or None
        Folder of the scenario or sweep file (``None``: a relative path is relative to
        the working directory).

    Returns
    -------
    list of pathlib.Path
        Absolute, resolved paths, sorted; empty when nothing local would be loaded.

    Examples
    --------
    >>> local_sources("controllers.smc:SlidingModeController", ".")
    []
    """
    try:
        module, _, is_path = parse_reference(text)
    except ValueError:
        return []
    bdir = pathlib.Path(base_dir).resolve() if base_dir is not None else None
    try:
        local = _local_target(module, is_path, bdir, "", text)
    except ConfigError:  # a file path to no file: nothing to run
        return []
    return [] if local is None else _sources(local[0])


def set_local_code_guard(guard: Callable[[list[pathlib.Path], str, str], None] | None) \
        -> Callable[[list[pathlib.Path], str, str], None] | None:
    """Install ``guard``, called as ``guard(source_files, key, value)`` before the code
    of a file or package beside a scenario (or named by a path) is run; it raises to
    refuse.  Modules already loaded (and unchanged) are not checked again.

    Parameters
    ----------
    guard : callable or None
        The check (``None``: none, the default).

    Returns
    -------
    callable or None
        The guard installed before.
    """
    global _guard
    with _lock:
        previous, _guard = _guard, guard
    return previous


#: The modules of classes a scenario or sweep file may name that moved to a sub-package
#: (the old ``cosim.sources:Step`` is ``cosim.components.sources:Step``; relayout: keep):
#: files written for the old layout still load.  Only installed modules are looked up
#: here, never a local one.
MOVED_MODULES = {  # relayout: keep (the old names, tools/relayout.py)
    "cosim.component": "cosim.components.component",
    "cosim.controller": "cosim.components.controller",
    "cosim.controller_base": "cosim.components.controller_base",
    "cosim.sources": "cosim.components.sources",
    "cosim.mock": "cosim.components.mock",
    "cosim.fmu_component": "cosim.fmi.fmu_component",
    "cosim.fmu_me": "cosim.fmi.fmu_me",
    "cosim.isolation": "cosim.fmi.isolation",
}


def _import(module: str, is_path: bool, base_dir: pathlib.Path | None, key: str,
            value: str) -> tuple[ModuleType, pathlib.Path | None]:
    local = _local_target(module, is_path, base_dir, key, value)
    if local is None:
        try:
            return importlib.import_module(MOVED_MODULES.get(module, module)), None
        except ImportError as exc:
            where = f"{base_dir} nor " if base_dir is not None else ""
            raise ConfigError(f"cannot import module {module!r} ({exc}): not found in "
                              f"{where}the installed packages", key=key, value=value) from None
        except Exception as exc:  # noqa: BLE001 - code run by the import
            raise ConfigError(f"importing module {module!r} failed: {type(exc).__name__}: "
                              f"{_first_line(exc)}", key=key, value=value) from None
    target, rest = local
    mod = _exec_local(target, key, value)
    if rest:
        try:
            mod = importlib.import_module(f"{mod.__name__}.{rest}")
        except ImportError as exc:
            raise ConfigError(f"cannot import module {module!r} from {target} ({exc})",
                              key=key, value=value) from None
        except Exception as exc:  # noqa: BLE001
            raise ConfigError(f"importing module {module!r} from {target} failed: "
                              f"{type(exc).__name__}: {_first_line(exc)}",
                              key=key, value=value) from None
    return mod, target


def resolve(text: str, base_dir: str | pathlib.Path | None, key: str, *,
            base: type | None = None) -> Reference:
    """Resolve ``"module:Name"`` against ``base_dir`` (see the module docstring).

    Parameters
    ----------
    text : str
        The reference as written in the file.
    base_dir : str or pathlib.Path or None
        Folder of the scenario or sweep file (searched first); ``None``: installed
        modules only (a relative file path is then relative to the working directory).
    key : str
        The dotted key of the setting, named in errors (``components.ctrl.class``).
    base : type, optional
        The object must be a subclass of this class (checked before anything is
        instantiated); ``None``: it must be callable.

    Returns
    -------
    Reference

    Raises
    ------
    cosim.errors.ConfigError
        Malformed reference, module not found or failing on import, no such name, or
        not a subclass of ``base`` (one line naming the key and the value).
    """
    try:
        module, name, is_path = parse_reference(text)
    except ValueError:
        expected = "'package.module:ClassName' or 'file.py:ClassName'" if base is not None \
            else "'package.module:function' or 'file.py:function'"
        raise ConfigError(f"expected {expected}", key=key, value=text) from None
    bdir = pathlib.Path(base_dir).resolve() if base_dir is not None else None
    mod, target = _import(module, is_path, bdir, key, text)
    what = "class" if base is not None else "function"
    obj = getattr(mod, name, None)
    if obj is None:
        raise ConfigError(f"module {module!r} has no {what} {name!r} "
                          f"({_candidates(mod, base)})", key=key, value=text)
    if base is not None:
        if not (isinstance(obj, type) and issubclass(obj, base)):
            kind = "a class" if isinstance(obj, type) else f"a {type(obj).__name__}"
            label = "cosim Component" if base.__name__ == "Component" else base.__name__
            raise ConfigError(f"{module}:{name} is {kind}, not a {label} class "
                              f"({_candidates(mod, base)})", key=key, value=text)
    elif not callable(obj):
        raise ConfigError(f"{module}:{name} is not callable", key=key, value=text)
    if target is None:
        return Reference(obj, module, name)
    return Reference(obj, module, name, str(target), _digest(_sources(target)))


def _candidates(mod: ModuleType, base: type | None) -> str:
    if base is not None:
        found = {n: v for n, v in vars(mod).items()
                 if not n.startswith("_") and isinstance(v, type) and issubclass(v, base)
                 and not inspect.isabstract(v)}
        own = [n for n, v in found.items() if v.__module__ == mod.__name__]
        names = sorted(own or found)  # those defined there (not imported) first
        return f"classes there: {', '.join(names)}" if names else \
            f"it defines no {base.__qualname__} subclass"
    names = sorted(n for n, v in vars(mod).items()
                   if not n.startswith("_") and inspect.isfunction(v)
                   and v.__module__ == mod.__name__)
    return f"functions there: {', '.join(names) or '(none)'}"


class LocalFunction:
    """A picklable handle of a function named by a reference (a sweep's ``runner``).

    Pickled as the reference and the folder, so that a worker process resolves it
    again (loading a local file there) instead of importing the private module name.

    Parameters
    ----------
    text : str
        The reference, ``"module:function"`` or ``"file.py:function"``.
    base_dir : str
        Folder it is resolved against.
    """

    def __init__(self, text: str, base_dir: str) -> None:
        self.text = text
        self.base_dir = str(base_dir)
        module, name, _ = parse_reference(text)
        self.__module__ = module
        self.__qualname__ = name

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        """Call the function (resolved once per process and file version)."""
        return resolve(self.text, self.base_dir, "runner").obj(*args, **kwargs)

    def __reduce__(self):
        return (LocalFunction, (self.text, self.base_dir))

    def __repr__(self) -> str:
        return f"LocalFunction({self.text!r}, {self.base_dir!r})"
