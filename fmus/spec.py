"""Read and check a plant's single source of truth, ``variables.toml``.

A model folder (``fmus/<Model>/`` or a test model folder) holds ``variables.toml`` and
the C sources of the neutral model API (``model.c``; see ``fmus/README.md``).  This
module turns ``variables.toml`` into a :class:`ModelSpec`; :mod:`fmus.codegen` turns a
spec into the model description and the C variable table.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
import tomllib
import uuid
from pathlib import Path

from .errors import ConfigError

__all__ = ["Variable", "ModelSpec", "load_spec", "SOLVER_DEFAULTS", "FMI3_ONLY_TYPES",
           "NUMERIC_TYPES", "TEXT_CAPACITY"]

#: Solver parameters added to every model that does not declare them.
SOLVER_DEFAULTS = {"rel_tol": 1e-8, "abs_tol": 1e-10, "max_step": 0.01}
_SOLVER_DOC = {
    "rel_tol": ("1", "Relative error tolerance of the embedded Dormand-Prince 5(4) solver "
                    "(Co-Simulation)"),
    "abs_tol": ("1", "Absolute error tolerance of the embedded solver, in the units of each "
                     "state (Co-Simulation)"),
    "max_step": ("s", "Largest internal step of the embedded solver (Co-Simulation)"),
}

_CAUSALITIES = ("parameter", "input", "output", "local", "independent", "structuralParameter")
_VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Float32", "Int8", "UInt8",
          "Int16", "UInt16", "UInt32", "Int64", "UInt64", "Binary")
#: types of FMI 3.0 only (a model using one builds for FMI 3.0 only)
FMI3_ONLY_TYPES = ("Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64", "UInt64",
                   "Binary")
#: the numeric types (they take min/max and, in FMI 3.0, dimensions)
NUMERIC_TYPES = ("Real", "Integer", "Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32",
                 "Int64", "UInt64")
#: capacity of the C buffer of a String (bytes, with the terminating NUL) or a Binary
TEXT_CAPACITY = 256
_INT_RANGE = {"Integer": (-2 ** 31, 2 ** 31 - 1), "Enumeration": (-2 ** 31, 2 ** 31 - 1), "Int8": (-2 ** 7, 2 ** 7 - 1),
              "UInt8": (0, 2 ** 8 - 1), "Int16": (-2 ** 15, 2 ** 15 - 1),
              "UInt16": (0, 2 ** 16 - 1), "UInt32": (0, 2 ** 32 - 1),
              "Int64": (-2 ** 63, 2 ** 63 - 1), "UInt64": (0, 2 ** 64 - 1)}
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\[\]()]*$")
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto "
    "if inline int long register restrict return short signed sizeof static struct switch "
    "typedef union unsigned void volatile while".split())
#: The keys of ``[model]``.
_MODEL_KEYS = ("name", "description", "start_time", "stop_time", "step_size",
               "can_interpolate_inputs", "pass_non_finite_outputs", "has_event_mode",
               "might_return_early", "refuse_event_mode")
_KEYS = frozenset({"name", "vr", "causality", "variability", "type", "unit", "start", "min",
                   "max", "nominal", "description", "state", "derivative_of",
                   "event_indicator", "dependencies", "dimensions", "declared_type"})


@dataclasses.dataclass(frozen=True)
class Variable:
    """One model variable.

    Attributes
    ----------
    name : str
        Name in the model description (``der(x1)`` allowed).
    vr : int
        Value reference (unique, >= 0; 0 is the independent variable ``time``).
    causality, variability : str
        FMI causality and variability.
    type : str
        ``Real``, ``Integer``, ``Boolean``, ``String`` (FMI 3: ``Float64``, ``Int32``,
        ``Boolean``, ``String``), or one of the FMI 3.0 only types ``Float32``, ``Int8``,
        ``UInt8``, ``Int16``, ``UInt16``, ``UInt32``, ``Int64``, ``UInt64``, ``Binary``.
    unit : str
        Unit name (declared in ``[units]``), ``""`` for none.
    start : float, str, tuple of float or None
        Start value (required for parameters and inputs, forbidden for calculated ones):
        a number, a string (String; Binary: hexadecimal digits), or for an array the
        tuple of its elements in row-major order.
    min, max : float or None
        Bounds; the binary rejects values outside them on set.
    description : str
        What the variable is.
    state : bool
        A continuous state (its derivative names it in ``derivative_of``).
    derivative_of : str or None
        Name of the state this variable is the derivative of.
    event_indicator : bool
        An event indicator (a sign change is a state event).
    nominal : float or None
        Nominal value of a state.
    dependencies : tuple of str or None
        For an output: the states and inputs it depends on (``()`` none; ``None``
        undeclared, i.e. all; a state output defaults to its own state).
    dimensions : tuple of int
        FMI 3.0 array variables (numeric types): the sizes, ``()`` for a scalar (a size
        given by a structural parameter is that parameter's start value).
    size_parameters : tuple of (str or None)
        For each dimension, the structural parameter that sets it (the model
        description's ``<Dimension valueReference=...>``), None for a fixed size.
    declared_type : str or None
        An Enumeration's type, a name of ``[enumerations]`` (the model description's
        TypeDefinitions; the variable's ``declaredType``); None for other types.
    """

    name: str
    vr: int
    causality: str
    variability: str
    type: str
    unit: str
    start: float | str | tuple | None
    min: float | None
    max: float | None
    description: str
    state: bool = False
    derivative_of: str | None = None
    event_indicator: bool = False
    nominal: float | None = None
    dependencies: tuple[str, ...] | None = None
    dimensions: tuple[int, ...] = ()
    declared_type: str | None = None
    size_parameters: tuple[str | None, ...] = ()

    @property
    def count(self) -> int:
        """Number of elements (1 for a scalar)."""
        return math.prod(self.dimensions) if self.dimensions else 1

    @property
    def cname(self) -> str:
        """The C identifier of the variable's field (``der(x1)`` -> ``der_x1``)."""
        return re.sub(r"\W+", "_", self.name).strip("_")


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """A model: its name, description, units, variables (sorted by value reference).

    Attributes
    ----------
    name : str
        Model name and model identifier (the binary's file name).
    description : str
        One-line description.
    variables : tuple of Variable
        Sorted by value reference.
    units : dict of str to dict of str to int
        Unit name to SI base-unit exponents.
    default_experiment : dict
        ``start_time``, ``stop_time``, ``step_size`` (those given).
    source : pathlib.Path
        The ``variables.toml`` read.
    token : str
        Instantiation token / GUID, a hash of ``variables.toml``.
    can_interpolate_inputs : bool
        ``[model] can_interpolate_inputs``: the FMI 2.0 Co-Simulation FMU declares
        ``canInterpolateInputs`` and accepts first input derivatives
        (``fmi2SetRealInputDerivatives``); default false.
    has_event_mode : bool
        ``[model] has_event_mode``: the FMI 3.0 Co-Simulation FMU declares
        ``hasEventMode``: instantiated with ``eventModeUsed``, its ``fmi3DoStep`` leaves
        events to the importer's Event Mode (``eventHandlingNeeded``); default false.
    might_return_early : bool
        ``[model] might_return_early`` (with ``has_event_mode``): it declares
        ``mightReturnEarlyFromDoStep`` and, with ``earlyReturnAllowed``, returns from
        ``fmi3DoStep`` at each event (``earlyReturn``, ``lastSuccessfulTime``); default
        false.
    refuse_event_mode : bool
        ``[model] refuse_event_mode`` (with ``has_event_mode``): ``hasEventMode`` is
        declared, yet ``fmi3InstantiateCoSimulation`` with ``eventModeUsed`` returns NULL,
        as some third-party FMUs do (a test model of the importer's fallback); default
        false.
    pass_non_finite_outputs : bool
        ``[model] pass_non_finite_outputs``: the getters return NaN/inf outputs with OK
        (as a third-party FMU may; for test models of the importer's checks); default
        false: a non-finite value is returned with Discard.
    enumerations : dict of str to tuple of (str, int)
        ``[enumerations]``: each Enumeration type's items (name, value), in file order.
    """

    name: str
    description: str
    variables: tuple[Variable, ...]
    units: dict
    default_experiment: dict
    source: Path
    token: str
    can_interpolate_inputs: bool = False
    pass_non_finite_outputs: bool = False
    has_event_mode: bool = False
    might_return_early: bool = False
    refuse_event_mode: bool = False
    enumerations: dict = dataclasses.field(default_factory=dict)

    @property
    def states(self) -> list[Variable]:
        """Continuous states in the order of their derivatives."""
        by_name = {v.name: v for v in self.variables}
        return [by_name[d.derivative_of] for d in self.variables if d.derivative_of]

    @property
    def derivatives(self) -> list[Variable]:
        """Derivative variables, in value-reference order."""
        return [v for v in self.variables if v.derivative_of]

    @property
    def event_indicators(self) -> list[Variable]:
        """Event indicator variables, in value-reference order."""
        return [v for v in self.variables if v.event_indicator]

    def by_name(self, name: str) -> Variable:
        """Return the variable called ``name`` (KeyError if none)."""
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)


def _err(path: Path, key: str, message: str, value: object = ...) -> ConfigError:
    return ConfigError(message, file=str(path), key=key, value=value)


def _number(path: Path, key: str, value: object, kind: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(path, key, f"expected a number ({kind})", value)
    if isinstance(value, float) and math.isnan(value):
        raise _err(path, key, "expected a number, not NaN", value)
    return value


def _given_number(path: Path, key: str, value: object, kind: str) -> float:
    """:func:`_number` of a value that must be given."""
    number = _number(path, key, value, kind)
    if number is None:
        raise _err(path, key, f"expected a number ({kind})", value)
    return number


def _variable(path: Path, i: int, raw: dict, enumerations: dict,
              structural: dict[str, int]) -> Variable:
    key = f"variable[{i}]"
    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise _err(path, f"{key}.{unknown[0]}", f"unknown key; expected one of {sorted(_KEYS)}")
    name = raw.get("name")
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise _err(path, f"{key}.name", "expected a name like x1 or der(x1)", name)
    key = f"variable[{i}] ({name})"
    vr = raw.get("vr")
    if isinstance(vr, bool) or not isinstance(vr, int) or vr < 1 or vr > 100000:
        raise _err(path, f"{key}.vr", "expected an integer value reference in 1..100000", vr)
    vtype = raw.get("type", "Real")
    if vtype not in _TYPES:
        raise _err(path, f"{key}.type", f"expected one of {_TYPES}", vtype)
    causality = raw.get("causality", "local")
    if causality not in _CAUSALITIES or causality == "independent":
        raise _err(path, f"{key}.causality", "expected parameter, input, output or local "
                   "(or structuralParameter, an FMI 3.0 array size)", causality)
    if causality == "structuralParameter" and vtype != "UInt64":
        raise _err(path, f"{key}.type", "a structuralParameter (an array size) is a UInt64",
                   vtype)
    default_var = ("fixed" if causality in ("parameter", "structuralParameter")
                   else "continuous" if vtype in ("Real", "Float32") else "discrete")
    variability = raw.get("variability", default_var)
    if variability not in _VARIABILITIES:
        raise _err(path, f"{key}.variability", f"expected one of {_VARIABILITIES}", variability)
    if causality in ("parameter", "structuralParameter") and variability not in (
            "fixed", "tunable"):
        raise _err(path, f"{key}.variability", "a parameter is fixed or tunable", variability)
    if vtype not in ("Real", "Float32") and variability == "continuous":
        raise _err(path, f"{key}.variability", f"a {vtype} cannot be continuous", variability)
    dims, size_parameters = _dimensions(path, key, raw.get("dimensions"), vtype, structural)
    declared = _declared_type(path, key, raw.get("declared_type"), vtype, enumerations)
    start = _start(path, f"{key}.start", raw.get("start"), vtype, dims)
    needs_start = causality in ("parameter", "structuralParameter", "input")
    if needs_start and start is None:
        raise _err(path, f"{key}.start", f"a {causality} needs a start value")
    if not needs_start and start is not None:
        raise _err(path, f"{key}.start", f"a calculated {causality} has no start value", start)
    vmin = _number(path, f"{key}.min", raw.get("min"), "lower bound")
    vmax = _number(path, f"{key}.max", raw.get("max"), "upper bound")
    if declared is not None:
        values = [value for _, value in enumerations[declared]]
        vmin = min(values) if vmin is None else vmin
        vmax = max(values) if vmax is None else vmax
        if start is not None and start not in values:
            raise _err(path, f"{key}.start", f"expected the value of an item of {declared} "
                       f"({', '.join(f'{n} = {x}' for n, x in enumerations[declared])})",
                       start)
    elif (vmin is not None or vmax is not None) and vtype not in NUMERIC_TYPES:
        raise _err(path, f"{key}.min", f"a {vtype} has no bounds")
    for x in (start if isinstance(start, tuple) else (start,)):
        if isinstance(x, (int, float)) and ((vmin is not None and x < vmin)
                                            or (vmax is not None and x > vmax)):
            raise _err(path, f"{key}.start", f"start value outside [{vmin}, {vmax}]", start)
    if vtype == "Boolean" and start is not None:
        start = 1.0 if start else 0.0
    description = raw.get("description")
    if not isinstance(description, str) or not description.strip():
        raise _err(path, f"{key}.description", "every variable needs a description", description)
    unit = raw.get("unit", "")
    if not isinstance(unit, str):
        raise _err(path, f"{key}.unit", "expected a unit name", unit)
    state = bool(raw.get("state", False))
    derivative_of = raw.get("derivative_of")
    event_indicator = bool(raw.get("event_indicator", False))
    if (state or derivative_of or event_indicator) and (
            vtype != "Real" or variability != "continuous" or (dims and event_indicator)
            or causality not in ("output", "local")):
        raise _err(path, key, "states, derivatives and event indicators are continuous Real "
                   "outputs or locals (event indicators scalars)")
    return Variable(name=name, vr=vr, causality=causality, variability=variability, type=vtype,
                    unit=unit, start=start, min=vmin, max=vmax, description=description.strip(),
                    state=state, derivative_of=derivative_of, event_indicator=event_indicator,
                    nominal=_number(path, f"{key}.nominal", raw.get("nominal"), "nominal"),
                    dependencies=_dependencies(path, key, raw, causality, state, name),
                    dimensions=dims, declared_type=declared, size_parameters=size_parameters)


def _declared_type(path: Path, key: str, raw: object, vtype: str,
                   enumerations: dict) -> str | None:
    """The Enumeration type of an Enumeration variable (None for other types)."""
    if vtype != "Enumeration":
        if raw is not None:
            raise _err(path, f"{key}.declared_type", "only an Enumeration has a declared_type",
                       raw)
        return None
    if raw not in enumerations:
        raise _err(path, f"{key}.declared_type", f"an Enumeration needs the name of a type of "
                   f"[enumerations] ({', '.join(enumerations) or 'none declared'})", raw)
    return str(raw)


def _enumerations(path: Path, raw: object) -> dict:
    """``[enumerations]``: type name -> its items, a list of names (values 1, 2, ...) or
    a table of name = integer value."""
    if not isinstance(raw, dict):
        raise _err(path, "enumerations", "expected a table of type name = [item names]", raw)
    out = {}
    for tname, items in raw.items():
        key = f"enumerations.{tname}"
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_.]*$", tname):
            raise _err(path, key, "expected a type name like Mode", tname)
        if isinstance(items, list):
            items = {n: k + 1 for k, n in enumerate(items)} if all(
                isinstance(n, str) for n in items) else None
        if not isinstance(items, dict) or not items or not all(
                isinstance(n, str) and re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", n)
                and isinstance(x, int) and not isinstance(x, bool) and abs(x) < 2 ** 31
                for n, x in items.items()):
            raise _err(path, key, "expected a list of item names (values 1, 2, ...) or a "
                       "table of item name = integer value", raw[tname])
        if len(set(items.values())) != len(items):
            raise _err(path, key, "two items have the same value", raw[tname])
        out[tname] = tuple(items.items())
    return out


def _dimensions(path: Path, key: str, raw: object, vtype: str,
                structural: dict[str, int]) -> tuple[tuple[int, ...], tuple[str | None, ...]]:
    """The sizes and, per dimension, the structural parameter naming it (None: fixed).
    A size given by a structural parameter is its start value (the C storage's size)."""
    if raw is None:
        return (), ()
    if (not isinstance(raw, list) or not raw or not all(
            (isinstance(d, int) and not isinstance(d, bool) and 1 <= d <= 10000)
            or (isinstance(d, str) and d in structural) for d in raw)):
        raise _err(path, f"{key}.dimensions", "expected a list of sizes in 1..10000 or "
                   f"names of structural parameters ({', '.join(structural) or 'none'})", raw)
    if vtype not in NUMERIC_TYPES:
        raise _err(path, f"{key}.dimensions", f"a {vtype} cannot be an array (numeric types "
                   f"only)", raw)
    return (tuple(structural[d] if isinstance(d, str) else d for d in raw),
            tuple(d if isinstance(d, str) else None for d in raw))


def _structural_sizes(path: Path, raw_vars: list) -> dict[str, int]:
    """The structural parameters (name -> start value, an array size in 1..10000)."""
    out = {}
    for raw in raw_vars:
        if isinstance(raw, dict) and raw.get("causality") == "structuralParameter":
            start = raw.get("start")
            if isinstance(start, bool) or not isinstance(start, int) or not 1 <= start <= 10000:
                raise _err(path, f"variable {raw.get('name')}.start", "a structuralParameter "
                           "needs a start value in 1..10000 (an array size)", start)
            out[str(raw.get("name"))] = start
    return out


def _start(path: Path, key: str, raw: object, vtype: str,
           dims: tuple[int, ...]) -> float | str | tuple | None:
    """The start value: a number, a string (String, Binary) or, for an array, a tuple."""
    if raw is None:
        return None
    if dims:
        size = math.prod(dims)
        if not isinstance(raw, list) or len(raw) != size:
            raise _err(path, key, f"expected a list of {size} numbers (row-major)", raw)
        return tuple(_scalar_start(path, key, x, vtype) for x in raw)
    return _scalar_start(path, key, raw, vtype)


def _scalar_start(path: Path, key: str, raw: object, vtype: str) -> float | str:
    if vtype in ("String", "Binary"):
        if not isinstance(raw, str):
            raise _err(path, key, f"expected a string ({vtype})", raw)
        if vtype == "Binary":
            try:
                data = bytes.fromhex(raw)
            except ValueError:
                raise _err(path, key, "expected hexadecimal digits (Binary)", raw) from None
            if len(data) > TEXT_CAPACITY:
                raise _err(path, key, f"at most {TEXT_CAPACITY} bytes", raw)
        elif len(raw.encode("utf-8")) >= TEXT_CAPACITY:
            raise _err(path, key, f"at most {TEXT_CAPACITY - 1} bytes (UTF-8)", raw)
        return raw
    value = _given_number(path, key, raw, "start value")
    if vtype in _INT_RANGE:
        lo, hi = _INT_RANGE[vtype]
        if not float(value).is_integer() or not lo <= value <= hi:
            raise _err(path, key, f"expected an integer in [{lo}, {hi}] ({vtype})", raw)
        if abs(value) > 2 ** 53:  # the C table holds start values as doubles
            raise _err(path, key, "a start value beyond 2**53 in magnitude is not supported",
                       raw)
        return int(value)
    return value


def _dependencies(path: Path, key: str, raw: dict, causality: str, state: bool,
                  name: str) -> tuple[str, ...] | None:
    deps = raw.get("dependencies")
    if deps is None:
        return (name,) if state else None
    if causality != "output":
        raise _err(path, f"{key}.dependencies", "only outputs declare dependencies", deps)
    if not isinstance(deps, list) or not all(isinstance(d, str) for d in deps):
        raise _err(path, f"{key}.dependencies", "expected a list of state or input names", deps)
    return tuple(deps)


def _solver_variables(path: Path, solver: dict, taken: set[int]) -> list[Variable]:
    unknown = sorted(set(solver) - set(SOLVER_DEFAULTS) - {"first_vr"})
    if unknown:
        raise _err(path, f"solver.{unknown[0]}",
                   f"unknown key; expected {sorted(SOLVER_DEFAULTS)} or first_vr")
    vr = solver.get("first_vr", max(taken | {0}) + 1)
    out = []
    for name, default in SOLVER_DEFAULTS.items():
        value = _given_number(path, f"solver.{name}", solver.get(name, default),
                              "solver setting")
        if not value > 0:
            raise _err(path, f"solver.{name}", "expected a value > 0", value)
        if vr in taken:
            raise _err(path, "solver.first_vr", f"value reference {vr} is already used", vr)
        unit, doc = _SOLVER_DOC[name]
        out.append(Variable(name=name, vr=vr, causality="parameter", variability="fixed",
                            type="Real", unit=unit, start=float(value), min=None, max=None,
                            description=doc))
        vr += 1
    return out


def _check_model(path: Path, name: str, variables: list[Variable], units: dict) -> None:
    seen_vr: dict[int, str] = {}
    seen_c: dict[str, str] = {}
    for v in variables:
        if v.vr in seen_vr:
            raise _err(path, f"variable {v.name}.vr",
                       f"value reference already used by {seen_vr[v.vr]}", v.vr)
        seen_vr[v.vr] = v.name
        if v.cname in seen_c or v.cname in _C_KEYWORDS or v.cname == "time" and v.vr != 0:
            raise _err(path, f"variable {v.name}.name",
                       f"C field name {v.cname!r} clashes with {seen_c.get(v.cname, 'C')}")
        seen_c[v.cname] = v.name
        if v.unit and v.unit not in units:
            raise _err(path, f"variable {v.name}.unit", "unit not declared in [units]", v.unit)
    names = {v.name: v for v in variables}
    derivative_of: dict[str, str] = {}
    for v in variables:
        if v.derivative_of:
            target = names.get(v.derivative_of)
            if target is None or not target.state:
                raise _err(path, f"variable {v.name}.derivative_of",
                           "expected the name of a variable with state = true", v.derivative_of)
            if v.dimensions != target.dimensions:
                raise _err(path, f"variable {v.name}.dimensions",
                           f"a derivative has the dimensions of its state "
                           f"{list(target.dimensions)}", list(v.dimensions))
            if v.derivative_of in derivative_of:
                raise _err(path, f"variable {v.name}.derivative_of",
                           f"state already has derivative {derivative_of[v.derivative_of]}",
                           v.derivative_of)
            derivative_of[v.derivative_of] = v.name
    for v in variables:
        for dep in v.dependencies or ():
            target = names.get(dep)
            if target is None or not (target.state or target.causality == "input"):
                raise _err(path, f"variable {v.name}.dependencies",
                           "expected names of states or inputs", dep)
        if v.state and v.name not in derivative_of:
            raise _err(path, f"variable {v.name}.state",
                       "a state needs a variable with derivative_of naming it")
    if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name):
        raise _err(path, "model.name", "expected a C identifier", name)


def _units(path: Path, raw: object) -> dict:
    if not isinstance(raw, dict):
        raise _err(path, "units", "expected a table of unit name = {base unit exponents}", raw)
    bases = {"kg", "m", "s", "A", "K", "mol", "cd", "rad"}
    for uname, exps in raw.items():
        if not isinstance(exps, dict) or set(exps) - bases or not all(
                isinstance(e, int) and not isinstance(e, bool) for e in exps.values()):
            raise _err(path, f"units.{uname}", f"expected integer exponents of {sorted(bases)}",
                       exps)
    return dict(raw)


def load_spec(model_dir: str | Path) -> ModelSpec:
    """Read ``model_dir/variables.toml`` into a checked :class:`ModelSpec`.

    Parameters
    ----------
    model_dir : str or pathlib.Path
        A model folder following the neutral model API (``fmus/README.md``).

    Returns
    -------
    ModelSpec

    Raises
    ------
    cosim.errors.ConfigError
        The file is missing or a setting is invalid; the message names the file, the
        key and the value.
    """
    path = Path(model_dir) / "variables.toml"
    try:
        text = path.read_bytes()
        data = tomllib.loads(text.decode("utf-8"))
    except FileNotFoundError:
        raise _err(path, "", "no variables.toml in the model folder") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise _err(path, "", f"not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"model", "solver", "units", "enumerations", "variable"})
    if unknown:
        raise _err(path, unknown[0], "unknown table; expected model, solver, units, "
                   "enumerations, variable")
    enumerations = _enumerations(path, data.get("enumerations", {}))
    model = data.get("model", {})
    if not isinstance(model, dict):
        raise _err(path, "model", "expected a [model] table", model)
    unknown = sorted(set(model) - set(_MODEL_KEYS))
    if unknown:  # a misspelt stop_time would silently drop the default experiment
        raise _err(path, f"model.{unknown[0]}",
                   f"unknown key; expected one of {', '.join(_MODEL_KEYS)}", model[unknown[0]])
    name = model.get("name", Path(model_dir).resolve().name)
    raw_vars = data.get("variable", [])
    if not isinstance(raw_vars, list):
        raise _err(path, "variable", "expected [[variable]] tables")
    structural = _structural_sizes(path, raw_vars)
    variables = [_variable(path, i, raw, enumerations, structural)
                 for i, raw in enumerate(raw_vars)]
    declared = {v.name for v in variables}
    solver = {k: v for k, v in data.get("solver", {}).items()}
    for sname in list(SOLVER_DEFAULTS):
        if sname in declared:
            raise _err(path, f"variable {sname}", "solver settings are declared in [solver]")
    variables += _solver_variables(path, solver, {v.vr for v in variables})
    time = Variable(name="time", vr=0, causality="independent", variability="continuous",
                    type="Real", unit="s", start=None, min=None, max=None,
                    description="Simulation time")
    units = _units(path, data.get("units", {}))
    units.setdefault("s", {"s": 1})
    units.setdefault("1", {})
    variables = sorted([time] + variables, key=lambda v: v.vr)
    _check_model(path, name, variables, units)
    experiment = {k: _number(path, f"model.{k}", model[k], "time in s")
                  for k in ("start_time", "stop_time", "step_size") if k in model}
    interpolate = model.get("can_interpolate_inputs", False)
    if not isinstance(interpolate, bool):
        raise _err(path, "model.can_interpolate_inputs", "expected true or false", interpolate)
    pass_non_finite = model.get("pass_non_finite_outputs", False)
    if not isinstance(pass_non_finite, bool):
        raise _err(path, "model.pass_non_finite_outputs", "expected true or false",
                   pass_non_finite)
    flags = {}
    for flag in ("has_event_mode", "might_return_early", "refuse_event_mode"):
        flags[flag] = model.get(flag, False)
        if not isinstance(flags[flag], bool):
            raise _err(path, f"model.{flag}", "expected true or false", flags[flag])
    if flags["might_return_early"] and not flags["has_event_mode"]:
        raise _err(path, "model.might_return_early", "an early return at events needs "
                   "has_event_mode = true", True)
    if flags["refuse_event_mode"] and not flags["has_event_mode"]:
        raise _err(path, "model.refuse_event_mode", "refusing an Event Mode it declares "
                   "needs has_event_mode = true", True)
    digest = hashlib.sha256(text).digest()
    token = "{" + str(uuid.UUID(bytes=digest[:16], version=4)) + "}"
    return ModelSpec(name=name, description=str(model.get("description", name)),
                     variables=tuple(variables), units=units, default_experiment=experiment,
                     source=path, token=token, can_interpolate_inputs=interpolate,
                     pass_non_finite_outputs=pass_non_finite, enumerations=enumerations,
                     **flags)
