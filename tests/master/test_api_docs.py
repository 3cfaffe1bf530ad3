"""Public API of cosim (master part): explicit __all__, docstrings present, numpydoc
Parameters on every public function that takes any."""

import importlib
import inspect

import pytest

MODULES = ["cosim", "cosim.component", "cosim.errors", "cosim.expression", "cosim.sources",
           "cosim.mock", "cosim.effects", "cosim.graph", "cosim.loops", "cosim.master",
           "cosim.master.options", "cosim.master.plan", "cosim.master.snapshot",
           "cosim.master.loop", "cosim.master.master", "cosim.master.tables",
           "cosim.recording", "cosim.results", "cosim.plotting", "cosim.fmu_description",
           "cosim.fmu_component", "cosim.fmu_me", "cosim.scenario", "cosim.scenario.schema",
           "cosim.scenario.overrides", "cosim.scenario.build", "cosim.scenario.scenario",
           "cosim.cli_run", "cosim.controller", "cosim.references", "cosim.scenario.skeleton",
           "cosim.cli_scenario", "fmus.scaffold", "fmus.cli", "cosim.cli_plot", "cosim.signals",
           "cosim.report", "cosim.kernel",
           "cosim.scenario.matching", "cosim.atomic", "cosim.streaming", "cosim.watchdog",
           "cosim.run_progress", "cosim.gallery", "cosim.study.labels", "cosim.study.plots",
           "cosim.validation", "cosim.isolation", "cosim.isolation_child",
           "cosim.isolation_process", "cosim.isolation_wire", "cosim.trust",
           "cosim.code_entries", "cosim.cli_trust", "cosim.supervisor", "cosim.breadcrumbs",
           "cosim.controller_base", "cosim.progress_bar", "cosim.parent_death"]


@pytest.mark.parametrize("name", MODULES)
def test_public_names_documented(name):
    module = importlib.import_module(name)
    assert module.__doc__ and module.__doc__.strip()
    assert isinstance(module.__all__, list)
    for attr in module.__all__:
        obj = getattr(module, attr)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert obj.__doc__ and obj.__doc__.strip(), f"{name}.{attr} has no docstring"
            if inspect.isfunction(obj) and inspect.signature(obj).parameters:
                assert "Parameters\n----------" in inspect.getdoc(obj), \
                    f"{name}.{attr}: no numpydoc Parameters section"
            if inspect.isclass(obj):
                for meth_name, meth in vars(obj).items():
                    if inspect.isfunction(meth) and not meth_name.startswith("_"):
                        doc = inspect.getdoc(getattr(obj, meth_name))
                        assert doc, f"{name}.{attr}.{meth_name} has no docstring"
