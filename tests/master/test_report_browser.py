"""The run report laid out by a real browser (headless Chromium, 1280 px wide): nothing
wider than the window, the figures before the first table, the message columns wrapped
at a readable width, not one word wide.  Skipped, with the reason, without chromium."""

import pathlib

import pytest

from browser import CHROMIUM, NO_CHROMIUM, WINDOW, layout
from cosim.cli import main

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
ROOT = pathlib.Path(__file__).parents[2]


def check_layout(report: pathlib.Path, work: pathlib.Path, messages: bool) -> dict:
    work.mkdir()
    page = layout(report, work)
    assert page["innerWidth"] == WINDOW[0]
    assert page["scrollWidth"] <= page["innerWidth"], page       # no horizontal scrolling
    assert max(page["imageRights"] + page["tableBoxRights"]) <= page["innerWidth"]
    assert page["figureTop"] is not None and page["tableTop"] is not None
    assert page["figureTop"] < page["tableTop"]                   # figures first
    if messages:
        assert page["messageWidths"] and min(page["messageWidths"]) >= 200, page
    return page


def test_run_report_in_a_browser(tmp_path, capsys):
    out = tmp_path / "fig5"
    assert main(["run", str(ROOT / "scenarios" / "rascon2012_fig5.toml"), "--out", str(out),
                 "--set", "simulation.stop=0.2"]) == 0
    check_layout(out / "report.html", tmp_path / "browser", messages=False)
