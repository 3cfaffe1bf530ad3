"""The progress bar of single runs: drawn on request (or on a terminal outside CI),
never changing the result; silent under CI and when stderr is not a terminal."""

import io
import sys

import numpy as np
import pytest

import cosim
from cosim.results import run_progress

DOC = {"simulation": {"stop": 2.0, "step": 1e-3},
       "components": {"src": {"source": "sine", "amplitude": 2.0, "frequency": 1.5}}}


def test_bar_drawn_and_result_identical(monkeypatch, capsys):
    monkeypatch.setattr(run_progress, "DELAY_S", 0.0)
    scenario = cosim.Scenario.from_dict(DOC)
    plain = scenario.run()
    shown = scenario.run(progress=True)
    err = capsys.readouterr().err
    assert "base: 0/2000" in err and "step/s" in err   # label, steps done / total
    np.testing.assert_array_equal(shown.data, plain.data)
    assert shown.status == plain.status == "ok"
    t = shown["time"]
    np.testing.assert_array_equal(t, np.arange(2001) * 1e-3)


@pytest.mark.parametrize("ci, tty", [("true", True), ("", False)])
def test_silent_under_ci_or_without_a_terminal(monkeypatch, capsys, ci, tty):
    monkeypatch.setattr(run_progress, "DELAY_S", 0.0)
    monkeypatch.setenv("CI", ci)
    fake = io.StringIO()
    fake.isatty = lambda: tty
    monkeypatch.setattr(sys, "stderr", fake)
    cosim.Scenario.from_dict(DOC).run(progress=None)
    assert fake.getvalue() == ""


def test_failure_keeps_partial_result_with_the_bar(monkeypatch, capsys):
    monkeypatch.setattr(run_progress, "DELAY_S", 0.0)
    doc = {"simulation": {"stop": 1.0, "step": 1e-3},
           "components": {"src": {"source": "expression", "expression": "1/(t - 0.5)"}}}
    with pytest.raises(cosim.errors.StepFailed) as exc:
        cosim.Scenario.from_dict(doc).run(progress=True)
    assert len(exc.value.result.data) == 500 and exc.value.result.status == "failed"
