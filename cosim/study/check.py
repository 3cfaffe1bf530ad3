"""A sweep checked against its base scenario before the first point runs.

A typo in an axis key (``components.ctrl.computation_dely``), an axis value of the
wrong type, or a metric on a signal the scenario does not record would otherwise give
a table of failed rows and an exit code 0.  :func:`check_sweep` refuses them first,
with one :class:`~cosim.errors.ConfigError` naming the sweep file, the sweep field
that holds the mistake and its value::

    sweep.toml: axis[1].key: rejected by the base scenario loop.toml:
    components.ctrl.computation_dely: unknown key 'computation_dely'; expected one of:
    ...; did you mean 'computation_delay'? (got 'components.ctrl.computation_dely')

What is checked, for every grid point (variants x axes), without building the master:

* its overrides (``set``, the variant's ``set``, the axis values, ``[derived]``) on the
  base scenario's document, against the scenario schema
  (:func:`cosim.scenario.schema.validate`: keys, types, ranges, a whole number of
  steps, sample periods that are multiples of the step);
* its components: a parameter the FMU (its model description) or the Python class
  (its signature, or the ``TypeError`` of its constructor) does not have, a parameter
  or start value of a type the FMU variable cannot take;
* the ``signal`` and ``reference`` columns of every metric against the columns the
  point records: ``recording.signals`` when given, else every output of every
  component.  An FMU's outputs are read from its model description (an FMU named by
  a model of ``fmus/`` only when loading the base scenario has located it: nothing is
  built here); a Python component's are those of an instance constructed with the
  point's parameters (once per class and parameters).  A component whose ports cannot
  be known this way (its construction raises: the point is then a failed row with
  that reason) is not checked.

What these checks cannot see (a parameter value the component's class refuses with a
``ConfigError``, an FMU that rejects its parameters when instantiated) stays a failed
row of that point, as do the bisection runs of a critical search, whose values are only
known as the search goes.
"""

from __future__ import annotations

import json
import pathlib
from typing import Any

from ..errors import ConfigError, UserError
from ..validation import closest
from .config import REFERENCE_RE, SweepConfig
from .grid import GridPoint

__all__ = ["check_sweep"]

#: Reasons of the scenario layer that say a key (not its value) is wrong.
_KEY_MISTAKES = ("unknown key", "there is no table", "is not a table", "malformed dotted key",
                 "unknown parameter")
#: Recorded columns listed in a message at most (the rest as "...").
_SHOWN = 24


def check_sweep(config: SweepConfig, base: Any, points: list[GridPoint]) -> None:
    """Check every point's overrides and every metric's signals against ``base``.

    Parameters
    ----------
    config : SweepConfig
        The sweep (its file is named in the messages).
    base : cosim.Scenario
        The loaded base scenario.
    points : list of GridPoint
        The grid (:func:`cosim.study.grid.expand_grid`).

    Raises
    ------
    ConfigError
        The first mistake: the sweep file, the field (``axis[1].key``,
        ``axis[0].values``, ``set.<key>``, ``variant[0].set.<key>``,
        ``derived.<key>``, ``metric[2].signal``) and its value.
    """
    from ..scenario.overrides import apply_overrides
    from ..scenario.schema import validate

    document = base.document
    ports = _PortCache()
    recorded_by_point = []
    for point in points:
        overrides = dict(point.overrides)
        try:
            doc = apply_overrides(document, overrides, base.file)
            spec = validate(doc, file=base.file, base_dir=base.base_dir)
            recorded_by_point.append((point, _recorded(spec, ports)))
        except UserError as exc:
            raise _point_error(config, base, point, exc) from None
    if config.replicates is not None and points:
        _check_seed_keys(config, base, points[0], ports)
    _check_metric_signals(config, base, recorded_by_point)
    _check_metric_instants(config, base)


def _check_seed_keys(config: SweepConfig, base: Any, point: GridPoint, ports: Any) -> None:
    """The replicates' seed keys, set as replicate 0 sets them at the first point."""
    from ..scenario.overrides import apply_overrides
    from ..scenario.schema import validate
    from .replicates import replicate_seeds

    assert config.replicates is not None  # called for a sweep with replicates
    overrides = dict(point.overrides) | dict(replicate_seeds(config.replicates, 0))
    try:
        doc = apply_overrides(base.document, overrides, base.file)
        _recorded(validate(doc, file=base.file, base_dir=base.base_dir), ports)
    except UserError as exc:
        raise ConfigError(f"rejected by the base scenario {pathlib.Path(str(base.file)).name}: "
                          f"{exc}", file=str(config.file), key="replicates.seed_keys",
                          value=list(config.replicates.seed_keys)) from None


# ------------------------------------------------------------ overrides of a point


def _source(value: Any) -> str | None:
    m = REFERENCE_RE.match(value) if isinstance(value, str) else None
    return None if m is None else m.group(1)


def _origins(config: SweepConfig, point: GridPoint) -> list[tuple[str, str, Any, str | None]]:
    """``(scenario key, sweep field, value, source key)`` of each override of ``point``,
    in the order they are applied (a later one wins); ``source key``: the key whose
    value a ``"${key}"`` or a ``[derived]`` setting takes."""
    resolved = dict(point.overrides)
    out = [(k, f"set.{k}", resolved.get(k, v), _source(v)) for k, v in config.set_overrides]
    for j, variant in enumerate(config.variants):
        if variant.name == point.variant:
            out += [(k, f"variant[{j}].set.{k}", resolved.get(k, v), _source(v))
                    for k, v in variant.overrides]
    out += [(a.key, f"axis[{i}]", value, None)
            for i, (a, value) in enumerate(zip(config.axes, point.axis_values, strict=True))]
    out += [(d.key, f"derived.{d.key}", resolved.get(d.key), d.source) for d in config.derived]
    return out


def _shared_parts(a: str, b: str) -> int:
    n = 0
    for x, y in zip(a.split("."), b.split("."), strict=False):
        if x != y:
            break
        n += 1
    return n


def _origin_of(config: SweepConfig, point: GridPoint, key: str | None):
    """The override the scenario's error at ``key`` comes from: the one of that key
    (or of a table around it, or inside it), else the one sharing the longest dotted
    prefix (``simulation.step`` for an error at ``simulation.stop``); the latest applied
    wins a tie.  ``None`` when none shares a part."""
    origins = _origins(config, point)
    best, best_score = None, 0
    for origin in origins if key is not None else ():
        assert key is not None  # no origin is looked at without a key
        scenario_key = origin[0]
        if (scenario_key == key or key.startswith(scenario_key + ".")
                or scenario_key.startswith(key + ".")):
            score = 1000
        else:
            score = _shared_parts(scenario_key, key)
        if score and score >= best_score:
            best, best_score = origin, score
    via = ""
    for _ in range(len(origins)):  # a value taken from another key: blame where it is given
        if best is None or best[3] is None:
            break
        source = [o for o in origins if o[0] == best[3]]
        if not source:
            break
        via = via or best[1]
        best = source[-1]
    return None if best is None else (best[0], best[1], best[2], via)


def _describe(config: SweepConfig, point: GridPoint) -> str:
    """``point 3 (variant 'k2', sample_period = 0.05, computation_delay = 1)``."""
    parts = [] if len(config.variants) == 1 else [f"variant {point.variant!r}"]
    parts += [f"{a.title} = {a.label(v)}"
              for a, v in zip(config.axes, point.axis_values, strict=True)]
    return f"point {point.index}" + (f" ({', '.join(parts)})" if parts else "")


def _point_error(config: SweepConfig, base: Any, point: GridPoint,
                 exc: UserError) -> ConfigError:
    key = exc.key if isinstance(exc, ConfigError) else None
    reason = exc.reason if isinstance(exc, ConfigError) else str(exc)
    what = f"{key}: {reason}" if key else reason
    rejected = f"rejected by the base scenario {pathlib.Path(str(base.file)).name}: {what}"
    origin = _origin_of(config, point, key)
    if origin is None:
        return ConfigError(f"{rejected}, at {_describe(config, point)}",
                           file=str(config.file))
    scenario_key, field_name, value, via = origin
    if via:
        rejected += f" (set through {via})"
    key_mistake = not via and any(m in reason for m in _KEY_MISTAKES)
    if field_name.startswith("axis["):
        if key_mistake:
            return ConfigError(rejected, file=str(config.file), key=f"{field_name}.key",
                               value=scenario_key)
        return ConfigError(f"{rejected}, at {_describe(config, point)}", file=str(config.file),
                           key=f"{field_name}.values", value=value)
    if key_mistake:
        return ConfigError(rejected, file=str(config.file), key=field_name, value=value)
    return ConfigError(f"{rejected}, at {_describe(config, point)}", file=str(config.file),
                       key=field_name, value=value)


# ------------------------------------------------------------- recorded signals


class _PortCache:
    """The output ports of components, by what determines them (``None``: unknown).

    A component whose construction shows a mistake in the sweep (a parameter the FMU
    or the class does not have, a value of a type the FMU variable cannot take) raises
    that :class:`ConfigError` for every point that has it.
    """

    def __init__(self) -> None:
        self._outputs: dict[str, tuple[str, ...] | ConfigError | None] = {}
        self._arrays: dict[str, dict[str, list[str]]] = {}

    @staticmethod
    def _key(comp) -> str:
        return json.dumps([comp.kind, comp.target, comp.fmi_version, comp.base_dir,
                           dict(comp.parameters), dict(comp.start), comp.interface,
                           comp.input_extrapolation, comp.feedthrough, comp.integrator],
                          sort_keys=True, default=repr)

    def outputs(self, comp) -> tuple[str, ...] | None:
        """The recorded outputs of the component ``comp`` (a ComponentSpec)."""
        key = self._key(comp)
        if key not in self._outputs:
            try:
                self._outputs[key] = (self._fmu_outputs(comp, key) if comp.kind == "fmu"
                                      else self._python_outputs(comp))
            except ConfigError as exc:
                self._outputs[key] = exc
        found = self._outputs[key]
        if isinstance(found, ConfigError):
            raise found
        return found

    def arrays(self, comp) -> dict[str, list[str]]:
        """FMI 3 array name -> its element ports (for ``recording.signals``)."""
        self.outputs(comp)
        return self._arrays.get(self._key(comp), {})

    def _fmu_outputs(self, comp, key: str) -> tuple[str, ...] | None:
        import dataclasses

        from cosim.fmi.fmu_description import load_fmu_info

        from ..scenario.build import build_component, resolve_fmu

        try:  # the model descriptions only: nothing is compiled (cosim.scenario.check)
            path = resolve_fmu(comp.target, comp.fmi_version, f"components.{comp.name}.fmu",
                               getattr(comp, "interface", None), build=False)
            info = load_fmu_info(path, build=False)
        except (UserError, OSError):
            return None  # the point is a failed row with the FMU's own message
        variables = info.variables
        for pname, value in comp.parameters.items():
            if pname not in variables:
                names = [v.name for v in info.md.modelVariables if v.causality == "parameter"]
                close = closest(pname, names)
                raise ConfigError(
                    f"unknown parameter {pname!r}: the FMU {path.name} has no variable of "
                    f"that name; its parameters: {', '.join(names) or '(none)'}"
                    + (f"; did you mean {close!r}?" if close else ""),
                    key=f"components.{comp.name}.parameters.{pname}", value=value)
        try:  # reads the model description only: checks names, causalities and types
            build_component(dataclasses.replace(comp, target=str(path)), build=False)
        except ConfigError:
            raise
        except UserError:
            return None
        arrays: dict[str, list[str]] = {}
        for port, (variable, _) in (info.ports or {}).items():
            if port != variable:
                arrays.setdefault(variable, []).append(port)
        self._arrays[key] = arrays
        return tuple(info.outputs)

    @staticmethod
    def _python_outputs(comp) -> tuple[str, ...] | None:
        from cosim.code.references import resolve
        from cosim.components.component import Component
        from cosim.components.sources import SOURCE_TYPES
        from cosim.components.text_signals import TEXT_TYPES

        try:
            cls = (SOURCE_TYPES[comp.target] if comp.kind == "source" else
                   resolve(comp.target, comp.base_dir or None, f"components.{comp.name}.class",
                           base=Component).obj)
        except UserError:
            return None
        try:
            instance = cls(comp.name, sample_period=comp.sample_period, **dict(comp.parameters))
        except TypeError as exc:  # a parameter the class does not take
            raise _unknown_parameter(cls, comp, exc) from None
        except Exception:  # noqa: BLE001 - a value the class refuses: a failed row
            return None
        types = instance.signal_types
        return tuple(o for o in instance.output_names if types.get(o) not in TEXT_TYPES)


def _unknown_parameter(cls: type, comp, exc: TypeError) -> ConfigError:
    """The ConfigError of a parameter a Python component's class does not take."""
    import inspect

    try:
        signature = inspect.signature(cls)
        accepted = [n for n, p in signature.parameters.items()
                    if p.kind is p.KEYWORD_ONLY or p.kind is p.POSITIONAL_OR_KEYWORD]
        open_ended = any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values())
    except (TypeError, ValueError):
        accepted, open_ended = [], True
    accepted = [n for n in accepted if n not in ("name", "sample_period")]
    text = str(exc)
    says_unknown = "unexpected keyword" in text or "unknown parameter" in text
    named = [p for p in comp.parameters if f"'{p}'" in text] if says_unknown else []
    unknown = named or ([] if open_ended else [p for p in comp.parameters if p not in accepted])
    # a source's options are keys of its table, a class's are in its parameters table
    key = f"components.{comp.name}" + ("" if comp.kind == "source" else ".parameters")
    if not unknown:
        return ConfigError(f"invalid parameters: {exc}", key=key, value=dict(comp.parameters))
    pname = unknown[0]
    close = closest(pname, accepted) if accepted else None
    known = f"; its parameters: {', '.join(accepted)}" if accepted and not open_ended else ""
    what = f"the {comp.target} source" if comp.kind == "source" else comp.target
    return ConfigError(f"unknown parameter {pname!r} of {what}{known}"
                       + (f"; did you mean {close!r}?" if close else ""),
                       key=f"{key}.{pname}", value=comp.parameters[pname])


def _recorded(spec, ports: _PortCache) -> tuple[frozenset[str], frozenset[str]]:
    """The columns a point records, and the components whose ports are unknown."""
    comps = {c.name: c for c in spec.components}
    unknown = frozenset(name for name, c in comps.items() if ports.outputs(c) is None)
    signals = spec.options.recording.signals
    if signals is None:
        names = {f"{name}.{o}" for name, c in comps.items() for o in ports.outputs(c) or ()}
    else:
        names = set()
        for s in signals:
            name, _, port = s.partition(".")
            elements = ports.arrays(comps[name]).get(port) if name in comps else None
            if elements:  # an FMI 3 array's name stands for its elements
                names.update(f"{name}.{e}" for e in elements)
            else:
                names.add(s)
    return frozenset(names | {"time"}), unknown


def _check_metric_signals(config: SweepConfig, base: Any, recorded_by_point: list) -> None:
    base_name = pathlib.Path(str(base.file)).name
    for i, metric in enumerate(config.metrics):
        columns = [("signal", metric.signal)]
        if metric.kind == "quadratic_cost":   # its columns: states and inputs
            opts = dict(metric.options)
            columns = [(f"{group}[{j}]", name) for group in ("states", "inputs")
                       for j, name in enumerate(opts[group])]
        if isinstance(metric.reference, str):
            columns.append(("reference", metric.reference))
        for field_name, signal in columns:
            missing = [(p, names) for p, (names, unknown) in recorded_by_point
                       if signal not in names and signal.partition(".")[0] not in unknown]
            if not missing:
                continue
            point, names = missing[0]
            where = (f"the base scenario {base_name}" if len(missing) == len(recorded_by_point)
                     else f"{_describe(config, point)} of the base scenario {base_name}")
            raise ConfigError(_missing_message(signal, names, where), file=str(config.file),
                              key=f"metric[{i}].{field_name}", value=signal)


def _check_metric_instants(config: SweepConfig, base: Any) -> None:
    """A metric ``at = "samples"`` needs a sampled component among its columns' ones."""
    periods = {c.name: c.sample_period for c in base.spec.components}
    for i, metric in enumerate(config.metrics):
        if metric.at != "samples":
            continue
        columns = [metric.signal] + ([metric.reference] if isinstance(metric.reference, str)
                                     else [])
        names = list(dict.fromkeys(c.partition(".")[0] for c in columns))
        if not any(periods.get(n) for n in names):
            base_name = pathlib.Path(str(base.file)).name
            raise ConfigError(f"at = 'samples' evaluates at the sample instants of the "
                              f"signal's or the reference's component, but "
                              f"{' and '.join(names)} {'have' if len(names) > 1 else 'has'} no "
                              f"sample_period in the base scenario {base_name}",
                              file=str(config.file), key=f"metric[{i}].at", value=metric.at)


def _missing_message(signal: str, names: frozenset[str], where: str) -> str:
    listed = sorted(names - {"time"})
    shown = ", ".join(listed[:_SHOWN]) + (", ..." if len(listed) > _SHOWN else "")
    close = closest(signal, listed)
    hint = f"; did you mean {close!r}?" if close else ""
    return (f"not a signal recorded by {where} (recorded: time, {shown}; "
            f"see recording.signals){hint}")
