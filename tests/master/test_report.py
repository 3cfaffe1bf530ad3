"""report.html of cosim run: self-contained (figures as PNG data URIs, links to files of
the folder), status, and tables holding the numbers of the CSVs."""

import math
import pathlib

from fmpy.util import read_csv

from cosim.cli import main
from html_report import decode_data_uri, parse_report

ROOT = pathlib.Path(__file__).parents[2]


def test_fig5_report(tmp_path, capsys):
    assert main(["run", str(ROOT / "scenarios" / "rascon2012_fig5.toml"), "--out",
                 str(tmp_path), "--set", "simulation.stop=0.3"]) == 0
    report = parse_report(tmp_path / "report.html")
    assert report.headings == ["Figures", "Runs", "Signals", "Configuration", "Versions"]
    (src,) = report.images                                 # the overlaid figure
    mime, png = decode_data_uri(src)
    assert mime == "image/png" and png == (tmp_path / "rascon2012_fig5.png").read_bytes()
    assert not any(src.startswith(("http:", "https:", "file:")) for src in report.images)
    for href in report.links:                              # links resolve in the folder
        assert (tmp_path / href).is_file(), href
    assert sorted(report.links) == ["result.csv", "result.json", "result_smc_hinf.csv",
                                    "result_smc_hinf.json"]
    head, rows = report.table("runs")
    assert head[:4] == ["run", "label", "status", "points"]
    assert [[c[0] for c in r[:4]] for r in rows] == [["base", "SMC", "ok", "301"],
                                                     ["smc_hinf", "SMC + H-infinity", "ok",
                                                      "301"]]
    head, rows = report.table("signals")
    assert head == ["run", "signal", "unit", "quantity", "min", "max", "final"]
    csvs = {"base": read_csv(str(tmp_path / "result.csv")),
            "smc_hinf": read_csv(str(tmp_path / "result_smc_hinf.csv"))}
    checked = 0
    for row in rows:
        run, col, unit = (c[0] for c in row[:3])
        x = csvs[run][col]
        for (text, exact), want in zip(row[4:], (x.min(), x.max(), x[-1]), strict=True):
            assert float(exact) == want                    # the exact CSV number
            assert math.isclose(float(text), want, rel_tol=5e-6, abs_tol=1e-300)
            checked += 1
    assert checked == 3 * 2 * 9
    units = {c[0][1][0]: c[0][2][0] for c in [[r] for r in rows]}
    assert units["ctrl.q6"] == "m" and units["ctrl.u"] == "N" and units["plant.x1"] == "m"
    text = (tmp_path / "report.html").read_text()
    assert "Overrides (--set): {&quot;simulation.stop&quot;: 0.3}" in text
    assert "[[plots]]" in text and "SMCHinfController" in text    # the scenario file
    versions = dict((r[0][0], r[1][0]) for r in report.table("versions")[1])
    assert set(versions) >= {"cosim", "fmpy", "numpy", "scipy", "python"}


def test_report_of_a_failed_run_keeps_what_ran(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text("""
[simulation]
stop = 0.01
step = 0.001
[components.src]
source = "expression"
expression = "1/(t - 0.005)"
unit = "m"
[recording]
signals = ["src.y"]
""")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 1
    report = parse_report(tmp_path / "out" / "report.html")
    (row,) = report.table("runs")[1]
    assert [c[0] for c in row[:4]] == ["base", "base", "failed", "5"]
    assert "src: evaluate raised ZeroDivisionError at t = 0.005" in row[-1][0]
    text = (tmp_path / "out" / "report.html").read_text()
    assert "Status: <b class=\"failed\">failed</b>" in text
