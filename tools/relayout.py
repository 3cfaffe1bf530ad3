"""Move cosim's top-level modules into sub-packages by concern, and rewrite references.

The map :data:`MOVES` (old module -> new module) is the whole relayout.  The script is
re-runnable and idempotent: run it on a tree (or on files written against the old
layout, e.g. another branch's new modules and tests) to bring them to the new layout::

    python tools/relayout.py              # git mv what is still at its old path, rewrite all
    python tools/relayout.py FILE ...     # rewrite only these files (no moves)
    python tools/relayout.py --check      # list the files that would change, exit 1 if any

What it rewrites:

- ``import`` / ``from`` statements, absolute (``from cosim.fmu_component import X``,
  ``from cosim import sources``, ``import cosim.recording as r``) and relative
  (``from .errors import X`` in a module that moved, ``from ..fmu_component import X``
  in a module that did not); a rewritten relative import becomes absolute
  (``from cosim.fmi.fmu_component import X``);
- every other dotted mention ``cosim.<old>`` in any text file: ``mock.patch`` /
  ``monkeypatch`` strings, ``python -m cosim.<old>``, ``module:Class`` references in
  scenarios and docs, docs prose; and file paths ``cosim/<old>.py``.

Afterwards the imports it changed are re-sorted with ``ruff check --select I --fix``
(when ruff is installed), so that ``ruff check .`` stays clean.
"""

from __future__ import annotations

import argparse
import ast
import functools
import pathlib
import re
import shutil
import subprocess
import sys
import textwrap

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: Old module -> new module.  A module not listed stays where it is.
MOVES: dict[str, str] = {
    # FMU adapters, model descriptions, port types, process isolation
    "cosim.fmu_component": "cosim.fmi.fmu_component",
    "cosim.fmu_description": "cosim.fmi.fmu_description",
    "cosim.fmu_me": "cosim.fmi.fmu_me",
    "cosim.fmu_signals": "cosim.fmi.fmu_signals",
    "cosim.isolation": "cosim.fmi.isolation",
    "cosim.isolation_child": "cosim.fmi.isolation_child",
    "cosim.isolation_process": "cosim.fmi.isolation_process",
    "cosim.isolation_spin": "cosim.fmi.isolation_spin",
    "cosim.isolation_wire": "cosim.fmi.isolation_wire",
    "cosim.cvode": "cosim.fmi.cvode",
    "cosim.fmu1_calls": "cosim.fmi.fmu1_calls",
    "cosim.fmu_logging": "cosim.fmi.fmu_logging",
    # results: recording, streaming, CSV, run result, display, figures, report, progress
    "cosim.results": "cosim.results.run_result",
    "cosim.recording": "cosim.results.recording",
    "cosim.streaming": "cosim.results.streaming",
    "cosim.whole_rows": "cosim.results.whole_rows",
    "cosim.display": "cosim.results.display",
    "cosim.chatter": "cosim.results.chatter",
    "cosim.plotting": "cosim.results.plotting",
    "cosim.report": "cosim.results.report",
    "cosim.progress_bar": "cosim.results.progress_bar",
    "cosim.run_progress": "cosim.results.run_progress",
    # the command line (cosim.cli itself becomes the package's __init__)
    "cosim.cli_run": "cosim.cli.run",
    "cosim.cli_plot": "cosim.cli.plot",
    "cosim.cli_scenario": "cosim.cli.scenario",
    "cosim.cli_trust": "cosim.cli.trust",
    "cosim.cli_ssp": "cosim.cli.ssp",
    "cosim.ssp.write": "cosim.scenario.ssp_export",
    "cosim.datasets": "cosim.results.datasets",
    "cosim.study.cli": "cosim.cli.sweep",
    "cosim.gallery": "cosim.cli.gallery",
    # running a command: supervision, interrupts and timeouts
    "cosim.supervisor": "cosim.runtime.supervisor",
    "cosim.watchdog": "cosim.runtime.watchdog",
    # process plumbing every layer may use (``import cosim`` installs the start-up handlers)
    "cosim.startup": "cosim.process.startup",
    "cosim.breadcrumbs": "cosim.process.breadcrumbs",
    "cosim.parent_death": "cosim.process.parent_death",
    # user code: module:Class references, the files that run code, trust
    "cosim.references": "cosim.code.references",
    "cosim.code_entries": "cosim.code.entries",
    "cosim.trust": "cosim.code.trust",
    # expressions of sources and tables
    "cosim.expression": "cosim.expressions.expression",
    "cosim.expression_limits": "cosim.expressions.limits",
    "cosim.expression_source": "cosim.expressions.source",
    # the component protocol and the Python components
    "cosim.component": "cosim.components.component",
    "cosim.kernel": "cosim.components.kernel",
    "cosim.controller_base": "cosim.components.controller_base",
    "cosim.controller": "cosim.components.controller",
    "cosim.sources": "cosim.components.sources",
    "cosim.signals": "cosim.components.signals",
    "cosim.text_signals": "cosim.components.text_signals",
    "cosim.mock": "cosim.components.mock",
    # the master's own pieces
    "cosim.effects": "cosim.master.effects",
    "cosim.loops": "cosim.master.loops",
    "cosim.graph": "cosim.master.graph",
}

#: Old modules that are new packages' names too (``cosim.results`` was the run result's
#: module and is the results package): a mention of one alone is left as it is (the
#: package re-exports the module's public names), ``cosim.results.RunResult`` and
#: ``from cosim.results import RunResult`` are rewritten, ``cosim.results.recording``
#: is not.
AMBIGUOUS = {"cosim.results"}
REWRITES = MOVES

#: The new packages (each gets an ``__init__.py`` with a docstring when created).
PACKAGES = {
    "cosim.fmi": "FMU components: the FMI adapters (Co-Simulation, Model Exchange), model "
                 "descriptions, port types and process isolation.",
    "cosim.results": "Results: recording, streaming to CSV, the run result, its display, "
                     "figures, the HTML report and the progress bar.",
    "cosim.cli": None,  # cosim/cli.py becomes cosim/cli/__init__.py
    "cosim.runtime": "Running a command: the supervised child, interrupts and timeouts.",
    "cosim.process": "Process plumbing every layer may use: the start-up signal handlers, the "
                     "crash record in shared memory (breadcrumbs), ending with the parent "
                     "process.",
    "cosim.code": "User code: ``module:Class`` references, the files a scenario or sweep "
                  "runs code from, and the trust store.",
    "cosim.expressions": "The expression language of sources and tables: parsing, checking, "
                         "limits.",
    "cosim.components": "The component protocol and the Python components: the base class, "
                        "kernels, sampled controllers, sources, signal labels, the mock.",
}

#: Files moved that are not a module rename (old path -> new path).
FILE_MOVES = {"cosim/cli.py": "cosim/cli/__init__.py"}

TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".cfg", ".ini", ".yml", ".yaml", ".sh", ".rst",
                 ".json", ".html", ".ssd", ".xml", ""}
#: Modules whose file moved without a rename (cosim/cli.py -> cosim/cli/__init__.py).
FILE_MOVED_MODULES = {"cosim.cli"}
SKIP_DIRS = {".git", "__pycache__", ".mypy_cache", ".ruff_cache", ".pytest_cache", "build",
             "dist", "node_modules", ".venv"}
SELF = pathlib.Path(__file__).resolve()

NEW_MODULES = set(MOVES.values()) | set(PACKAGES)
INVERSE = {new: old for old, new in MOVES.items()}


def module_path(module: str) -> pathlib.Path:
    """The file of ``module`` in the new layout (``.py`` or package ``__init__.py``)."""
    rel = pathlib.Path(*module.split("."))
    if (ROOT / rel).is_dir():
        return ROOT / rel / "__init__.py"
    return ROOT / rel.with_suffix(".py")


@functools.cache
def exists_now(module: str) -> bool:
    """``module`` is in the tree or is one of the new layout's modules."""
    if module in NEW_MODULES:
        return True
    rel = pathlib.Path(*module.split("."))
    return (ROOT / rel).is_dir() or (ROOT / rel.with_suffix(".py")).is_file()


def map_module(module: str) -> str:
    """The new name of ``module`` (itself when it did not move)."""
    return REWRITES.get(module, module)


def file_module(path: pathlib.Path) -> tuple[str, bool] | None:
    """The module name of a Python file under ROOT and whether it is a package init."""
    try:
        rel = path.resolve().relative_to(ROOT)
    except ValueError:
        return None
    parts = list(rel.with_suffix("").parts)
    if not parts:
        return None
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts = parts[:-1]
    return ".".join(parts), is_pkg


def resolve_relative(module: str, is_pkg: bool, level: int, target: str | None) -> str | None:
    """``from <level dots><target>`` seen from ``module``; None above the top."""
    package = module.split(".") if is_pkg else module.split(".")[:-1]
    if level - 1 >= len(package):
        return None
    base = package[:len(package) - (level - 1)]
    return ".".join(base + ([target] if target else []))


# ------------------------------------------------------------------------ imports
_FROM = re.compile(r"^([ \t]*)from[ \t]+(\.+[\w.]*|cosim\b[\w.]*)[ \t]+import\b")


def _from_statements(lines: list[str]):
    """``(first line, last line, indent, ast.ImportFrom)`` of each ``from . import`` or
    ``from cosim... import`` statement (found line by line: parsing whole files is slow)."""
    k = 0
    while k < len(lines):
        m = _FROM.match(lines[k])
        if not m:
            k += 1
            continue
        first, text = k, lines[k]
        if "(" in text.split("#")[0] and ")" not in text.split("#")[0]:
            while ")" not in lines[k].split("#")[0] and k + 1 < len(lines):
                k += 1
                text += lines[k]
        while text.rstrip().endswith("\\") and k + 1 < len(lines):
            k += 1
            text += lines[k]
        k += 1
        try:
            node = ast.parse(text.strip()).body[0]
        except (SyntaxError, IndexError):
            continue
        if isinstance(node, ast.ImportFrom):
            yield first + 1, k, m.group(1), node


def _import_lines(src: str, path: pathlib.Path) -> list[tuple[int, int, str]]:
    """(first line, last line, replacement) of the import statements to rewrite."""
    here = file_module(path)
    edits = []
    lines = src.splitlines(keepends=True)
    for lineno, end_lineno, indent, node in _from_statements(lines):
        if node.level:
            if here is None:
                continue
            mod, is_pkg = here
            old_mod = INVERSE.get(mod, mod)
            # a moved module was a plain module before (cosim/cli.py too)
            old_is_pkg = is_pkg and mod not in INVERSE and mod not in FILE_MOVED_MODULES
            resolved_old = resolve_relative(old_mod, old_is_pkg, node.level, node.module)
            resolved_here = resolve_relative(mod, is_pkg, node.level, node.module)
            if resolved_old is None or not resolved_old.startswith("cosim"):
                continue
            new = _rewrite_from(resolved_old, node, indent, resolved_here,
                                moved_file=mod in INVERSE or mod in FILE_MOVED_MODULES)
        else:
            if not node.module or not node.module.startswith("cosim"):
                continue
            new = _rewrite_from(node.module, node, indent, node.module)
        if new is not None:
            edits.append((lineno, end_lineno, new))
    return edits


def _names(node: ast.ImportFrom) -> list[str]:
    return [a.name + (f" as {a.asname}" if a.asname else "") for a in node.names]


def _rewrite_from(resolved: str, node: ast.ImportFrom, indent: str,
                  resolved_here: str | None, moved_file: bool = False) -> str | None:
    """The statement rewritten to the new layout, or None when it needs no change.

    ``resolved`` is the module the statement imports from in the old layout (a relative
    import resolved from where its file used to be), ``resolved_here`` where it points
    from the file's present place; in a file that moved (``moved_file``) a relative
    import is read as written against the old layout.
    """
    if all(f"{resolved}.{a.name}" not in MOVES and exists_now(f"{resolved}.{a.name}")
           for a in node.names):
        return None  # new layout already: ``from cosim.results import recording``
    # ``from pkg import mod1, mod2``: each moved submodule is imported from its new package
    groups: dict[str, list[str]] = {}
    for alias in node.names:
        child = f"{resolved}.{alias.name}"
        if child not in MOVES and exists_now(child):  # a new module: stays
            groups.setdefault(resolved, []).append(
                alias.name + (f" as {alias.asname}" if alias.asname else ""))
        elif child in REWRITES:
            pkg, _, name = REWRITES[child].rpartition(".")
            bound = alias.asname or alias.name
            groups.setdefault(pkg, []).append(name if name == bound else f"{name} as {bound}")
        else:
            text = alias.name + (f" as {alias.asname}" if alias.asname else "")
            groups.setdefault(map_module(resolved), []).append(text)
    if len(groups) == 1:
        target = next(iter(groups))
        if target == (resolved_here if node.level else resolved) and \
                not any(f"{resolved}.{a.name}" in REWRITES for a in node.names):
            return None  # unchanged, or a relative import still right where it is
        if node.level and not moved_file and resolved not in MOVES and target == resolved \
                and not any(f"{resolved}.{a.name}" in REWRITES for a in node.names) \
                and resolved_here is not None and exists_now(resolved_here):
            return None  # written against the new layout
        if node.level and moved_file and resolved not in MOVES and not exists_now(resolved):
            return None  # names no old module: written against the new layout
    out = []
    for target, names in groups.items():
        line = f"{indent}from {target} import {', '.join(names)}\n"
        if len(line) > 99:
            inner = "".join(f"{indent}    {n},\n" for n in names)
            line = f"{indent}from {target} import (\n{inner}{indent})\n"
        out.append(line)
    return "".join(out)


def rewrite_imports(src: str, path: pathlib.Path) -> str:
    """``src`` with its import statements brought to the new layout."""
    edits = _import_lines(src, path)
    if not edits:
        return src
    lines = src.splitlines(keepends=True)
    for first, last, new in sorted(edits, reverse=True):
        tail = lines[last - 1]
        comment = ""
        m = re.search(r"\)?\s*(#.*)$", tail)
        if m and first == last and "#" in tail:
            comment = "  " + m.group(1)
        if comment:
            new = new.rstrip("\n") + comment + "\n"
        lines[first - 1:last] = [new]
    return "".join(lines)


# ------------------------------------------------------------------ dotted names
def _dotted_pattern() -> re.Pattern[str]:
    olds = sorted(REWRITES, key=len, reverse=True)
    return re.compile(r"(?<![\w.])(" + "|".join(re.escape(o) for o in olds) + r")(?![\w])"
                      r"(\.[A-Za-z_]\w*)?")


DOTTED = _dotted_pattern()
PATHS = re.compile(r"(?<![\w./])(" + "|".join(
    re.escape(o.replace(".", "/")) for o in sorted(MOVES, key=len, reverse=True))
    + r")\.py\b")


def _dotted(match: re.Match[str]) -> str:
    old, tail = match.group(1), match.group(2) or ""
    if old in AMBIGUOUS and (not tail or tail == ".py"):
        return match.group(0)
    if tail and f"{old}{tail}" not in MOVES and exists_now(f"{old}{tail}"):
        # already the new layout: cosim.results.recording
        return match.group(0)
    if tail and f"{old}{tail}" in REWRITES:  # a longer old name (cosim.study.cli)
        return REWRITES[f"{old}{tail}"]
    return REWRITES[old] + tail


#: The same names in regular expressions (``cosim\\.whole_rows``, a logger's name).
ESCAPED = re.compile(r"(?<![\w.\\])(" + "|".join(
    re.escape(o.replace(".", "\\.")) for o in sorted(REWRITES, key=len, reverse=True)
    if o not in AMBIGUOUS) + r")(?![\w])")


def _escaped(match: re.Match[str]) -> str:
    return REWRITES[match.group(1).replace("\\.", ".")].replace(".", "\\.")


def _path(match: re.Match[str]) -> str:
    old = match.group(1).replace("/", ".")
    return MOVES[old].replace(".", "/") + ".py"


KEEP = "relayout: keep"


def rewrite_text(text: str) -> str:
    """Dotted module names and ``cosim/<old>.py`` paths brought to the new layout (a line
    saying ``relayout: keep``, and the lines of the bracket it opens, stay as they are)."""
    out = []
    keep_depth = 0
    for line in text.splitlines(keepends=True):
        if KEEP in line or keep_depth > 0:
            keep_depth = max(0, keep_depth + line.count("{") + line.count("[")
                             - line.count("}") - line.count("]"))
            out.append(line)
            continue
        line = DOTTED.sub(_dotted, line)
        line = ESCAPED.sub(_escaped, line)
        line = PATHS.sub(_path, line)
        out.append(line.replace("cosim/cli.py", "cosim/cli/__init__.py"))
    return "".join(out)


def rewrite_source(src: str, path: pathlib.Path) -> str:
    """The text of the file at ``path`` brought to the new layout (a file saying
    ``relayout: skip-file`` is left as it is: it quotes the old layout on purpose)."""
    if SKIP_FILE in src:
        return src
    if path.suffix == ".py":
        src = rewrite_imports(src, path)
    return rewrite_text(src)


def rewrite_file(path: pathlib.Path) -> bool:
    """Rewrite one file in place; True if it changed."""
    try:
        src = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError):
        return False
    new = rewrite_source(src, path)
    if new != src:
        path.write_text(new, encoding="utf-8")
        return True
    return False


SKIP_FILE = "relayout: skip-file"


def text_files(root: pathlib.Path) -> list[pathlib.Path]:
    """The repository's text files (those git tracks, when it is a git checkout)."""
    try:
        listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                                 "--exclude-standard"], cwd=root, capture_output=True,
                                check=True).stdout.decode().split("\0")
        candidates = sorted(root / p for p in listed if p)
    except (OSError, subprocess.CalledProcessError):
        candidates = sorted(root.rglob("*"))
    out = []
    for p in candidates:
        if any(part in SKIP_DIRS for part in p.relative_to(root).parts):
            continue
        if p.is_file() and p.resolve() != SELF and (p.suffix in TEXT_SUFFIXES):
            if p.suffix == "" and p.name not in {"run", "Makefile"}:
                continue
            out.append(p)
    return out


# --------------------------------------------------------------------------- moves
def move_files() -> list[str]:
    """``git mv`` every module still at its old path; create the new packages."""
    done = []
    for pkg, doc in PACKAGES.items():
        d = ROOT / pathlib.Path(*pkg.split("."))
        d.mkdir(parents=True, exist_ok=True)
        init = d / "__init__.py"
        if doc is not None and not init.exists():
            text = textwrap.fill(doc, 88)
            init.write_text(f'"""{text}"""\n\n#: A namespace: import the modules '
                            f'(``from {pkg} import ...``).\n__all__: list[str] = []\n',
                            encoding="utf-8")
            subprocess.run(["git", "add", str(init)], cwd=ROOT, check=True)
    moves = dict(FILE_MOVES)
    for old, new in MOVES.items():
        moves.setdefault(old.replace(".", "/") + ".py", new.replace(".", "/") + ".py")
    for old, new in moves.items():
        src, dst = ROOT / old, ROOT / new
        if src.is_file() and not dst.exists():
            dst.parent.mkdir(parents=True, exist_ok=True)
            subprocess.run(["git", "mv", old, new], cwd=ROOT, check=True)
            done.append(f"{old} -> {new}")
    return done


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", type=pathlib.Path,
                        help="rewrite only these files (default: the whole repository)")
    parser.add_argument("--check", action="store_true",
                        help="change nothing; list the files that would change")
    args = parser.parse_args(argv)
    if args.check:
        files = args.files or text_files(ROOT)
        stale = []
        for p in files:
            src = p.read_text(encoding="utf-8", errors="replace")
            if rewrite_source(src, p) != src:
                stale.append(p)
        for p in stale:
            print(p)
        return 1 if stale else 0
    if not args.files:
        for line in move_files():
            print("moved", line)
    files = args.files or text_files(ROOT)
    changed = [p for p in files if rewrite_file(p)]
    for p in changed:
        print("rewrote", p.relative_to(ROOT) if p.is_absolute() else p)
    py = [str(p) for p in changed if p.suffix == ".py"]
    if py and shutil.which("ruff"):
        subprocess.run(["ruff", "check", "--quiet", "--select", "I", "--fix", *py], cwd=ROOT,
                       check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
