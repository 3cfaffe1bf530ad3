"""Dotted overrides of scenario settings (``simulation.stop = 2.0``).

An override replaces one value of the raw scenario document, addressed by its
dotted key.  The tables on the way must exist, except the optional sub-tables
that the schema allows to be absent (``simulation.loop_solver``, ``recording``,
``components.NAME.parameters``, ``components.NAME.start``); the result is validated
like the file itself, so an unknown key still fails with a message naming it.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping

from ..errors import ConfigError
from ..toml_errors import integer_too_long

__all__ = ["apply_overrides", "parse_assignment", "flatten"]

_CREATABLE = {("simulation", "loop_solver"), ("recording",), ("parameters",), ("start",)}


def flatten(table: Mapping, prefix: str = "") -> dict[str, object]:
    """Flatten nested tables into ``{"a.b.c": value}`` (lists and empty tables are leaves).

    Parameters
    ----------
    table : mapping
        Nested tables (a TOML document).
    prefix : str, optional
        Prepended to every key.

    Returns
    -------
    dict of str to object
        Dotted key -> value.
    """
    out: dict[str, object] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def parse_assignment(text: str) -> tuple[str, object]:
    """Parse ``key=value`` from the command line; the value is read as TOML, else a string.

    Parameters
    ----------
    text : str
        One ``--set`` argument.

    Returns
    -------
    tuple of (str, object)
        The dotted key and the value.

    Examples
    --------
    >>> parse_assignment("simulation.stop=2.5")
    ('simulation.stop', 2.5)
    >>> parse_assignment("components.plant.fmu=my.fmu")
    ('components.plant.fmu', 'my.fmu')
    """
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError("expected key=value", key="--set", value=text)
    value = value.strip()
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value
    except ValueError as exc:    # an integer literal too long to convert
        raise ConfigError(f"{key}: {integer_too_long(exc)}", key="--set") from None
    return key, parsed


def _split(key: str) -> list[str]:
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise ConfigError("malformed dotted key", key=key, value=key)
    return parts


def apply_overrides(doc: Mapping, overrides: Mapping[str, object] | None,
                    file: str | None = None) -> dict:
    """Return a deep copy of ``doc`` with the dotted ``overrides`` applied.

    Parameters
    ----------
    doc : mapping
        The scenario document (not changed).
    overrides : mapping of str to object or None
        Dotted key -> value.
    file : str, optional
        The scenario file, named in error messages.

    Returns
    -------
    dict
        The document with the overrides applied.

    Raises
    ------
    ConfigError
        A key whose parent table does not exist (naming the key), or a key that
        descends into a value that is not a table.
    """
    out = copy.deepcopy(dict(doc))
    for key, value in (overrides or {}).items():
        parts = _split(key)
        node = out
        for depth, part in enumerate(parts[:-1]):
            if part not in node:
                path = tuple(parts[: depth + 1])
                if path in _CREATABLE or (part in ("parameters", "start") and depth == 2
                                          and parts[0] == "components"):
                    node[part] = {}
                else:
                    tables = sorted(k for k, x in node.items() if isinstance(x, dict))
                    where = "the scenario" if depth == 0 else repr(".".join(parts[:depth]))
                    raise ConfigError(f"there is no table {'.'.join(path)!r} in {where}; "
                                      f"its tables: {', '.join(tables) or '(none)'}",
                                      file=file, key=key, value=value)
            node = node[part]
            if not isinstance(node, dict):
                raise ConfigError(f"{'.'.join(parts[: depth + 1])!r} is not a table",
                                  file=file, key=key, value=value)
        node[parts[-1]] = copy.deepcopy(value)
    return out
