"""Every run of every scenario of the repository takes the compiled loop (issue "one
engine": no scenario of the project's own is sent to the Python loop), and the master
says so in its INFO line (``cosim -v run``)."""

from __future__ import annotations

import logging
import pathlib

import pytest

from cosim import load_scenario
from cosim.components.kernel import numba_enabled
from cosim.errors import ConfigError

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _runs():
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        try:
            scenario = load_scenario(path)
        except ConfigError as exc:
            if "this is a sweep file" in str(exc):
                continue  # a sweep's points are overrides of one of the scenarios here
            raise
        for name in ("base",) + scenario.variants:
            yield pytest.param(path.name, name, id=f"{path.stem}[{name}]")


@pytest.mark.skipif(not numba_enabled(), reason="the compiled loop needs numba")
@pytest.mark.parametrize(("file", "run"), list(_runs()))
def test_scenario_runs_compiled(file, run, caplog):
    scenario = load_scenario(ROOT / "scenarios" / file)
    if run != "base":
        scenario = scenario.with_variant(run)
    master = scenario.build_master()
    with caplog.at_level(logging.INFO, logger="cosim.master"):
        master.initialize()
    master.terminate()
    lines = [r.getMessage() for r in caplog.records
             if r.getMessage().startswith("master loop:")]
    assert lines == ["master loop: compiled"]
