"""SSP export: a scenario -> an ``.ssp`` archive that other tools run.

``export_ssp(scenario, out)`` writes a zip with

- ``SystemStructure.ssd``: one flat ``ssd:System`` with an ``ssd:Component`` per FMU
  component (``source="resources/<file>.fmu"``, every scalar input and output declared
  as a typed connector, as libcosim requires), an ``ssd:Connection`` per connection
  between two of them (a :class:`cosim.ssp.transform.LinearTransformation` component in
  between folded back into ``ssc:LinearTransformation``), a parameter binding per
  component with parameters or input start values, and ``ssd:DefaultExperiment``
  (start, stop) with the step as libcosim's OSP annotation
  (``osp:FixedStepAlgorithm/@baseStepSize``; a component's own sample period as
  ``osp:StepSizeHint``);
- ``resources/``: the FMUs (each file once) and one ``<component>.ssv`` parameter set
  per binding.

The SSD and every ``.ssv`` are validated against the SSP 1.0 XSD before the archive is
written.  What the archive cannot hold is left out and said, one line each
(:attr:`SSPExport.left_out`): Python components (no FMU to pack) and the connections
to and from them, connection effects (delay, noise, quantization, saturation), component
options without an SSP equivalent (computation delay, jitter, ...), variants.
"""

from __future__ import annotations

import math
import os
import pathlib
import tempfile
import zipfile
from dataclasses import dataclass, field
from typing import Any

from lxml import etree

from cosim.errors import ConfigError
from cosim.fmi.fmu_description import load_fmu_info
from cosim.scenario import Scenario
from cosim.scenario.build import resolve_fmu
from cosim.scenario.schema import ComponentSpec, ConnectionSpec
from cosim.ssp.archive import SSD_NAME
from cosim.ssp.read import OSP_ANNOTATION
from cosim.ssp.transform import REFERENCE as TRANSFORM_CLASS
from cosim.ssp.xml import NS, validate

__all__ = ["export_ssp", "SSPExport", "OSP_NS"]

#: The namespace of libcosim's annotations (``osp:``).
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_NSMAP = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"], "osp": OSP_NS}
#: FMI type -> (SSD connector type, SSV parameter type)
_TYPES = {"Real": ("Real", "Real"), "Float64": ("Real", "Real"), "Float32": ("Real", "Real"),
          "Integer": ("Integer", "Integer"), "Enumeration": ("Integer", "Integer"),
          "Boolean": ("Boolean", "Boolean"), "String": ("String", "String")}
_TYPES.update({t: ("Integer", "Integer") for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32",
                                                   "UInt32", "Int64", "UInt64")})
#: The name of every parameter set written: ecos applies the sets of one name, given to
#: its ``init(parameter_set=...)``; libcosim applies a component's first set.
PARAMETER_SET = "initialValues"
_IGNORED_OPTIONS = {"computation_delay": 0, "jitter_steps": 0, "input_extrapolation": "hold",
                    "feedthrough": None, "isolation": "none", "integrator": None,
                    "logging": False}


@dataclass
class SSPExport:
    """What :func:`export_ssp` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The ``.ssp`` archive.
    components : list of str
        The components exported (FMUs).
    left_out : list of str
        One line per thing the archive does not hold, and why.
    """

    path: pathlib.Path
    components: list[str] = field(default_factory=list)
    left_out: list[str] = field(default_factory=list)


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{_NSMAP[prefix]}}}{name}"


def _sub(parent: etree._Element, tag: str, **attrs: str) -> etree._Element:
    return etree.SubElement(parent, _q(tag), {k: v for k, v in attrs.items() if v is not None})


def _number(x: float) -> str:
    return repr(float(x))


class _Writer:
    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.spec = scenario.spec
        self.report_lines: list[str] = []
        self.fmus: dict[str, tuple[ComponentSpec, pathlib.Path]] = {}
        self.transforms: dict[str, tuple[float, float]] = {}

    def leave_out(self, line: str) -> None:
        self.report_lines.append(line)

    # -- what goes in ------------------------------------------------------------------
    def classify(self) -> None:
        into: dict[str, list[ConnectionSpec]] = {}
        for c in self.spec.connections:
            into.setdefault(c.dst, []).append(c)
            into.setdefault(c.src, []).append(c)
        for comp in self.spec.components:
            if comp.kind == "fmu":
                path = resolve_fmu(comp.target, comp.fmi_version, f"components.{comp.name}.fmu")
                self.fmus[comp.name] = (comp, path)
            elif comp.kind == "class" and comp.target == TRANSFORM_CLASS:
                p = comp.parameters
                self.transforms[comp.name] = (float(p.get("factor", 1.0)),
                                              float(p.get("offset", 0.0)))
            else:
                what = (f"class {comp.target}" if comp.kind == "class"
                        else f"source {comp.target!r}")
                conns = ", ".join(f"{c.src}.{c.src_port} -> {c.dst}.{c.dst_port}"
                                  for c in into.get(comp.name, []))
                self.leave_out(f"{comp.name}: left out: a Python component ({what}) has no "
                               f"FMU to pack" + (f"; its connections are left out too: {conns}"
                                                 if conns else ""))

    def _options(self, comp: ComponentSpec) -> None:
        for key, default in _IGNORED_OPTIONS.items():
            value = getattr(comp, key)
            if value not in (default, {}) and value:
                shown = key
                if key == "jitter_steps":  # in seconds, as the scenario gives it
                    shown, value = "jitter", value * self.spec.options.step
                self.leave_out(f"{comp.name}: {shown} = {value!r} has no SSP equivalent: "
                               f"exported without it")

    def connections(self) -> list[tuple[ConnectionSpec, str, str, str, str, float, float]]:
        """``(connection, src, src_port, dst, dst_port, factor, offset)`` between FMUs,
        traced through the transformation components."""
        feeding = {c.dst: c for c in self.spec.connections if c.dst in self.transforms}
        out = []
        for c in self.spec.connections:
            if c.dst not in self.fmus:
                continue
            src, port, factor, offset, chain = c.src, c.src_port, 1.0, 0.0, [c]
            while src in self.transforms and src in feeding:
                f, o = self.transforms[src]
                factor, offset = factor * f, factor * o + offset
                up = feeding[src]
                chain.append(up)
                src, port = up.src, up.src_port
            if src not in self.fmus:
                continue  # from a Python component: said with it
            for link in chain:
                self._effects(link)
            out.append((c, src, port, c.dst, c.dst_port, factor, offset))
        return out

    def _effects(self, c: ConnectionSpec) -> None:
        e = c.effects
        named = []
        if e.delay_steps:
            named.append(f"delay of {e.delay_steps} steps")
        if e.noise_std:
            named.append(f"noise_std = {e.noise_std!r}")
        if e.quantization is not None:
            named.append(f"quantization = {e.quantization!r}")
        if e.saturation is not None:
            named.append(f"saturation = {list(e.saturation)!r}")
        if e.to_integer:
            named.append('convert = "round"')
        if named:
            self.leave_out(f"connection '{c.src}.{c.src_port} -> {c.dst}.{c.dst_port}': "
                           f"{', '.join(named)} has no SSP equivalent: exported without it")

    # -- the files ---------------------------------------------------------------------
    def ssd(self, fmu_names: dict[str, str], bindings: dict[str, str]) -> etree._Element:
        spec, opts = self.spec, self.spec.options
        root = etree.Element(_q("ssd:SystemStructureDescription"), nsmap=_NSMAP,
                             version="1.0", name=spec.title or "system")
        system = _sub(root, "ssd:System", name=_safe(spec.title or "system"))
        elements = _sub(system, "ssd:Elements")
        for name, (comp, path) in self.fmus.items():
            info = load_fmu_info(path)
            el = _sub(elements, "ssd:Component", name=name, type="application/x-fmu-sharedlibrary",
                      source=f"resources/{fmu_names[str(path)]}")
            if comp.interface != "auto":
                el.set("implementation", {"co-simulation": "CoSimulation",
                                          "model-exchange": "ModelExchange"}[comp.interface])
            connectors = _sub(el, "ssd:Connectors")
            for v in info.md.modelVariables:
                if v.causality not in ("input", "output") or v.type not in _TYPES \
                        or getattr(v, "dimensions", None):
                    continue
                con = _sub(connectors, "ssd:Connector", name=v.name, kind=v.causality)
                _sub(con, f"ssc:{_TYPES[v.type][0]}")
            if not len(connectors):
                el.remove(connectors)
            if name in bindings:
                pb = _sub(_sub(el, "ssd:ParameterBindings"), "ssd:ParameterBinding",
                          source=f"resources/{bindings[name]}")
                pb.set("type", "application/x-ssp-parameter-set")
            if comp.sample_period is not None and not math.isclose(comp.sample_period,
                                                                   opts.step):
                ann = _sub(_sub(el, "ssd:Annotations"), "ssc:Annotation", type=OSP_ANNOTATION)
                _sub(ann, "osp:StepSizeHint", value=_number(comp.sample_period))
            self._options(comp)
        conns = _sub(system, "ssd:Connections")
        for _c, src, sport, dst, dport, factor, offset in self.connections():
            el = _sub(conns, "ssd:Connection", startElement=src, startConnector=sport,
                      endElement=dst, endConnector=dport)
            if factor != 1.0 or offset != 0.0:
                _sub(el, "ssc:LinearTransformation", factor=_number(factor),
                     offset=_number(offset))
        if not len(conns):
            system.remove(conns)
        de = _sub(root, "ssd:DefaultExperiment", startTime=_number(opts.start),
                  stopTime=_number(opts.stop))
        ann = _sub(_sub(de, "ssd:Annotations"), "ssc:Annotation", type=OSP_ANNOTATION)
        _sub(_sub(ann, "osp:Algorithm"), "osp:FixedStepAlgorithm",
             baseStepSize=_number(opts.step))
        if opts.ordering != "gauss-seidel":
            self.leave_out(f"simulation.ordering = {opts.ordering!r}: SSP names no master "
                           f"algorithm: exported without it")
        if spec.variants:
            self.leave_out(f"variants ({', '.join(spec.variants)}): left out: the archive "
                           f"holds the base scenario")
        return root

    def parameter_set(self, comp: ComponentSpec, path: pathlib.Path) -> etree._Element | None:
        values: dict[str, Any] = {**comp.parameters, **comp.start}
        if not values:
            return None
        variables = load_fmu_info(path).variables
        root = etree.Element(_q("ssv:ParameterSet"), nsmap={"ssv": NS["ssv"]}, version="1.0",
                             name=PARAMETER_SET)
        params = _sub(root, "ssv:Parameters")
        for name, value in values.items():
            v = variables.get(name)
            if v is None:  # an element of an FMI 3 array, "u[1]"
                self.leave_out(f"{comp.name}: the value of {name!r} (an array element) has "
                               f"no SSP parameter: exported without it")
                continue
            kind = _TYPES.get(v.type, (None, None))[1] or ("Binary" if v.type == "Binary"
                                                         else None)
            if kind is None or isinstance(value, list | tuple):
                self.leave_out(f"{comp.name}: the value of {name!r} ({v.type}"
                               f"{', an array' if isinstance(value, list | tuple) else ''}) "
                               f"has no SSP parameter type: exported without it")
                continue
            p = _sub(params, "ssv:Parameter", name=name)
            if kind == "Real":
                text = _number(value)
            elif kind == "Boolean":
                text = "true" if value else "false"
            elif kind == "Integer":
                text = str(int(value))
            else:
                text = str(value)
            _sub(p, f"ssv:{kind}", value=text)
        return root if len(params) else None

    def write(self, out: pathlib.Path) -> SSPExport:
        self.classify()
        if not self.fmus:
            raise ConfigError("the scenario has no FMU component: there is nothing to "
                              "export (" + "; ".join(self.report_lines) + ")",
                              file=self.scenario.file)
        fmu_names: dict[str, str] = {}
        for _comp, path in self.fmus.values():
            if str(path) not in fmu_names:
                stem, n = path.stem, 1
                name = f"{stem}.fmu"
                while name in fmu_names.values():
                    n += 1
                    name = f"{stem}_{n}.fmu"
                fmu_names[str(path)] = name
        sets = {name: self.parameter_set(comp, path) for name, (comp, path) in self.fmus.items()}
        bindings = {name: f"{name}.ssv" for name, s in sets.items() if s is not None}
        root = self.ssd(fmu_names, bindings)
        shown = f"{out}!{SSD_NAME}"
        validate(root, "ssd", shown)
        for name, s in sets.items():
            if s is not None:
                validate(s, "ssv", f"{out}!resources/{name}.ssv")
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        os.close(fd)
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
                zf.writestr(SSD_NAME, _text(root))
                for path_text, name in fmu_names.items():
                    zf.write(path_text, f"resources/{name}")
                for name, s in sets.items():
                    if s is not None:
                        zf.writestr(f"resources/{name}.ssv", _text(s))
            os.replace(tmp, out)
        except BaseException:
            pathlib.Path(tmp).unlink(missing_ok=True)
            raise
        return SSPExport(out, list(self.fmus), self.report_lines)


def _text(root: etree._Element) -> bytes:
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _safe(name: str) -> str:
    return name.strip() or "system"


def export_ssp(scenario: Scenario, out: str | os.PathLike) -> SSPExport:
    """Write ``scenario`` as an SSP archive.

    Parameters
    ----------
    scenario : cosim.Scenario
        The scenario (its base run; variants are not exported).
    out : path
        The ``.ssp`` file to write (replaced atomically).

    Returns
    -------
    SSPExport
        The archive, the components in it and one line per thing left out.

    Raises
    ------
    ConfigError
        ``out`` does not end in ``.ssp``, or the scenario has no FMU component.
    """
    p = pathlib.Path(out)
    if p.suffix.lower() != ".ssp":
        raise ConfigError("expected a file name ending in .ssp", key="--out", value=str(out))
    return _Writer(scenario).write(p)
