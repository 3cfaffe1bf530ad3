"""Public API of cosim (master part): explicit __all__, docstrings present, numpydoc
Parameters on every public function that takes any (the rules of tests/api_docs.py)."""

import pytest

from api_docs import assert_public_names_documented

MODULES = [
    "cosim", "cosim.errors", "cosim.validation", "cosim.atomic",
    "cosim.components", "cosim.components.component", "cosim.components.sources",
    "cosim.components.mock", "cosim.components.controller", "cosim.components.signals",
    "cosim.components.kernel", "cosim.components.controller_base",
    "cosim.expressions", "cosim.expressions.expression",
    "cosim.code", "cosim.code.references", "cosim.code.trust", "cosim.code.entries",
    "cosim.process", "cosim.process.breadcrumbs", "cosim.process.parent_death",
    "cosim.master", "cosim.master.effects", "cosim.master.graph", "cosim.master.loops",
    "cosim.master.options", "cosim.master.plan", "cosim.master.snapshot",
    "cosim.master.loop", "cosim.master.master", "cosim.master.tables",
    "cosim.results", "cosim.results.recording", "cosim.results.run_result",
    "cosim.results.plotting", "cosim.results.report", "cosim.results.streaming",
    "cosim.results.run_progress", "cosim.results.progress_bar", "cosim.results.versions",
    "cosim.fmi", "cosim.fmi.fmu_description", "cosim.fmi.fmu_component", "cosim.fmi.fmu_me",
    "cosim.fmi.isolation", "cosim.fmi.isolation_child", "cosim.fmi.isolation_process",
    "cosim.fmi.isolation_wire",
    "cosim.runtime", "cosim.runtime.watchdog", "cosim.runtime.supervisor",
    "cosim.scenario", "cosim.scenario.schema", "cosim.scenario.overrides",
    "cosim.scenario.build", "cosim.scenario.scenario", "cosim.scenario.skeleton",
    "cosim.scenario.matching",
    "cosim.study.labels", "cosim.study.plots",
    "cosim.cli.run", "cosim.cli.scenario", "cosim.cli.plot", "cosim.cli.gallery",
    "cosim.cli.trust", "fmus.scaffold", "fmus.cli",
]


@pytest.mark.parametrize("name", MODULES)
def test_public_names_documented(name):
    assert_public_names_documented(name)
