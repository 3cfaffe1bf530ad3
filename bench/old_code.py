"""Old code from git, for side-by-side benchmarks of two revisions.

``export_revision(rev, dest)`` writes the tree of ``rev`` with ``git archive`` (nothing in
the repository changes: no worktree, no checkout); ``import_package_as`` imports one of
its packages under another name, so that the old and the new ``controllers`` live in one
process.  The revision's other imports (``cosim``) resolve to the current code, modules
that moved into packages since included (``tools/relayout.py``'s table of moves: the
old names are aliases of the new modules while old code is imported).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import io
import pathlib
import subprocess
import sys
import tarfile
from types import ModuleType

__all__ = ["ROOT", "resolve_revision", "export_revision", "import_package_as",
           "import_module_at"]

ROOT = pathlib.Path(__file__).resolve().parents[1]


def resolve_revision(rev: str) -> str:
    """The full commit hash of ``rev`` (a branch, tag, ``HEAD~3``, a hash).

    Parameters
    ----------
    rev : str
        Any revision git understands.

    Returns
    -------
    str
        The 40-digit commit hash.
    """
    out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{rev}^{{commit}}"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"unknown revision {rev!r}: {out.stderr.strip()}")
    return out.stdout.strip()


def export_revision(rev: str, dest: pathlib.Path, paths: tuple[str, ...] = ()) -> pathlib.Path:
    """Write the files of ``rev`` (only ``paths`` if given) under ``dest``.

    Parameters
    ----------
    rev : str
        The revision.
    dest : pathlib.Path
        Target directory (created).
    paths : tuple of str
        Sub-trees to export (default: everything).

    Returns
    -------
    pathlib.Path
        ``dest``.
    """
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar",
                              resolve_revision(rev), *paths], capture_output=True, check=True)
    dest.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(dest, filter="data")
    return dest


class _MovedModuleAlias(importlib.abc.Loader):
    """Loads a former module name as the module it became (the same module object)."""

    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(self.new)

    def exec_module(self, module: ModuleType) -> None:
        pass


class _MovedModules(importlib.abc.MetaPathFinder):
    """Finds the former names of modules that moved into packages (the ones
    ``tools/relayout.py`` maps), so that the imports of an old revision's code resolve."""

    def find_spec(self, name, path=None, target=None):
        new = _relayout().map_module(name)
        if new == name:
            return None
        return importlib.util.spec_from_loader(name, _MovedModuleAlias(new))


def _relayout() -> ModuleType:
    """``tools/relayout.py``, the table of module moves (imported once)."""
    if "relayout" not in sys.modules:
        sys.path.insert(0, str(ROOT / "tools"))
        try:
            importlib.import_module("relayout")
        finally:
            sys.path.pop(0)
    return sys.modules["relayout"]


def alias_moved_modules() -> None:
    """Let the former names of moved modules import the modules they became, in this
    process (idempotent): old code imported by :func:`import_package_as` or
    :func:`import_module_at` then runs against the current tree."""
    if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
        sys.meta_path.append(_MovedModules())


def import_package_as(root: pathlib.Path, package: str, alias: str) -> ModuleType:
    """Import ``root/package`` as the top-level package ``alias``.

    Parameters
    ----------
    root : pathlib.Path
        Directory holding the package.
    package : str
        The package's directory name (``"controllers"``).
    alias : str
        Name to register it under (``"controllers_old"``); its relative imports follow.

    Returns
    -------
    module
        The package; import its modules with ``importlib.import_module(alias + ".smc")``.
    """
    alias_moved_modules()
    init = root / package / "__init__.py"
    spec = importlib.util.spec_from_file_location(alias, init,
                                                  submodule_search_locations=[str(init.parent)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[alias] = module
    spec.loader.exec_module(module)
    return module


def import_module_at(rev: str, module: str, alias: str, dest: pathlib.Path) -> ModuleType:
    """Import module ``module`` as it was at ``rev``, under the name ``alias``.

    The module is looked up by its current dotted name and, for a module that moved into
    a package since (``tools/relayout.py``'s table of moves), by its former names.  It is
    imported as a module of its former package, so that its relative imports name the
    modules of that time, which :func:`alias_moved_modules` resolves to this tree's code.

    Parameters
    ----------
    rev : str
        The revision.
    module : str
        The module's current dotted name (``"cosim.fmi.isolation"``).
    alias : str
        Name to register it under in ``sys.modules``.
    dest : pathlib.Path
        Directory the file is exported into.

    Returns
    -------
    types.ModuleType
        The imported module.
    """
    alias_moved_modules()
    commit = resolve_revision(rev)
    moves = _relayout().MOVES
    for name in [module, *(old for old, new in moves.items() if new == module)]:
        path = name.replace(".", "/") + ".py"
        known = subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{commit}:{path}"],
                               capture_output=True)
        if known.returncode == 0:
            break
    else:
        raise SystemExit(f"{module} is not in revision {rev}")
    export_revision(commit, dest, (path,))
    spec = importlib.util.spec_from_file_location(alias, dest / path)
    imported = importlib.util.module_from_spec(spec)
    imported.__package__ = name.rpartition(".")[0]   # its relative imports: the former package
    sys.modules[alias] = imported
    spec.loader.exec_module(imported)
    return imported
