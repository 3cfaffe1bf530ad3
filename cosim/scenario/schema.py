"""Schema of scenario files: validation with defaults, into frozen dataclasses.

The reference of every key is in ``docs/master.md``.  The checks are those of
:mod:`cosim.validation`: every mistake raises :class:`~cosim.errors.ConfigError`
naming the file, the dotted key and the value.  The tables that hold options of the
Python API (``[simulation]``, ``simulation.loop_solver``, a connection's effects) are
checked against the specs of those classes.
"""

from __future__ import annotations

import pathlib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from cosim.components.sources import SOURCE_TYPES
from cosim.master import effects, loops
from cosim.master.effects import EffectConfig
from cosim.master.loops import LoopSolverOptions
from cosim.results.chatter import DRAW_STYLES, RUN_LAYOUTS
from cosim.results.recording import RecordOptions
from cosim.timing import NetworkOptions, ProcessorOptions, TimingConfig, TimingOptions
from cosim.timing.options import parse_config

from ..errors import ConfigError, ConnectionError_
from ..master import MasterOptions, decimation_factor
from ..master import options as master_options
from ..validation import Boolean, Checker, Choice, Integer, Number, Text, whole_multiple

__all__ = ["ComponentSpec", "ConnectionSpec", "PlotSpec", "ScenarioSpec", "validate",
           "parse_connection"]

TOP_KEYS = ("title", "description", "label", "simulation", "components", "connections",
            "recording", "plots", "variants", "processors", "networks")
_M = master_options.FIELDS
SIMULATION_FIELDS = {"start": _M["start"], "stop": _M["stop"], "step": _M["step"],
                     "ordering": _M["ordering"], "loop_solver": None,
                     "on_failure": _M["on_failure"], "divergence_limit": _M["divergence_limit"],
                     "timeout": Number(positive=True), "compiled": _M["compiled"]}
LOOP_FIELDS = loops.FIELDS
INTERFACES = ("auto", "co-simulation", "model-exchange")
FMU_FIELDS = {"fmu": Text(), "fmi_version": Choice((1, 2, 3)), "parameters": None,
              "input_extrapolation": Choice(("hold", "linear")), "logging": Boolean(),
              "feedthrough": None, "interface": Choice(INTERFACES), "integrator": None,
              "isolation": Choice(("none", "process")),
              "isolation_timeout": Number(positive=True), "event_mode": Boolean()}
CLASS_FIELDS = {"class": Text(), "parameters": None}
COMMON_FIELDS = {"sample_period": Number(positive=True), "computation_delay": Integer(minimum=0),
                 "start": None, "jitter": Number(minimum=0.0), "jitter_seed": Integer(minimum=0)}
#: A sampled FMU's or class's timing models (cosim.timing.options), checked with the
#: [processors] and [networks] tables
TIMING_FIELDS = {"timing": None}
_E = effects.FIELDS
CONNECTION_FIELDS = {"from": None, "to": None, "delay": Number(minimum=0.0),
                     "delay_steps": _E["delay_steps"], "delay_samples": Integer(minimum=0),
                     "noise_std": _E["noise_std"], "noise_seed": _E["noise_seed"],
                     "quantization": _E["quantization"], "saturation": _E["saturation"],
                     "break_loop": Boolean(), "convert": Choice(master_options.CONVERSIONS)}
RECORDING_FIELDS = {"signals": None, "every": Integer(minimum=1)}
PLOT_FIELDS = {"file": Text(), "signals": None, "panels": None, "title": Text(),
               "signal_info": None, "style": None, "runs": Choice(RUN_LAYOUTS)}
SIGNAL_INFO_FIELDS = {"quantity": Text(), "symbol": Text(), "unit": Text()}
#: Top-level keys that only sweep files have.
SWEEP_KEYS = ("base", "axis", "runner", "metric", "critical", "plot", "derived", "combine",
              "variant", "set", "save_runs")

_CONN_RE = re.compile(r"^\s*[\"']?([A-Za-z_][\w-]*)\.([^\s\"']+)[\"']?\s*->\s*"
                      r"[\"']?([A-Za-z_][\w-]*)\.([^\s\"']+)[\"']?\s*$")
_PORT_RE = re.compile(r"^\s*([A-Za-z_][\w-]*)\.(\S+)\s*$")


@dataclass(frozen=True)
class ComponentSpec:
    """One validated ``[components.NAME]`` table.

    ``kind`` is ``"fmu"``, ``"class"`` or ``"source"``; ``target`` is the FMU path
    (absolute) or model name, the ``module:Class`` reference as written, or the source
    type.  A class loaded from a Python file beside the scenario (or a file path) has
    ``base_dir``, the folder the reference is resolved against, and ``source_digest``,
    a hash of its source file(s) (so that editing the file changes
    :meth:`cosim.Scenario.key`); both are empty for an installed module.
    """

    name: str
    kind: str
    target: str
    fmi_version: int | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)
    start: Mapping[str, float] = field(default_factory=dict)
    sample_period: float | None = None
    computation_delay: int = 0
    input_extrapolation: str = "hold"
    logging: bool = False
    jitter_steps: int = 0
    jitter_seed: int = 0
    feedthrough: Mapping[str, tuple[str, ...]] | None = None
    interface: str = "auto"
    integrator: Mapping[str, Any] | None = None
    isolation: str = "none"
    event_mode: bool | None = None  # None: used where declared, with a fallback
    isolation_timeout: float | None = None  # seconds per call (not part of Scenario.key())
    base_dir: str = ""
    source_digest: str = ""
    timing: TimingOptions | None = None   # cosim.timing: the component's timing models


@dataclass(frozen=True)
class ConnectionSpec:
    """One validated connection (``key`` says where it was written)."""

    src: str
    src_port: str
    dst: str
    dst_port: str
    effects: EffectConfig
    key: str
    break_loop: bool = False
    convert: str = "exact"


@dataclass(frozen=True)
class PlotSpec:
    """One ``[[plots]]`` entry: a file and its panels of signals."""

    file: str
    panels: tuple[tuple[str, ...], ...]
    title: str = ""
    #: column -> {"quantity", "symbol", "unit"} replacing the declared labels
    signal_info: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    #: column -> how it is drawn (:data:`cosim.results.chatter.DRAW_STYLES`; default "auto")
    style: Mapping[str, str] = field(default_factory=dict)
    #: "overlay" (runs in the same panels) or "separate" (one column of panels per run)
    runs: str = "overlay"


@dataclass(frozen=True)
class ScenarioSpec:
    """A validated scenario (no variants applied)."""

    title: str
    options: MasterOptions
    components: tuple[ComponentSpec, ...]
    connections: tuple[ConnectionSpec, ...]
    plots: tuple[PlotSpec, ...]
    variants: Mapping[str, Mapping[str, Any]]
    label: str = ""  # legend label of the run (not part of Scenario.key())
    timeout: float | None = None  # wall-clock limit in seconds (not part of Scenario.key())
    processors: Mapping[str, ProcessorOptions] = field(default_factory=dict)
    networks: Mapping[str, NetworkOptions] = field(default_factory=dict)

    @property
    def timing(self) -> TimingConfig | None:
        """The timing models of the components, processors and networks (None: none)."""
        comps = {c.name: c.timing for c in self.components if c.timing is not None}
        if not comps:
            return None
        return TimingConfig(comps, self.processors, self.networks)


def parse_connection(text: str) -> tuple[str, str, str, str]:
    """Split ``"a.y -> b.u"`` into ``("a", "y", "b", "u")`` (``None`` if malformed).

    Each side may be quoted: ``'"plant.x1" -> "ctrl.x1"'``.

    Parameters
    ----------
    text : str
        The connection as written in the scenario.

    Returns
    -------
    tuple of str or None
        ``(source component, output, destination component, input)``.

    Examples
    --------
    >>> parse_connection('"plant.x1" -> "ctrl.x1"')
    ('plant', 'x1', 'ctrl', 'x1')
    >>> parse_connection("plant.der(x) -> log.u")
    ('plant', 'der(x)', 'log', 'u')
    """
    m = _CONN_RE.match(text)
    return None if m is None else m.groups()  # type: ignore[return-value]


def _port(c: Checker, value: Any, key: str) -> tuple[str, str]:
    m = _PORT_RE.match(value) if isinstance(value, str) else None
    if not m:
        raise c.error("expected 'component.port'", key, value)
    return m.group(1), m.group(2)


def _simulation(c: Checker, doc: Mapping) -> tuple[dict[str, Any], float | None]:
    """The keyword arguments of :class:`MasterOptions` (but ``recording``) and the
    run's wall-clock limit."""
    if "simulation" not in doc:
        raise c.error("missing table [simulation] (start, stop, step)", "simulation")
    sim = c.fields(c.table(doc["simulation"], "simulation"), SIMULATION_FIELDS, "simulation",
                   required=("stop", "step"))
    timeout = sim.pop("timeout", None)
    ls = sim.pop("loop_solver", {})
    if isinstance(ls, bool):
        ls = {"enabled": ls}
    key = "simulation.loop_solver"
    sim["loop_solver"] = LoopSolverOptions(**c.fields(c.table(ls, key), LOOP_FIELDS, key))
    return sim, timeout


def _resolve_path(value: str, base_dir: pathlib.Path) -> str:
    p = pathlib.Path(value).expanduser()
    return str(p if p.is_absolute() else (base_dir / p).resolve())


def _timing(c: Checker, name: str, t: Mapping, step: float) -> dict[str, Any]:
    """The sample period, computation delay, start values and jitter of a component."""
    where = f"components.{name}"
    sp = t.get("sample_period")
    if sp is not None:
        decimation_factor(name, sp, step)  # raises ConfigError naming both values
    delay = t.get("computation_delay", 0)
    if delay and sp is None:
        raise c.error("computation_delay needs a sample_period", f"{where}.computation_delay",
                      delay)
    jitter_steps = 0
    if "jitter" in t:
        if sp is None:
            raise c.error("jitter needs a sample_period", f"{where}.jitter", t["jitter"])
        multiple = whole_multiple(t["jitter"], step)
        if multiple is None:
            raise c.error(f"the jitter must be a whole multiple of the communication step "
                          f"({step!r})", f"{where}.jitter", t["jitter"])
        jitter_steps = multiple
    start = c.table(t.get("start", {}), f"{where}.start")
    # an integer stays an integer (an Integer/Enumeration input takes 2, not 2.0), a
    # Boolean input takes true/false, an FMI 3 array a list, a String a string; the
    # component checks the value against the variable's type
    typed = (bool, int, str, list) if "fmu" in t else (int,)
    start = {k: x if isinstance(x, typed) and not (isinstance(x, bool) and "fmu" not in t)
             else c.number(x, f"{where}.start.{k}") for k, x in start.items()}
    return dict(sample_period=sp, computation_delay=delay, start=start,
                jitter_steps=jitter_steps, jitter_seed=t.get("jitter_seed", 0))


def _component(c: Checker, name: str, raw: Any, base_dir: pathlib.Path,
               step: float) -> ComponentSpec:
    where = f"components.{name}"
    t = c.table(raw, where)
    kinds = [k for k in ("fmu", "class", "source") if k in t]
    if len(kinds) != 1:
        raise c.error("a component needs exactly one of 'fmu', 'class' or 'source'", where,
                      kinds or sorted(t))
    kind = kinds[0]
    if kind == "source":   # the other keys are the source's parameters
        t = {**t, **c.fields({k: x for k, x in t.items() if k in COMMON_FIELDS},
                             COMMON_FIELDS, where)}
        t["source"] = c.choice(t["source"], f"{where}.source", tuple(SOURCE_TYPES))
    else:
        t = c.fields(t, {**(FMU_FIELDS if kind == "fmu" else CLASS_FIELDS), **COMMON_FIELDS,
                         **TIMING_FIELDS}, where)
    common = _timing(c, name, t, step)
    params = c.table(t.get("parameters", {}), f"{where}.parameters")
    if kind == "fmu":
        return _fmu_component(c, name, t, base_dir, params, common)
    if kind == "class":
        from cosim.code.references import resolve
        from cosim.components.component import Component

        ref = resolve(t["class"], base_dir, f"{where}.class", base=Component)
        return ComponentSpec(name, "class", t["class"],
                             parameters=_resolve_path_parameters(ref.obj, params, base_dir),
                             base_dir=str(base_dir) if ref.file else "",
                             source_digest=ref.digest, **common)
    target = t["source"]
    extra = {k: x for k, x in t.items() if k not in ("source", "parameters", *COMMON_FIELDS)}
    params = _resolve_path_parameters(SOURCE_TYPES[target], {**params, **extra}, base_dir)
    return ComponentSpec(name, "source", target, parameters=params, **common)


def _fmu_component(c: Checker, name: str, t: Mapping, base_dir: pathlib.Path,
                   params: dict, common: dict) -> ComponentSpec:
    where = f"components.{name}"
    target = t["fmu"]
    if target.endswith(".fmu") or "/" in target or "\\" in target:
        target = _resolve_path(target, base_dir)
        if not pathlib.Path(target).is_file():
            raise c.error("no such FMU file", f"{where}.fmu", t["fmu"])
    ft = t.get("feedthrough")
    if ft is not None:
        ft = {o: c.strings(deps, f"{where}.feedthrough.{o}", "a list of input names")
              for o, deps in c.table(ft, f"{where}.feedthrough").items()}
    integ = t.get("integrator")
    if integ is not None:
        integ = c.table(integ, f"{where}.integrator")
    if "isolation_timeout" in t and t.get("isolation", "none") != "process":
        raise c.error('isolation_timeout needs isolation = "process"',
                      f"{where}.isolation_timeout", t["isolation_timeout"])
    return ComponentSpec(name, "fmu", target, fmi_version=t.get("fmi_version"),
                         parameters=params, feedthrough=ft, integrator=integ,
                         interface=t.get("interface", "auto"),
                         input_extrapolation=t.get("input_extrapolation", "hold"),
                         logging=t.get("logging", False), isolation=t.get("isolation", "none"),
                         isolation_timeout=t.get("isolation_timeout"),
                         event_mode=t.get("event_mode"), **common)


def _resolve_path_parameters(cls: type, params: dict[str, Any],
                             base_dir: pathlib.Path) -> dict[str, Any]:
    """Resolve the parameters the class declares in ``path_parameters`` (non-empty
    strings) against the scenario file's folder."""
    out = dict(params)
    for pname in getattr(cls, "path_parameters", ()):
        value = out.get(pname)
        if isinstance(value, str) and value:
            out[pname] = _resolve_path(value, base_dir)
    return out


def _effects(c: Checker, t: Mapping, key: str, step: float,
             dst_period: float | None) -> EffectConfig:
    """The effects of a connection table (whose values ``c.fields`` checked)."""
    given = [k for k in ("delay", "delay_steps", "delay_samples") if k in t]
    if len(given) > 1:
        raise c.error("give at most one of delay, delay_steps, delay_samples", key, given)
    steps = t.get("delay_steps", 0)
    if "delay_samples" in t:
        steps = t["delay_samples"] * (1 if dst_period is None else round(dst_period / step))
    elif "delay" in t:
        steps = whole_multiple(t["delay"], step)
        if steps is None:
            raise c.error(f"the delay must be a whole multiple of the communication step "
                          f"({step!r})", f"{key}.delay", t["delay"])
    return EffectConfig(delay_steps=steps, noise_std=t.get("noise_std", 0.0),
                        noise_seed=t.get("noise_seed", 0), quantization=t.get("quantization"),
                        saturation=t.get("saturation"))


def _connection(c: Checker, item: Any, key: str) -> tuple[tuple[str, str, str, str], dict]:
    """The two ends of a connection and its checked table (empty for a string)."""
    if isinstance(item, str):
        parts = parse_connection(item)
        if parts is None:
            raise c.error("expected 'component.output -> component.input'", key, item)
        return parts, {}
    if isinstance(item, Mapping):
        table = c.fields(item, CONNECTION_FIELDS, key, required=("from", "to"))
        return _port(c, item["from"], f"{key}.from") + _port(c, item["to"], f"{key}.to"), table
    raise c.error("expected a string 'a.y -> b.u' or a table", key, item)


def _connections(c: Checker, doc: Mapping, comps: dict[str, ComponentSpec],
                 step: float) -> tuple[ConnectionSpec, ...]:
    raw = doc.get("connections", [])
    if not isinstance(raw, list):
        raise c.error("expected a list of 'a.y -> b.u' strings or [[connections]] tables",
                      "connections", raw)
    out = []
    for k, item in enumerate(raw):
        key = f"connections[{k}]"
        (src, sp, dst, dp), table = _connection(c, item, key)
        for name in (src, dst):
            if name not in comps:
                raise c.error(f"unknown component {name!r}; components: {', '.join(comps)}",
                              key, item, ConnectionError_)
        eff = _effects(c, table, key, step, comps[dst].sample_period)
        out.append(ConnectionSpec(src, sp, dst, dp, eff, key, table.get("break_loop", False),
                                  table.get("convert", "exact")))
    return tuple(out)


def _recording(c: Checker, doc: Mapping) -> RecordOptions:
    rec = c.fields(c.table(doc.get("recording", {}), "recording"), RECORDING_FIELDS,
                   "recording")
    signals = rec.get("signals")
    if signals is not None:
        signals = c.strings(signals, "recording.signals",
                            "a list of 'component.variable' strings")
    return RecordOptions(signals=signals, every=rec.get("every", 1))


def _plots(c: Checker, doc: Mapping) -> tuple[PlotSpec, ...]:
    raw = doc.get("plots", [])
    if not isinstance(raw, list):
        raise c.error("expected [[plots]] tables", "plots", raw)
    out = []
    for k, p in enumerate(raw):
        key = f"plots[{k}]"
        p = c.fields(c.table(p, key), PLOT_FIELDS, key, required=("file",))
        if pathlib.Path(p["file"]).suffix.lower() not in (".png", ".pdf", ".svg"):
            raise c.error("expected a .png, .pdf or .svg file name", f"{key}.file", p["file"])
        if ("signals" in p) == ("panels" in p):
            raise c.error("give exactly one of 'signals' (one panel) or 'panels'", key,
                          sorted(p))
        panels = [p["signals"]] if "signals" in p else p["panels"]
        if not isinstance(panels, list) or not panels or not all(
                isinstance(pl, list) and pl and all(isinstance(s, str) for s in pl)
                for pl in panels):
            raise c.error("expected non-empty lists of 'component.variable' strings",
                          f"{key}.{'signals' if 'signals' in p else 'panels'}",
                          p.get("signals", p.get("panels")))
        out.append(PlotSpec(p["file"], tuple(tuple(pl) for pl in panels), p.get("title", ""),
                            _signal_info(c, p.get("signal_info", {}), f"{key}.signal_info"),
                            _styles(c, p.get("style", {}), panels, f"{key}.style"),
                            p.get("runs", "overlay")))
    return tuple(out)


def _styles(c: Checker, raw: Any, panels: list, key: str) -> dict[str, str]:
    """A plot table's ``style``: signals of its panels -> one of DRAW_STYLES."""
    plotted = [sig for panel in panels for sig in panel]
    out = {}
    for sig, style in c.table(raw, key).items():
        if sig not in plotted:
            raise c.error(f"not a signal of this plot's panels; expected one of "
                          f"{', '.join(plotted)}", f"{key}.{sig}", sig)
        out[sig] = c.choice(style, f"{key}.{sig}", DRAW_STYLES)
    return out


def _signal_info(c: Checker, raw: Any, key: str) -> dict[str, dict[str, str]]:
    return {col: c.fields(c.table(given, f"{key}.{col}"), SIGNAL_INFO_FIELDS, f"{key}.{col}")
            for col, given in c.table(raw, key).items()}


def _not_a_sweep(c: Checker, doc: Mapping) -> None:
    sweep_keys = [k for k in doc if k in SWEEP_KEYS]
    if sweep_keys and "simulation" not in doc:
        name = c.file or "SWEEP.toml"
        raise c.error(f"this is a sweep file (it has {', '.join(map(repr, sweep_keys[:3]))}), "
                      f"not a scenario: run it with 'cosim sweep {name}'", sweep_keys[0])


def _variants(c: Checker, doc: Mapping) -> dict[str, dict[str, Any]]:
    from .overrides import flatten

    raw = c.table(doc.get("variants", {}), "variants")
    out = {}
    for name, table in raw.items():
        if not re.match(r"^[A-Za-z0-9_][\w.-]*$", name):
            raise c.error("variant names may only use letters, digits, '_', '-', '.'",
                          f"variants.{name}", name)
        table = c.table(table, f"variants.{name}")
        flat = flatten(table)
        if any(k.split(".")[0] == "variants" for k in flat):
            raise c.error("a variant cannot define variants", f"variants.{name}", table)
        out[name] = flat
    return out


def validate(doc: Mapping, *, file: str | None = None, base_dir: str | pathlib.Path = ".") \
        -> ScenarioSpec:
    """Validate a raw scenario document and fill in defaults.

    Parameters
    ----------
    doc : mapping
        The parsed TOML document (overrides already applied).
    file : str, optional
        The scenario file, for messages.
    base_dir : path
        Directory relative paths are resolved against.

    Returns
    -------
    ScenarioSpec

    Raises
    ------
    ConfigError
        Naming the file, the key and the value.
    """
    c = Checker(file)
    try:
        return _validate(c, doc, pathlib.Path(base_dir))
    except ConfigError as exc:
        raise (exc if exc.file else c.located(exc)) from None


def _validate(c: Checker, doc: Mapping, base: pathlib.Path) -> ScenarioSpec:
    _not_a_sweep(c, doc)
    c.keys(doc, TOP_KEYS, "")
    sim, timeout = _simulation(c, doc)
    options = MasterOptions(recording=_recording(c, doc), **sim)
    comps_raw = c.table(doc.get("components", {}), "components")
    if not comps_raw:
        raise c.error("a scenario needs at least one component", "components")
    comps = {name: _component(c, name, t, base, options.step)
             for name, t in comps_raw.items()}
    comps, processors, networks = _timing_models(c, doc, comps_raw, comps, base)
    return ScenarioSpec(
        title=c.string(doc.get("title", ""), "title"),
        options=options,
        components=tuple(comps.values()),
        connections=_connections(c, doc, comps, options.step),
        plots=_plots(c, doc),
        variants=_variants(c, doc),
        label=c.string(doc.get("label", ""), "label"),
        timeout=timeout, processors=processors, networks=networks,
    )


def _timing_models(c: Checker, doc: Mapping, raw: Mapping, comps: dict[str, ComponentSpec],
                   base: pathlib.Path) -> tuple[dict[str, ComponentSpec],
                                                dict[str, ProcessorOptions],
                                                dict[str, NetworkOptions]]:
    """The components' ``timing`` tables and the ``[processors]`` / ``[networks]``
    tables (:mod:`cosim.timing.options`), checked together."""
    tables = {name: t["timing"] for name, t in raw.items()
              if isinstance(t, Mapping) and "timing" in t}
    for name in tables:
        spec = comps[name]
        where = f"components.{name}"
        if spec.sample_period is None:
            raise c.error("timing models need a sample_period", f"{where}.timing", name)
        for other, given in (("computation_delay", spec.computation_delay),
                             ("jitter", spec.jitter_steps)):
            if given:
                raise c.error(f"give either {other} or a timing table (its delay and jitter "
                              f"replace {other})", f"{where}.{other}", raw[name][other])
    config = parse_config(c, tables, doc.get("processors", {}), doc.get("networks", {}), base)
    comps = {name: spec if name not in config.components else
             replace(spec, timing=config.components[name]) for name, spec in comps.items()}
    return comps, dict(config.processors), dict(config.networks)
