"""A single self-contained HTML page per run or sweep (``report.html``).

Everything is inside the file: figures as ``data:`` URIs (PNG; SVG figures as SVG),
tables, the configuration, versions, status and failures; no script, no style
sheet to fetch, so the page opens from the file system, by mail or in an archive.

* :func:`write_run_report`: what ``cosim run`` writes next to ``result.csv``: the
  status, the figures, one row per run (status, points, time span, wall time,
  message), for every recorded signal its unit, minimum, maximum and final value per
  run, the scenario file and overrides, the versions.
* :func:`write_sweep_report`: what ``cosim sweep`` writes next to ``summary.csv``:
  counts and wall time, the figures, the critical values (``critical.csv``), the
  failed or diverged points with their reasons, the summary table (``summary.csv``),
  the sweep file and its base scenario, the versions.

Figures come first, tables after.  Nothing is wider than the page: text cells
(messages, reasons) wrap, a table wider than the page scrolls inside its own box, a
long one (more than :data:`SCROLL_ROWS` rows) too.

Numbers are shown to 6 significant digits; each table cell of a float carries the
exact value written in the CSV files in its ``title`` attribute.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import pathlib
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from cosim.atomic import atomic_path

from .versions import versions

if TYPE_CHECKING:
    from cosim.results.run_result import RunResult

__all__ = ["write_run_report", "write_sweep_report", "REPORT_FILE", "html_table"]

#: File name of the report in the output folder.
REPORT_FILE = "report.html"

#: The files of a sweep's folder the report links to.
SWEEP_FILES = ("summary.csv", "critical.csv", "critical.json", "refinement.csv", "sweep.json")

#: Tables of more rows than this scroll in a box of about this many rows.
SCROLL_ROWS = 25

_CSS = """
body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;
overflow-wrap:break-word}
h1{font-size:1.4em} h2{font-size:1.15em;border-bottom:1px solid #ccc;padding-bottom:.2em}
.table{max-width:100%;overflow-x:auto;margin:.5em 0}
table{border-collapse:collapse;font-size:.85em}
td,th{border:1px solid #ccc;padding:.2em .5em;text-align:right;vertical-align:top;
white-space:nowrap}
th{background:#f2f2f2;position:sticky;top:0} td.text{text-align:left}
td.wrap{min-width:16em;max-width:40em;white-space:normal;overflow-wrap:anywhere}
.ok{color:#176f2c}.diverged{color:#a65e00}.failed{color:#b00020}
pre{background:#f7f7f7;padding:.6em;overflow-x:auto;font-size:.8em;white-space:pre-wrap}
img{max-width:100%;height:auto;border:1px solid #eee}
figure{margin:1em 0}
.scroll{max-height:30em;overflow:auto}
"""


def _esc(value: object) -> str:
    return html.escape(str(value), quote=True)


def _number(value: Any) -> float | None:  # anything float() may read
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, (int, float)):
        return float(value)
    try:
        return float(value)  # a CSV cell
    except (TypeError, ValueError):
        return None


def _cell(value: object) -> str:
    """One ``<td>``: numbers to 6 digits with the exact text in ``title``; a text of
    several words (a message, a reason) wraps."""
    number = _number(value)
    if number is None or isinstance(value, int):
        cls = f" {value}" if value in ("ok", "diverged", "failed") else ""
        if isinstance(value, str) and len(value) > 30:
            cls += " wrap"
        return f'<td class="text{cls}">{_esc(value)}</td>'
    exact = value if isinstance(value, str) else repr(value)
    return f'<td title="{_esc(exact)}">{number:.6g}</td>'


def html_table(columns: Sequence[str], rows: Iterable[Sequence[object]],
               table_id: str = "") -> str:
    """An HTML table (header ``columns``, one ``<tr>`` per row).

    Parameters
    ----------
    columns : sequence of str
        Header cells.
    rows : iterable of sequence
        Cell values; floats are shown to 6 digits, the exact value in ``title``.
    table_id : str
        The table's ``id`` attribute (tests and links find tables by it).

    Returns
    -------
    str
    """
    ident = f' id="{_esc(table_id)}"' if table_id else ""
    head = "".join(f"<th>{_esc(c)}</th>" for c in columns)
    lines = ["<tr>" + "".join(_cell(v) for v in row) + "</tr>" for row in rows]
    box = "table scroll" if len(lines) > SCROLL_ROWS else "table"
    body = "\n".join(lines)
    return f'<div class="{box}"><table{ident}>\n<tr>{head}</tr>\n{body}\n</table></div>'


def _image(path: pathlib.Path) -> str:
    """The figure as an ``<img>`` with a data URI (PNG or SVG; a PDF is linked)."""
    suffix = path.suffix.lower()
    if suffix == ".pdf":
        return f'<p><a href="{_esc(path.name)}">{_esc(path.name)}</a> (PDF)</p>'
    mime = "image/svg+xml" if suffix == ".svg" else "image/png"
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (f'<figure><img alt="{_esc(path.name)}" src="data:{mime};base64,{data}">'
            f"<figcaption>{_esc(path.name)}</figcaption></figure>")


def _page(title: str, sections: Sequence[tuple[str, str]], intro: str = "") -> str:
    body = intro + "\n".join(f'<h2 id="{_esc(ident)}">{_esc(head)}</h2>\n{content}'
                     for ident, head, content in
                     ((h.lower().replace(" ", "-"), h, c) for h, c in sections))
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{_esc(title)}</title><style>{_CSS}</style></head>\n"
            f"<body><h1>{_esc(title)}</h1>\n{body}\n</body></html>\n")


def _file_text(path: str | pathlib.Path | None) -> str:
    if not path:
        return "<p>(given as a dict: no file)</p>"
    p = pathlib.Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError:
        return f"<p>{_esc(p)} (not readable)</p>"
    except UnicodeDecodeError:  # an .ssp archive (a zip)
        return f"<p>{_esc(p)} (not a text file)</p>"
    return f"<p>{_esc(p)}</p><pre>{_esc(text)}</pre>"


def _versions_table(versions: Mapping[str, str]) -> str:
    return html_table(["software", "version"], sorted(versions.items()), "versions")


def _write(out_dir: str | pathlib.Path, text: str) -> pathlib.Path:
    path = pathlib.Path(out_dir) / REPORT_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:  # a symlink there is replaced, not followed
        tmp.write_text(text, encoding="utf-8")
    return path


# ------------------------------------------------------------------------- runs
def _runs_table(results: Mapping[str, RunResult]) -> str:
    rows = []
    for name, r in results.items():
        n = len(r.data)
        rows.append([name, r.metadata.get("label", name), r.status, n,
                     float(r.time[0]) if n else "", float(r.time[-1]) if n else "",
                     r.metadata.get("wall_time_s", ""), r.message or ""])
    return html_table(["run", "label", "status", "points", "t start [s]", "t end [s]",
                       "wall [s]", "message"], rows, "runs")


def _signals_table(results: Mapping[str, RunResult]) -> str:
    rows = []
    for name, r in results.items():
        info = r.metadata.get("signals", {})
        for col in r.names:
            if col == "time" or not len(r.data):
                continue
            x = r.data[col]
            unit = info.get(col, {}).get("unit", "")
            if x.dtype == object:  # a String / Binary signal: its final text only
                last = x[-1].hex() if isinstance(x[-1], bytes) else str(x[-1])
                rows.append([name, col, unit, info.get(col, {}).get("quantity", ""),
                             "", "", last])
                continue
            rows.append([name, col, unit, info.get(col, {}).get("quantity", ""),
                         float(x.min()), float(x.max()), float(x[-1])])
    return html_table(["run", "signal", "unit", "quantity", "min", "max", "final"], rows,
                      "signals")


def write_run_report(scenario, results: Mapping[str, RunResult], out_dir: str | pathlib.Path,
                     figures: Sequence[str | pathlib.Path] = (),
                     error: str = "") -> pathlib.Path:
    """Write ``out_dir/report.html`` for the runs of one scenario.

    Parameters
    ----------
    scenario : cosim.scenario.Scenario
        The scenario run (its file, title, overrides).
    results : mapping of str to RunResult
        The runs by name (``"base"``, variant names), as :meth:`Scenario.run_all`
        returns them; partial results of a failed run included.
    out_dir : path
        The output folder (the run's CSV files are there).
    figures : sequence of path
        Figure files to embed (those that exist are embedded).
    error : str
        The error that stopped the runs, if any.

    Returns
    -------
    pathlib.Path
        The report written.
    """
    status = "failed" if error else ("ok" if all(r.status == "ok" for r in results.values())
                                     else "not ok")
    description = scenario.document.get("description", "")
    head = (f"<p>{_esc(description)}</p>" if description else "") + (
            f"<p>Status: <b class=\"{_esc(status)}\">{_esc(status)}</b>"
            f"{'; ' + _esc(error) if error else ''}</p>"
            f"<p>Scenario {_esc(scenario.file or '(dict)')}, key {_esc(scenario.key())}; "
            f"results in this folder: "
            + ", ".join(f'<a href="{_esc(p)}">{_esc(p)}</a>' for p in _run_files(results))
            + "</p>")
    figs = "\n".join(_image(pathlib.Path(f)) for f in figures if pathlib.Path(f).is_file())
    overrides = json.dumps(scenario.document.get("variants", {}), indent=1)
    sections = [
        ("Figures", figs or "<p>(no figures)</p>"),
        ("Runs", _runs_table(results)),
        ("Signals", _signals_table(results)),
        ("Configuration", _file_text(scenario.file)
         + f"<p>Overrides (--set): {_esc(json.dumps(_overrides(results)))}</p>"
         + f"<p>Variants:</p><pre>{_esc(overrides)}</pre>"),
        ("Versions", _versions_table(versions())),
    ]
    return _write(out_dir, _page(scenario.title, sections, intro=head))


def _overrides(results: Mapping[str, RunResult]) -> dict:
    """The overrides of the base run (``result.json``'s ``overrides``)."""
    base = results.get("base") or next(iter(results.values()), None)
    return dict(base.metadata.get("overrides", {})) if base is not None else {}


def _run_files(results: Mapping[str, RunResult]) -> list[str]:
    stems = ["result" if name == "base" else f"result_{name}" for name in results]
    return [f"{s}{ext}" for s in stems for ext in (".csv", ".json")]


# ----------------------------------------------------------------------- sweeps
def _csv_rows(path: pathlib.Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return (rows[0], rows[1:]) if rows else ([], [])


def write_sweep_report(result, out_dir: str | pathlib.Path | None = None) -> pathlib.Path:
    """Write ``report.html`` for a finished sweep, from the files it wrote.

    Parameters
    ----------
    result : cosim.study.sweep.SweepResult
        The sweep's result (its output folder holds ``summary.csv``,
        ``critical.csv``, ``sweep.json`` and the plots).
    out_dir : path, optional
        Where to write (default: the sweep's output folder).

    Returns
    -------
    pathlib.Path
        The report written.
    """
    out = pathlib.Path(out_dir if out_dir is not None else result.out_dir)
    cfg = result.config
    cols, rows = _csv_rows(out / "summary.csv")
    ccols, crows = _csv_rows(out / "critical.csv")
    bad = [r for r in result.rows if r.get("status") != "ok"]
    failures = (html_table(["index", "variant", "status", "reason"],
                           [[r["index"], r["variant"], r["status"], r.get("reason", "")]
                            for r in bad], "failures") if bad else "<p>none</p>")
    figs = "\n".join(_image(out / p.file) for p in cfg.plots if (out / p.file).is_file())
    sections = [
        ("Status", f"<p>{_esc(result.summary_line())}</p><p>Files: "
         + ", ".join(f'<a href="{n}">{n}</a>' for n in SWEEP_FILES if (out / n).is_file())
         + "</p>"),
        ("Figures", figs or "<p>(no plots)</p>"),
        ("Critical values", html_table(ccols, crows, "critical")),
        ("Failed or diverged points", failures),
        ("Summary table", html_table(cols, rows, "summary")),
        ("Configuration", _file_text(cfg.file)
         + ("" if cfg.base is None else "<p>Base scenario:</p>" + _file_text(cfg.base))),
        ("Versions", _versions_table(versions())),
    ]
    return _write(out, _page(f"Sweep {cfg.name}", sections))
