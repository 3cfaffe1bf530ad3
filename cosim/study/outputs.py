"""Writing a sweep's outputs: tables (CSV), critical values (JSON, CSV), plots, metadata.

Files in the output directory:

``summary.csv``
    One row per grid point, in grid order: ``index, variant``, the axes, the metrics,
    ``meets_criterion`` (when the sweep has a criterion), ``status, reason,
    diverged_time, key``.  Floats are written with ``repr`` (exact round trip);
    ``nan`` marks a metric that has no value (failed or diverged run).
``refinement.csv``
    The runs of the bisection (same columns, ``index = -1``).
``replicates.csv``
    With ``[replicates]``: one row per replicate run (grid, ``index`` of its point, and
    bisection, ``index = -1``) with its ``replicate`` number; ``summary.csv`` then
    holds the statistics (:mod:`cosim.study.replicate_rows`).
``critical.json`` / ``critical.csv``
    One entry per criterion and line (variant x other axes): status, critical value,
    bracketing interval, tolerance, message.
``sweep.json``
    What ran: sweep file, base scenario, counts, executor, wall time.
plots
    One file per ``[[plot]]`` (see :mod:`cosim.study.plots`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from ..atomic import atomic_path
from .replicate_rows import replicate_columns

__all__ = ["write_outputs", "format_value", "table_csv"]


def format_value(value: Any) -> str:
    """CSV text of a table cell (``repr`` for floats, ``true``/``false`` for booleans)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def table_csv(columns: list[str], rows: list[dict]) -> str:
    """The CSV text of a table."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([format_value(r.get(c, "")) for c in columns])
    return buf.getvalue()


def _write(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _none_if_nan(x):
    return None if isinstance(x, float) and math.isnan(x) else x


def write_outputs(result) -> None:
    """Write every output file of a :class:`~cosim.study.sweep.SweepResult`."""
    out = Path(result.out_dir)
    _write(out / "summary.csv", table_csv(result.columns, result.rows))
    _write(out / "refinement.csv", table_csv(result.columns, result.refinement))
    if result.config.replicates is not None:
        _write(out / "replicates.csv", table_csv(replicate_columns(result.config),
                                                 result.replicate_rows))
    crit = [{"criterion_name": c["criterion_name"], "criterion": c["criterion"],
             "line": c["line"], "variant": c["variant"], "others": c["others"],
             "axis": c["axis"], **c["result"].to_dict()}
            for c in result.critical]
    _write(out / "critical.json", json.dumps(crit, indent=1, default=repr) + "\n")
    cols = ["criterion_name", "criterion", "line", "variant", "axis", "status", "critical",
            "lower", "upper",
            "relative_width", "rtol", "converged", "message"]
    rows = [{k: ("" if c.get(k) is None else c.get(k)) for k in cols} for c in crit]
    _write(out / "critical.csv", table_csv(cols, rows))
    cfg = result.config
    meta = {"sweep": str(cfg.file), "name": cfg.name,
            "base": None if cfg.base is None else str(cfg.base),
            "runner": cfg.runner,
            "points": len(result.rows), "computed": result.n_computed,
            "reused": result.n_reused, "ok": result.count("ok"),
            "diverged": result.count("diverged"), "failed": result.count("failed"),
            "refinement_runs": len(result.refinement), "executor": result.executor,
            "wall_time_s": result.wall_time}
    _write(out / "sweep.json", json.dumps(meta, indent=1) + "\n")
    if cfg.plots:
        from .plots import plot_metric

        for spec in cfg.plots:
            plot_metric(result, spec, out / spec.file)
