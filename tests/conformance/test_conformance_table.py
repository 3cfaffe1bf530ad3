"""The FMI feature table of docs/master.md against the suite: every *supported* row
names a conformance test that exists, every *refused* row a message the code raises
(the clock and Scheduled Execution refusals are run here)."""

from __future__ import annotations

import pathlib
import re

import pytest

from cosim.errors import FMULoadError
from cosim.fmi.fmu_component import FMUComponent
from fmu_edits import edit_description
from repo_files import defined_tests, table_rows

ROOT = pathlib.Path(__file__).parents[2]
HERE = pathlib.Path(__file__).parent


def _rows() -> list[tuple[str, str, str]]:
    rows = table_rows((ROOT / "docs" / "master.md").read_text(), "## FMI feature support")
    return [(c[0], c[1], c[2].strip("`")) for c in rows if len(c) == 3 and c[0] != "feature"]


def test_every_supported_feature_names_an_existing_conformance_test():
    rows = _rows()
    assert len(rows) >= 15
    supported = [r for r in rows if r[1] == "supported"]
    assert len(supported) >= 10
    for feature, _, ref in supported:
        file, name = ref.split("::")
        assert name in defined_tests(HERE / file), f"{feature}: no test {ref}"


def test_every_status_is_supported_refused_or_untested():
    """No feature is left "not used" (FMI 3 Co-Simulation event mode and early return
    were, before they were supported)."""
    statuses = {status for _, status, _ in _rows()}
    assert statuses <= {"supported", "refused", "untested"}, statuses


def test_every_refusal_message_is_in_the_code():
    code = "\n".join(p.read_text() for p in (ROOT / "cosim").rglob("*.py"))
    code = re.sub(r'"\s*\n\s*f?"', "", code)  # join implicitly concatenated strings
    for feature, status, message in _rows():
        if status == "refused":
            assert message in code, f"{feature}: {message!r} not raised anywhere"


def test_clocks_and_scheduled_execution_are_refused_in_one_line(conformance_fmu, tmp_path):
    src = conformance_fmu("AllTypes", 3)
    clocked = edit_description(src, tmp_path / "clock.fmu", lambda t: t.replace(
        "</ModelVariables>", '<Clock name="tick" valueReference="70" causality="input" '
        'intervalVariability="triggered"/></ModelVariables>'))
    with pytest.raises(FMULoadError) as exc:
        FMUComponent("c", clocked)
    assert str(exc.value) == (f"{clocked}: the FMU has clocks (tick); FMI 3 clocks are not "
                              f"supported (FMUs without clocks are)")
    scheduled = edit_description(src, tmp_path / "se.fmu", lambda t: re.sub(
        r"<ModelExchange [^>]*/>\s*<CoSimulation ([^>]*)/>",
        r"<ScheduledExecution \1/>", t))
    with pytest.raises(FMULoadError) as exc:
        FMUComponent("c", scheduled)
    assert str(exc.value) == (f"{scheduled}: the FMU offers Scheduled Execution only; "
                              f"Scheduled Execution is not supported (Co-Simulation and "
                              f"Model Exchange are)")
