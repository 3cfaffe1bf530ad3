"""SSP import: an ``.ssp`` archive or an ``.ssd`` file -> the document of a scenario.

``read_ssp(path)`` returns a :class:`SSPImport`, whose ``doc`` is the dict
:meth:`cosim.Scenario.from_dict` takes (the structure of a TOML scenario):

- every ``ssd:Component`` (an FMU, ``source`` relative to the ``.ssd``) is a component;
  the components of nested ``ssd:System`` elements are flattened, their dotted SSP path
  ``sub.gain`` becoming the name ``sub__gain`` (scenario names have no dots);
- every connection, traced through the connectors of nested systems to the output
  that feeds it, is a connection; a linear transformation (``ssc:LinearTransformation``)
  and the conversion between the units of its two connectors (``ssc:Real/@unit``,
  defined in ``ssd:Units``; not with ``suppressUnitConversion``) become one
  :class:`cosim.ssp.transform.LinearTransformation` component between the two ends;
- parameter bindings (an ``.ssv`` file or inline ``ssv:ParameterSet``, with ``prefix``
  and an ``.ssm`` parameter mapping or inline ``ssm:ParameterMapping``) set the FMUs'
  parameters and the start values of their inputs; a binding of an enclosing system
  overrides its elements' own, a later binding an earlier one;
- ``ssd:DefaultExperiment`` gives ``simulation.start`` / ``stop``, its OSP annotation
  (``osp:FixedStepAlgorithm/@baseStepSize``, what libcosim reads and
  :mod:`cosim.scenario.ssp_export` writes) the step; without them the scenario asks for them
  (``--set simulation.step=...``); a component's ``osp:StepSizeHint`` its
  ``sample_period``.

The file is validated against the SSP 1.0 XSD first.  Whatever of SSP the importer does
not support is one :class:`~cosim.errors.SSPError` naming the element and its line.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
import urllib.parse
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from lxml import etree

from cosim.errors import FMULoadError, SSPError
from cosim.fmi.fmu_description import load_fmu_info
from cosim.ssp.archive import SSD_NAME, unpack
from cosim.ssp.transform import REFERENCE as TRANSFORM_CLASS
from cosim.ssp.units import BASE_UNITS, Unit, conversion
from cosim.ssp.xml import NS, describe, parse, q, start_line, validate

__all__ = ["read_ssp", "SSPImport", "SEPARATOR", "SSP_SUFFIXES", "flat_name"]

#: The file suffixes read as SSP (by ``cosim.load_scenario`` and ``cosim run``).
SSP_SUFFIXES = (".ssp", ".ssd")

#: Joins the parts of a nested element's path into one component name.
SEPARATOR = "__"
FMU_TYPE = "application/x-fmu-sharedlibrary"
OSP_ANNOTATION = "com.opensimulationplatform"
INTERFACES = {"any": "auto", "CoSimulation": "co-simulation", "ModelExchange": "model-exchange"}
#: Elements the importer refuses (tag -> why), wherever they appear.
UNSUPPORTED = {
    "ssd:SignalDictionaries": "signal dictionaries are not supported",
    "ssd:SignalDictionaryReference": "signal dictionaries are not supported",
    "ssc:BooleanMappingTransformation": "mapping transformations are not supported "
                                        "(linear transformations are)",
    "ssc:IntegerMappingTransformation": "mapping transformations are not supported "
                                        "(linear transformations are)",
    "ssc:EnumerationMappingTransformation": "mapping transformations are not supported "
                                            "(linear transformations are)",
}

Key = tuple[tuple[str, ...], str]  # (element path, connector name)


@dataclass
class SSPImport:
    """The result of :func:`read_ssp`.

    Attributes
    ----------
    doc : dict
        The scenario document (:meth:`cosim.Scenario.from_dict`).
    ssd : pathlib.Path
        The ``SystemStructure.ssd`` read (inside the unpacked archive for an ``.ssp``).
    base_dir : pathlib.Path
        The folder the FMU paths of ``doc`` are relative to (absolute paths are used).
    names : dict
        Component name -> its dotted SSP path (``sub__gain`` -> ``sub.gain``).
    """

    doc: dict[str, Any]
    ssd: pathlib.Path
    base_dir: pathlib.Path
    names: dict[str, str] = field(default_factory=dict)


def flat_name(path: Iterable[str]) -> str:
    """The scenario name of the element at SSP ``path``.

    Parameters
    ----------
    path : iterable of str
        The names from the top-level system's element down (``("sub", "gain")``).

    Returns
    -------
    str
        The parts joined by :data:`SEPARATOR` (``"sub__gain"``); characters a scenario
        name cannot hold become ``_``.
    """
    parts = [re.sub(r"[^\w-]", "_", p) for p in path]
    name = SEPARATOR.join(parts)
    return name if re.match(r"[A-Za-z_]", name) else "_" + name


@dataclass
class _Connector:
    kind: str
    unit: str | None
    line: int | None


@dataclass
class _Element:
    path: tuple[str, ...]
    el: etree._Element
    connectors: dict[str, _Connector]
    fmu: pathlib.Path | None = None       # components only
    variables: dict[str, Any] = field(default_factory=dict)
    children: dict[str, _Element] = field(default_factory=dict)


@dataclass
class _Edge:
    src: Key
    factor: float
    offset: float
    line: int | None


class _Reader:
    def __init__(self, ssd: pathlib.Path, shown: str, archive: str | None) -> None:
        self.ssd = ssd
        self.archive = archive  # the .ssp as the user named it, for an archive
        self.folder = ssd.parent
        self.shown = f"{archive}!{SSD_NAME}" if archive else shown
        self.units: dict[str, Unit] = {}
        self.elements: dict[tuple[str, ...], _Element] = {}
        self.edges: dict[Key, _Edge] = {}

    # -- errors ------------------------------------------------------------------------
    def error(self, el: etree._Element | None, message: str, file: str | None = None) -> SSPError:
        return SSPError(message, file=file or self.shown,
                        line=None if el is None else start_line(el),
                        element=None if el is None else describe(el))

    # -- the document ------------------------------------------------------------------
    def read(self) -> SSPImport:
        tree = parse(self.ssd, self.shown)
        validate(tree, "ssd", self.shown)
        root = tree.getroot()
        self._refuse_unsupported(root, self.shown)
        for u in root.findall("ssd:Units/ssc:Unit", _NSMAP):
            self.units[u.get("name")] = _unit(u)
        system = root.find("ssd:System", _NSMAP)
        self._system(system, ())
        components: dict[str, dict[str, Any]] = {}
        names: dict[str, str] = {}
        for path, e in self.elements.items():
            if e.fmu is None:
                continue
            name = flat_name(path)
            if name in components:
                raise self.error(e.el, f"its scenario name {name!r} is that of "
                                       f"{names[name]!r} too: rename one of them")
            names[name] = ".".join(path)
            table: dict[str, Any] = {"fmu": str(e.fmu)}
            interface = INTERFACES[e.el.get("implementation", "any")]
            if interface != "auto":
                table["interface"] = interface
            hint = _step_size_hint(e.el)
            if hint is not None:
                table["sample_period"] = hint
            components[name] = table
        self._parameters(components)
        connections = self._connections(components, names)
        doc: dict[str, Any] = {"title": root.get("name")}
        if root.get("description"):
            doc["description"] = root.get("description")
        doc["simulation"] = self._experiment(root)
        doc["components"] = components
        doc["connections"] = connections
        return SSPImport(doc, self.ssd, self.folder, names)

    def _refuse_unsupported(self, root: etree._Element, shown: str) -> None:
        for el in root.iter():
            if not isinstance(el.tag, str):
                continue  # comments, processing instructions
            for tag, why in UNSUPPORTED.items():
                if el.tag == q(tag):
                    raise self.error(el, why, shown)

    # -- systems and components --------------------------------------------------------
    def _system(self, el: etree._Element, path: tuple[str, ...]) -> _Element:
        system = _Element(path, el, self._connectors(el))
        self.elements[path] = system
        for child in el.findall("ssd:Elements/*", _NSMAP):
            if not isinstance(child.tag, str):
                continue
            name = child.get("name")
            if name in system.children:
                raise self.error(child, f"a second element named {name!r} in the system")
            if child.tag == q("ssd:System"):
                system.children[name] = self._system(child, path + (name,))
            else:
                system.children[name] = self._component(child, path + (name,))
        for c in el.findall("ssd:Connections/ssd:Connection", _NSMAP):
            self._connection(system, c)
        return system

    def _component(self, el: etree._Element, path: tuple[str, ...]) -> _Element:
        kind = el.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise self.error(el, f"components of type {kind!r} are not supported (FMUs, "
                                 f"type {FMU_TYPE!r}, are)")
        fmu = self._file(el, el.get("source"))
        try:
            info = load_fmu_info(fmu)
        except FMULoadError as exc:
            raise self.error(el, f"cannot load its FMU: {exc}") from None
        component = _Element(path, el, self._connectors(el), fmu=fmu,
                             variables={v.name: v for v in info.md.modelVariables})
        self.elements[path] = component
        return component

    def _file(self, el: etree._Element, source: str | None) -> pathlib.Path:
        parsed = urllib.parse.urlparse(source or "")
        if parsed.scheme not in ("", "file") or parsed.netloc:
            raise self.error(el, f"source {source!r}: only files beside the .ssd (relative "
                                 f"paths or file: URIs) are supported")
        p = pathlib.Path(urllib.parse.unquote(parsed.path))
        p = p if p.is_absolute() else self.folder / p
        if not p.is_file():
            raise self.error(el, f"source {source!r}: no such file ({p})")
        return p.resolve()

    def _shown(self, source: str) -> str:
        """How messages name a file the SSD references: ``x.ssp!resources/p.ssv`` in
        an archive, else its path beside the ``.ssd`` as the user named that."""
        if self.archive:
            return f"{self.archive}!{urllib.parse.unquote(source)}"
        return os.path.join(os.path.dirname(self.shown), urllib.parse.unquote(source))

    def _connectors(self, el: etree._Element) -> dict[str, _Connector]:
        out = {}
        for c in el.findall("ssd:Connectors/ssd:Connector", _NSMAP):
            real = c.find("ssc:Real", _NSMAP)
            unit = real.get("unit") if real is not None else None
            if unit is not None and unit not in self.units:
                raise self.error(c, f"unit {unit!r} is not defined in ssd:Units (defined: "
                                    f"{', '.join(sorted(self.units)) or 'none'})")
            out[c.get("name")] = _Connector(c.get("kind"), unit, c.sourceline)
        return out

    # -- connections -------------------------------------------------------------------
    def _kind(self, system: _Element, key: Key, c: etree._Element) -> str:
        path, name = key
        element = self.elements.get(path)
        if element is None:
            raise self.error(c, f"{path[-1]!r} is no element of system "
                                f"{system.el.get('name')!r} (it has: "
                                f"{', '.join(sorted(system.children)) or 'none'})")
        if name in element.connectors:
            return element.connectors[name].kind
        if element.fmu is not None and name in element.variables:
            return element.variables[name].causality
        where = (f"the FMU {element.fmu.name} has no variable {name!r}" if element.fmu
                 else f"system {element.el.get('name')!r} declares no connector {name!r}")
        raise self.error(c, where)

    def _connection(self, system: _Element, c: etree._Element) -> None:
        ends = []
        for side in ("start", "end"):
            elem = c.get(f"{side}Element")
            ends.append((system.path + (elem,) if elem is not None else system.path,
                         c.get(f"{side}Connector")))
        kinds = [self._kind(system, k, c) for k in ends]
        for k, kind in zip(ends, kinds, strict=True):
            if kind not in ("input", "output"):
                raise self.error(c, f"connector {'.'.join(k[0] + (k[1],))!r} is of kind "
                                    f"{kind!r}: only input and output connectors can be "
                                    f"connected (parameter connections are not supported)")
        inner = [k[0] != system.path for k in ends]
        if inner[0] and inner[1]:   # element to element: output -> input
            if sorted(kinds) != ["input", "output"]:
                raise self.error(c, f"connects two {kinds[0]}s: expected an output and an input")
            src, dst = ends if kinds[0] == "output" else ends[::-1]
        elif inner[0] or inner[1]:  # system to element: the same kinds
            if kinds[0] != kinds[1]:
                raise self.error(c, "connects a system connector and an element connector "
                                    "of different kinds (SSP: the kinds must match)")
            sys_end, elem_end = (ends[1], ends[0]) if inner[0] else (ends[0], ends[1])
            src, dst = (sys_end, elem_end) if kinds[0] == "input" else (elem_end, sys_end)
        else:                       # system to system: input -> output
            if sorted(kinds) != ["input", "output"]:
                raise self.error(c, "connects two connectors of its system of the same kind")
            src, dst = ends if kinds[0] == "input" else ends[::-1]
        if dst in self.edges:
            raise self.error(c, f"{'.'.join(dst[0] + (dst[1],))!r} is connected twice "
                                f"(also at line {self.edges[dst].line})")
        factor, offset = 1.0, 0.0
        if c.get("suppressUnitConversion", "false") not in ("true", "1"):
            factor, offset = self._unit_conversion(c, src, dst)
        lt = c.find("ssc:LinearTransformation", _NSMAP)
        if lt is not None:
            f, o = float(lt.get("factor", 1.0)), float(lt.get("offset", 0.0))
            factor, offset = f * factor, f * offset + o  # units first (SSP), then the map
        self.edges[dst] = _Edge(src, factor, offset, start_line(c))

    def _unit_conversion(self, c: etree._Element, src: Key, dst: Key) -> tuple[float, float]:
        units = [self._connector_unit(k) for k in (src, dst)]
        if units[0] is None or units[1] is None or units[0] == units[1]:
            return 1.0, 0.0
        conv = conversion(self.units[units[0]], self.units[units[1]])
        if conv is None:
            raise self.error(c, f"connects {units[0]!r} to {units[1]!r}: units of different "
                                f"dimensions (set suppressUnitConversion=\"true\" to connect "
                                f"them as they are)")
        return conv

    def _connector_unit(self, key: Key) -> str | None:
        c = self.elements[key[0]].connectors.get(key[1])
        return None if c is None else c.unit

    def _connections(self, components: dict[str, dict], names: dict[str, str]) -> list:
        out: list[Any] = []
        for dst, edge in self.edges.items():
            target = self.elements[dst[0]]
            if target.fmu is None:
                continue  # into a system connector: followed from the inputs it feeds
            src, factor, offset = edge.src, edge.factor, edge.offset
            while self.elements[src[0]].fmu is None:  # a system connector: go upstream
                upstream = self.edges.get(src)
                if upstream is None:
                    break  # an input of the top-level system (or unconnected): no source
                src = upstream.src
                factor, offset = factor * upstream.factor, factor * upstream.offset + offset
            if self.elements[src[0]].fmu is None:
                continue  # the FMU input keeps its start value
            a = f"{flat_name(src[0])}.{src[1]}"
            b = f"{flat_name(dst[0])}.{dst[1]}"
            if factor == 1.0 and offset == 0.0:
                out.append(f"{a} -> {b}")
                continue
            name = flat_name(dst[0] + (dst[1], "transform"))
            if name in components:
                raise SSPError(f"the transformation into {b} would be named {name!r}, the "
                               f"name of a component", file=self.shown, line=edge.line)
            components[name] = {"class": TRANSFORM_CLASS,
                                "parameters": {"factor": factor, "offset": offset}}
            names[name] = f"{'.'.join(dst[0] + (dst[1],))} (transformation)"
            out += [f"{a} -> {name}.u", f"{name}.y -> {b}"]
        return out

    # -- parameters --------------------------------------------------------------------
    def _parameters(self, components: dict[str, dict]) -> None:
        ordered = sorted(self.elements.values(), key=lambda e: -len(e.path))
        for element in ordered:   # innermost first: an enclosing system's bindings win
            for b in element.el.findall("ssd:ParameterBindings/ssd:ParameterBinding", _NSMAP):
                for name, value, where in self._binding(b):
                    self._assign(element, name, value, where, components)

    def _binding(self, b: etree._Element) -> list[tuple[str, Any, tuple]]:
        """``(name, value, (file, element))`` of each parameter of a binding."""
        if b.get("sourceBase", "SSD") != "SSD" or (
                b.find("ssd:ParameterMapping", _NSMAP) is not None
                and b.find("ssd:ParameterMapping", _NSMAP).get("sourceBase", "SSD") != "SSD"):
            raise self.error(b, 'sourceBase="component" is not supported (files relative '
                                'to the .ssd are)')
        source = b.get("source")
        if source is not None:
            file = self._file(b, source)
            shown = self._shown(source)
            tree = parse(file, shown)
            validate(tree, "ssv", shown)
            self._refuse_unsupported(tree.getroot(), shown)
            pset, pshown = tree.getroot(), shown
        else:
            pset = b.find("ssd:ParameterValues/ssv:ParameterSet", _NSMAP)
            pshown = self.shown
            if pset is None:
                return []
            validate(pset, "ssv", pshown)
        mapping = self._mapping(b)
        prefix = b.get("prefix", "")
        out = []
        for p in pset.findall("ssv:Parameters/ssv:Parameter", _NSMAP):
            name = prefix + p.get("name")
            value = self._value(p, pshown)
            if name in mapping:
                name, factor, offset, mel = mapping[name]
                if factor != 1.0 or offset != 0.0:
                    if isinstance(value, bool) or not isinstance(value, int | float):
                        raise self.error(mel, f"a linear transformation of the parameter "
                                              f"{p.get('name')!r}, which is not a number")
                    value = factor * value + offset
            out.append((name, value, (pshown, p)))
        return out

    def _mapping(self, b: etree._Element) -> dict[str, tuple[str, float, float, Any]]:
        m = b.find("ssd:ParameterMapping", _NSMAP)
        if m is None:
            return {}
        if m.get("source") is not None:
            file = self._file(m, m.get("source"))
            shown = self._shown(m.get("source"))
            tree = parse(file, shown)
            validate(tree, "ssm", shown)
            self._refuse_unsupported(tree.getroot(), shown)
            root = tree.getroot()
        else:
            root = m.find("ssm:ParameterMapping", _NSMAP)
            if root is None:
                return {}
            validate(root, "ssm", self.shown)
            self._refuse_unsupported(root, self.shown)
        out = {}
        for e in root.findall("ssm:MappingEntry", _NSMAP):
            lt = e.find("ssc:LinearTransformation", _NSMAP)
            factor = float(lt.get("factor", 1.0)) if lt is not None else 1.0
            offset = float(lt.get("offset", 0.0)) if lt is not None else 0.0
            out[e.get("source")] = (e.get("target"), factor, offset, e)
        return out

    def _value(self, p: etree._Element, shown: str) -> Any:
        typed = next(c for c in p if isinstance(c.tag, str))
        kind = etree.QName(typed).localname
        text = typed.get("value")
        if kind == "Real":
            value = float(text)
            unit = typed.get("unit")
            if unit is None or math.isnan(value):
                return value
            if unit not in self.units:
                raise self.error(p, f"unit {unit!r} is not defined in ssd:Units (defined: "
                                    f"{', '.join(sorted(self.units)) or 'none'})", shown)
            return value, unit
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            return text in ("true", "1")
        if kind in ("String", "Binary"):
            return text
        raise self.error(p, f"ssv:{kind} parameter values are not supported (Real, Integer, "
                            f"Boolean, String and Binary are)", shown)

    def _assign(self, element: _Element, name: str, value: Any, where: tuple,
                components: dict[str, dict]) -> None:
        shown, p = where
        target, var = element, name
        while target.fmu is None:   # a system: the first part of the name is an element
            head, _, rest = var.partition(".")
            child = target.children.get(head)
            if child is None or not rest:
                raise self.error(p, f"{name!r} names no element of system "
                                    f"{target.el.get('name')!r} (its elements: "
                                    f"{', '.join(sorted(target.children)) or 'none'}; "
                                    f"parameters of a system are named element.variable)",
                                 shown)
            target, var = child, rest
        v = target.variables.get(var)
        if v is None:
            raise self.error(p, f"the FMU {target.fmu.name} of {'.'.join(target.path)!r} has "
                                f"no variable {var!r}", shown)
        if isinstance(value, tuple):   # a Real with a unit: convert to the variable's unit
            value = self._to_variable_unit(value, v, p, shown)
        table = components[flat_name(target.path)]
        if v.causality == "parameter":
            table.setdefault("parameters", {})[var] = value
        elif v.causality == "input":
            table.setdefault("start", {})[var] = value
        else:
            raise self.error(p, f"{var!r} of {'.'.join(target.path)!r} is a {v.causality} "
                                f"of the FMU: only parameters and inputs take values", shown)

    def _to_variable_unit(self, value: tuple, v: Any, p: etree._Element, shown: str) -> float:
        x, unit = value
        declared = getattr(v, "unit", None) or getattr(v, "declaredType", None) and \
            getattr(v.declaredType, "unit", None)
        if declared is None or declared == unit or declared not in self.units:
            return x
        conv = conversion(self.units[unit], self.units[declared])
        if conv is None:
            raise self.error(p, f"its unit {unit!r} and the variable's {declared!r} have "
                                f"different dimensions", shown)
        return conv[0] * x + conv[1]

    # -- the experiment ----------------------------------------------------------------
    def _experiment(self, root: etree._Element) -> dict[str, Any]:
        sim: dict[str, Any] = {}
        de = root.find("ssd:DefaultExperiment", _NSMAP)
        if de is not None:
            if de.get("startTime") is not None:
                sim["start"] = float(de.get("startTime"))
            if de.get("stopTime") is not None:
                sim["stop"] = float(de.get("stopTime"))
            for a in de.findall("ssd:Annotations/ssc:Annotation", _NSMAP):
                if a.get("type") != OSP_ANNOTATION:
                    continue
                for el in a.iter():
                    if isinstance(el.tag, str) and etree.QName(el).localname == \
                            "FixedStepAlgorithm" and el.get("baseStepSize") is not None:
                        sim["step"] = float(el.get("baseStepSize"))
        return sim


_NSMAP = NS


def _step_size_hint(el: etree._Element) -> float | None:
    """A component's ``osp:StepSizeHint`` (libcosim's annotation of its step), if any."""
    for a in el.findall("ssd:Annotations/ssc:Annotation", _NSMAP):
        if a.get("type") == OSP_ANNOTATION:
            for child in a.iter():
                if isinstance(child.tag, str) and etree.QName(child).localname == \
                        "StepSizeHint" and child.get("value") is not None:
                    return float(child.get("value"))
    return None


def _unit(u: etree._Element) -> Unit:
    base = u.find("ssc:BaseUnit", _NSMAP)
    attrs = base.attrib if base is not None else {}
    return Unit(u.get("name"), tuple(int(attrs.get(k, 0)) for k in BASE_UNITS),
                float(attrs.get("factor", 1.0)), float(attrs.get("offset", 0.0)))


def read_ssp(path: str | os.PathLike) -> SSPImport:
    """Read an SSP system as a scenario document.

    Parameters
    ----------
    path : path
        An ``.ssp`` archive (unpacked once into the FMU cache,
        :func:`cosim.ssp.archive.unpack`) or an ``.ssd`` file (the FMUs and parameter
        files beside it).

    Returns
    -------
    SSPImport
        The scenario document and where it came from.

    Raises
    ------
    SSPError
        Not valid against the SSP 1.0 XSD, or something the importer does not support:
        one line naming the file, the line and the element.
    """
    p = pathlib.Path(path)
    if p.suffix.lower() == ".ssp":
        return _Reader(unpack(p) / SSD_NAME, str(p), archive=str(p)).read()
    if not p.is_file():
        raise SSPError("no such SSD file", file=str(p))
    return _Reader(p.resolve(), str(p), archive=None).read()
