"""The sweep report laid out by a real browser (headless Chromium, 1280 px wide; the
checks of tests/master/test_report_browser.py): nothing wider than the window, the
figures first, the failed points' reasons wrapped at a readable width.  Skipped, with
the reason, without chromium."""

import pathlib
import sys

import pytest

from cosim.cli import main

sys.path.insert(0, str(pathlib.Path(__file__).parents[1] / "master"))
from browser import CHROMIUM, NO_CHROMIUM  # noqa: E402
from test_report_browser import check_layout  # noqa: E402

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
ROOT = pathlib.Path(__file__).parents[2]


def test_sweep_report_with_long_reasons_in_a_browser(scenario_sweep, tmp_path, capsys):
    out = tmp_path / "out"
    # 3 sample periods (the last unstable) x 2 delays x 2 variants (one invalid): the
    # failed, diverged and good rows of the table, its figure
    sweep = scenario_sweep(periods="[0.01, 0.1, 1.25]")
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1"]) == 0
    # the failed points' reasons name the file: long texts, wrapped in their column
    check_layout(out / "report.html", tmp_path / "browser", messages=True)


@pytest.mark.slow
def test_quick_study_report_in_a_browser(tmp_path, capsys):
    out = tmp_path / "quick"
    assert main(["sweep", str(ROOT / "scenarios" / "rascon2012_sample_rate_quick.toml"),
                 "--out", str(out)]) == 0
    page = check_layout(out / "report.html", tmp_path / "browser", messages=True)
    assert page["figureTop"] < 400                                # not below a long table
