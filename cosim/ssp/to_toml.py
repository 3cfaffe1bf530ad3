"""The scenario of an SSP system as a TOML file (``cosim scenario from-ssp``).

The file is the document :func:`cosim.ssp.read.read_ssp` builds, written as TOML: it
runs to the same numbers as the SSP system (bit for bit: the values are written with
``repr``, which reads back exactly).  The FMUs of an ``.ssd`` are referenced where they
are (relative to the TOML file); those of an ``.ssp`` archive are copied into a folder
beside it (``<file stem>_fmus/``), so that the scenario does not depend on a cache.
Each component's table says which SSP element it came from.
"""

from __future__ import annotations

import os
import pathlib
import shutil

from cosim.code.entries import toml_key, toml_value
from cosim.errors import ConfigError
from cosim.ssp.read import SSPImport, read_ssp

__all__ = ["scenario_toml", "write_scenario_toml"]


def scenario_toml(imported: SSPImport, fmu_paths: dict[str, str], source: str) -> str:
    """The TOML text of an imported system.

    Parameters
    ----------
    imported : SSPImport
        What :func:`read_ssp` returned.
    fmu_paths : dict
        Component name -> the ``fmu`` value to write (relative to the TOML file).
    source : str
        The SSP file, as the user named it (for the header comment).

    Returns
    -------
    str
    """
    doc = imported.doc
    lines = [f"# The scenario of the SSP system {source}, written by "
             f"'cosim scenario from-ssp'.", "# It runs to the same numbers as the SSP file; "
             "add controllers, effects, plots and variants below (docs/master.md).", ""]
    for key in ("title", "description"):
        if key in doc:
            lines.append(f"{key} = {toml_value(doc[key])}")
    lines.append("connections = [")
    lines += [f"    {toml_value(c)}," for c in doc["connections"]]
    lines += ["]", "", "[simulation]"]
    lines += [f"{k} = {toml_value(v)}" for k, v in doc["simulation"].items()]
    for name, table in doc["components"].items():
        lines += ["", f"[components.{toml_key([name])}]  # SSP: {imported.names[name]}"]
        for k, v in table.items():
            shown = fmu_paths[name] if k == "fmu" else v
            lines.append(f"{toml_key([k])} = {toml_value(shown)}")
    return "\n".join(lines) + "\n"


def write_scenario_toml(system: str | os.PathLike, out: str | os.PathLike,
                        force: bool = False) -> pathlib.Path:
    """Write the TOML scenario of an SSP system.

    Parameters
    ----------
    system : path
        The ``.ssp`` or ``.ssd`` file.
    out : path
        The TOML file to write.
    force : bool
        Overwrite ``out`` (and the FMUs copied beside it) if they exist.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    ConfigError
        ``out`` exists and ``force`` is false.
    SSPError
        See :func:`read_ssp`.
    """
    out_path = pathlib.Path(out)
    if out_path.exists() and not force:
        raise ConfigError("exists already; use --force to overwrite it", file=str(out_path))
    imported = read_ssp(system)
    folder = out_path.resolve().parent
    archive = pathlib.Path(system).suffix.lower() == ".ssp"
    copies = folder / f"{out_path.stem}_fmus"
    fmu_paths: dict[str, str] = {}
    for name, table in imported.doc["components"].items():
        if "fmu" not in table:
            continue
        fmu = pathlib.Path(table["fmu"])
        if archive:
            copies.mkdir(parents=True, exist_ok=True)
            target = copies / fmu.relative_to(imported.base_dir).as_posix().replace("/", "_")
            if not target.exists() or force:
                shutil.copyfile(fmu, target)
            fmu = target
        fmu_paths[name] = pathlib.Path(os.path.relpath(fmu, folder)).as_posix()
    text = scenario_toml(imported, fmu_paths, str(system))
    folder.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, out_path)
    return out_path
