"""What a recorded signal is: its quantity, symbol and unit (for axis labels and legends).

Every column ``component.variable`` of a run carries a :class:`SignalInfo`:

* FMU ports and variables: from the model description (``unit`` or the declared
  type's unit, ``description`` as the quantity, the variable name as the symbol);
* Python components (controllers, sources): from the class attribute
  ``signal_info`` (port name -> :class:`SignalInfo` or a dict with the same keys),
  or an instance attribute of the same name (sources take ``unit`` and
  ``quantity`` options); a ``units`` mapping (port -> unit, as
  :class:`cosim.Controller` declares) gives the units when ``signal_info`` does not;
  a port without a declaration gets its name as symbol and no unit;
* a scenario's ``[[plots]]`` table overrides any of them with
  ``signal_info = {"ctrl.s" = {unit = "m", quantity = "sliding variable"}}``.

The run's ``result.json`` stores them under ``"signals"`` so that ``cosim plot``
labels a re-plotted CSV the same way.

>>> SignalInfo(quantity="position error of mass 2", symbol="q6", unit="m").label()
'q6 [m]'
>>> SignalInfo(symbol="s").label()
's'
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

__all__ = ["SignalInfo", "component_signal_info", "signal_info_of", "merge_info",
           "info_from_dict"]

INFO_KEYS = ("quantity", "symbol", "unit")


@dataclass(frozen=True)
class SignalInfo:
    """The physical meaning of one signal.

    Attributes
    ----------
    quantity : str
        What it is, in words (``"position error of mass 2"``).
    symbol : str
        Its short name in figures (``"q6"``).
    unit : str
        Its unit (``"m"``, ``"N"``; ``""`` for none or unknown; ``"1"`` dimensionless).
    """

    quantity: str = ""
    symbol: str = ""
    unit: str = ""

    def label(self) -> str:
        """``"symbol [unit]"`` (the symbol alone without a unit)."""
        return f"{self.symbol} [{self.unit}]" if self.unit else self.symbol

    def to_dict(self) -> dict[str, str]:
        """The fields as a dict (JSON)."""
        return asdict(self)


def info_from_dict(value: Mapping[str, Any] | SignalInfo, default_symbol: str = "") \
        -> SignalInfo:
    """A :class:`SignalInfo` from a dict with keys ``quantity``, ``symbol``, ``unit``.

    Parameters
    ----------
    value : mapping or SignalInfo
        The declaration; missing keys are empty.
    default_symbol : str
        Symbol used when the declaration gives none.

    Returns
    -------
    SignalInfo
    """
    if isinstance(value, SignalInfo):
        info = value
    else:
        info = SignalInfo(**{k: str(value[k]) for k in INFO_KEYS if k in value})
    return info if info.symbol else replace(info, symbol=default_symbol)


def merge_info(base: SignalInfo, override: Mapping[str, Any]) -> SignalInfo:
    """``base`` with the keys given in ``override`` replaced.

    Parameters
    ----------
    base : SignalInfo
        The declared information.
    override : mapping
        Some of ``quantity``, ``symbol``, ``unit``.

    Returns
    -------
    SignalInfo
    """
    return replace(base, **{k: str(override[k]) for k in INFO_KEYS if k in override})


def _fmu_info(component) -> dict[str, SignalInfo]:
    info = getattr(component, "info", None)
    md = getattr(info, "md", None)
    if md is None:
        return {}
    out = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
        quantity = v.description or (v.declaredType.quantity if v.declaredType is not None
                                     else "") or ""
        out[v.name] = SignalInfo(quantity=quantity, symbol=v.name, unit=unit)
    return out


def component_signal_info(component) -> dict[str, SignalInfo]:
    """The :class:`SignalInfo` of every port of ``component`` (inputs and outputs).

    Parameters
    ----------
    component : cosim.components.component.Component
        An FMU component (units from its model description) or a Python component
        (its ``signal_info`` declarations).

    Returns
    -------
    dict of str to SignalInfo
        Port name -> information; undeclared ports get their name as the symbol.
    """
    declared = _fmu_info(component)
    units = getattr(component, "units", None)  # cosim.Controller's ``units`` (port -> unit)
    if isinstance(units, Mapping):
        for port, unit in units.items():
            if isinstance(unit, str):
                declared[port] = SignalInfo(symbol=port, unit=unit)
    for port, value in dict(getattr(component, "signal_info", None) or {}).items():
        declared[port] = info_from_dict(value, port)
    ports: Iterable[str] = tuple(component.input_names) + tuple(component.output_names)
    return {p: declared.get(p, SignalInfo(symbol=p)) for p in ports}


def signal_info_of(components, columns: Iterable[str]) -> dict[str, SignalInfo]:
    """The :class:`SignalInfo` of recorded ``columns`` (``component.variable``).

    Parameters
    ----------
    components : sequence of Component
        The run's components.
    columns : iterable of str
        Recorded column names (``time`` is skipped).

    Returns
    -------
    dict of str to SignalInfo
    """
    by_name = {c.name: component_signal_info(c) for c in components}
    out = {}
    for col in columns:
        if col == "time":
            continue
        comp, _, var = col.partition(".")
        out[col] = by_name.get(comp, {}).get(var, SignalInfo(symbol=var or col))
    return out
