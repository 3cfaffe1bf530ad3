"""The full paper study of docs/study.md, run again: its table of critical sample periods
is what the run gives (slow: the 312 points and the bisection, about 70 s of CPU in the
compiled loop; `python -m pytest -m slow tests/study/test_study_paper_full_slow.py`).

The exact-contact lines at long sample periods are sensitive to rounding (docs/study.md,
docs/rascon2012.md "Speed"), so the page's numbers are those of the compiled loop, the
default with numba; without numba the test is skipped."""

import math
import re
from pathlib import Path

import pytest

from cosim.study import load_sweep

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "study.md").read_text()

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]

DELAY = {"none": 0, "1 sample": 1}
CONTACT = {"smooth": 2, "exact": 1}


def stated_table() -> dict[tuple, tuple[str, str]]:
    """(controller, delay, contact) -> (1 mm cell, 1 cm cell) of the page's table."""
    block = DOC.split("| controller | delay | contact | h_crit, 1 mm | h_crit, 1 cm |\n", 1)[1]
    rows = {}
    for line in block.split("\n\n", 1)[0].splitlines()[1:]:
        ctrl, delay, contact, mm, cm = [c.strip() for c in line.strip("|").split(" | ")]
        rows[(ctrl, DELAY[delay], CONTACT[contact])] = (mm, cm)
    return rows


def agrees(cell: str, result) -> bool:
    """A cell (``none``, ``>= 0.1 ...``, ``0.0131 [0.0131, 0.0133] ...``) against a
    CriticalResult, to the 3 digits shown."""
    if cell == "none":
        return result.status == "none"
    if cell.startswith(">= 0.1"):
        return result.status == "all"
    lo, hi = (float(v) for v in re.match(r"[\d.]+ \[([\d.]+), ([\d.]+)\]", cell).groups())
    return (result.status == "bracketed" and math.isclose(result.lower, lo, rel_tol=5e-3)
            and math.isclose(result.upper, hi, rel_tol=5e-3))


def test_the_critical_table_is_the_runs(tmp_path):
    pytest.importorskip("numba")
    rows = stated_table()
    assert len(rows) == 12
    result = load_sweep(ROOT / "scenarios" / "rascon2012_sample_rate.toml").run(
        tmp_path / "out", workers=2, progress=False)
    assert result.count("ok") == 288 and result.count("diverged") == 24
    found = 0
    for c in result.critical:
        others = c["others"]
        if others["components.w1.expression"] != "0":
            assert c["result"].status == "none"              # disturbed: no line meets either
            continue
        key = (c["variant"], others["components.ctrl.computation_delay"],
               others["components.plant.parameters.contact_model"])
        cell = rows[key][0 if c["criterion_name"] == "q6_1mm" else 1]
        assert agrees(cell, c["result"]), (key, c["criterion_name"], cell, c["result"])
        found += 1
    assert found == 24
