"""Short text and HTML displays of results and scenarios (notebooks, the REPL).

``repr()`` of a :class:`~cosim.results.run_result.RunResult` or
:class:`~cosim.study.sweep.SweepResult` is a few lines (status, points, time span, the
signals' count and first names), never the data; ``_repr_html_`` (what Jupyter shows)
is a small table of the same, with each signal's unit and range for a run, the critical
values for a sweep.  Both are bounded in length whatever the size of the result:
at most :data:`MAX_NAMES` names in text, :data:`MAX_ROWS` rows in HTML.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence

from cosim.time_format import format_time

__all__ = ["MAX_NAMES", "MAX_ROWS", "names_text", "html_summary", "run_text", "run_html",
           "sweep_text", "sweep_html", "scenario_html"]

#: Names listed in a text display before "... (N more)".
MAX_NAMES = 6
#: Rows of an HTML table before "N more".
MAX_ROWS = 12
#: Characters of a message shown.
MAX_MESSAGE = 160


def _esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def _short(text: str, limit: int = MAX_MESSAGE) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def names_text(names: Sequence[str], limit: int = MAX_NAMES) -> str:
    """``"a, b, c, ... (4 more)"``.

    Parameters
    ----------
    names : sequence of str
    limit : int
        Names shown.

    Returns
    -------
    str
    """
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names) - limit} more)" if len(names) > limit else "")


def html_summary(title: str, fields: Iterable[tuple[str, object]],
                 table: tuple[Sequence[str], Sequence[Sequence[object]]] | None = None) -> str:
    """A heading, a list of ``name: value`` fields and an optional table (at most
    :data:`MAX_ROWS` rows, then a line saying how many more).

    Parameters
    ----------
    title : str
    fields : iterable of (str, object)
    table : (header, rows), optional

    Returns
    -------
    str
    """
    items = "".join(f"<tr><th style='text-align:left'>{_esc(k)}</th>"
                    f"<td style='text-align:left'>{_esc(v)}</td></tr>" for k, v in fields)
    out = f"<div><b>{_esc(title)}</b><table>{items}</table>"
    if table is not None:
        head, rows = table
        body = "".join("<tr>" + "".join(f"<td>{_esc(c)}</td>" for c in row) + "</tr>"
                       for row in rows[:MAX_ROWS])
        more = (f"<p>... {len(rows) - MAX_ROWS} more</p>" if len(rows) > MAX_ROWS else "")
        out += ("<table><tr>" + "".join(f"<th>{_esc(h)}</th>" for h in head) + "</tr>"
                + body + "</table>" + more)
    return out + "</div>"


# --------------------------------------------------------------------------- runs
def _signals(result) -> list[str]:
    return [n for n in result.names if n != "time"]


def _units(result) -> dict[str, str]:
    declared = result.metadata.get("signals", {}) if isinstance(result.metadata, dict) else {}
    return {n: (declared.get(n) or {}).get("unit", "") for n in _signals(result)}


def _span(result) -> str:
    if not len(result.data):
        return "nothing recorded" if not result.rows else f"{result.rows} points (in the CSV)"
    step = result.metadata.get("step") if isinstance(result.metadata, dict) else None
    return (f"{result.rows} points, t = {format_time(result.time[0], step)} .. "
            f"{format_time(result.time[-1], step)} s")


def run_text(result) -> str:
    """The text display of a :class:`~cosim.results.run_result.RunResult` (a few lines)."""
    units = _units(result)
    names = [f"{n} [{u}]" if u else n for n, u in units.items()]
    wall = result.metadata.get("wall_time_s") if isinstance(result.metadata, dict) else None
    lines = [f"<RunResult {result.status}: {_span(result)}"
             + (f", {wall:.3g} s wall" if wall is not None else ""),
             f"  {len(names)} signals: {names_text(names)}"]
    if result.message:
        lines.append(f"  message: {_short(result.message)}")
    return "\n".join(lines) + ">"


def run_html(result) -> str:
    """The HTML display of a :class:`~cosim.results.run_result.RunResult`: its summary and one row
    per signal (unit, minimum, maximum, final value)."""
    units = _units(result)
    rows = []
    for n in _signals(result):
        x = result.data[n]
        if not len(x) or x.dtype == object:
            rows.append([n, units[n], "", "", str(x[-1]) if len(x) else ""])
        else:
            rows.append([n, units[n], f"{x.min():.6g}", f"{x.max():.6g}", f"{x[-1]:.6g}"])
    fields = [("status", result.status), ("points", _span(result))]
    if result.message:
        fields.append(("message", _short(result.message)))
    title = result.metadata.get("title", "") if isinstance(result.metadata, dict) else ""
    return html_summary(f"RunResult {title}".strip(), fields,
                        (["signal", "unit", "min", "max", "final"], rows))


# ------------------------------------------------------------------------- sweeps
def _critical_rows(result) -> list[list[str]]:
    rows = []
    for c in result.critical:
        r = c["result"]
        value = "" if r.critical is None else f"{r.critical:.4g}"
        rows.append([c["criterion_name"], c["line"], r.status, value])
    return rows


def sweep_text(result) -> str:
    """The text display of a :class:`~cosim.study.sweep.SweepResult` (a few lines)."""
    cfg = result.config
    lines = [f"<SweepResult {cfg.name}: {len(result.rows)} points ({result.count('ok')} ok, "
             f"{result.count('diverged')} diverged, {result.count('failed')} failed), "
             f"{result.wall_time:.3g} s",
             f"  axes: {names_text([a.key for a in cfg.axes])}; "
             f"metrics: {names_text([m.name for m in cfg.metrics])}"]
    crit = _critical_rows(result)
    if crit:
        lines.append(f"  critical: {names_text([f'{r[1]}: {r[3] or r[2]}' for r in crit], 3)}")
    lines.append(f"  results in {result.out_dir}")
    return "\n".join(lines) + ">"


def sweep_html(result) -> str:
    """The HTML display of a :class:`~cosim.study.sweep.SweepResult`: counts, axes,
    metrics and the critical values."""
    cfg = result.config
    fields = [("points", f"{len(result.rows)} ({result.count('ok')} ok, "
                         f"{result.count('diverged')} diverged, {result.count('failed')} "
                         f"failed)"),
              ("axes", names_text([a.key for a in cfg.axes])),
              ("metrics", names_text([m.name for m in cfg.metrics])),
              ("results in", result.out_dir)]
    return html_summary(f"SweepResult {cfg.name}", fields,
                        (["criterion", "line", "status", "critical"], _critical_rows(result)))


# ---------------------------------------------------------------------- scenarios
def _scenario_fields(scenario) -> list[tuple[str, str]]:
    o = scenario.spec.options
    comps = [c.name for c in scenario.spec.components]
    return [("file", scenario.file or "(dict)"),
            ("time", f"{o.start:g} .. {o.stop:g} s, step {o.step:g} s"),
            ("components", names_text(comps)),
            ("variants", names_text(list(scenario.variants)) or "(none)")]


def scenario_html(scenario) -> str:
    """The HTML display of a :class:`~cosim.scenario.Scenario`: title, file, time span,
    components, variants."""
    title = scenario.title + (f" [{scenario.variant}]" if scenario.variant else "")
    return html_summary(f"Scenario {title}", _scenario_fields(scenario))
