"""Build components and the master from a validated :class:`ScenarioSpec`."""

from __future__ import annotations

import pathlib
from typing import Any

from ..component import Component
from ..errors import ConfigError, FMULoadError
from ..fmu_description import load_fmu_info
from ..master import Connection, Master
from ..references import resolve
from ..sources import SOURCE_TYPES
from .matching import check_matched_parameters
from .schema import ComponentSpec, ScenarioSpec

__all__ = ["build_component", "build_master", "resolve_fmu", "located_fmu", "import_class"]


def import_class(path: str, key: str, base_dir: str | pathlib.Path | None = None) -> type:
    """Import the Component class ``module:ClassName``; ConfigError naming the key if impossible.

    The module is looked up as a file path (``"./mypd.py:PD"``), beside the scenario
    (``"mypd:PD"`` with ``base_dir/mypd.py``) and then among the installed packages
    (see :mod:`cosim.references`).  The class is checked to be a Component subclass
    before anything is instantiated.

    Parameters
    ----------
    path : str
        ``package.module:ClassName`` or ``file.py:ClassName``.
    key : str
        Scenario key of the class, named in the error.
    base_dir : str or pathlib.Path, optional
        The scenario file's folder, searched first.

    Returns
    -------
    type
        The class, a subclass of :class:`cosim.component.Component`.
    """
    return resolve(path, base_dir, key, base=Component).obj


_located: dict[tuple[str, int], pathlib.Path] = {}


def resolve_fmu(target: str, fmi_version: int | None, key: str) -> pathlib.Path:
    """An FMU path, or a model name of ``fmus/`` located (and built) by ``fmus.build``.

    Model names are located once per process (``fmus.build.locate`` checks the sources
    and the compiler, which costs a few milliseconds).

    Parameters
    ----------
    target : str
        A ``.fmu`` path (or any absolute path), else a model name of ``fmus/``.
    fmi_version : int or None
        FMI version of a model built from ``fmus/`` (``None``: 2).
    key : str
        Scenario key, named in the error.

    Returns
    -------
    pathlib.Path
        The FMU file.
    """
    p = pathlib.Path(target)
    if p.suffix == ".fmu" or p.is_absolute():
        return p
    cached = _located.get((target, fmi_version or 2))
    if cached is not None and cached.is_file():
        return cached
    try:
        from fmus.build import locate
    except ImportError as exc:
        raise ConfigError(f"model name {target!r} needs fmus.build ({exc}); give a .fmu path",
                          key=key, value=target) from None
    try:
        path = pathlib.Path(locate(target, fmi_version or 2))
        _located[(target, fmi_version or 2)] = path
        return path
    except (KeyError, FileNotFoundError, LookupError, FMULoadError) as exc:
        raise ConfigError(f"unknown FMU model name ({exc}); give a model of fmus/ or a .fmu "
                          f"path", key=key, value=target) from None


def located_fmu(target: str, fmi_version: int | None) -> pathlib.Path | None:
    """The FMU of a model name of ``fmus/`` if :func:`resolve_fmu` located it in this
    process (loading a scenario that names it does), else ``None``: never builds.

    Parameters
    ----------
    target : str
        A model name of ``fmus/``.
    fmi_version : int or None
        FMI version (``None``: 2).

    Returns
    -------
    pathlib.Path or None
    """
    path = _located.get((target, fmi_version or 2))
    return path if path is not None and path.is_file() else None


def _isolated(component: Component, spec: ComponentSpec) -> Component:
    """``isolation = "process"``: the component runs in a child process."""
    if getattr(spec, "isolation", "none") != "process":
        return component
    from ..isolation import DEFAULT_CALL_TIMEOUT, ProcessIsolated

    limit = getattr(spec, "isolation_timeout", None)
    return ProcessIsolated(component, DEFAULT_CALL_TIMEOUT if limit is None else limit)


def build_component(spec: ComponentSpec) -> Component:
    """Construct one component (cheap: an FMU is only read, not instantiated).

    Parameters
    ----------
    spec : ComponentSpec
        The validated component entry of a scenario.

    Returns
    -------
    Component
        An FMU component, a source or an instance of the named class.
    """
    key = f"components.{spec.name}"
    try:
        if spec.kind == "fmu":
            from ..fmu_component import FMUComponent

            path = resolve_fmu(spec.target, spec.fmi_version, f"{key}.fmu")
            common: dict[str, Any] = dict(  # the keyword arguments of both FMU classes
                fmi_version=spec.fmi_version, parameters=dict(spec.parameters),
                start=dict(spec.start), sample_period=spec.sample_period,
                input_extrapolation=spec.input_extrapolation, logging_on=spec.logging,
                feedthrough=spec.feedthrough, event_mode=spec.event_mode)
            interface = spec.interface
            if interface == "auto":
                md = load_fmu_info(path).md
                interface = "co-simulation" if md.coSimulation is not None else "model-exchange"
            if interface == "model-exchange":
                from ..fmu_me import MEComponent

                return MEComponent(spec.name, path, integrator=spec.integrator, **common)
            if spec.integrator is not None:
                raise ConfigError('integrator settings need interface = "model-exchange"',
                                  key=f"{key}.integrator", value=dict(spec.integrator))
            return FMUComponent(spec.name, path, **common)
        if spec.kind == "class":
            cls = import_class(spec.target, f"{key}.class", spec.base_dir or None)
        else:
            cls = SOURCE_TYPES[spec.target]
        comp = cls(spec.name, sample_period=spec.sample_period, **dict(spec.parameters))
    except TypeError as exc:
        raise ConfigError(f"invalid parameters: {exc}", key=f"{key}.parameters",
                          value=dict(spec.parameters)) from None
    except FMULoadError:
        raise
    except ConfigError as exc:
        k = exc.key or key
        if k in spec.parameters:  # a bare parameter name (e.g. "design")
            k = f"{key}.parameters.{k}"
        elif not k.startswith("components."):
            k = f"components.{k}"
        raise ConfigError(exc.reason, key=k, value=exc.value) from None
    variables = getattr(getattr(comp, "info", None), "variables", {})
    for port in spec.start:
        # an FMU also takes start values of its input variables that are not ports
        # (an array's list, a String), checked by the component
        if port not in comp.input_names and port not in variables:
            raise ConfigError(f"{spec.name!r} has no input {port!r}; its inputs: "
                              f"{', '.join(comp.input_names) or '(none)'}",
                              key=f"{key}.start.{port}", value=spec.start[port])
    return comp


def build_master(spec: ScenarioSpec) -> Master:
    """Construct the components and the master (validates ports, loops, periods).

    Parameters
    ----------
    spec : ScenarioSpec
        The validated scenario.

    Returns
    -------
    Master
        The master with fresh components, its recorded signals checked, the
        components' matched parameters compared with the connected FMUs'
        (:mod:`cosim.scenario.matching`).
    """
    components = [build_component(c) for c in spec.components]
    check_matched_parameters(spec, components)
    components = [_isolated(comp, c) for comp, c in zip(components, spec.components, strict=True)]
    connections = [Connection(c.src, c.src_port, c.dst, c.dst_port, c.effects, c.key,
                              break_loop=c.break_loop, convert=c.convert)
                   for c in spec.connections]
    input_start = {f"{c.name}.{p}": x for c in spec.components for p, x in c.start.items()}
    delays = {c.name: c.computation_delay for c in spec.components if c.computation_delay}
    jitter = {c.name: (c.jitter_steps, c.jitter_seed) for c in spec.components
              if c.jitter_steps}
    for comp in components:
        if comp.name in jitter and not getattr(comp, "handles_variable_steps", True):
            raise ConfigError("jitter needs variable communication steps, which this FMU "
                              "does not support (canHandleVariableCommunicationStepSize "
                              "is false)", key=f"components.{comp.name}.jitter",
                              value=jitter[comp.name][0] * spec.options.step)
    master = Master(components, connections, spec.options, computation_delay=delays,
                    input_start=input_start, jitter=jitter)
    master.check_recording()
    return master
