"""A scenario is checked once into its plan, from its file and its FMUs' model
descriptions (``cosim.scenario.check``): loading compiles no C, a mistake is reported
with the message a built FMU gives, and every run is made on the plan of the scenario
(one plan per scenario object, one master per run: ``docs/architecture.md``,
"Scenarios")."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

import cosim
import cosim.master.master as master_module
import cosim.scenario.build
import cosim.scenario.check as check_module
import fmus.build
import fmus.source_fmu
from cosim.errors import ConfigError, FMULoadError
from cosim.fmi.fmu_component import FMUComponent
from fmu_edits import without_members

TEXT = """\
connections = ["force.y -> plant.{port}"]

[simulation]
stop = 0.02
step = 1.0e-3

[components.force]
source = "expression"
expression = "3*sin(2*t) + 2"

[components.plant]
fmu = "{fmu}"
fmi_version = {version}

[[plots]]
file = "p.png"
panels = [["plant.x1"]]

[variants.push]
"components.force.expression" = "4"
"""


@pytest.fixture
def no_compiler(monkeypatch, tmp_path, two_mass_fmu):
    """An empty FMU cache (the session's FMUs are built before, in their own), and every
    way of compiling C (the toolchain's builds, the builds of FMUs shipped as sources)
    replaced by a spy that records the call and fails it."""
    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path / "empty-cache"))
    monkeypatch.setattr(cosim.scenario.build, "_located", {})
    monkeypatch.setattr(cosim.scenario.build, "_described", {})
    calls: list[str] = []

    def refuse(name):
        def spy(*args, **kwargs):
            calls.append(name)
            raise AssertionError(f"{name} called while validating")
        return spy

    monkeypatch.setattr(fmus.build, "_run_compiler", refuse("fmus.build._run_compiler"))
    monkeypatch.setattr(fmus.build, "build_fmu", refuse("fmus.build.build_fmu"))
    monkeypatch.setattr(fmus.source_fmu, "_run", refuse("fmus.source_fmu._run"))
    return calls


@pytest.mark.parametrize("version", [2, 3])
def test_loading_compiles_nothing_and_reports_a_bad_port(tmp_path, no_compiler, two_mass_fmu,
                                                         version):
    """With an empty FMU cache, a scenario naming a model of fmus/ loads without a
    compile (the model description comes from the toolchain's source FMU); a bad port
    name is the one-line error that the built FMU gives, word for word."""
    good = tmp_path / "good.toml"
    good.write_text(TEXT.format(port="u", fmu="TwoMassContact", version=version))
    scenario = cosim.load_scenario(good)
    assert scenario.variants == ("push",)
    scenario.with_variant("push")
    bad = tmp_path / "bad.toml"
    bad.write_text(TEXT.format(port="uu", fmu="TwoMassContact", version=version))
    with pytest.raises(ConfigError) as described:
        cosim.load_scenario(bad)
    assert no_compiler == []
    built = tmp_path / "built.toml"  # the same mistake against the FMU built with a binary
    built.write_text(TEXT.format(port="uu", fmu=two_mass_fmu[version], version=version))
    with pytest.raises(ConfigError) as reference:
        cosim.load_scenario(built)
    message = str(described.value)
    assert "\n" not in message
    assert message == str(reference.value).replace(str(built), str(bad))
    assert message.startswith(f"{bad}: connections[0]: component 'plant' has no input 'uu' "
                              f"in 'force.y -> plant.uu'; its inputs: u, ")
    assert described.value.key == "connections[0]"


def test_fmu_shipping_sources_is_checked_without_building(tmp_path, no_compiler,
                                                          two_mass_fmu):
    """An FMU with C sources and no binary for this platform: loading reads its own
    model description (nothing compiled); its component cannot be set up."""
    fmu = tmp_path / "TwoMassContact.fmu"
    without_members(two_mass_fmu[2], fmu, ("binaries/",))
    path = tmp_path / "s.toml"
    path.write_text(TEXT.format(port="w9", fmu=fmu, version=2))
    with pytest.raises(ConfigError, match=r"has no input 'w9' in 'force.y -> plant.w9'"):
        cosim.load_scenario(path)
    path.write_text(TEXT.format(port="u", fmu=fmu, version=2))
    cosim.load_scenario(path)
    described = FMUComponent("plant", fmu, build=False)
    assert described.info.description_only and described.info.path == fmu
    with pytest.raises(FMULoadError, match="made from the model description only"):
        described.setup(0.0)
    assert no_compiler == []


def test_description_is_the_build_s(tmp_path, monkeypatch, two_mass_fmu, arm_fmu):
    """The toolchain's source FMU of every plant (written without a compiler) carries
    the model description of the build, byte for byte, the same sources, no binary."""
    monkeypatch.setattr(fmus.build, "_run_compiler", _unreachable)
    built = {(name, v): fmus.build.locate(name, v) for name in fmus.build.list_models()
             for v in (2, 3)}  # in the session's cache (tests/conftest.py)
    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path / "empty-cache"))
    monkeypatch.setattr(fmus.build, "find_compiler", _unreachable)  # no compiler needed
    for (name, version), path in built.items():
        described = fmus.build.locate_description(name, version)
        assert described.name == f"{name}.fmu" and described.is_relative_to(tmp_path)
        with zipfile.ZipFile(path) as zb, zipfile.ZipFile(described) as zd:
            assert zd.read("modelDescription.xml") == zb.read("modelDescription.xml")
            binaries = {n for n in zb.namelist() if n.startswith("binaries/")}
            assert binaries and set(zd.namelist()) == set(zb.namelist()) - binaries
            for member in zd.namelist():
                assert zd.read(member) == zb.read(member), member
        assert fmus.build.locate_description(name, version) == described  # cached
    for interface in fmus.build.INTERFACES:  # FMI 1.0: one FMU per interface
        described = fmus.build.locate_description("TwoMassContact", 1, interface)
        with zipfile.ZipFile(described) as zd:
            xml = zd.read("modelDescription.xml").decode()
        assert ("CoSimulation_StandAlone" in xml) == (interface == "co-simulation")


def _unreachable(*args, **kwargs):
    raise AssertionError("the session's FMUs are built before the tests")


def test_one_plan_per_scenario_one_master_per_run(tmp_path, monkeypatch, two_mass_fmu):
    """``run_all`` of a scenario with one variant makes exactly two plans (the base
    scenario's and the variant's, when each is checked) and two masters (one per run,
    each on its scenario's plan); running the scenario again makes no plan."""
    plans, masters = [], []

    def counted(make_plan):
        def spy(*args, **kwargs):
            plans.append(make_plan(*args, **kwargs))
            return plans[-1]
        return spy

    monkeypatch.setattr(check_module, "make_plan", counted(check_module.make_plan))
    monkeypatch.setattr(master_module, "make_plan", counted(master_module.make_plan))
    init = master_module.Master.__init__

    def counted_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        masters.append(self)

    monkeypatch.setattr(master_module.Master, "__init__", counted_init)
    path = tmp_path / "s.toml"
    path.write_text(TEXT.format(port="u", fmu="TwoMassContact", version=2))
    scenario = cosim.load_scenario(path)
    assert (len(plans), len(masters)) == (1, 0)
    results = scenario.run_all(plots=False, report=False)
    assert list(results) == ["base", "push"]
    assert all(r.status == "ok" and len(r.data) == 21 for r in results.values())
    assert (len(plans), len(masters)) == (2, 2)
    assert masters[0]._plan is plans[0] and masters[1]._plan is plans[1]
    assert results["push"]["force.y"].tolist() == [4.0] * 21  # the variant's own plan
    again = scenario.run()  # on the same plan: the same run, bit for bit
    assert (len(plans), len(masters)) == (2, 3) and masters[2]._plan is plans[0]
    for name in results["base"].names:
        np.testing.assert_array_equal(again[name], results["base"][name])


def test_a_plan_runs_only_the_components_it_was_made_from():
    """``Master(..., plan=plan)`` with components other than the plan's (a name, a
    port) is refused with the difference named, before anything is set up."""
    from cosim.components.mock import MockComponent
    from cosim.errors import CosimError
    from cosim.master import Connection, Master, MasterOptions

    def parts(port="u"):
        return ([MockComponent("src", inputs=(), outputs=("y",)),
                 MockComponent("gain", inputs=(port,), outputs=("y",))],
                [Connection("src", "y", "gain", port)], MasterOptions(stop=0.01, step=1e-3))

    made = Master(*parts())
    plan = made._plan
    again = Master(*parts(), plan=plan)  # the same declarations: the plan as it is
    assert again._plan is plan and again.run().rows == 11
    with pytest.raises(CosimError) as info:
        Master(*parts(port="v"), plan=plan)
    assert str(info.value) == ("the plan was made for another 'gain' (inputs u; outputs y): "
                               "its FMU or class changed since the scenario was checked")
    components, connections, options = parts()
    with pytest.raises(CosimError, match=r"^the plan was made for the components src, gain, "
                                         r"not gain, src$"):
        Master(components[::-1], connections, options, plan=plan)
