"""Parameters that a Python component and the FMUs it is connected to must share.

A component class may declare ``matched_parameters = ("r", "g")`` (class attribute,
see :class:`cosim.components.component.Component`): each named parameter of the component
(``component.params[name]``) must equal the parameter of the same name of every FMU
connected to it (in either direction) that has one; the FMU's value is the one the
scenario sets, else the FMU's start value.  A disagreement is a
:class:`~cosim.errors.ConfigError` when the scenario is loaded, e.g.
``components.ctrl.parameters.r: must equal parameter 'r' of the connected FMU
'plant' (1.0) (got 1.2)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from cosim.components.component import Component

from ..errors import ConfigError
from .schema import ScenarioSpec

__all__ = ["check_matched_parameters"]


def _fmu_parameter(comp: Component, given: dict, name: str) -> float | None:
    """The value of the FMU parameter ``name`` (set or start), None if it has none."""
    info = getattr(comp, "info", None)
    if info is None:
        return None
    var = info.variables.get(name)
    if var is None or var.causality != "parameter":
        return None
    value = given.get(name, var.start)
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def check_matched_parameters(spec: ScenarioSpec, components: Sequence[Component]) -> None:
    """Raise ``ConfigError`` when a declared matched parameter differs from an FMU's.

    Parameters
    ----------
    spec : ScenarioSpec
        The validated scenario (connections, the FMUs' given parameters).
    components : sequence of Component
        The built components, in the order of ``spec.components``.

    Raises
    ------
    cosim.errors.ConfigError
        Naming ``components.NAME.parameters.PARAM``, the FMU and both values.
    """
    given = {c.name: dict(c.parameters) for c in spec.components}
    by_name = {c.name: c for c in components}
    neighbours: dict[str, list[str]] = {c.name: [] for c in components}
    for conn in spec.connections:
        for a, b in ((conn.src, conn.dst), (conn.dst, conn.src)):
            if b not in neighbours[a]:
                neighbours[a].append(b)
    for comp in components:
        names = comp.matched_parameters
        params = getattr(comp, "params", {})
        for other in neighbours[comp.name]:
            for name in names:
                theirs = _fmu_parameter(by_name[other], given[other], name)
                if theirs is None or name not in params:
                    continue
                ours = float(params[name])
                if not math.isclose(ours, theirs, rel_tol=1e-12, abs_tol=0.0):
                    raise ConfigError(f"must equal parameter {name!r} of the connected FMU "
                                      f"{other!r} ({theirs!r})",
                                      key=f"components.{comp.name}.parameters.{name}",
                                      value=params[name])
