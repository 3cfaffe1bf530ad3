"""One validation layer for scenario files, sweep files and the options of the Python API.

Every check of a setting's type and range is written here once, with one message per
mistake, and raises :class:`~cosim.errors.ConfigError` naming the file (when there is
one), the dotted key, the value and what was expected::

    scenarios/x.toml: simulation.step: expected a number > 0 (got -1)
    scenarios/x.toml: simulation.stpe: unknown key 'stpe'; expected one of: start, stop,
    step, ...; did you mean 'step'? (got 1)

:class:`Checker` holds the checks, bound to a file: the scenario schema
(:mod:`cosim.scenario.schema`) and the sweep files (:mod:`cosim.study.config`) use one
each.  The options dataclasses of the Python API (:class:`~cosim.master.MasterOptions`,
:class:`~cosim.master.loops.LoopSolverOptions`, :class:`~cosim.results.recording.RecordOptions`,
:class:`~cosim.master.effects.EffectConfig`, :class:`~cosim.master.Connection`) declare their
fields as specs (:class:`Number`, :class:`Integer`, :class:`Choice`, :class:`Boolean`,
...) checked by :func:`check_fields` on construction; a scenario table that holds the
same settings is checked against the same specs (:meth:`Checker.fields`), so a
mistake reads the same from a file and from Python.  Checks that relate several
settings (``stop > start``, a whole number of steps) stay with the class that owns
them and raise through the same error type.

Whole multiples (a stop time in steps, a sample period, a delay or a jitter in
communication steps) are decided by one rule, :func:`whole_multiple`: ``x = k*unit``
to a relative ``1e-9`` of ``max(|x|, unit)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError

__all__ = ["Checker", "Number", "Integer", "Choice", "Boolean", "Text", "Instance", "Bounds",
           "check_fields", "whole_multiple", "choices_text", "closest", "RELATIVE_TOLERANCE"]

#: Relative tolerance of :func:`whole_multiple` (rounding of decimal inputs).
RELATIVE_TOLERANCE = 1e-9


def whole_multiple(x: float, unit: float) -> int | None:
    """``k`` if ``x`` is ``k`` times ``unit`` (``unit > 0``) to a relative 1e-9, else ``None``.

    Parameters
    ----------
    x : float
        The quantity (a time span, a period, a delay).
    unit : float
        The unit it must be a whole multiple of (the communication step), ``> 0``.

    Returns
    -------
    int or None
        The integer ``k = round(x / unit)`` when
        ``|k*unit - x| <= 1e-9 * max(|x|, unit)``.

    Examples
    --------
    >>> whole_multiple(0.01, 0.001), whole_multiple(0.0105, 0.001)
    (10, None)
    >>> whole_multiple(0.1 + 1e-15, 0.001)
    100
    """
    k = round(x / unit)
    if abs(k * unit - x) <= RELATIVE_TOLERANCE * max(abs(x), unit):
        return int(k)
    return None


def _edits(a: str, b: str) -> int:
    """Edits (insertion, deletion, substitution, swap of neighbours) from ``a`` to ``b``."""
    prev2: list[int] = []  # the row before prev (from the third row on)
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        row = [i]
        for j, cb in enumerate(b, 1):
            row.append(min(prev[j] + 1, row[j - 1] + 1, prev[j - 1] + (ca != cb)))
            if i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                row[j] = min(row[j], prev2[j - 2] + 1)
        prev2, prev = prev, row
    return prev[-1]


def closest(word: str, candidates: Iterable[str]) -> str | None:
    """The candidate a mistyped ``word`` most likely meant, if it is close.

    Close: at most one edit per three characters (one at least), counting a swap of
    neighbours as one edit (``stpe`` -> ``step``); ties go to the first candidate.

    Parameters
    ----------
    word : str
        The word given.
    candidates : iterable of str
        The valid words.

    Returns
    -------
    str or None

    Examples
    --------
    >>> closest("stpe", ["start", "stop", "step"]), closest("colour", ["name", "base"])
    ('step', None)
    """
    limit = max(1, len(word) // 3)
    scored = [(_edits(word.lower(), c.lower()), k, c) for k, c in enumerate(candidates)]
    best = min(scored, default=None)
    return best[2] if best is not None and best[0] <= limit else None


def _shown(choice: object) -> str:
    return f'"{choice}"' if isinstance(choice, str) else repr(choice)


def choices_text(choices: Iterable[object]) -> str:
    """``"a" or "b"`` for two choices, ``one of "a", "b", "c"`` for more.

    Parameters
    ----------
    choices : iterable
        The allowed values (strings are shown in TOML's double quotes).

    Returns
    -------
    str
    """
    shown = [_shown(c) for c in choices]
    if len(shown) == 2:
        return f"{shown[0]} or {shown[1]}"
    return "one of " + ", ".join(shown)


class Checker:
    """The checks of settings, bound to the file they come from (``None``: the Python
    API).  Each check returns the value (numbers as ``float``) or raises
    :class:`~cosim.errors.ConfigError` naming the file, the key and the value.

    Parameters
    ----------
    file : str, optional
        The file named in the messages.
    """

    def __init__(self, file: str | None = None) -> None:
        self.file = None if file is None else str(file)

    def error(self, message: str, key: str | None, value: Any = ...,
              cls: type[ConfigError] = ConfigError) -> ConfigError:
        """A :class:`ConfigError` (or ``cls``) with this checker's file.

        Parameters
        ----------
        message : str
            What was expected.
        key : str or None
            The dotted key.
        value : object, optional
            The value given.
        cls : type, optional
            A ConfigError subclass.

        Returns
        -------
        ConfigError
        """
        return cls(message, file=self.file, key=key, value=value)

    def located(self, exc: ConfigError, key: str | None = None) -> ConfigError:
        """``exc`` (raised without a file, e.g. by an options class) with this file,
        and ``key`` where it named none.

        Parameters
        ----------
        exc : ConfigError
            The error.
        key : str, optional
            The key to name when ``exc`` names none.

        Returns
        -------
        ConfigError
        """
        new = type(exc).__new__(type(exc))   # the same class (ConnectionError_, ...)
        ConfigError.__init__(new, exc.reason, file=self.file, key=exc.key or key,
                             value=exc.value)
        return new

    # ---- tables and keys
    def table(self, value: Any, key: str) -> dict:
        """A table (a mapping), as a dict."""
        if not isinstance(value, Mapping):
            raise self.error("expected a table", key, value)
        return dict(value)

    def keys(self, table: Mapping, allowed: Iterable[str], where: str) -> None:
        """Refuse a key not in ``allowed``, naming the allowed ones and the closest."""
        allowed = tuple(allowed)
        for k in table:
            if k not in allowed:
                close = closest(str(k), allowed)
                hint = f"; did you mean {close!r}?" if close else ""
                raise self.error(f"unknown key {k!r}; expected one of: {', '.join(allowed)}"
                                 f"{hint}", f"{where}.{k}" if where else str(k), table[k])

    def require(self, table: Mapping, names: Iterable[str], where: str) -> None:
        """Refuse a table without one of ``names``: ``missing key 'stop'``."""
        for name in names:
            if name not in table:
                raise self.error(f"missing key {name!r}", f"{where}.{name}" if where else name)

    def tagged_table(self, value: Any, key: str, tag: str,
                     kinds: Mapping[str, tuple[tuple[str, ...], tuple[str, ...]]],
                     *, excluded: Iterable[str] = ()) -> tuple[dict, str]:
        """A table whose key ``tag`` names its kind (``{distribution = "uniform", ...}``),
        with the keys of that kind: none unknown, the required ones given.

        Parameters
        ----------
        value : object
            The table as written.
        key : str
            Its dotted key.
        tag : str
            The key that names the kind (``"distribution"``, ``"model"``).
        kinds : mapping
            Kind -> (required keys, optional keys), in the order the messages list them.
        excluded : iterable of str, optional
            Optional keys this table may not have.

        Returns
        -------
        tuple of (dict, str)
            The table and its kind.

        Raises
        ------
        ConfigError
            Not a table, no ``tag`` (``missing key 'model' (one of: ...)``), an unknown
            kind, an unknown key or a missing required one.
        """
        t = self.table(value, key)
        if tag not in t:
            raise self.error(f"missing key {tag!r} (one of: {', '.join(kinds)})",
                             f"{key}.{tag}")
        kind = self.choice(t[tag], f"{key}.{tag}", tuple(kinds))
        required, optional = kinds[kind]
        excluded = tuple(excluded)
        self.keys(t, (tag, *required, *(k for k in optional if k not in excluded)), key)
        self.require(t, required, key)
        return t, kind

    def fields(self, table: Mapping, specs: Mapping[str, Any], where: str,
               required: Iterable[str] = ()) -> dict[str, Any]:
        """Check a table against field specs: no unknown key, the required ones given,
        each given value checked by its spec (``None``: taken as is, for the caller).

        Parameters
        ----------
        table : mapping
            The table.
        specs : mapping
            Key -> spec (:class:`Number`, :class:`Integer`, ... or ``None``), in the
            order the messages list them.
        where : str
            The table's dotted key.
        required : iterable of str, optional
            Keys that must be given.

        Returns
        -------
        dict
            The given keys with their checked values.
        """
        self.keys(table, specs, where)
        self.require(table, required, where)
        key = (lambda k: f"{where}.{k}") if where else (lambda k: k)
        return {k: v if specs[k] is None else specs[k].check(self, v, key(k))
                for k, v in table.items()}

    # ---- values
    def number(self, value: Any, key: str, *, positive: bool = False,
               minimum: float | None = None, allow_inf: bool = False) -> float:
        """A real number: finite (or ``inf`` with ``allow_inf``), ``> 0`` with
        ``positive``, ``>= minimum``."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error("expected a number", key, value)
        try:
            x = float(value)
        except OverflowError:            # an integer beyond the float range
            raise self.error("expected a finite number", key, value) from None
        if math.isnan(x) or (math.isinf(x) and not allow_inf):
            raise self.error("expected a finite number", key, value)
        if positive and not x > 0:
            raise self.error("expected a number > 0", key, value)
        if minimum is not None and not x >= minimum:
            raise self.error(f"expected a number >= {minimum:g}", key, value)
        return x

    def probability(self, value: Any, key: str) -> float:
        """A number in ``[0, 1]``."""
        p = self.number(value, key)
        if not 0.0 <= p <= 1.0:
            raise self.error("expected a probability in [0, 1]", key, value)
        return p

    def integer(self, value: Any, key: str, *, minimum: int) -> int:
        """An integer ``>= minimum`` (``true``/``false`` are not integers)."""
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(f"expected an integer >= {minimum}", key, value)
        return value

    def string(self, value: Any, key: str, *, nonempty: bool = False) -> str:
        """A string (non-empty with ``nonempty``)."""
        if not isinstance(value, str) or (nonempty and not value):
            raise self.error("expected a non-empty string" if nonempty else "expected a string",
                             key, value)
        return value

    def choice(self, value: Any, key: str, choices: Iterable[object]) -> Any:
        """One of ``choices`` (of the same type: ``true`` is not ``1``)."""
        choices = tuple(choices)
        if not any(type(value) is type(c) and value == c for c in choices):
            raise self.error(f"expected {choices_text(choices)}", key, value)
        return value

    def boolean(self, value: Any, key: str) -> bool:
        """``true`` or ``false``."""
        if not isinstance(value, bool):
            raise self.error("expected true or false", key, value)
        return value

    def strings(self, value: Any, key: str, expected: str) -> tuple[str, ...]:
        """A list of strings, as a tuple; ``expected`` names what (the message)."""
        if not isinstance(value, (list, tuple)) or not all(isinstance(s, str) for s in value):
            raise self.error(f"expected {expected}", key, value)
        return tuple(value)


# ---------------------------------------------------------------- field specs


@dataclass(frozen=True)
class Number:
    """A real number (see :meth:`Checker.number`); ``optional``: ``None`` allowed."""

    positive: bool = False
    minimum: float | None = None
    allow_inf: bool = False
    optional: bool = False

    def check(self, c: Checker, value: Any, key: str) -> float | None:
        """The checked value (a float)."""
        if value is None and self.optional:
            return None
        return c.number(value, key, positive=self.positive, minimum=self.minimum,
                        allow_inf=self.allow_inf)


@dataclass(frozen=True)
class Integer:
    """An integer ``>= minimum`` (see :meth:`Checker.integer`)."""

    minimum: int

    def check(self, c: Checker, value: Any, key: str) -> int:
        """The checked value."""
        return c.integer(value, key, minimum=self.minimum)


@dataclass(frozen=True)
class Choice:
    """One of a few values (see :meth:`Checker.choice`)."""

    choices: tuple

    def check(self, c: Checker, value: Any, key: str) -> Any:
        """The checked value."""
        return c.choice(value, key, self.choices)


@dataclass(frozen=True)
class Boolean:
    """``true`` or ``false`` (``optional``: or ``None``, the key absent)."""

    optional: bool = False

    def check(self, c: Checker, value: Any, key: str) -> bool | None:
        """The checked value."""
        if value is None and self.optional:
            return None
        return c.boolean(value, key)


@dataclass(frozen=True)
class Text:
    """A string (``nonempty``: not ``""``)."""

    nonempty: bool = False

    def check(self, c: Checker, value: Any, key: str) -> str:
        """The checked value."""
        return c.string(value, key, nonempty=self.nonempty)


@dataclass(frozen=True)
class Instance:
    """An instance of ``cls`` (an options object of the Python API)."""

    cls: type

    def check(self, c: Checker, value: Any, key: str) -> Any:
        """The checked value."""
        if not isinstance(value, self.cls):
            raise c.error(f"expected a {self.cls.__name__}", key, value)
        return value


@dataclass(frozen=True)
class Bounds:
    """A pair ``[lo, hi]`` of numbers (``-inf``/``inf`` allowed) with ``lo <= hi``, as a
    tuple; ``optional``: ``None`` allowed."""

    optional: bool = False

    def check(self, c: Checker, value: Any, key: str) -> tuple[float, float] | None:
        """The checked value."""
        if value is None and self.optional:
            return None
        if isinstance(value, (list, tuple)) and len(value) == 2:
            lo, hi = (c.number(x, key, allow_inf=True) for x in value)
            if lo <= hi:
                return lo, hi
        raise c.error("expected [lo, hi] with lo <= hi", key, value)


def check_fields(obj: object, specs: Mapping[str, Any], prefix: str) -> None:
    """Check the fields of a frozen dataclass against specs, in its ``__post_init__``;
    numbers are stored as ``float``.

    Parameters
    ----------
    obj : dataclass instance
        The options object being constructed.
    specs : mapping
        Field name -> spec.
    prefix : str
        Dotted key of the fields in messages (``"simulation"``: ``simulation.step``).

    Raises
    ------
    ConfigError
        Naming ``prefix.field``, the value and what was expected (no file).
    """
    c = Checker(None)
    for name, spec in specs.items():
        checked = spec.check(c, getattr(obj, name), f"{prefix}.{name}")
        object.__setattr__(obj, name, checked)
