"""``cosim scenario new``: a scenario skeleton written from an FMU's interface.

:func:`scenario_skeleton` reads any FMU (FMI 2.0 or 3.0) and writes a scenario that
runs as it is: the FMU as component ``plant`` with its default experiment, its
parameters and input start values listed (commented, with start values and units),
every output recorded and plotted.  Without a controller the connections and a
controller table are commented, ready to fill in; with ``controller="mypd:PD"`` the
controller is added and its ports are connected to the plant's variables of the same
name (``plant.x -> ctrl.x``, ``ctrl.F -> plant.F``); ports without a match are listed
as comments.
"""

from __future__ import annotations

import math
import os
import pathlib

from cosim.code.entries import toml_value
from cosim.code.references import resolve
from cosim.components.component import Component
from cosim.fmi.fmu_description import REAL_TYPES, load_fmu_info
from cosim.fmi.fmu_signals import array_shape

from ..errors import ConfigError

__all__ = ["scenario_skeleton", "write_skeleton"]


def _toml_value(value) -> str:
    """A value as TOML (:func:`~cosim.code.entries.toml_value`); a string as written,
    only ``\\`` and ``"`` escaped (paths and titles stay readable)."""
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return toml_value(value)


def _start(v):
    """The start value of an fmpy variable as a Python value (or None); of an FMI 3
    array of numbers, the list of its elements (``start="1 0 0"``: ``[1.0, 0.0, 0.0]``)."""
    if v.start is None:
        return None
    if getattr(v, "dimensions", None) and v.type not in ("String", "Binary"):
        values = [_scalar_start(v, x) for x in str(v.start).split()]
        shape = array_shape(v)
        size = math.prod(shape) if shape is not None else len(values)
        return values * size if len(values) == 1 else values  # one value: every element
    return _scalar_start(v, str(v.start))


def _scalar_start(v, text: str):
    """One start value (``text``) of the fmpy variable ``v`` as a Python value."""
    if v.type in REAL_TYPES:
        return float(text)
    if v.type in ("Integer", "Int32", "Int64", "Int16", "Int8", "UInt32", "UInt64", "UInt16",
                  "UInt8", "Enumeration"):
        return int(text)
    if v.type == "Boolean":
        return text.lower() in ("true", "1")
    return text


def _unit(v) -> str:
    unit = v.unit or (getattr(v.declaredType, "unit", None) if v.declaredType else None)
    return unit or ""


def _key(name: str) -> str:
    return name if name.replace("_", "a").isalnum() else _toml_value(name)


def _comment(v) -> str:
    unit = _unit(v)
    return "  # " + " ".join(x for x in (f"[{unit}]" if unit else "", v.description or "") if x)


def _nice(x: float) -> str:
    return f"{x:.12g}"


def scenario_skeleton(fmu: str | os.PathLike, scenario_path: str | os.PathLike,
                      controller: str | None = None) -> str:
    """The text of a scenario for ``fmu``, to be written at ``scenario_path``.

    Parameters
    ----------
    fmu : path-like
        The FMU file.
    scenario_path : path-like
        Where the scenario will be written (the FMU path and the controller are
        relative to its folder).
    controller : str, optional
        A component class, ``"module:Class"`` or ``"file.py:Class"``, resolved from the
        scenario's folder: added as component ``ctrl`` and connected by name.

    Returns
    -------
    str
        The scenario (TOML).

    Raises
    ------
    cosim.errors.FMULoadError
        The FMU cannot be read.
    cosim.errors.ConfigError
        The controller cannot be imported or is not a Component class.
    """
    info = load_fmu_info(fmu)
    md = info.md
    folder = pathlib.Path(scenario_path).resolve().parent
    rel = pathlib.Path(os.path.relpath(pathlib.Path(fmu).resolve(), folder)).as_posix()
    ex = md.defaultExperiment
    start = float(ex.startTime) if ex is not None and ex.startTime is not None else 0.0
    stop = float(ex.stopTime) if ex is not None and ex.stopTime is not None else start + 10.0
    step = float(ex.stepSize) if ex is not None and ex.stepSize is not None else 1e-3
    variables = info.variables
    params = [v for v in md.modelVariables if v.causality in ("parameter", "structuralParameter")
              and v.variability != "constant"]
    # one line per input variable (an FMI 3 array's elements are ports name[i])
    inputs = [variables[v] for v in dict.fromkeys(info.ports[n][0] for n in info.inputs)]
    outputs = list(info.outputs)

    ctrl = None
    if controller is not None:
        ctrl = resolve(controller, folder, "--controller", base=Component).obj
        try:
            probe = ctrl("ctrl")
        except (TypeError, ConfigError) as exc:
            raise ConfigError(f"cannot construct {controller} with its default parameters "
                              f"({exc})", key="--controller", value=controller) from None
        c_in, c_out = tuple(probe.input_names), tuple(probe.output_names)
    conns: list[str] = []
    loose: list[str] = []
    if ctrl is not None:
        for n in c_in:
            (conns if n in outputs else loose).append(
                f"plant.{n} -> ctrl.{n}" if n in outputs else f"ctrl.{n} (no plant output {n})")
        for n in c_out:
            (conns if n in info.inputs else loose).append(
                f"ctrl.{n} -> plant.{n}" if n in info.inputs else f"ctrl.{n} (no plant input {n})")

    title = md.modelName if ctrl is None else f"{md.modelName} with {ctrl.__name__}"
    lines = [f"# Scenario for the FMU {md.modelName} (written by: cosim scenario new --fmu "
             f"{rel}{f' --controller {controller}' if controller else ''}).",
             "# Reference of every key: docs/master.md (\"Scenario files\").", "",
             f"title = {_toml_value(title)}"]
    if ctrl is None:
        lines += ["connections = [",
                  "    # connect a controller: uncomment, rename, add [components.ctrl] below"]
        lines += [f'    # "plant.{o} -> ctrl.{o}",' for o in outputs]
        lines += [f'    # "ctrl.u -> plant.{inputs[0].name}",'] if inputs else []
        lines += ["]"]
    else:
        lines += ["connections = ["] + [f'    "{c}",' for c in conns] + ["]"]
        lines += [f"# not connected: {c}" for c in loose]
    lines += ["", "[simulation]", f"start = {_toml_value(start)}",
              f"stop = {_toml_value(stop)}  # the FMU's default experiment",
              f"step = {_toml_value(step)}  # communication step [s]", "",
              "[components.plant]", f"fmu = {_toml_value(rel)}  # relative to this file",
              "", "[components.plant.parameters]   # uncomment to change (FMU start values)"]
    for v in params:
        value = _start(v)
        text = _toml_value(value) if value is not None else "0.0"
        note = ("  (a structural parameter: an array size, this value only)"
                if v.causality == "structuralParameter" else "")
        lines.append(f"# {_key(v.name)} = {text}{_comment(v)}{note}")
    lines += ["", "[components.plant.start]        # input values while not connected"]
    for v in inputs:
        value = _start(v)
        prefix = "# " if value is not None else ""
        lines.append(f"{prefix}{_key(v.name)} = {_toml_value(value if value is not None else 0.0)}"
                     f"{_comment(v)}")
    period = _toml_value(float(_nice(10 * step)))
    if ctrl is None:
        lines += ["", "# [components.ctrl]",
                  '# class = "mycontroller:MyController"  # mycontroller.py beside this file',
                  f"# sample_period = {period}  # [s] a multiple of simulation.step",
                  "# parameters = {}"]
    else:
        lines += ["", "[components.ctrl]", f"class = {_toml_value(controller)}",
                  f"sample_period = {period}  # [s] a multiple of simulation.step",
                  "computation_delay = 0  # samples", "",
                  "[components.ctrl.parameters]    # uncomment to change"]
        for n, p in getattr(ctrl, "PARAMETERS", {}).items():
            unit = getattr(ctrl, "units", {}).get(n, "")
            lines.append(f"# {n} = {_toml_value(p.default)}" + (f"  # [{unit}]" if unit else ""))
    signals = [f"plant.{o}" for o in outputs]
    if ctrl is not None:
        signals += [f"ctrl.{o}" for o in c_out]
    lines += ["", "[recording]", "signals = [" + ", ".join(f'"{s}"' for s in signals) + "]"]
    if signals:
        lines += ["", "[[plots]]", f'file = "{md.modelName}.png"',
                  "panels = [" + ", ".join(f'["{s}"]' for s in signals) + "]"]
    return "\n".join(lines) + "\n"


def write_skeleton(fmu: str | os.PathLike, out: str | os.PathLike,
                   controller: str | None = None, *, force: bool = False) -> pathlib.Path:
    """Write :func:`scenario_skeleton` to ``out`` (refusing to overwrite unless ``force``).

    Parameters
    ----------
    fmu : path-like
        The FMU file.
    out : path-like
        The scenario file to write.
    controller : str, optional
        A component class to add and connect (see :func:`scenario_skeleton`).
    force : bool
        Overwrite an existing file.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    cosim.errors.ConfigError
        ``out`` exists (and not ``force``).
    """
    out = pathlib.Path(out)
    if out.exists() and not force:
        raise ConfigError("already exists (nothing was overwritten; --force replaces it)",
                          key=str(out))
    text = scenario_skeleton(fmu, out, controller)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return out
