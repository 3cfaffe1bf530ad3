"""Parameters that Python component classes declare as paths (``path_parameters``) are
resolved against the scenario file's folder, like ``fmu`` paths."""

import pathlib

import pytest

import cosim
from cosim.components.component import Component
from cosim.components.sources import Table

SCENARIO = """
connections = ["plant.x1 -> ctrl.x1", "plant.v1 -> ctrl.v1", "plant.Fd1 -> ctrl.Fd1",
               "plant.x2 -> ctrl.x2", "plant.v2 -> ctrl.v2", "plant.Fd2 -> ctrl.Fd2",
               "ctrl.u -> plant.u"]
[simulation]
stop = 0.002
step = 1e-3
[components.plant]
fmu = "TwoMassContact"
[components.ctrl]
class = "controllers.smc_hinf:SMCHinfController"
parameters = {design = "designs/d.json", feedback = "state"}
"""


def test_declared_paths():
    from controllers.smc_hinf import SMCHinfController

    assert Component.path_parameters == ()
    assert SMCHinfController.path_parameters == ("design",)
    assert Table.path_parameters == ("file",)


def test_design_file_is_relative_to_the_scenario_folder(tmp_path, monkeypatch):
    from controllers.hinf_design import design

    folder = tmp_path / "study"
    (folder / "designs").mkdir(parents=True)
    design(gamma=1.6, rho=1.0, eps=0.1, kappa="regularised", leak=0.5).save(
        folder / "designs" / "d.json")
    (folder / "s.toml").write_text(SCENARIO)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the working directory plays no part
    sc = cosim.load_scenario(folder / "s.toml")
    want = str((folder / "designs" / "d.json").resolve())
    assert sc.spec.components[1].parameters["design"] == want
    ctrl = sc.build_master().components[1]
    assert pathlib.Path(ctrl.design.source) == pathlib.Path(want)
    # an override is resolved the same way; an empty design (compute it) is left alone
    sc2 = sc.with_overrides({"components.ctrl.parameters.design": ""})
    assert sc2.spec.components[1].parameters["design"] == ""
    with pytest.raises(cosim.errors.ConfigError,
                       match=r"components\.ctrl\.parameters\.design: .*/study/missing\.json"):
        sc.with_overrides({"components.ctrl.parameters.design": "missing.json"})


def test_table_file_through_class_and_source(tmp_path, monkeypatch):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "u.csv").write_text("time,u\n0,1\n1,2\n")
    monkeypatch.chdir(tmp_path / "data")
    doc = {"simulation": {"stop": 0.002, "step": 1e-3},
           "components": {"a": {"class": "cosim.components.sources:Table", "parameters": {
                              "file": "data/u.csv"}},
                          "b": {"source": "table", "file": "data/u.csv"},
                          "c": {"source": "table", "file": str(tmp_path / "data/u.csv")}}}
    sc = cosim.Scenario.from_dict(doc, base_dir=tmp_path)
    want = str(tmp_path.resolve() / "data" / "u.csv")
    assert [c.parameters["file"] for c in sc.spec.components] == [want] * 3
    assert sc.run()["a.u"][-1] == 1.002
