"""Build components and the master from a validated :class:`ScenarioSpec`."""

from __future__ import annotations

import pathlib
from typing import Any

from cosim.code.references import resolve
from cosim.components.component import Component
from cosim.components.sources import SOURCE_TYPES
from cosim.fmi.fmu_description import load_fmu_info

from ..errors import ConfigError, FMULoadError
from ..master import Connection, Master
from ..master.plan import Plan
from .matching import check_matched_parameters
from .schema import ComponentSpec, ScenarioSpec

__all__ = ["build_component", "build_master", "declared_components", "check_jitter",
           "master_arguments", "resolve_fmu", "import_class"]


def import_class(path: str, key: str, base_dir: str | pathlib.Path | None = None) -> type:
    """Import the Component class ``module:ClassName``; ConfigError naming the key if impossible.

    The module is looked up as a file path (``"./mypd.py:PD"``), beside the scenario
    (``"mypd:PD"`` with ``base_dir/mypd.py``) and then among the installed packages
    (see :mod:`cosim.code.references`).  The class is checked to be a Component subclass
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
        The class, a subclass of :class:`cosim.components.component.Component`.
    """
    return resolve(path, base_dir, key, base=Component).obj


_located: dict[tuple[str, int, str | None], pathlib.Path] = {}
_described: dict[tuple[str, int, str | None], pathlib.Path] = {}


def _build_key(target: str, fmi_version: int | None, interface: str | None) -> tuple:
    """The key of a located build: an FMI 1.0 FMU has one interface (the scenario's
    ``interface``, ``"auto"``: Co-Simulation), FMI 2.0 and 3.0 FMUs have both."""
    version = fmi_version or 2
    if version != 1:
        return target, version, None
    return target, 1, "model-exchange" if interface == "model-exchange" else "co-simulation"


def resolve_fmu(target: str, fmi_version: int | None, key: str,
                interface: str | None = None, *, build: bool = True) -> pathlib.Path:
    """An FMU path, or a model name of ``fmus/`` located (and built) by ``fmus.build``.

    Model names are located once per process (``fmus.build.locate`` checks the sources
    and the compiler, which costs a few milliseconds).  With ``build=False`` a model
    name is the model's source FMU (``fmus.build.locate_description``: its model
    description and sources, written without compiling): what a scenario is checked
    against.

    Parameters
    ----------
    target : str
        A ``.fmu`` path (or any absolute path), else a model name of ``fmus/``.
    fmi_version : int or None
        FMI version of a model built from ``fmus/`` (``None``: 2).
    key : str
        Scenario key, named in the error.
    interface : str, optional
        FMI 1.0, whose FMU offers one interface: ``"model-exchange"`` builds the Model
        Exchange FMU, anything else the Co-Simulation one.
    build : bool
        Build a model name's FMU (True), or give its source FMU without compiling.

    Returns
    -------
    pathlib.Path
        The FMU file.
    """
    p = pathlib.Path(target)
    if p.suffix == ".fmu" or p.is_absolute():
        return p
    located = _build_key(target, fmi_version, interface)
    registry = _located if build else _described
    cached = registry.get(located)
    if cached is not None and cached.is_file():
        return cached
    try:
        from fmus.build import locate, locate_description
    except ImportError as exc:
        raise ConfigError(f"model name {target!r} needs fmus.build ({exc}); give a .fmu path",
                          key=key, value=target) from None
    try:
        path = pathlib.Path((locate if build else locate_description)(
            target, located[1], located[2]))
        registry[located] = path
        return path
    except (KeyError, FileNotFoundError, LookupError, FMULoadError) as exc:
        raise ConfigError(f"unknown FMU model name ({exc}); give a model of fmus/ or a .fmu "
                          f"path", key=key, value=target) from None


def _isolated(component: Component, spec: ComponentSpec) -> Component:
    """``isolation = "process"``: the component runs in a child process."""
    if getattr(spec, "isolation", "none") != "process":
        return component
    from cosim.fmi.isolation import DEFAULT_CALL_TIMEOUT, ProcessIsolated

    limit = getattr(spec, "isolation_timeout", None)
    return ProcessIsolated(component, DEFAULT_CALL_TIMEOUT if limit is None else limit)


def build_component(spec: ComponentSpec, *, build: bool = True) -> Component:
    """Construct one component (cheap: an FMU is only read, not instantiated).

    Parameters
    ----------
    spec : ComponentSpec
        The validated component entry of a scenario.
    build : bool
        An FMU built from C sources (a model of ``fmus/``, an FMU that ships sources
        only): build it (True), or read its model description only, compiling nothing
        (False: a component to check the scenario against, which cannot be set up).

    Returns
    -------
    Component
        An FMU component, a source or an instance of the named class.
    """
    key = f"components.{spec.name}"
    try:
        if spec.kind == "fmu":
            from cosim.fmi.fmu_component import FMUComponent

            path = resolve_fmu(spec.target, spec.fmi_version, f"{key}.fmu", spec.interface,
                               build=build)
            common: dict[str, Any] = dict(  # the keyword arguments of both FMU classes
                fmi_version=spec.fmi_version, parameters=dict(spec.parameters),
                start=dict(spec.start), sample_period=spec.sample_period,
                input_extrapolation=spec.input_extrapolation, logging_on=spec.logging,
                feedthrough=spec.feedthrough, event_mode=spec.event_mode, build=build)
            interface = spec.interface
            if interface == "auto":
                md = load_fmu_info(path, build=build).md
                interface = "co-simulation" if md.coSimulation is not None else "model-exchange"
            if interface == "model-exchange":
                from cosim.fmi.fmu_me import MEComponent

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


def declared_components(spec: ScenarioSpec) -> list[Component]:
    """The scenario's components as declarations, to check the scenario against: the
    Python components constructed, the FMUs read from their model descriptions only
    (nothing compiled, nothing instantiated: ``build_component(c, build=False)``), the
    matched parameters compared (:mod:`cosim.scenario.matching`), the jitter checked.

    Parameters
    ----------
    spec : ScenarioSpec
        The validated scenario.

    Returns
    -------
    list of Component
        In the scenario's order; none can be set up (an FMU from sources has no binary).
    """
    components = [build_component(c, build=False) for c in spec.components]
    check_matched_parameters(spec, components)
    check_jitter(spec, components)
    return components


def check_jitter(spec: ScenarioSpec, components: list[Component]) -> None:
    """A jittered component must take variable communication steps.

    Parameters
    ----------
    spec : ScenarioSpec
        The validated scenario.
    components : list of Component
        Its components, in its order.

    Raises
    ------
    ConfigError
        Naming ``components.<name>.jitter``.
    """
    for comp, c in zip(components, spec.components, strict=True):
        if c.jitter_steps and not comp.handles_variable_steps:
            raise ConfigError("jitter needs variable communication steps, which this FMU "
                              "does not support (canHandleVariableCommunicationStepSize "
                              "is false)", key=f"components.{comp.name}.jitter",
                              value=c.jitter_steps * spec.options.step)


def master_arguments(spec: ScenarioSpec) -> dict[str, Any]:
    """The keyword arguments of :class:`~cosim.master.Master` (and of
    :func:`~cosim.master.plan.make_plan`) a scenario gives besides its components:
    connections, options, computation delays, input start values, jitter, timing.

    Parameters
    ----------
    spec : ScenarioSpec
        The validated scenario.

    Returns
    -------
    dict
        ``connections``, ``options``, ``computation_delay``, ``input_start``,
        ``jitter``, ``timing``.
    """
    return dict(
        connections=[Connection(c.src, c.src_port, c.dst, c.dst_port, c.effects, c.key,
                                break_loop=c.break_loop, convert=c.convert)
                     for c in spec.connections],
        options=spec.options,
        computation_delay={c.name: c.computation_delay for c in spec.components
                           if c.computation_delay},
        input_start={f"{c.name}.{p}": x for c in spec.components for p, x in c.start.items()},
        jitter={c.name: (c.jitter_steps, c.jitter_seed) for c in spec.components
                if c.jitter_steps},
        timing=spec.timing)


def build_master(spec: ScenarioSpec, *, announce: bool = True,
                 plan: Plan | None = None) -> Master:
    """Construct the components and the master (validates ports, loops, periods).

    Parameters
    ----------
    spec : ScenarioSpec
        The validated scenario.
    announce : bool, optional
        Log the timing models' load-time lines (:func:`cosim.master.plan.announce_timing`).
    plan : Plan, optional
        The scenario's plan, made when it was checked (:func:`cosim.scenario.check.check_scenario`):
        the master runs on it instead of making its own (the components' declarations
        are those it was made from).

    Returns
    -------
    Master
        The master with fresh components (FMUs built from their sources when needed),
        its recorded signals checked, the components' matched parameters compared with
        the connected FMUs' (:mod:`cosim.scenario.matching`).
    """
    components = [build_component(c) for c in spec.components]
    if plan is None:
        check_matched_parameters(spec, components)
        check_jitter(spec, components)
    components = [_isolated(comp, c) for comp, c in zip(components, spec.components, strict=True)]
    args = master_arguments(spec)
    master = Master(components, args.pop("connections"), args.pop("options"),
                    announce=announce, plan=plan, **args)
    if plan is None:
        master.check_recording()
    return master
