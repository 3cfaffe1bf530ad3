"""Sweep files: reading and validating the TOML that describes a study.

The format is documented in ``docs/study.md``.  In short::

    name = "my_study"                 # optional (default: the file's stem)
    base = "../scenarios/x.toml"      # base scenario, relative to this file
    # runner = "pkg.module:function"  # or: a point function instead of a scenario
    combine = "product"               # "product" (default) or "zip"
    save_runs = false                 # write each point's full result (CSV)
    set = { "simulation.stop" = 5.0 } # overrides applied to every point

    [[axis]]                          # one table per axis
    key = "components.ctrl.sample_period"
    log = { start = 1e-4, stop = 1e-1, num = 13 }   # or linspace = {...} or values = [...]
                                      # (divisor_of = 25.0: snap to 25/N, N integer)
    group = "g"                       # optional: axes of one group are zipped
    name = "h"                        # optional short name, labels = [...] for values

    [derived]                         # settings that follow others
    "simulation.step" = "${components.ctrl.sample_period}"
    "components.ctrl.computation_delay" = { from = "components.ctrl.sample_period", scale = 1.0 }

    [[variant]]                       # lines of the plots (default: one, "base")
    name = "smc"
    set = { "components.ctrl.beta" = 2.0 }

    [[metric]]
    name = "max_e_last5"
    kind = "max_abs"                  # see cosim.study.metrics.METRICS
    signal = "plant.x2"
    reference = "ref.y"               # optional: column or number, e = signal - reference
    last = 5.0                        # or window = [t_a, t_b]

    [critical]                        # or several: [[critical]] tables, each with a name
    axis = "components.ctrl.sample_period"
    metric = "max_e_last5"
    below = 1e-3                      # or above = ...
    rtol = 0.02
    divisor_of = 25.0                 # optional: candidates 25/N (or quantum = q: k*q)

    [replicates]                      # optional: N runs per point, their own seeds
    count = 10
    seed_keys = ["components.noise.seed"]

    [[plot]]
    metric = "max_e_last5"            # x defaults to the critical axis
    where = { "components.ctrl.computation_delay" = 0 }   # optional row filter
    variants = ["smc"]                # optional

Every mistake raises :class:`cosim.errors.ConfigError` naming the file, the key and
the value.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.code.references import is_reference

from ..errors import ConfigError
from ..toml_errors import integer_too_long
from ..validation import Checker, Integer, Number, Text
from .metrics import AT, METRICS

__all__ = [
    "Axis", "Derived", "Variant", "MetricSpec", "Criterion", "PlotSpec", "Replicates",
    "SweepConfig",
    "read_sweep_config", "parse_sweep_config", "REFERENCE_RE",
]

#: A string override of the form ``"${dotted.key}"`` takes the value of that key.
REFERENCE_RE = re.compile(r"^\$\{([A-Za-z0-9_.\-]+)\}$")

_TOP_KEYS = ("name", "description", "base", "runner", "combine", "save_runs", "set", "axis",
             "derived", "variant", "metric", "critical", "plot", "replicates")
_METRIC_COMMON = ("name", "kind", "signal", "reference", "window", "last", "label", "unit",
                  "at")


@dataclass(frozen=True)
class Axis:
    """One swept setting: a dotted scenario key and its values (``group``: zipped axes)."""

    key: str
    values: tuple
    group: str | None = None
    name: str | None = None
    labels: tuple[str, ...] | None = None

    @property
    def title(self) -> str:
        """Short name for labels: ``name``, else the last part of the key."""
        return self.name or self.key.rsplit(".", 1)[-1]

    def label(self, value) -> str:
        """Label of one of the axis values (``labels`` if given, else the value)."""
        if self.labels is not None:
            for v, lab in zip(self.values, self.labels, strict=True):
                if v == value:
                    return lab
        return str(value)


@dataclass(frozen=True)
class Derived:
    """A setting computed from another one of the same point: ``key = scale * source``."""

    key: str
    source: str
    scale: float = 1.0


@dataclass(frozen=True)
class Variant:
    """A named set of overrides; one line per variant in the plots."""

    name: str
    overrides: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class MetricSpec:
    """Which metric of which signal, over which window.

    ``reference`` (a column name or a number) is subtracted from ``signal``;
    ``last`` selects the final ``last`` seconds; ``options`` are the kind's extra
    keyword arguments (``band``, ``target``, ``relative``, ``bound``).
    """

    name: str
    kind: str
    signal: str
    reference: str | float | None = None
    window: tuple[float | None, float | None] | None = None
    last: float | None = None
    options: tuple[tuple[str, Any], ...] = ()
    #: axis label of plots (default: from the kind and the signal, ``"IAE of q6"``)
    label: str = ""
    #: unit (default: from the kind and the signal's unit, ``"m s"`` for the IAE of m)
    unit: str | None = None
    #: ``"all"``: every recorded point (between samples too, where the communication
    #: step is finer than the sample period); ``"samples"``: only the sample instants of
    #: the sampled component of ``signal`` (else of ``reference``)
    at: str = "all"


@dataclass(frozen=True)
class Replicates:
    """Independent repetitions of every point with their own seeds (``[replicates]``).

    Replicate ``r`` sets each key of ``seed_keys`` to its own integer, the ``j``-th
    word of ``numpy.random.SeedSequence(seed, spawn_key=(r,)).generate_state(...)``:
    the same seeds at every grid point (common random numbers), independent streams
    between replicates and keys.  Summaries give per metric the mean, the standard
    deviation, the ``confidence`` interval of the mean (t distribution) and the
    ``quantiles``.
    """

    count: int
    seed_keys: tuple[str, ...]
    seed: int = 0
    quantiles: tuple[float, ...] = (0.05, 0.5, 0.95)
    confidence: float = 0.95


@dataclass(frozen=True)
class Criterion:
    """The criterion of the critical value: ``metric < below`` (or ``> above``) along ``axis``."""

    axis: str
    metric: str
    below: float | None = None
    above: float | None = None
    rtol: float = 0.02
    quantum: float | None = None
    max_runs: int = 30
    divisor_of: float | None = None
    name: str = "criterion"
    #: with replicates: the criterion holds at a point when it holds with probability
    #: >= ``probability`` (decided on the ``confidence`` interval of the proportion)
    probability: float | None = None
    confidence: float = 0.95
    #: replicates a bisection point may take (batches of ``count``) while undecided
    max_replicates: int | None = None

    @property
    def column(self) -> str:
        """Table column telling whether a run meets it: ``meets_<name>``."""
        return f"meets_{self.name}"

    def passes(self, value: float | None) -> bool:
        """Whether a metric value meets the criterion (``nan``/``None`` never does)."""
        if value is None or not math.isfinite(value):
            return False
        if self.below is not None:
            return value < self.below
        assert self.above is not None  # a criterion has a bound (checked when read)
        return value > self.above

    def describe(self) -> str:
        """``"metric < 0.001"`` style text (``"... with probability >= 0.9 (95 %
        confidence)"`` with a probability)."""
        text = (f"{self.metric} < {self.below:g}" if self.below is not None
                else f"{self.metric} > {self.above:g}")
        if self.probability is not None:
            text += (f" with probability >= {self.probability:g} "
                     f"({100 * self.confidence:g} % confidence)")
        return text


@dataclass(frozen=True)
class PlotSpec:
    """A plot of ``metric`` against axis ``x`` (log axes), one line per variant.

    ``where`` keeps only the rows whose axes have these values (axis key to value);
    ``variants`` keeps only these variants.
    """

    metric: str
    x: str
    file: str
    logy: bool = True
    title: str | None = None
    where: tuple[tuple[str, Any], ...] = ()
    variants: tuple[str, ...] | None = None


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep file."""

    name: str
    file: Path
    base: Path | None
    axes: tuple[Axis, ...]
    combine: str = "product"
    set_overrides: tuple[tuple[str, Any], ...] = ()
    derived: tuple[Derived, ...] = ()
    variants: tuple[Variant, ...] = (Variant("base"),)
    metrics: tuple[MetricSpec, ...] = ()
    criteria: tuple[Criterion, ...] = ()
    plots: tuple[PlotSpec, ...] = ()
    save_runs: bool = False
    description: str = ""
    runner: str | None = None
    replicates: Replicates | None = None
    axis_keys: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "axis_keys", tuple(a.key for a in self.axes))

    @property
    def critical(self) -> Criterion | None:
        """The first criterion (``None`` when the sweep has none)."""
        return self.criteria[0] if self.criteria else None

    def labelled_axes(self) -> tuple[Axis, ...]:
        """The axes that name a line: every axis but the 2nd, 3rd... of a zipped group
        (they move with the first of their group)."""
        seen, out = set(), []
        for a in self.axes:
            if a.group is None or a.group not in seen:
                out.append(a)
            if a.group is not None:
                seen.add(a.group)
        return tuple(out)


def read_sweep_config(path: str | Path) -> SweepConfig:
    """Read and validate a sweep file.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    SweepConfig

    Raises
    ------
    ConfigError
        The file is missing, not TOML, or a setting is invalid.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read the sweep file ({exc.strerror})", file=str(path)) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=str(path)) from None
    except ValueError as exc:    # an integer literal too long to convert
        raise ConfigError(integer_too_long(exc), file=str(path)) from None
    return parse_sweep_config(raw, path)


def _overrides(c: Checker, value: Any, key: str) -> tuple[tuple[str, Any], ...]:
    """A table of dotted overrides, as pairs."""
    return tuple((c.string(k, f"{key}.{k}", nonempty=True), v)
                 for k, v in c.table(value, key).items())


def parse_sweep_config(raw: dict, path: Path) -> SweepConfig:
    """Validate the parsed TOML ``raw`` of the sweep file ``path``.

    See :func:`read_sweep_config`.
    """
    c = Checker(str(path))
    c.keys(raw, _TOP_KEYS, "")
    if ("base" in raw) == ("runner" in raw):
        raise c.error("give exactly one of base (a scenario file, relative to the sweep file) "
                      "and runner (\"module:function\")", "base")
    base = runner = None
    if "base" in raw:
        base = (path.parent / c.string(raw["base"], "base", nonempty=True)).resolve()
        if not base.is_file():
            raise c.error(f"base scenario not found at {base}", "base", raw["base"])
    else:
        runner = c.string(raw["runner"], "runner", nonempty=True)
        if not is_reference(runner):
            raise c.error('expected "package.module:function" or "file.py:function"', "runner",
                          runner)
    combine = c.choice(raw.get("combine", "product"), "combine", ("product", "zip"))
    axes = _parse_axes(c, raw.get("axis"), combine)
    set_overrides = _overrides(c, raw.get("set", {}), "set")
    variants = _parse_variants(c, raw.get("variant"))
    derived = _parse_derived(c, raw.get("derived", {}))
    _check_references(c, axes, set_overrides, variants, derived)
    metrics = _parse_metrics(c, raw.get("metric", []))
    names = {m.name for m in metrics}
    axis_keys = [a.key for a in axes]
    criteria = _parse_criteria(c, raw.get("critical"), names, axis_keys)
    for crit in criteria:
        axis = next(a for a in axes if a.key == crit.axis)
        bad = [v for v in axis.values
               if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0]
        if bad:
            raise c.error("the critical axis must hold positive numbers (search in log)",
                          f"axis {crit.axis}", bad[0])
        partners = [a.key for a in axes if a.group is not None and a.group == axis.group
                    and a.key != axis.key]
        if partners:  # a line (fixed other axes) would hold one value, bisection none
            raise c.error("the critical axis cannot be zipped with other axes (a setting that "
                          "follows it belongs in [derived])", f"axis {crit.axis}", partners[0])
    replicates = _parse_replicates(c, raw.get("replicates"), axes)
    for i, crit in enumerate(criteria):
        where = "critical" if isinstance(raw.get("critical"), dict) else f"critical[{i}]"
        if crit.probability is not None and replicates is None:
            raise c.error("a probability needs replicates (a [replicates] table)",
                          f"{where}.probability", crit.probability)
    critical = criteria[0] if criteria else None
    plots = _parse_plots(c, raw.get("plot", []), names, axes, critical,
                         [v.name for v in variants])
    return SweepConfig(
        name=c.string(raw.get("name", path.stem), "name", nonempty=True), file=path.resolve(),
        base=base,
        axes=axes, combine=combine, set_overrides=set_overrides, derived=derived,
        variants=variants, metrics=metrics, criteria=criteria, plots=plots,
        save_runs=c.boolean(raw.get("save_runs", False), "save_runs"),
        description=str(raw.get("description", "")), runner=runner, replicates=replicates,
    )


def _parse_replicates(c: Checker, raw, axes) -> Replicates | None:
    if raw is None:
        return None
    t = c.fields(c.table(raw, "replicates"),
                 {"count": Integer(minimum=2), "seed": Integer(minimum=0),
                  "seed_keys": None, "quantiles": None, "confidence": Number(positive=True)},
                 "replicates", required=("count", "seed_keys"))
    keys = c.strings(t["seed_keys"], "replicates.seed_keys",
                     "a list of dotted scenario keys (each replicate sets them to its seeds)")
    if not keys or not all(keys):
        raise c.error("expected a non-empty list of dotted scenario keys",
                      "replicates.seed_keys", t["seed_keys"])
    clash = [k for k in keys if k in {a.key for a in axes}]
    if clash:
        raise c.error("a seed key cannot also be an axis", "replicates.seed_keys", clash[0])
    quantiles = t.get("quantiles", [0.05, 0.5, 0.95])
    if (not isinstance(quantiles, list)
            or not all(isinstance(q, (int, float)) and not isinstance(q, bool)
                       and 0 < q < 1 for q in quantiles)):
        raise c.error("expected a list of numbers in (0, 1)", "replicates.quantiles", quantiles)
    confidence = t.get("confidence", 0.95)
    if not confidence < 1:
        raise c.error("expected a number in (0, 1)", "replicates.confidence", confidence)
    return Replicates(t["count"], keys, t.get("seed", 0),
                      tuple(float(q) for q in quantiles), confidence)


def _parse_axes(c: Checker, raw, combine: str) -> tuple[Axis, ...]:
    if raw is None:
        raise c.error("missing: at least one [[axis]] table", "axis")
    if not isinstance(raw, list) or not raw:
        raise c.error("expected an array of tables ([[axis]])", "axis", raw)
    axes, seen = [], set()
    for i, item in enumerate(raw):
        where = f"axis[{i}]"
        item = c.table(item, where)
        c.keys(item, ("key", "values", "log", "linspace", "group", "name", "labels"), where)
        key = c.string(item.get("key"), f"{where}.key", nonempty=True)
        if key in seen:
            raise c.error("axis key given twice", f"{where}.key", key)
        seen.add(key)
        given = [k for k in ("values", "log", "linspace") if k in item]
        if len(given) != 1:
            raise c.error("give exactly one of values, log, linspace", where, given)
        kind = given[0]
        if kind == "values":
            values = item["values"]
            if not isinstance(values, list) or not values:
                raise c.error("expected a non-empty list", f"{where}.values", values)
            values = tuple(values)
        else:
            values = _spaced(c, item[kind], f"{where}.{kind}", log=(kind == "log"))
        group = item.get("group")
        if group is not None:
            group = c.string(group, f"{where}.group", nonempty=True)
        if combine == "zip":
            group = "__zip__"
        name = item.get("name")
        if name is not None:
            name = c.string(name, f"{where}.name", nonempty=True)
        labels = item.get("labels")
        if labels is not None:
            if (not isinstance(labels, list) or len(labels) != len(values)
                    or not all(isinstance(x, str) for x in labels)):
                raise c.error(f"expected a list of {len(values)} strings (one per value)",
                              f"{where}.labels", labels)
            labels = tuple(labels)
        axes.append(Axis(key, values, group, name, labels))
    lengths: dict[str, tuple[int, str]] = {}
    for a in axes:
        if a.group is None:
            continue
        if a.group in lengths and lengths[a.group][0] != len(a.values):
            n, other = lengths[a.group]
            name = "combine = \"zip\"" if a.group == "__zip__" else f"group {a.group!r}"
            raise c.error(f"zipped axes must have the same length ({name}: {other} has {n} values)",
                          f"axis {a.key}", len(a.values))
        lengths.setdefault(a.group, (len(a.values), a.key))
    return tuple(axes)


def _spaced(c: Checker, raw, key: str, log: bool) -> tuple[float, ...]:
    t = c.fields(c.table(raw, key), {"start": Number(positive=log), "stop": Number(positive=log),
                                     "num": Integer(minimum=1),
                                     "divisor_of": Number(positive=True)}, key)
    for k in ("start", "stop", "num"):
        if k not in t:
            raise c.error("missing (start, stop and num are required)", f"{key}.{k}")
    start, stop, num = t["start"], t["stop"], t["num"]
    if log:
        vals = np.logspace(math.log10(start), math.log10(stop), num)
        vals[0], vals[-1] = start, stop  # exact end points
    else:
        vals = np.linspace(start, stop, num)
    if "divisor_of" in t:
        # snap to the nearest D / N (N integer) so that each value divides D exactly
        d = t["divisor_of"]
        if np.any(vals <= 0) or np.any(vals > d):
            raise c.error("snapping to divisors needs values in (0, divisor_of]",
                          f"{key}.divisor_of", d)
        vals = np.array([d / max(1, round(d / v)) for v in vals])
        if len(set(vals.tolist())) < len(vals):
            raise c.error("values collide after snapping to divisors (fewer points or a wider "
                          "range needed)", f"{key}.divisor_of", d)
    # rounded to 12 significant digits, so that 1e-4 ... 1e-1 grids are the decimal
    # numbers a user would type (and 25/N divides 25 to 1e-12)
    return tuple(float(f"{v:.12g}") for v in vals)


def _parse_variants(c: Checker, raw) -> tuple[Variant, ...]:
    if raw is None:
        return (Variant("base"),)
    if not isinstance(raw, list) or not raw:
        raise c.error("expected an array of tables ([[variant]])", "variant", raw)
    out, names = [], set()
    for i, item in enumerate(raw):
        where = f"variant[{i}]"
        item = c.table(item, where)
        c.keys(item, ("name", "set"), where)
        name = c.string(item.get("name"), f"{where}.name", nonempty=True)
        if name in names:
            raise c.error("variant name given twice", f"{where}.name", name)
        names.add(name)
        out.append(Variant(name, _overrides(c, item.get("set", {}), f"{where}.set")))
    return tuple(out)


def _parse_derived(c: Checker, raw) -> tuple[Derived, ...]:
    out = []
    for key, value in c.table(raw, "derived").items():
        where = f"derived.{key}"
        if isinstance(value, str):
            m = REFERENCE_RE.match(value)
            if not m:
                raise c.error('expected "${dotted.key}" or {from = "dotted.key", scale = 1.0}',
                              where, value)
            out.append(Derived(key, m.group(1)))
        elif isinstance(value, dict):
            c.keys(value, ("from", "scale"), where)
            source = c.string(value.get("from"), f"{where}.from", nonempty=True)
            out.append(Derived(key, source, c.number(value.get("scale", 1.0), f"{where}.scale")))
        else:
            raise c.error('expected "${dotted.key}" or {from = "dotted.key", scale = 1.0}',
                          where, value)
    return tuple(out)


def _check_references(c: Checker, axes, set_overrides, variants, derived) -> None:
    """Every ``${key}`` must name an axis, a ``set`` key or a key every variant sets."""
    known = {a.key for a in axes} | {k for k, v in set_overrides if not _is_ref(v)}
    common = None
    for v in variants:
        keys = {k for k, val in v.overrides if not _is_ref(val)}
        common = keys if common is None else common & keys
    known |= common or set()
    for d in derived:
        if d.source not in known:
            raise c.error("refers to a key that is neither an axis, a [set] key nor set by every "
                          "variant", f"derived.{d.key}", d.source)
        if d.key in {a.key for a in axes}:
            raise c.error("a derived setting cannot also be an axis", f"derived.{d.key}", d.source)
    for where, pairs in [("set", set_overrides)] + [(f"variant {v.name!r} set", v.overrides)
                                                    for v in variants]:
        for k, val in pairs:
            ref = REFERENCE_RE.match(val) if _is_ref(val) else None
            if ref is not None and ref.group(1) not in known:
                raise c.error("refers to a key that is neither an axis, a [set] key nor set by "
                              "every variant", f"{where}.{k}", val)


def _is_ref(value) -> bool:
    return isinstance(value, str) and REFERENCE_RE.match(value) is not None


def _parse_metrics(c: Checker, raw) -> tuple[MetricSpec, ...]:
    if not isinstance(raw, list):
        raise c.error("expected an array of tables ([[metric]])", "metric", raw)
    out, names = [], set()
    for i, item in enumerate(raw):
        where = f"metric[{i}]"
        item = c.table(item, where)
        kind = c.string(item.get("kind"), f"{where}.kind", nonempty=True)
        if kind not in METRICS:
            raise c.error(f"unknown metric kind (expected one of {', '.join(METRICS)})",
                          f"{where}.kind", kind)
        extra = tuple(METRICS[kind][1])
        c.keys(item, _METRIC_COMMON + extra, where)
        name = c.string(item.get("name"), f"{where}.name", nonempty=True)
        if name in names:
            raise c.error("metric name given twice", f"{where}.name", name)
        names.add(name)
        quadratic: tuple[tuple[str, Any], ...] = ()
        if kind == "quadratic_cost":
            quadratic = _quadratic_options(c, item, where)
            signal = dict(quadratic)["states"][0]   # the first state names the metric
        else:
            signal = c.string(item.get("signal"), f"{where}.signal", nonempty=True)
        reference = item.get("reference")
        if reference is not None and not isinstance(reference, str):
            reference = c.number(reference, f"{where}.reference")
        window = item.get("window")
        if window is not None:
            if kind == "divergence_time":
                raise c.error("divergence_time takes no window", f"{where}.window", window)
            if not isinstance(window, list) or len(window) != 2:
                raise c.error("expected [t_a, t_b]", f"{where}.window", window)
            window = tuple(c.number(w, f"{where}.window") for w in window)
            if window[1] <= window[0]:
                raise c.error("window end must be after its start", f"{where}.window", list(window))
        last = item.get("last")
        if last is not None:
            if window is not None:
                raise c.error("give window or last, not both", f"{where}.last", last)
            last = c.number(last, f"{where}.last", positive=True)
        options = quadratic or tuple((k, item[k]) for k in METRICS[kind][1] if k in item)
        if kind == "settling_time" and "band" not in item:
            raise c.error("settling_time needs band", f"{where}.band")
        for k, v in () if quadratic else options:
            if k == "relative":
                c.boolean(v, f"{where}.{k}")
            else:
                c.number(v, f"{where}.{k}", positive=(k in ("band", "bound")))
        label = c.string(item["label"], f"{where}.label", nonempty=True) if "label" in item else ""
        unit = c.string(item["unit"], f"{where}.unit", nonempty=True) if "unit" in item else None
        at = c.choice(item.get("at", "all"), f"{where}.at", AT)
        if at != "all" and kind == "divergence_time":
            raise c.error("divergence_time is evaluated at every recorded point", f"{where}.at",
                          at)
        out.append(MetricSpec(name, kind, signal, reference, window, last, options, label,
                              unit, at))
    return tuple(out)


def _weights(c: Checker, value: Any, key: str, names: tuple[str, ...]) -> tuple:
    """A weight of ``quadratic_cost``: an ``n x n`` matrix (rows: lists of numbers) or a
    list of ``n`` numbers (the diagonal), one row and column per signal of ``names``."""
    n = len(names)
    expected = (f"a {n} x {n} matrix (a list of {n} rows of {n} numbers) or a list of {n} "
                f"numbers (its diagonal), one per signal of {', '.join(names)}")
    if not isinstance(value, list) or len(value) != n:
        raise c.error(f"expected {expected}", key, value)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        rows = [[float(v) if i == j else 0.0 for j in range(n)] for i, v in enumerate(value)]
    elif all(isinstance(r, list) and len(r) == n for r in value):
        rows = [[c.number(v, key) for v in r] for r in value]
    else:
        raise c.error(f"expected {expected}", key, value)
    m = np.array(rows, dtype=float)
    if not all(math.isfinite(v) for v in m.ravel()):
        raise c.error("expected finite numbers", key, value)
    if not np.allclose(m, m.T):
        raise c.error("expected a symmetric matrix", key, value)
    if np.min(np.linalg.eigvalsh(m)) < -1e-12 * max(1.0, float(np.abs(m).max())):
        raise c.error("expected a positive semi-definite matrix (a cost that cannot be "
                      "negative)", key, value)
    return tuple(tuple(r) for r in rows)


def _quadratic_options(c: Checker, item: dict, where: str) -> tuple[tuple[str, Any], ...]:
    """``states``, ``inputs``, ``Q``, ``R``, ``input_rule`` of a ``quadratic_cost``."""
    for k in ("signal", "reference"):
        if k in item:
            raise c.error("quadratic_cost takes states (and inputs) instead of signal and "
                          "reference", f"{where}.{k}", item[k])
    if "states" not in item:
        raise c.error("quadratic_cost needs states (the recorded columns of x)",
                      f"{where}.states")
    states = c.strings(item["states"], f"{where}.states", "a non-empty list of column names")
    inputs = c.strings(item.get("inputs", []), f"{where}.inputs", "a list of column names")
    if not states or not all(states):
        raise c.error("expected a non-empty list of column names", f"{where}.states",
                      item["states"])
    if "Q" not in item:
        raise c.error("quadratic_cost needs Q (the weight of the states)", f"{where}.Q")
    Q = _weights(c, item["Q"], f"{where}.Q", states)
    if inputs and "R" not in item:
        raise c.error("quadratic_cost with inputs needs R (their weight)", f"{where}.R")
    if "R" in item and not inputs:
        raise c.error("R weights the inputs: give inputs too", f"{where}.R", item["R"])
    R = _weights(c, item["R"], f"{where}.R", inputs) if inputs else ()
    rule = c.choice(item.get("input_rule", "hold"), f"{where}.input_rule",
                    ("hold", "trapezoid"))
    return (("states", states), ("inputs", inputs), ("Q", Q), ("R", R), ("input_rule", rule))


def _parse_criteria(c: Checker, raw, metric_names: set, axis_keys: list) -> tuple[Criterion, ...]:
    if raw is None:
        return ()
    if isinstance(raw, dict):
        return (_parse_critical(c, raw, "critical", metric_names, axis_keys, named=False),)
    if not isinstance(raw, list) or not raw:
        raise c.error("expected a table [critical] or an array of tables [[critical]]",
                      "critical", raw)
    out = [_parse_critical(c, t, f"critical[{i}]", metric_names, axis_keys, named=len(raw) > 1)
           for i, t in enumerate(raw)]
    names = [cr.name for cr in out]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise c.error("criterion name given twice", f"critical[{i}].name", n)
    return tuple(out)


_CRITICAL_FIELDS = {"name": Text(nonempty=True), "axis": Text(nonempty=True),
                   "metric": Text(nonempty=True), "below": Number(), "above": Number(),
                   "rtol": Number(positive=True), "quantum": Number(positive=True),
                   "max_runs": Integer(minimum=0), "divisor_of": Number(positive=True),
                   "probability": Number(positive=True), "confidence": Number(positive=True),
                   "max_replicates": Integer(minimum=1)}


def _parse_critical(c: Checker, raw, where: str, metric_names: set, axis_keys: list,
                    named: bool) -> Criterion:
    t = c.fields(c.table(raw, where), _CRITICAL_FIELDS, where)
    if named and "name" not in t:
        raise c.error("several criteria: each needs a name", f"{where}.name")
    name = t.get("name", "criterion")
    if not re.match(r"^[A-Za-z0-9_]+$", name):
        raise c.error("expected letters, digits and _ (it names a table column)",
                      f"{where}.name", name)
    axis = t.get("axis", axis_keys[0])
    if axis not in axis_keys:
        raise c.error(f"not an axis of the sweep (axes: {', '.join(axis_keys)})", f"{where}.axis",
                      axis)
    metric = c.string(t.get("metric"), f"{where}.metric", nonempty=True)
    if metric not in metric_names:
        raise c.error(f"not a metric of the sweep (metrics: {', '.join(sorted(metric_names))})",
                      f"{where}.metric", metric)
    if ("below" in t) == ("above" in t):
        raise c.error("give exactly one of below, above", where)
    if "quantum" in t and "divisor_of" in t:
        raise c.error("give quantum or divisor_of, not both", f"{where}.divisor_of",
                      t["divisor_of"])
    for k in ("probability", "confidence"):
        if k in t and not t[k] < 1:
            raise c.error("expected a number in (0, 1)", f"{where}.{k}", t[k])
    return Criterion(axis, metric, t.get("below"), t.get("above"), rtol=t.get("rtol", 0.02),
                     quantum=t.get("quantum"), max_runs=t.get("max_runs", 30),
                     divisor_of=t.get("divisor_of"), name=name,
                     probability=t.get("probability"), confidence=t.get("confidence", 0.95),
                     max_replicates=t.get("max_replicates"))


def _parse_plots(c: Checker, raw, metric_names, axes, critical,
                 variant_names) -> tuple[PlotSpec, ...]:
    axis_keys = [a.key for a in axes]
    if not isinstance(raw, list):
        raise c.error("expected an array of tables ([[plot]])", "plot", raw)
    out = []
    for i, item in enumerate(raw):
        where = f"plot[{i}]"
        item = c.table(item, where)
        c.keys(item, ("metric", "x", "file", "logy", "title", "where", "variants"), where)
        metric = c.string(item.get("metric"), f"{where}.metric", nonempty=True)
        if metric not in metric_names:
            raise c.error(f"not a metric of the sweep (metrics: {', '.join(sorted(metric_names))})",
                          f"{where}.metric", metric)
        x = item.get("x", critical.axis if critical else axis_keys[0])
        if x not in axis_keys:
            raise c.error(f"not an axis of the sweep (axes: {', '.join(axis_keys)})",
                          f"{where}.x", x)
        file = c.string(item.get("file", f"{metric}.png"), f"{where}.file", nonempty=True)
        if Path(file).name != file or Path(file).suffix.lower() not in (".png", ".pdf", ".svg"):
            raise c.error("expected a file name ending in .png, .pdf or .svg", f"{where}.file",
                          file)
        title = item.get("title")
        filt = c.table(item.get("where", {}), f"{where}.where")
        for k, v in filt.items():
            axis = next((a for a in axes if a.key == k), None)
            if axis is None:
                raise c.error(f"not an axis of the sweep (axes: {', '.join(axis_keys)})",
                              f"{where}.where.{k}", k)
            if v not in axis.values:
                raise c.error(f"not a value of axis {k}", f"{where}.where.{k}", v)
        sel = item.get("variants")
        if sel is not None:
            if not isinstance(sel, list) or not all(isinstance(v, str) and v in variant_names
                                                    for v in sel):
                raise c.error(f"expected a list of variant names ({', '.join(variant_names)})",
                              f"{where}.variants", sel)
            sel = tuple(sel)
        out.append(PlotSpec(metric, x, file, c.boolean(item.get("logy", True), f"{where}.logy"),
                            None if title is None else c.string(title, f"{where}.title",
                                                                nonempty=True),
                            tuple(filt.items()), sel))
    return tuple(out)
