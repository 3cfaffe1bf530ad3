"""The tables of docs/robustness.md, from the outputs of its four studies.

::

    python tools/robustness_tables.py --run     # run the studies into out/gallery/<name>
                                                # (resumed where stored), then as below
    python tools/robustness_tables.py           # read out/gallery/<name>/ and write
                                                # docs/robustness_results.csv and the
                                                # tables of docs/robustness.md
    python tools/robustness_tables.py --check   # exit 1 if docs/robustness.md's tables
                                                # differ from docs/robustness_results.csv

The studies are the sweeps of :data:`STUDIES` (``scenarios/<name>.toml``).  Each one's
``summary.csv`` (mean and 95 % confidence interval of every metric over the
replicates, the probability of each criterion with its Clopper-Pearson interval),
``critical.csv`` (the probabilistic critical sample period), ``replicates.csv`` (every
replicate: the divergence instants of the Lian & Lin study) and ``sweep.json`` (runs,
wall time) are reduced to one CSV of numbers, ``docs/robustness_results.csv``; the
tables between ``<!-- table:NAME -->`` and ``<!-- /table -->`` in docs/robustness.md
are rendered from that CSV alone (:func:`render_tables`), so that
``tests/study/test_robustness_docs.py`` checks the doc against the committed CSV
without running anything, and its slow test regenerates the CSV and compares.
``--run`` also records each study's CPU time (this process and its children,
``resource.getrusage``) and wall time, serial (``--workers``, default 1).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import pathlib
import re
import resource
import sys
import time
from collections import defaultdict
from collections.abc import Callable

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "robustness.md"
RESULTS = ROOT / "docs" / "robustness_results.csv"
WORK = pathlib.Path("out") / "gallery"

#: The studies, in the order they run.
STUDIES = ("robustness_rascon_jitter", "robustness_rascon_dropouts", "robustness_rascon_cpu",
           "robustness_lian_force_delay")

#: Columns of docs/robustness_results.csv.
FIELDS = ("study", "kind", "variant", "disturbance", "h", "name", "value", "low", "high",
          "n", "status")

DISTURBANCE = {"0": "none", "1.5*cos(0.5*t)": "eq. 39"}


def _num(text: str) -> float:
    return float(text) if text not in ("", None) else math.nan


def _h_column(row: dict) -> str:
    return next(k for k in row if k.endswith(".sample_period"))


def extract(study: str, out: pathlib.Path) -> list[dict]:
    """The rows of docs/robustness_results.csv of one study's output folder.

    Parameters
    ----------
    study : str
        The sweep's name (``scenarios/<study>.toml``).
    out : pathlib.Path
        Its output folder.

    Returns
    -------
    list of dict
        ``kind`` ``metric`` (mean, CI, replicates ok), ``probability`` (of a criterion,
        Clopper-Pearson interval), ``critical`` (status, critical value, bracket),
        ``diverged`` (replicates diverged; first and last divergence in samples) and
        ``runs`` (runs computed or reused, bisection points, diverged runs, and the CPU
        and wall time that ``--run`` measured, else the wall time of ``sweep.json``).
    """
    from cosim.study.config import read_sweep_config

    config = read_sweep_config(ROOT / "scenarios" / f"{study}.toml")
    rows: list[dict] = []

    def add(**kw):
        rows.append({f: kw.get(f, "") for f in FIELDS} | {"study": study})

    with open(out / "summary.csv", newline="") as fh:
        summary = list(csv.DictReader(fh))
    for r in summary:
        h = _h_column(r)
        dist = DISTURBANCE.get(r.get("components.w1.expression", ""), "")
        for m in config.metrics:
            add(kind="metric", variant=r["variant"], disturbance=dist, h=r[h], name=m.name,
                value=r[m.name], low=r[f"{m.name}_ci_low"], high=r[f"{m.name}_ci_high"],
                n=r["replicates_ok"], status=r["status"])
        for c in config.criteria:
            add(kind="probability", variant=r["variant"], disturbance=dist, h=r[h],
                name=c.name, value=r[f"p_{c.name}"], low=r[f"p_{c.name}_low"],
                high=r[f"p_{c.name}_high"], status=r[f"decided_{c.name}"])
    with open(out / "critical.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            m = re.search(r"disturbance ?= ?([^,]+)$", r["line"])
            add(kind="critical", variant=r["variant"], disturbance=m.group(1) if m else "",
                name=r["criterion_name"], value=r["critical"], low=r["lower"],
                high=r["upper"], status=r["status"])
    diverged: dict[tuple, list[float]] = defaultdict(list)
    counts: dict[tuple, int] = defaultdict(int)
    all_diverged = 0
    with open(out / "replicates.csv", newline="") as fh:
        for r in csv.DictReader(fh):
            all_diverged += r["status"] == "diverged"
            if int(r["index"]) < 0:
                continue  # bisection runs
            key = (r["variant"], DISTURBANCE.get(r.get("components.w1.expression", ""), ""),
                   r[_h_column(r)])
            counts[key] += 1
            if r["status"] == "diverged":
                diverged[key].append(_num(r["diverged_time"]) / float(key[2]))
    for key, n in counts.items():
        samples = diverged.get(key, [])
        add(kind="diverged", variant=key[0], disturbance=key[1], h=key[2], name="samples",
            value=len(samples), low=f"{min(samples):.0f}" if samples else "",
            high=f"{max(samples):.0f}" if samples else "", n=n)
    info = json.loads((out / "sweep.json").read_text())
    add(kind="runs", name="computed", value=info["computed"] + info["reused"])
    add(kind="runs", name="refinement_runs", value=info["refinement_runs"])
    add(kind="runs", name="diverged_runs", value=all_diverged)
    cpu = out / "cpu_time.json"      # written by --run: the whole study, measured
    if cpu.is_file():
        t = json.loads(cpu.read_text())
        add(kind="runs", name="cpu_time_s", value=f"{t['cpu_s']:.0f}")
        add(kind="runs", name="wall_time_s", value=f"{t['wall_s']:.0f}")
    else:
        add(kind="runs", name="wall_time_s", value=f"{info['wall_time_s']:.0f}")
    return rows


def write_results(rows: list[dict], path: pathlib.Path = RESULTS) -> None:
    """Write docs/robustness_results.csv.

    Parameters
    ----------
    rows : list of dict
    path : pathlib.Path
    """
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def read_results(path: pathlib.Path = RESULTS) -> list[dict]:
    """Read docs/robustness_results.csv.

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    list of dict
    """
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# -- rendering ---------------------------------------------------------------------------

def fmt(x: float | str) -> str:
    """Three significant digits, ``1.23e-04`` below 1e-3, plain up to 1e4."""
    x = float(x)
    if math.isnan(x):
        return "nan"
    if x == 0:
        return "0"
    if 1e-3 <= abs(x) < 1e4:
        return f"{x:.3g}"
    return f"{x:.2e}"


def _ci(r: dict) -> str:
    if r["status"] != "ok":
        return r["status"]
    if r["low"] == r["high"] == r["value"] or float(r["high"]) - float(r["low"]) == 0:
        return f"{fmt(r['value'])} (all equal)"
    return f"{fmt(r['value'])} [{fmt(r['low'])}, {fmt(r['high'])}]"


def _select(rows, study, kind, **kw):
    return [r for r in rows if r["study"] == study and r["kind"] == kind
            and all(r[k] == v for k, v in kw.items())]


def _hs(rows) -> list[str]:
    return sorted({r["h"] for r in rows}, key=float)


def _variant_by_h(sel: list[dict], cell: Callable[[dict], str]) -> str:
    """A markdown table of the rows ``sel``: a row per variant (in their order), a
    column per h (ascending), ``cell(row)`` in each."""
    hs = _hs(sel)
    variants = list(dict.fromkeys(r["variant"] for r in sel))
    lines = ["| variant | " + " | ".join(f"h = {fmt(h)} s" for h in hs) + " |",
             "|---" * (len(hs) + 1) + "|"]
    for v in variants:
        cells = {r["h"]: cell(r) for r in sel if r["variant"] == v}
        lines.append(f"| {v} | " + " | ".join(cells[h] for h in hs) + " |")
    return "\n".join(lines)


def metric_table(rows: list[dict], study: str, metric: str, disturbance: str = "") -> str:
    """Mean [95 % CI] of ``metric`` over the replicates: a row per variant, a column per h.

    Parameters
    ----------
    rows : list of dict
        docs/robustness_results.csv.
    study, metric, disturbance : str

    Returns
    -------
    str
        A markdown table.
    """
    return _variant_by_h(_select(rows, study, "metric", name=metric,
                                 disturbance=disturbance), _ci)


def probability_table(rows: list[dict], study: str, criterion: str,
                      disturbance: str = "") -> str:
    """P(criterion met) [Clopper-Pearson 95 %] per variant and h.

    Parameters
    ----------
    rows : list of dict
    study, criterion, disturbance : str

    Returns
    -------
    str
    """
    return _variant_by_h(_select(rows, study, "probability", name=criterion,
                                 disturbance=disturbance),
                         lambda r: f"{float(r['value']):.2f} [{float(r['low']):.2f}, "
                                   f"{float(r['high']):.2f}]")


def critical_table(rows: list[dict], study: str, disturbance: str = "") -> str:
    """The probabilistic critical sample period of every criterion and line.

    Parameters
    ----------
    rows : list of dict
    study, disturbance : str

    Returns
    -------
    str
    """
    sel = _select(rows, study, "critical", disturbance=disturbance)
    names = list(dict.fromkeys(r["name"] for r in sel))
    variants = list(dict.fromkeys(r["variant"] for r in sel))
    lines = ["| variant | " + " | ".join(f"h_crit, {n}" for n in names) + " |",
             "|---" * (len(names) + 1) + "|"]
    for v in variants:
        cells = []
        for n in names:
            r = next(r for r in sel if r["variant"] == v and r["name"] == n)
            if r["status"] == "none":
                cells.append("none")
            elif r["status"] == "all":
                cells.append(f">= {fmt(r['value'])}")
            else:
                cells.append(f"{fmt(r['value'])} [{fmt(r['low'])}, {fmt(r['high'])}]")
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def diverged_table(rows: list[dict], study: str) -> str:
    """Replicates diverged and their divergence instant in samples, per variant and h.

    Parameters
    ----------
    rows : list of dict
    study : str

    Returns
    -------
    str
    """
    sel = _select(rows, study, "diverged")
    hs = _hs(sel)
    variants = list(dict.fromkeys(r["variant"] for r in sel))
    lines = ["| switching law | " + " | ".join(f"h = {fmt(h)} s" for h in hs) + " |",
             "|---" * (len(hs) + 1) + "|"]
    for v in variants:
        cells = {}
        for r in sel:
            if r["variant"] == v:
                span = r["low"] if r["low"] == r["high"] else f"{r['low']}-{r['high']}"
                cells[r["h"]] = f"{r['value']} of {r['n']} diverged, after {span} samples"
        lines.append(f"| {v} | " + " | ".join(cells[h] for h in hs) + " |")
    return "\n".join(lines)


def runs_table(rows: list[dict]) -> str:
    """Runs and duration of every study.

    Parameters
    ----------
    rows : list of dict

    Returns
    -------
    str
    """
    lines = ["| study | runs (grid and bisection) | bisection points | diverged runs | CPU time "
             "| wall time |", "|---|---|---|---|---|---|"]
    for s in dict.fromkeys(r["study"] for r in rows):
        got = {r["name"]: r["value"] for r in _select(rows, s, "runs")}
        cpu = f"{got['cpu_time_s']} s" if "cpu_time_s" in got else "not measured"
        lines.append(f"| `{s}` | {got['computed']} | {got['refinement_runs']} | "
                     f"{got['diverged_runs']} | {cpu} | {got['wall_time_s']} s |")
    return "\n".join(lines)


def render_tables(rows: list[dict]) -> dict[str, str]:
    """Every table of docs/robustness.md by its marker name.

    Parameters
    ----------
    rows : list of dict
        docs/robustness_results.csv.

    Returns
    -------
    dict of str to str
    """
    j, d, c, lian = STUDIES
    return {
        "jitter_max_q6": metric_table(rows, j, "max_q6_last5", "none"),
        "jitter_p_1mm": probability_table(rows, j, "q6_1mm", "none"),
        "jitter_critical": critical_table(rows, j, "none"),
        "jitter_iae_disturbed": metric_table(rows, j, "iae_q6", "eq. 39"),
        "jitter_tv_u": metric_table(rows, j, "tv_u_per_s", "none"),
        "dropouts_max_q6": metric_table(rows, d, "max_q6_last5", "none"),
        "dropouts_p_1mm": probability_table(rows, d, "q6_1mm", "none"),
        "dropouts_critical": critical_table(rows, d, "none"),
        "dropouts_iae_disturbed": metric_table(rows, d, "iae_q6", "eq. 39"),
        "cpu_max_q6_smc": metric_table(rows, c, "max_q6_last5_smc"),
        "cpu_max_q6_hinf": metric_table(rows, c, "max_q6_last5_hinf"),
        "cpu_critical": critical_table(rows, c),
        "lian_diverged": diverged_table(rows, lian),
        "lian_critical": critical_table(rows, lian),
        "runs": runs_table(rows),
    }


TABLE_RE = re.compile(r"(<!-- table:(\w+) -->\n)((?:(?!<!-- ).)*?)\n?<!-- /table -->", re.S)


def doc_tables(text: str) -> dict[str, str]:
    """The tables of a document between ``<!-- table:NAME -->`` and ``<!-- /table -->``.

    Parameters
    ----------
    text : str

    Returns
    -------
    dict of str to str
    """
    return {m.group(2): m.group(3) for m in TABLE_RE.finditer(text)}


def fill_doc(text: str, tables: dict[str, str]) -> str:
    """``text`` with every marked table replaced by ``tables[name]``.

    Parameters
    ----------
    text : str
    tables : dict of str to str

    Returns
    -------
    str
    """
    return TABLE_RE.sub(lambda m: m.group(1) + tables[m.group(2)] + "\n<!-- /table -->", text)


def run_studies(work: pathlib.Path, workers: int) -> None:
    """Run every study into ``work/<name>``, recording its CPU and wall time.

    Parameters
    ----------
    work : pathlib.Path
    workers : int
    """
    from cosim.study.sweep import load_sweep

    for study in STUDIES:
        out = work / study
        before = [resource.getrusage(w) for w in (resource.RUSAGE_SELF,
                                                   resource.RUSAGE_CHILDREN)]
        start = time.perf_counter()
        result = load_sweep(ROOT / "scenarios" / f"{study}.toml").run(out, workers=workers)
        wall = time.perf_counter() - start
        after = [resource.getrusage(w) for w in (resource.RUSAGE_SELF,
                                                  resource.RUSAGE_CHILDREN)]
        cpu = sum(a.ru_utime + a.ru_stime - b.ru_utime - b.ru_stime
                  for a, b in zip(after, before, strict=True))
        (out / "cpu_time.json").write_text(json.dumps({"cpu_s": cpu, "wall_s": wall}))
        print(f"{study}: {result.summary_line()} ({cpu:.0f} s of CPU)")


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module's docstring.

    Parameters
    ----------
    argv : list of str, optional

    Returns
    -------
    int
    """
    p = argparse.ArgumentParser(prog="python tools/robustness_tables.py")
    p.add_argument("--run", action="store_true", help="run the studies first")
    p.add_argument("--check", action="store_true",
                   help="compare docs/robustness.md with docs/robustness_results.csv")
    p.add_argument("--work", type=pathlib.Path, default=WORK)
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args(argv)
    text = DOC.read_text()
    if args.check:
        wrong = [n for n, t in render_tables(read_results()).items()
                 if doc_tables(text).get(n) != t]
        for n in wrong:
            print(f"docs/robustness.md: table {n} differs from docs/robustness_results.csv")
        return 1 if wrong else 0
    if args.run:
        run_studies(args.work, args.workers)
    rows = [r for s in STUDIES for r in extract(s, args.work / s)]
    write_results(rows)
    rendered = render_tables(read_results())
    filled = fill_doc(text, rendered)
    if doc_tables(filled) != rendered:
        print(f"{DOC}: expected one <!-- table:NAME --> ... <!-- /table --> block for each "
              f"of {', '.join(rendered)}", file=sys.stderr)
        return 1
    DOC.write_text(filled)
    print(f"wrote {RESULTS} and the tables of {DOC}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
