"""Unit conversion between SSP connectors.

A unit is its exponents of the SI base units (kg, m, s, A, K, mol, cd, rad) and a
``factor`` and ``offset`` to them: ``value_in_base = factor * value + offset``
(``<ssc:Unit><ssc:BaseUnit .../></ssc:Unit>``, the same as an FMU's
``UnitDefinitions``).  Between two units of the same exponents the conversion is the
linear map ``y = (f_a x + o_a - o_b) / f_b``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Unit", "BASE_UNITS", "conversion"]

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A unit: exponents of :data:`BASE_UNITS`, factor and offset to them."""

    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0


def conversion(source: Unit, target: Unit) -> tuple[float, float] | None:
    """The linear map converting a value in ``source`` to ``target``.

    Parameters
    ----------
    source, target : Unit
        The two units.

    Returns
    -------
    tuple of float or None
        ``(factor, offset)`` with ``y = factor * x + offset``, or ``None`` when the two
        have different dimensions.

    Examples
    --------
    >>> m = Unit("m", (0, 1, 0, 0, 0, 0, 0, 0))
    >>> mm = Unit("mm", (0, 1, 0, 0, 0, 0, 0, 0), factor=1e-3)
    >>> conversion(m, mm)
    (1000.0, 0.0)
    """
    if source.exponents != target.exponents:
        return None
    factor = source.factor / target.factor
    return factor, (source.offset - target.offset) / target.factor
