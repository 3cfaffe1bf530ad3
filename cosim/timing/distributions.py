"""Distributions of delays and execution times, drawn with a ``numpy.random.Generator``.

A distribution is written in a scenario as a table with a ``distribution`` key::

    {distribution = "constant", value = 0.002}
    {distribution = "uniform", low = 0.001, high = 0.004}
    {distribution = "pmf", values = [0.001, 0.002], probabilities = [0.7, 0.3]}
    {distribution = "normal", mean = 0.002, std = 5e-4, low = 0.0, high = 0.004}
    {distribution = "empirical", file = "latencies.csv", column = "latency", scale = 1e-3}

``normal`` is truncated to ``[low, high]`` (``scipy.stats.truncnorm``); ``empirical``
draws with replacement from the numbers of a file (one number per line, or a CSV whose
first row may be a header; ``column`` names or numbers (0-based) the column, default the
first; ``scale`` multiplies every number, e.g. ``1e-3`` for milliseconds), resolved
against the scenario file's folder.  :func:`parse_distribution` checks such a table.
"""

from __future__ import annotations

import csv
import math
import pathlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.validation import Checker, Number, Text

__all__ = ["Distribution", "Constant", "Uniform", "Pmf", "TruncatedNormal", "Empirical",
           "DISTRIBUTIONS", "parse_distribution", "read_numbers"]


class Distribution:
    """A distribution of nonnegative times (base class)."""

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` independent draws.

        Parameters
        ----------
        rng : numpy.random.Generator
            The generator (seeded by the caller).
        n : int
            Number of draws.

        Returns
        -------
        numpy.ndarray
            float64, shape ``(n,)``.
        """
        raise NotImplementedError

    @property
    def low(self) -> float:
        """The smallest value the distribution can give."""
        raise NotImplementedError

    @property
    def high(self) -> float:
        """The largest value the distribution can give."""
        raise NotImplementedError


@dataclass(frozen=True)
class Constant(Distribution):
    """A point mass at ``value``."""

    value: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return np.full(n, self.value)

    @property
    def low(self) -> float:
        return self.value

    @property
    def high(self) -> float:
        return self.value


class _Interval(Distribution):
    """A distribution whose bounds are its ``lo`` and ``hi`` fields (base class)."""

    lo: float
    hi: float

    @property
    def low(self) -> float:
        return self.lo

    @property
    def high(self) -> float:
        return self.hi


@dataclass(frozen=True)
class Uniform(_Interval):
    """Uniform on ``[low, high)`` (``Generator.uniform``)."""

    lo: float
    hi: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(self.lo, self.hi, n)


@dataclass(frozen=True)
class Pmf(Distribution):
    """A discrete distribution: ``values[j]`` with probability ``probabilities[j]``."""

    values: tuple[float, ...]
    probabilities: tuple[float, ...]

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        p = np.asarray(self.probabilities)
        return rng.choice(np.asarray(self.values), size=n, p=p / p.sum())

    @property
    def low(self) -> float:
        return min(v for v, p in zip(self.values, self.probabilities, strict=True) if p > 0)

    @property
    def high(self) -> float:
        return max(v for v, p in zip(self.values, self.probabilities, strict=True) if p > 0)


@dataclass(frozen=True)
class TruncatedNormal(_Interval):
    """A normal distribution ``N(mean, std^2)`` truncated to ``[lo, hi]``."""

    mean: float
    std: float
    lo: float
    hi: float

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        from scipy import stats  # on first use: scipy.stats costs ~0.5 s of start-up

        a, b = (self.lo - self.mean) / self.std, (self.hi - self.mean) / self.std
        return np.asarray(stats.truncnorm.rvs(a, b, loc=self.mean, scale=self.std, size=n,
                                              random_state=rng), dtype=float)


@dataclass(frozen=True)
class Empirical(Distribution):
    """Draws with replacement from measured values (read from ``file``)."""

    values: tuple[float, ...]
    file: str = ""

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.choice(np.asarray(self.values), size=n, replace=True)

    @property
    def low(self) -> float:
        return min(self.values)

    @property
    def high(self) -> float:
        return max(self.values)


#: The ``distribution`` names and the keys each takes (required, optional).
DISTRIBUTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "constant": (("value",), ()),
    "uniform": (("low", "high"), ()),
    "pmf": (("values", "probabilities"), ()),
    "normal": (("mean", "std", "low", "high"), ()),
    "empirical": (("file",), ("column", "scale")),
}


def read_numbers(path: pathlib.Path, column: str | int | None, c: Checker,
                 key: str) -> tuple[float, ...]:
    """The numbers of one column of a file: one number per line, or a CSV whose first
    row may be a header (then ``column`` may name a column).

    Parameters
    ----------
    path : pathlib.Path
        The file.
    column : str or int or None
        A header name or a 0-based column number (default: the first column).
    c : Checker
        Names the scenario file in an error.
    key : str
        The dotted key of the ``file`` entry (for an error).

    Returns
    -------
    tuple of float

    Raises
    ------
    ConfigError
        The file is missing or unreadable, the column unknown, a cell not a number, or
        no number at all.
    """
    try:
        with path.open(newline="") as f:
            rows = [r for r in csv.reader(f) if r and any(cell.strip() for cell in r)]
    except OSError as exc:
        raise c.error(f"cannot read the file {str(path)!r} ({exc.strerror})", key,
                      str(path)) from None
    header: list[str] | None = None
    if rows:
        try:
            float(rows[0][0 if not isinstance(column, int) else min(column, len(rows[0]) - 1)])
        except ValueError:
            header, rows = [h.strip() for h in rows[0]], rows[1:]
    if isinstance(column, str):
        if header is None or column not in header:
            raise c.error(f"{str(path)!r} has no column {column!r}"
                          + (f"; its columns: {', '.join(header)}" if header else
                             " (it has no header row)"), key.rsplit(".", 1)[0] + ".column",
                          column)
        j = header.index(column)
    else:
        j = column or 0
    values = []
    for line, row in enumerate(rows, 2 if header else 1):
        try:
            values.append(float(row[j]))
        except (ValueError, IndexError):
            raise c.error(f"{str(path)!r} line {line}: expected a number in column {j} "
                          f"(got {','.join(row)!r})", key, str(path)) from None
    if not values:
        raise c.error(f"{str(path)!r} holds no number", key, str(path))
    if not all(math.isfinite(v) for v in values):
        raise c.error(f"{str(path)!r} holds a number that is not finite", key, str(path))
    return tuple(values)


def parse_distribution(c: Checker, value: Any, key: str, base_dir: pathlib.Path | None,
                       *, minimum: float | None = 0.0) -> Distribution:
    """Check a distribution table and return the :class:`Distribution`.

    Parameters
    ----------
    c : Checker
        The file's checker (names the file in errors).
    value : object
        The table as written.
    key : str
        Its dotted key (``components.ctrl.timing.delay``).
    base_dir : pathlib.Path or None
        The folder an ``empirical`` file is resolved against (None: the current one).
    minimum : float or None, optional
        The smallest value allowed (delays and execution times: 0; a jitter offset:
        None, any sign).

    Returns
    -------
    Distribution

    Raises
    ------
    ConfigError
        One line naming the file, the key and the value: an unknown distribution, a
        missing or unknown key, a value below ``minimum``, probabilities that are not in
        [0, 1] or do not sum to 1, ``low > high``, a missing empirical file.
    """
    t, kind = c.tagged_table(value, key, "distribution", DISTRIBUTIONS)
    at_least = (lambda x, k: _at_least(c, x, k, minimum))
    if kind == "constant":
        return Constant(at_least(t["value"], f"{key}.value"))
    if kind == "uniform":
        lo, hi = at_least(t["low"], f"{key}.low"), at_least(t["high"], f"{key}.high")
        if not lo <= hi:
            raise c.error(f"expected low <= high (low = {lo:g})", f"{key}.high", t["high"])
        return Uniform(lo, hi)
    if kind == "pmf":
        values = _numbers(c, t["values"], f"{key}.values")
        probs = _numbers(c, t["probabilities"], f"{key}.probabilities")
        for j, v in enumerate(values):
            at_least(v, f"{key}.values[{j}]")
        for j, p in enumerate(probs):
            c.probability(p, f"{key}.probabilities[{j}]")
        if len(values) != len(probs) or not values:
            raise c.error(f"expected as many probabilities as values ({len(values)})",
                          f"{key}.probabilities", t["probabilities"])
        if abs(sum(probs) - 1.0) > 1e-9:
            raise c.error(f"the probabilities must sum to 1 (they sum to {sum(probs):.12g})",
                          f"{key}.probabilities", t["probabilities"])
        return Pmf(tuple(values), tuple(probs))
    if kind == "normal":
        mean = c.number(t["mean"], f"{key}.mean")
        std = Number(positive=True).check(c, t["std"], f"{key}.std")
        lo, hi = at_least(t["low"], f"{key}.low"), at_least(t["high"], f"{key}.high")
        if not lo < hi:
            raise c.error(f"expected low < high (low = {lo:g})", f"{key}.high", t["high"])
        assert std is not None
        return TruncatedNormal(mean, std, lo, hi)
    name = Text(nonempty=True).check(c, t["file"], f"{key}.file")
    path = pathlib.Path(name).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise c.error(f"no such file {str(path)!r} (a relative path is resolved against "
                      f"the scenario file's folder)", f"{key}.file", name)
    column = t.get("column")
    if column is not None and (isinstance(column, bool) or not isinstance(column, (str, int))
                               or (isinstance(column, int) and column < 0)):
        raise c.error("expected a column name or a column number >= 0", f"{key}.column",
                      column)
    scale = Number(positive=True).check(c, t.get("scale", 1.0), f"{key}.scale")
    assert scale is not None
    raw = read_numbers(path, column, c, f"{key}.file")
    measured = tuple(v * scale for v in raw)
    if minimum is not None and min(measured) < minimum:
        j = int(np.argmin(measured))
        raise c.error(f"{str(path)!r} holds {raw[j]!r}: expected numbers >= {minimum:g}",
                      f"{key}.file", name)
    return Empirical(measured, str(path))


def _at_least(c: Checker, x: Any, key: str, minimum: float | None) -> float:
    return c.number(x, key, minimum=minimum)


def _numbers(c: Checker, value: Any, key: str) -> list[float]:
    if not isinstance(value, (list, tuple)):
        raise c.error("expected a list of numbers", key, value)
    return [c.number(x, f"{key}[{j}]") for j, x in enumerate(value)]

