"""report.html of cosim sweep: self-contained; its critical and summary tables hold the
numbers of critical.csv and summary.csv; failed points listed with their reasons."""

import csv
import pathlib
import sys

import pytest

from cosim.cli import main

sys.path.insert(0, str(pathlib.Path(__file__).parents[1] / "master"))
from html_report import decode_data_uri, parse_report  # noqa: E402

ROOT = pathlib.Path(__file__).parents[2]


def _csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def check_sweep_report(out: pathlib.Path, n_plots: int) -> None:
    report = parse_report(out / "report.html")
    assert report.headings == ["Status", "Figures", "Critical values",
                               "Failed or diverged points", "Summary table", "Configuration",
                               "Versions"]
    assert len(report.images) == n_plots
    assert sorted(report.links) == sorted(["summary.csv", "critical.csv", "critical.json",
                                           "refinement.csv", "sweep.json"])
    for href in report.links:
        assert (out / href).is_file(), href
    for src in report.images:
        mime, data = decode_data_uri(src)
        assert mime == "image/png" and data[:8] == b"\x89PNG\r\n\x1a\n"
    for ident, name in (("summary", "summary.csv"), ("critical", "critical.csv")):
        head, rows = report.table(ident)
        want_head, want_rows = _csv(out / name)
        assert head == want_head
        assert len(rows) == len(want_rows)
        for row, want in zip(rows, want_rows, strict=True):
            for (text, exact), w in zip(row, want, strict=True):
                assert (exact if exact is not None else text) == w   # the CSV's text
                if exact is not None:
                    assert float(text) == pytest.approx(float(w), rel=5e-6, nan_ok=True)
    head, summary = _csv(out / "summary.csv")
    bad = [r for r in summary if r[head.index("status")] != "ok"]
    if bad:
        _, rows = report.table("failures")
        assert [[c[0] for c in r] for r in rows] == [
            [b[head.index(k)] for k in ("index", "variant", "status", "reason")] for b in bad]


def test_sweep_report(scenario_sweep, tmp_path, capsys):
    path = scenario_sweep()
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    check_sweep_report(out, n_plots=1)
    _, failures = parse_report(out / "report.html").table("failures")
    assert {r[1][0] for r in failures if r[2][0] == "failed"} == {"bad"}  # invalid variant


@pytest.mark.slow
def test_quick_paper_sweep_report(tmp_path, capsys):
    out = tmp_path / "quick"
    assert main(["sweep", str(ROOT / "scenarios" / "rascon2012_sample_rate_quick.toml"),
                 "--out", str(out)]) == 0
    check_sweep_report(out, n_plots=6)
