"""The entries of a scenario or sweep file that load Python code from files.

A scenario names a component class as ``module:Class`` and a sweep a point function
as ``runner = "module:function"`` (:mod:`cosim.code.references`).  Such a reference runs
the code of a file when it names a file path (``"./mypd.py:PD"``) or a module or
package beside the file (``"mypd:PD"`` with ``mypd.py`` there); an installed module
(``"controllers.smc:SlidingModeController"``) is the user's own environment.

:func:`scan` reads a file as TOML, exactly as the loaders do (escapes resolved), and
lists every string of it, at any depth, that would load a local file: a component's
``class``, a sweep's ``runner``, and overrides of them wherever they are written
(a scenario's ``variants``, a sweep's ``set``, ``[[variant]]`` tables, an axis's
``values``).  Looking at every string, not at the keys meant for references, is what
makes the listing complete: ``"\\u0063lass" = "\\u0065vil:X"`` is listed as
``components.ctrl.class = "evil:X"``.  A sweep's strings are looked up beside the
sweep file and beside its base scenario (its overrides apply to the scenario, whose
folder they are resolved against).  A file's ``base`` (a sweep's base scenario) is
scanned too.

Keys and values are shown as TOML with every character outside printable ASCII
escaped (``\\u0435``, not a look-alike ``e``): what is shown is what runs.

Examples
--------
>>> toml_key(["components", "ctrl", "class"])
'components.ctrl.class'
>>> toml_key(["set", "components.ctrl.class"])
'set."components.ctrl.class"'
>>> toml_key(["axis", 0, "values", 1])
'axis[0].values[1]'
>>> toml_string("./\\u0435vil.py:X")
'"./\\\\u0435vil.py:X"'
"""

from __future__ import annotations

import hashlib
import math
import os
import pathlib
import re
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from .references import local_sources

__all__ = ["CodeEntry", "ScannedFile", "scan", "toml_key", "toml_string", "toml_value",
           "file_sha256"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string, every character outside printable ASCII escaped.

    Parameters
    ----------
    text : str
        Any string.

    Returns
    -------
    str
        ``"..."``; parsing it as TOML gives ``text`` back.
    """
    out = []
    for ch in text:
        code = ord(ch)
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif 0x20 <= code < 0x7F:
            out.append(ch)
        elif code <= 0xFFFF:
            out.append(f"\\u{code:04x}")
        else:
            out.append(f"\\U{code:08x}")
    return '"' + "".join(out) + '"'


def toml_value(value: Any) -> str:
    """A value written as TOML: ``true`` / ``false``, an integer, a float (``inf``,
    ``-inf``, ``nan`` too; ``repr``, so that it reads back exactly), an array of a list
    or tuple, an inline table of a dict, else the value's ``str`` as :func:`toml_string`.

    Parameters
    ----------
    value : object
        The value.

    Returns
    -------
    str

    Examples
    --------
    >>> toml_value({"k": [1, 0.1, float("-inf")], "on": True, "s": "x"})
    '{k = [1, 0.1, -inf], on = true, s = "x"}'
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key([k])} = {toml_value(v)}"
                               for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return toml_string(str(value))


def toml_key(parts: list[str | int]) -> str:
    """A key path (table keys and array indices) written as TOML: ``a."b.c"[0]``.

    Parameters
    ----------
    parts : list of str or int
        The keys from the document's root; an int is an array index.

    Returns
    -------
    str
    """
    text = ""
    for part in parts:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            name = part if _BARE_KEY.match(part) else toml_string(part)
            text += f".{name}" if text else name
    return text


def file_sha256(path: str | pathlib.Path) -> str:
    """SHA-256 (hex) of a file's bytes; ``""`` if it cannot be read.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    str
    """
    try:
        return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


@dataclass(frozen=True)
class CodeEntry:
    """One string of a file that loads Python code from files.

    Attributes
    ----------
    key : str
        Its key path as parsed, in TOML (``components.ctrl.class``).
    value : str
        The reference as parsed (``"./evil.py:X"``).
    sources : tuple of str
        The Python files it runs (absolute paths).
    """

    key: str
    value: str
    sources: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.key} = {toml_string(self.value)}"


@dataclass(frozen=True)
class ScannedFile:
    """A scenario or sweep file and the code it loads.

    Attributes
    ----------
    path : str
        The file (absolute, resolved).
    sha256 : str
        SHA-256 of its bytes (``""``: unreadable).
    entries : tuple of CodeEntry
        Its strings that load code from files, in document order.
    code : mapping of str to str
        Every Python file those entries run -> its SHA-256.
    error : str
        Why the file could not be read as TOML (``""``: it was).
    """

    path: str
    sha256: str
    entries: tuple[CodeEntry, ...] = ()
    code: Mapping[str, str] = field(default_factory=dict)
    error: str = ""

    @property
    def loads_code(self) -> bool:
        """Whether the file loads any Python code from files."""
        return bool(self.entries)


def _strings(node: object, parts: list[str | int]) -> Iterator[tuple[list[str | int], str]]:
    if isinstance(node, str):
        yield parts, node
    elif isinstance(node, Mapping):
        for k, v in node.items():
            yield from _strings(v, parts + [str(k)])
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _strings(v, parts + [i])


def _read(path: pathlib.Path) -> tuple[bytes | None, dict | str]:
    """The bytes and the document, or the reason it cannot be read."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        return None, f"cannot read it: {exc.strerror or exc}"
    try:
        return data, tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, ValueError) as exc:
        return data, f"invalid TOML: {exc}"  # the loader reports it, loading nothing


def _included(doc: Mapping, folder: pathlib.Path) -> pathlib.Path | None:
    base = doc.get("base")
    if not isinstance(base, str) or not base:
        return None
    p = (folder / base).resolve()  # as the sweep loader resolves it
    return p if p.is_file() else None


def scan(path: str | os.PathLike[str]) -> list[ScannedFile]:
    """The file and the files it includes (a sweep's ``base``), each with its code entries.

    Parameters
    ----------
    path : str or pathlib.Path
        A scenario or sweep file.  An unreadable file or invalid TOML has no entries
        (the loader then reports the mistake, without running anything).

    Returns
    -------
    list of ScannedFile
        ``path`` first, then the files it includes, each once.
    """
    out: list[ScannedFile] = []
    seen: set[str] = set()
    todo = [pathlib.Path(path).expanduser().resolve()]
    while todo:
        p = todo.pop(0)
        if str(p) in seen:
            continue
        seen.add(str(p))
        data, doc = _read(p)
        if isinstance(doc, str):
            out.append(ScannedFile(str(p), "" if data is None else hashlib.sha256(data)
                                   .hexdigest(), error=doc))
            continue
        assert data is not None  # a document was parsed from it
        include = _included(doc, p.parent)
        folders = [p.parent] + ([include.parent] if include is not None else [])
        entries: list[CodeEntry] = []
        code: dict[str, str] = {}
        for parts, text in _strings(doc, []):
            sources = sorted({str(s) for folder in folders for s in local_sources(text, folder)})
            if sources:
                entries.append(CodeEntry(toml_key(parts), text, tuple(sources)))
                code.update((s, file_sha256(s)) for s in sources)
        out.append(ScannedFile(str(p), hashlib.sha256(data).hexdigest(), tuple(entries),
                               dict(sorted(code.items()))))
        if include is not None:
            todo.append(include)
    return out
