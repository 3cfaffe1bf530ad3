"""Expansion of a sweep's axes and variants into grid points with resolved overrides.

Order of the grid: variants (outer, in file order), then the product of the axis
*groups* in the order they first appear; an axis without ``group`` is its own group,
axes of one group advance together (zip).  ``combine = "zip"`` puts all axes in one
group.  The point index is the position in that order and is the sort key of every
table, whatever the executor.

Overrides of a point, applied in this order (later wins): the sweep's ``set``, the
variant's ``set``, the axis values, then ``[derived]`` settings.  A string value
``"${key}"`` is replaced by the point's value of ``key``; a derived setting
``{from = key, scale = s}`` is ``s * value(key)`` (exactly ``value(key)`` when
``s = 1``, keeping its type).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from .config import REFERENCE_RE, SweepConfig, Variant

__all__ = ["GridPoint", "expand_grid", "group_indices", "resolve_overrides"]


@dataclass(frozen=True)
class GridPoint:
    """One point of a sweep.

    Attributes
    ----------
    index : int
        Position in the grid (table order).
    variant : str
        Variant name.
    axis_values : tuple
        The values of the axes, in the order of ``SweepConfig.axis_keys``.
    overrides : tuple of (str, object)
        Resolved dotted-key overrides applied to the base scenario.
    """

    index: int
    variant: str
    axis_values: tuple
    overrides: tuple[tuple[str, Any], ...]

    def line(self, axis_keys: tuple[str, ...], x_axis: str) -> tuple:
        """Identity of the point's line along ``x_axis``: variant and the other axis values."""
        return (self.variant,) + tuple(v for k, v in zip(axis_keys, self.axis_values, strict=True)
                                       if k != x_axis)


def _groups(config: SweepConfig) -> list[list[int]]:
    order: list[list[int]] = []
    by_name: dict[str, list[int]] = {}
    for i, axis in enumerate(config.axes):
        if axis.group is None:
            order.append([i])
        elif axis.group in by_name:
            by_name[axis.group].append(i)
        else:
            by_name[axis.group] = [i]
            order.append(by_name[axis.group])
    return order


def group_indices(config: SweepConfig) -> list[list[int]]:
    """The axis groups of ``config`` in grid order, each a list of axis indices (an axis
    without ``group`` alone; ``combine = "zip"``: one group of every axis).

    Parameters
    ----------
    config : SweepConfig

    Returns
    -------
    list of list of int
    """
    return _groups(config)


def expand_grid(config: SweepConfig) -> list[GridPoint]:
    """All grid points of ``config``, in table order.

    Parameters
    ----------
    config : SweepConfig

    Returns
    -------
    list of GridPoint
    """
    groups = _groups(config)
    ranges = [range(len(config.axes[g[0]].values)) for g in groups]
    points: list[GridPoint] = []
    for variant in config.variants:
        for combo in itertools.product(*ranges):
            values: list[Any] = [None] * len(config.axes)
            for group, j in zip(groups, combo, strict=True):
                for i in group:
                    values[i] = config.axes[i].values[j]
            assignment = dict(zip(config.axis_keys, values, strict=True))
            points.append(GridPoint(len(points), variant.name, tuple(values),
                                    resolve_overrides(config, variant, assignment)))
    return points


def resolve_overrides(config: SweepConfig, variant: Variant,
                      assignment: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    """The overrides of one point: ``set``, variant, axes, derived; references resolved.

    Parameters
    ----------
    config : SweepConfig
    variant : Variant
    assignment : mapping of str to object
        Axis key to value for this point.

    Returns
    -------
    tuple of (str, object)
        Sorted by key (a canonical order).
    """
    d: dict[str, Any] = dict(config.set_overrides)
    d.update(variant.overrides)
    d.update(assignment)
    resolved = {k: _deref(d, k, config) for k in d}
    for der in config.derived:
        src = resolved[der.source]
        if der.scale == 1.0:
            resolved[der.key] = src
        else:
            if isinstance(src, bool) or not isinstance(src, (int, float)):
                raise ConfigError("a scaled derived setting needs a numeric source",
                                  file=str(config.file), key=f"derived.{der.key}", value=src)
            resolved[der.key] = der.scale * src
    return tuple(sorted(resolved.items()))


def _deref(d: Mapping[str, Any], key: str, config: SweepConfig, depth: int = 0) -> Any:
    value = d[key]
    m = REFERENCE_RE.match(value) if isinstance(value, str) else None
    if m is None:
        return value
    target = m.group(1)
    if depth > 10 or target not in d:
        raise ConfigError("unresolvable or circular reference", file=str(config.file),
                          key=key, value=value)
    return _deref(d, target, config, depth + 1)
