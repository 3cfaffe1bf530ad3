"""Reading FMU files: model description, variables, feedthrough, platform check.

Everything here is static information about an ``.fmu`` file, cached per process
(keyed by path, size and modification time), so building a component for every run
of a sweep costs a dictionary look-up, not an unzip.
"""

from __future__ import annotations

import atexit
import os
import pathlib
import shutil
import threading
import zipfile
from dataclasses import dataclass

import fmpy
from fmpy.model_description import ModelDescription, read_model_description

from .errors import FMULoadError

__all__ = ["FMUInfo", "load_fmu_info", "describe_fmu", "REAL_TYPES"]

#: Variable types exchanged as floats by the master.
REAL_TYPES = ("Real", "Float64", "Float32")

_cache: dict[tuple, "FMUInfo"] = {}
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
        2 or 3.
    inputs, outputs : tuple of str
        Real-typed input and output names, in model-description order.
    feedthrough : dict of str to frozenset of str
        Output -> inputs it depends on directly (from ModelStructure; an output
        without a ``dependencies`` attribute depends on every input).
    """

    path: pathlib.Path
    md: ModelDescription
    fmi_version: int
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    feedthrough: dict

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
                    d = fmpy.extract(str(self.path))
                except (zipfile.BadZipFile, OSError) as exc:
                    raise FMULoadError(f"{self.path}: cannot extract the FMU ({exc})") from None
                _unzipped.append(d)
                object.__setattr__(self, "_dir", d)
            return d


@atexit.register
def _cleanup() -> None:  # pragma: no cover - process exit
    for d in _unzipped:
        shutil.rmtree(d, ignore_errors=True)


def _feedthrough(md: ModelDescription, inputs: tuple[str, ...],
                 outputs: tuple[str, ...]) -> dict:
    declared = {u.variable.name: u for u in md.outputs}
    ft = {}
    for o in outputs:
        unknown = declared.get(o)
        if unknown is None or unknown.dependencies is None:
            deps = frozenset(inputs)
        else:
            deps = frozenset(d.name for d in unknown.dependencies if d.name in inputs)
        if deps:
            ft[o] = deps
    return ft


def load_fmu_info(path: str | os.PathLike) -> FMUInfo:
    """Read and check an FMU file (cached).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.fmu`` file.

    Returns
    -------
    FMUInfo
        Its static information (cached by path, size and modification time).

    Raises
    ------
    FMULoadError
        Not a file, not a zip archive, no valid model description, FMI 1.0, no
        interface, or no binary for this platform.
    """
    p = pathlib.Path(path)
    try:
        st = p.stat()
    except OSError:
        raise FMULoadError(f"{p}: no such FMU file") from None
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    with _lock:
        if key in _cache:
            return _cache[key]
    if not zipfile.is_zipfile(p):
        raise FMULoadError(f"{p}: not an FMU (not a zip archive; the file may be corrupt or "
                           f"truncated)")
    try:
        md = read_model_description(str(p), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exceptions here
        raise FMULoadError(f"{p}: cannot read modelDescription.xml ({exc})") from None
    if md.fmiVersion not in ("2.0",) and not md.fmiVersion.startswith("3."):
        raise FMULoadError(f"{p}: FMI {md.fmiVersion} is not supported (FMI 2.0 and 3.0 only)")
    if md.coSimulation is None and md.modelExchange is None:
        raise FMULoadError(f"{p}: the FMU offers neither Co-Simulation nor Model Exchange")
    try:
        platforms = fmpy.supported_platforms(str(p))
    except zipfile.BadZipFile as exc:
        raise FMULoadError(f"{p}: corrupt FMU archive ({exc})") from None
    if fmpy.platform not in platforms:
        raise FMULoadError(f"{p}: the FMU has no binary for this platform ({fmpy.platform}); "
                           f"it has: {', '.join(platforms) or 'none'}")
    inputs = tuple(v.name for v in md.modelVariables
                   if v.causality == "input" and v.type in REAL_TYPES)
    outputs = tuple(v.name for v in md.modelVariables
                    if v.causality == "output" and v.type in REAL_TYPES)
    info = FMUInfo(p, md, 2 if md.fmiVersion == "2.0" else 3, inputs, outputs,
                   _feedthrough(md, inputs, outputs))
    with _lock:
        _cache[key] = info
    return info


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
    if md.description:
        lines.append(f"  {md.description}")
    ex = md.defaultExperiment
    if ex is not None:
        parts = [f"{k} {getattr(ex, a)}" for k, a in (("start", "startTime"), ("stop", "stopTime"),
                                                        ("step", "stepSize"))
                 if getattr(ex, a, None) is not None]
        lines.append(f"  default experiment: {', '.join(parts) or 'none'}")
    rows = [("name", "causality", "type", "unit", "start", "description")]
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None
                          and getattr(v.declaredType, "unit", None) else "")
        rows.append((v.name, v.causality or "", v.type, unit or "",
                     "" if v.start is None else str(v.start), v.description or ""))
    widths = [max(len(r[k]) for r in rows) for k in range(5)]
    for r in rows:
        lines.append("  " + "  ".join(r[k].ljust(widths[k]) for k in range(5)) + "  " + r[5])
    ft = ", ".join(f"{o} <- {{{', '.join(sorted(d))}}}" for o, d in info.feedthrough.items())
    lines.append(f"  direct feedthrough: {ft or 'none'}")
    return "\n".join(lines)
