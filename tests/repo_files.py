"""The repository's documents and scripts as the tests read them: the tables of a
markdown section, the test functions of a test file, a script of ``tools/`` or
``bench/`` loaded as a module."""

from __future__ import annotations

import ast
import importlib.util
import pathlib
import sys
from types import ModuleType


def table_rows(text: str, heading: str) -> list[list[str]]:
    """The cells of every table line (``| a | b |``) of a markdown section, the header
    lines included, the separator lines (``|---|:-:|``) left out.

    Parameters
    ----------
    text : str
        The markdown document.
    heading : str
        The section's heading line (``"## FMI feature support"``); the section ends at
        the next ``## `` heading.

    Returns
    -------
    list of list of str
        The stripped cells of each line, in order.
    """
    section = text.split(heading, 1)[1].split("\n## ", 1)[0]
    lines = [ln.strip() for ln in section.splitlines() if ln.strip().startswith("|")]
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
    return [row for row in cells if not set(row[0]) <= set("-: ")]


def defined_tests(path: pathlib.Path) -> set[str]:
    """The names of the module-level test functions of a test file (not imported).

    Parameters
    ----------
    path : pathlib.Path
        The test file.

    Returns
    -------
    set of str
    """
    tree = ast.parse(path.read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef)
            and n.name.startswith("test_")}


def load_script(path: pathlib.Path, name: str) -> ModuleType:
    """A script (not part of a package) executed as the module ``name``, registered in
    ``sys.modules`` while and after it runs (its dataclasses need it there).

    Parameters
    ----------
    path : pathlib.Path
        The script.
    name : str
        The module name to give it.

    Returns
    -------
    module
    """
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
