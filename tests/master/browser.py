"""A report laid out by a real browser (headless Chromium from Debian; tests only).

:func:`layout` opens a copy of a ``report.html`` with a small script appended that
measures the laid-out page (the page's width against the window's, where the first
figure and the first table start, the right edge of every image and table box) and
writes the numbers into the DOM, which ``chromium --dump-dom`` prints.  The report
itself has no script; only the copy does.
"""

from __future__ import annotations

import json
import pathlib
import re
import shutil
import subprocess

#: Chromium's executable, or None (the tests that need it are then skipped).
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

#: Why a browser test is skipped.
NO_CHROMIUM = "chromium is not installed (apt-get install chromium; .ci/run installs it)"

WINDOW = (1280, 2000)

_MEASURE = """<script>
window.addEventListener("load", function () {
  function top(sel) { var e = document.querySelector(sel);
    return e ? e.getBoundingClientRect().top + window.scrollY : null; }
  function rights(sel) { return Array.from(document.querySelectorAll(sel)).map(
    function (e) { return e.getBoundingClientRect().right; }); }
  var out = {scrollWidth: document.documentElement.scrollWidth,
             innerWidth: window.innerWidth,
             figureTop: top("figure img"), tableTop: top("table"),
             imageRights: rights("img"), tableBoxRights: rights("div.table"),
             messageWidths: Array.from(document.querySelectorAll("td.wrap")).map(
               function (e) { return e.getBoundingClientRect().width; })};
  var p = document.createElement("pre"); p.id = "layout";
  p.textContent = JSON.stringify(out); document.body.appendChild(p);
});
</script>"""

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
          "--disable-component-update", "--disable-sync", "--no-first-run",
          "--hide-scrollbars", f"--window-size={WINDOW[0]},{WINDOW[1]}"]


def _run(args: list[str], profile: pathlib.Path) -> str:
    # the timeout only catches a hang: a page of a few MB lays out in seconds
    proc = subprocess.run([CHROMIUM, *_FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=300, check=False)
    return proc.stdout


def layout(report: pathlib.Path, work: pathlib.Path) -> dict:
    """The measured layout of ``report`` in a 1280 px wide window.

    Parameters
    ----------
    report : pathlib.Path
        A ``report.html``.
    work : pathlib.Path
        An empty folder (the measured copy and a fresh browser profile go there).

    Returns
    -------
    dict
        ``scrollWidth``, ``innerWidth``, ``figureTop``, ``tableTop`` (px from the
        page's top, None when absent), ``imageRights``, ``tableBoxRights``,
        ``messageWidths`` (px).
    """
    copy = work / "measured.html"
    copy.write_text(report.read_text(encoding="utf-8").replace("</body>", _MEASURE + "</body>"),
                    encoding="utf-8")
    dom = _run(["--run-all-compositor-stages-before-draw", "--virtual-time-budget=10000",
                "--dump-dom", copy.as_uri()], work / "profile")
    found = re.search(r'<pre id="layout">(.*?)</pre>', dom, re.S)
    assert found, f"no layout measured; chromium printed: {dom[:500]!r}"
    return json.loads(found.group(1).replace("&quot;", '"'))


def screenshot(report: pathlib.Path, png: pathlib.Path, work: pathlib.Path) -> pathlib.Path:
    """A screenshot of the top of ``report`` (1280 x 2000 px) into ``png``."""
    _run([f"--screenshot={png}", report.as_uri()], work / "profile-shot")
    return png
