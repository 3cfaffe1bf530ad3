"""Reading FMU files: model description, variables, feedthrough, platform check.

Everything here is static information about an ``.fmu`` file, cached per process
(keyed by path, size and modification time), so building a component for every run
of a sweep costs a dictionary look-up, not an unzip.
"""

from __future__ import annotations

import atexit
import logging
import os
import pathlib
import shutil
import tempfile
import threading
import zipfile
import zlib
from dataclasses import dataclass

import fmpy
from fmpy.model_description import ModelDescription, read_model_description

from cosim.errors import FMULoadError
from cosim.process.scratch import scratch_root

from .fmu_signals import element_names, left_out, port_type

__all__ = ["FMUInfo", "load_fmu_info", "describe_fmu", "REAL_TYPES", "extracted_count",
           "hand_over_extracted", "adopt_extracted"]

#: Variable types exchanged as floats by the master.
REAL_TYPES = ("Real", "Float64", "Float32")

_log = logging.getLogger(__name__)
_cache: dict[tuple, FMUInfo] = {}
_lock = threading.Lock()
_unzipped: list[str] = []


@dataclass(frozen=True)
class FMUInfo:
    """Static information about one FMU file.

    Attributes
    ----------
    path : pathlib.Path
        The ``.fmu`` file.
    md : fmpy.model_description.ModelDescription
        The parsed model description.
    fmi_version : int
        1, 2 or 3.
    inputs, outputs : tuple of str
        Input and output port names, in model-description order: the variables of a
        numeric type (Real, Integer, Enumeration, Boolean; FMI 3: Float32/64, Int8 ..
        UInt64, Boolean), carried as float64 signals (:mod:`cosim.fmi.fmu_signals`); the
        elements of an FMI 3 array as ``name[i,j]`` (a size given by a structural
        parameter is its start value).  Inputs and outputs that are not ports are
        named in one WARNING when the file is first loaded.
    feedthrough : dict of str to frozenset of str
        Output -> inputs it depends on directly (from ModelStructure; an output
        without a ``dependencies`` attribute depends on every input).
    ports : dict of str to (str, int)
        Port name -> (variable name, element index): a scalar is its own port, an
        FMI 3 array has one port ``name[i,j]`` per element.
    description_only : bool
        The model description of an FMU that ships C sources and no binary for this
        platform, read without building one (``load_fmu_info(path, build=False)``):
        enough to check a configuration, not to instantiate the FMU.
    """

    path: pathlib.Path
    md: ModelDescription
    fmi_version: int
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    feedthrough: dict
    ports: dict = None  # type: ignore[assignment]
    description_only: bool = False

    @property
    def variables(self) -> dict:
        """Name -> fmpy ``ModelVariable``."""
        return {v.name: v for v in self.md.modelVariables}

    def unzip_dir(self) -> str:
        """Directory of the extracted FMU (extracted once per process)."""
        with _lock:
            d = getattr(self, "_dir", None)
            if d is None or not os.path.isdir(d):
                try:
                    d = fmpy.extract(str(self.path),
                                     unzipdir=tempfile.mkdtemp(dir=scratch_root()))
                except (zipfile.BadZipFile, OSError, zlib.error, EOFError) as exc:
                    # zlib.error, EOFError: a damaged member of a valid archive
                    raise FMULoadError(f"{self.path}: cannot extract the FMU: the archive is "
                                       f"damaged ({exc})") from None
                _unzipped.append(d)
                object.__setattr__(self, "_dir", d)
            return d


@atexit.register
def _cleanup() -> None:  # pragma: no cover - process exit
    for d in _unzipped:
        shutil.rmtree(d, ignore_errors=True)


def _feedthrough(md: ModelDescription, inputs: tuple[str, ...], outputs: tuple[str, ...],
                 ports: dict) -> dict:
    """Output port -> input ports it depends on (an array's elements all depend on what
    the array variable depends on)."""
    declared = {u.variable.name: u for u in md.outputs}
    elements: dict[str, list[str]] = {}
    for n in inputs:
        elements.setdefault(ports[n][0], []).append(n)
    ft = {}
    for o in outputs:
        unknown = declared.get(ports[o][0])
        if unknown is None or unknown.dependencies is None:
            deps = frozenset(inputs)
        else:
            deps = frozenset(e for d in unknown.dependencies for e in elements.get(d.name, ()))
        if deps:
            ft[o] = deps
    return ft


#: FMI 1.0 Co-Simulation capabilities (``Implementation/*/Capabilities``) read into
#: ``md.coSimulation``, which fmpy leaves at their defaults
_FMI1_CAPABILITIES = ("canHandleVariableCommunicationStepSize", "canInterpolateInputs")


def _fmi1_details(p: pathlib.Path, md: ModelDescription) -> None:
    """FMI 1.0: what fmpy does not read from the model description: ``md.outputs`` from
    the outputs' ``DirectDependency`` elements (an output without one depends on every
    input, one with an empty one on none) and the Co-Simulation capabilities."""
    import xml.etree.ElementTree as ET

    from fmpy.model_description import Unknown

    try:
        with zipfile.ZipFile(p) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (zipfile.BadZipFile, KeyError, ET.ParseError, OSError) as exc:
        raise FMULoadError(f"{p}: cannot read modelDescription.xml ({exc})") from None
    variables = {v.name: v for v in md.modelVariables}
    md.outputs = []
    for sv in root.iter("ScalarVariable"):
        v = variables.get(sv.get("name", ""))
        if v is None or v.causality != "output":
            continue
        unknown = Unknown(variable=v)
        dep = sv.find("DirectDependency")
        if dep is not None:
            names = [(n.text or "").strip() for n in dep.findall("Name")]
            unknown.dependencies = [variables[n] for n in names if n in variables]
        md.outputs.append(unknown)
    caps = root.find("Implementation/*/Capabilities")
    if md.coSimulation is not None and caps is not None:
        for name in _FMI1_CAPABILITIES:
            setattr(md.coSimulation, name, caps.get(name, "false") in ("true", "1"))


def _check_binaries(p: pathlib.Path, md: ModelDescription) -> None:
    """Each interface's model identifier must name a binary of this platform."""
    with zipfile.ZipFile(p) as z:
        names = set(z.namelist())
    folder = (f"binaries/{fmpy.platform_tuple if md.fmiVersion.startswith('3.') else fmpy.platform}"
              f"/")
    present = sorted(n for n in names if n.startswith(folder) and n != folder)
    for kind, iface in (("Co-Simulation", md.coSimulation), ("Model Exchange", md.modelExchange)):
        if iface is None:
            continue
        wanted = folder + iface.modelIdentifier + fmpy.sharedLibraryExtension
        if wanted not in names:
            raise FMULoadError(f"{p}: the {kind} model identifier {iface.modelIdentifier!r} "
                               f"names no binary of this platform (expected {wanted}; the "
                               f"FMU has: {', '.join(present) or 'none'})")


_TYPE_CLASS = {"Float64": "Real", "Float32": "Real", "Int32": "Integer"}


def _check_input_references(p: pathlib.Path, md: ModelDescription) -> None:
    """An input must not share its value reference with another variable of its type:
    a value set for one would overwrite the other (silently wrong results)."""
    owners: dict[tuple[str, int], list] = {}
    for v in md.modelVariables:
        owners.setdefault((_TYPE_CLASS.get(v.type, v.type), v.valueReference), []).append(v)
    for (kind, vr), group in owners.items():
        inputs = [v for v in group if v.causality == "input"]
        if inputs and len(group) > 1:
            first = inputs[0]
            other = next(v for v in group if v is not first)
            raise FMULoadError(
                f"{p}: {first.causality} {first.name!r} and {other.causality} {other.name!r} "
                f"share the value reference {vr} ({kind}): a value set for one would "
                f"overwrite the other; the FMU's model description is inconsistent")


def load_fmu_info(path: str | os.PathLike, *, build: bool = True) -> FMUInfo:
    """Read and check an FMU file (cached).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.fmu`` file.
    build : bool
        For an FMU that ships C sources and no binary for this platform: build the
        binary (True, the default: the information of the built copy) or read the
        file's own model description, compiling nothing (False: what a scenario is
        checked against; such an information cannot be instantiated).

    Returns
    -------
    FMUInfo
        Its static information (cached by path, size and modification time).

    Raises
    ------
    FMULoadError
        Not a file, not a zip archive, no valid model description, an FMI version
        other than 1.0, 2.0 and 3.x, no interface, or no binary for this platform and
        no C sources (an FMU that ships C sources and no binary for this platform is
        built from them, once, into the FMU cache: :mod:`fmus.source_fmu`).
    BuildError
        The FMU's C sources do not compile, or there is no C compiler.
    """
    p = pathlib.Path(path)
    try:
        st = p.stat()
    except OSError:
        raise FMULoadError(f"{p}: no such FMU file") from None
    key: tuple[str | int, ...] = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    with _lock:
        if key in _cache:
            return _cache[key]
        if not build and key + ("sources",) in _cache:
            return _cache[key + ("sources",)]
    if not zipfile.is_zipfile(p):
        raise FMULoadError(f"{p}: not an FMU (not a zip archive; the file may be corrupt or "
                           f"truncated)")
    try:
        md = read_model_description(str(p), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exceptions here
        raise FMULoadError(f"{p}: cannot read modelDescription.xml ({exc})") from None
    if md.fmiVersion not in ("1.0", "2.0") and not md.fmiVersion.startswith("3."):
        raise FMULoadError(f"{p}: FMI {md.fmiVersion} is not supported (FMI 1.0, 2.0 and 3.0 "
                           f"are)")
    if md.coSimulation is None and md.modelExchange is None:
        if getattr(md, "scheduledExecution", None) is not None:
            raise FMULoadError(f"{p}: the FMU offers Scheduled Execution only; Scheduled "
                               f"Execution is not supported (Co-Simulation and Model "
                               f"Exchange are)")
        raise FMULoadError(f"{p}: the FMU offers neither Co-Simulation nor Model Exchange")
    try:
        platforms = fmpy.supported_platforms(str(p))
    except zipfile.BadZipFile as exc:
        raise FMULoadError(f"{p}: corrupt FMU archive ({exc})") from None
    from_sources = fmpy.platform not in platforms
    if from_sources:
        if "c-code" not in platforms:
            raise FMULoadError(f"{p}: the FMU has no binary for this platform "
                               f"({fmpy.platform}) and no C sources to build one from; it "
                               f"has: {', '.join(platforms) or 'none'}")
        if build:  # sources: a binary built for this platform, cached
            info = load_fmu_info(_built_from_sources(p))
            with _lock:
                _cache[key] = info
            return info
        key += ("sources",)  # the file's own description, no binary
    else:
        _check_binaries(p, md)
    _check_input_references(p, md)
    fmi_version = {"1.0": 1, "2.0": 2}.get(md.fmiVersion, 3)
    if fmi_version == 1:
        _fmi1_details(p, md)
    ports: dict[str, tuple[str, int]] = {}
    for v in md.modelVariables:
        if v.causality in ("input", "output") and port_type(fmi_version, v) is not None:
            for k, element in enumerate(element_names(v)):
                ports[element] = (v.name, k)
    missing = left_out(fmi_version, md.modelVariables)
    if missing and not from_sources:  # never silently absent from the results (once per
        # file and process: the binary built from the sources says it, when it is run)
        _log.warning("the FMU %s: not ports, so neither connected nor recorded: %s", p,
                     ", ".join(missing))
    kind = {v.name: v.causality for v in md.modelVariables}
    inputs = tuple(n for n, (v, _) in ports.items() if kind[v] == "input")
    outputs = tuple(n for n, (v, _) in ports.items() if kind[v] == "output")
    info = FMUInfo(p, md, fmi_version, inputs, outputs,
                   _feedthrough(md, inputs, outputs, ports), ports,
                   description_only=from_sources)
    with _lock:
        _cache[key] = info
    return info


def _built_from_sources(p: pathlib.Path) -> pathlib.Path:
    """The FMU ``p`` with a binary for this platform compiled from the C sources it ships
    (:mod:`fmus.source_fmu`: built once into the FMU cache, the file itself unchanged)."""
    try:
        from fmus.source_fmu import with_platform_binary
    except ImportError as exc:  # pragma: no cover - fmus is part of the distribution
        raise FMULoadError(f"{p}: the FMU has no binary for this platform ({fmpy.platform}); "
                           f"building one from its C sources needs fmus ({exc})") from None
    return with_platform_binary(p)


def describe_fmu(path: str | os.PathLike) -> str:
    """A text table of an FMU's variables: name, causality, type, unit, start, description.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.fmu`` file.

    Returns
    -------
    str
        Header (model, FMI version, interfaces, capability flags), one line per
        variable and the direct feedthrough (what ``cosim info`` prints).
    """
    info = load_fmu_info(path)
    md = info.md
    cs = md.coSimulation
    kinds = " + ".join(k for k, x in (("Co-Simulation", md.coSimulation),
                                      ("Model Exchange", md.modelExchange)) if x is not None)
    lines = [f"{md.modelName}  (FMI {md.fmiVersion} {kinds}, {info.path})",
             f"  generated by {md.generationTool or '?'}; guid {md.guid}",
             f"  canGetAndSetFMUstate={getattr(cs, 'canGetAndSetFMUstate', False)}, "
             f"canHandleVariableCommunicationStepSize="
             f"{getattr(cs, 'canHandleVariableCommunicationStepSize', False)}, "
             f"canInterpolateInputs={getattr(cs, 'canInterpolateInputs', False)}"]
    if getattr(cs, "hasEventMode", False):  # FMI 3.0 Co-Simulation Event Mode
        lines[-1] += (f", hasEventMode=True, mightReturnEarlyFromDoStep="
                      f"{getattr(cs, 'mightReturnEarlyFromDoStep', False)}")
    if md.description:
        lines.append(f"  {md.description}")
    ex = md.defaultExperiment
    if ex is not None:
        parts = [f"{k} {getattr(ex, a)}" for k, a in (("start", "startTime"), ("stop", "stopTime"),
                                                        ("step", "stepSize"))
                 if getattr(ex, a, None) is not None]
        lines.append(f"  default experiment: {', '.join(parts) or 'none'}")
    rows = [("name", "causality", "type", "unit", "start", "description")]
    enums: dict = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None
                          and getattr(v.declaredType, "unit", None) else "")
        vtype = v.type
        if v.type == "Enumeration" and v.declaredType is not None:
            vtype = f"Enumeration ({v.declaredType.name})"
            enums[v.declaredType.name] = v.declaredType
        rows.append((v.name, v.causality or "", vtype, unit or "",
                     "" if v.start is None else str(v.start), v.description or ""))
    widths = [max(len(r[k]) for r in rows) for k in range(5)]
    for r in rows:
        lines.append("  " + "  ".join(r[k].ljust(widths[k]) for k in range(5)) + "  " + r[5])
    for name, t in enums.items():
        items = ", ".join(f"{i.name} = {i.value}" for i in getattr(t, "items", []))
        lines.append(f"  enumeration {name}: {items}")
    ft = ", ".join(f"{o} <- {{{', '.join(sorted(d))}}}" for o, d in info.feedthrough.items())
    lines.append(f"  direct feedthrough: {ft or 'none'}")
    return "\n".join(lines)


# ----------------------------------------------- extracted FMUs across processes
def extracted_count() -> int:
    """How many FMU folders this process has extracted so far (a mark for
    :func:`hand_over_extracted`).

    Returns
    -------
    int
    """
    return len(_unzipped)


def hand_over_extracted(since: int) -> list[tuple[tuple, str]]:
    """The FMUs this process extracted after the mark ``since`` (``(cache key,
    folder)``), for a parent process to adopt (:mod:`cosim.runtime.supervisor`: the
    next child, the next sweep point, does not extract them again); the folders of no
    cached model description are removed.

    Parameters
    ----------
    since : int
        A mark from :func:`extracted_count`.

    Returns
    -------
    list of (tuple, str)
    """
    new = set(_unzipped[since:])
    adopted = [(key, info.__dict__["_dir"]) for key, info in _cache.items()
               if info.__dict__.get("_dir") in new]
    for d in new - {d for _, d in adopted}:
        shutil.rmtree(d, ignore_errors=True)
    return adopted


def adopt_extracted(extracted: list[tuple[tuple, str]]) -> None:
    """Take over folders a child process extracted (:func:`hand_over_extracted`): a
    cached model description without a folder gets it (removed when this process
    exits); a folder not needed is removed.

    Parameters
    ----------
    extracted : list of (tuple, str)
        What the child handed over.
    """
    for key, d in extracted:
        info = _cache.get(key)
        have = info.__dict__.get("_dir") if info is not None else None
        if info is None or (have is not None and os.path.isdir(have)):
            shutil.rmtree(d, ignore_errors=True)
            continue
        object.__setattr__(info, "_dir", d)
        _unzipped.append(d)  # removed when this process exits
