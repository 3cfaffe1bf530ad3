"""The scaffolds: ``cosim fmus new`` writes a model folder that builds (FMI 2 and 3),
validates with fmpy and simulates the mass-spring-damper it describes (checked against
the analytic solution); ``cosim scenario new`` writes a scenario from any FMU that runs
without edits; their mistakes are one-line errors with exit code 2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu

import cosim
from cosim.cli import main


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    """``cosim fmus new Plant`` + ``cosim fmus build Plant`` in a temporary folder."""
    root = tmp_path_factory.mktemp("scaffold")
    assert main(["fmus", "new", "Plant", "--dir", str(root)]) == 0
    out = root / "fmus-build"
    assert main(["fmus", "build", str(root / "Plant"), "--out", str(out)]) == 0
    return root, {v: out / f"fmi{v}" / "Plant.fmu" for v in (2, 3)}


def test_model_folder_contents(plant):
    root, _ = plant
    assert sorted(p.name for p in (root / "Plant").iterdir()) == \
        ["model.c", "readme.md", "variables.toml"]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_scaffold_builds_and_validates(plant, fmi_version):
    path = plant[1][fmi_version]
    assert path.is_file()
    assert validate_fmu(str(path)) == []


def _free_response(t, m=1.0, d=0.5, k=4.0, x0=0.1):
    """x(t) of m x'' + d x' + k x = 0, x(0) = x0, x'(0) = 0 (underdamped)."""
    w0 = math.sqrt(k / m)
    zeta = d / (2.0 * math.sqrt(k * m))
    wd = w0 * math.sqrt(1.0 - zeta**2)
    return np.exp(-zeta * w0 * t) * x0 * (np.cos(wd * t) + zeta * w0 / wd * np.sin(wd * t))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_generated_scenario_runs_without_edits(plant, tmp_path, fmi_version):
    """The skeleton runs as written (plant alone, its default experiment); with x0 set,
    x(t) is the analytic free response of the mass-spring-damper to 1e-7."""
    fmu = plant[1][fmi_version]
    scenario = tmp_path / "plant.toml"
    assert main(["scenario", "new", "--fmu", str(fmu), "--out", str(scenario)]) == 0
    text = scenario.read_text()
    assert 'fmu = "' in text and "# m = 1.0  # [kg] Mass" in text
    assert '# "plant.x -> ctrl.x",' in text and "# [components.ctrl]" in text
    s = cosim.load_scenario(scenario)
    assert (s.spec.options.stop, s.spec.options.step) == (10.0, 1e-3)  # default experiment
    rest = s.run(tmp_path / "out")
    assert rest.status == "ok" and np.all(rest["plant.x"] == 0.0)  # at rest, F = 0
    assert (tmp_path / "out" / "Plant.png").is_file()
    moved = s.with_overrides({"components.plant.parameters.x0": 0.1}).run()
    np.testing.assert_allclose(moved["plant.x"], _free_response(moved.time), rtol=0,
                               atol=1e-7)


def test_scenario_with_controller_is_connected_by_name(plant, tmp_path):
    (tmp_path / "mypd.py").write_text(
        "import cosim\n\n@cosim.sampled_controller(inputs=['x', 'v'], outputs=['F'], "
        "parameters={'kp': 40.0, 'kd': 8.0, 'r': 1.0}, units={'kp': 'N/m'})\n"
        "def PD(t, y, p):\n    return p.kp * (p.r - y.x) - p.kd * y.v\n")
    scenario = tmp_path / "pd.toml"
    assert main(["scenario", "new", "--fmu", str(plant[1][2]), "--controller", "mypd:PD",
                 "--out", str(scenario)]) == 0
    text = scenario.read_text()
    for line in ('"plant.x -> ctrl.x",', '"plant.v -> ctrl.v",', '"ctrl.F -> plant.F",',
                 'class = "mypd:PD"', "# kp = 40.0  # [N/m]"):
        assert line in text, line
    r = cosim.load_scenario(scenario).run()
    # the loop settles where the spring balances the P term: kp (r - x) = k x
    assert r["plant.x"][-1] == pytest.approx(40.0 / 44.0, abs=1e-3)


CLI_MISTAKES = [
    (["fmus", "new", "3plant"], "NAME: the model name must be a C identifier"),
    (["fmus", "new", "while"], "NAME: the model name must be a C identifier"),
    (["fmus", "new", "my-plant"], "NAME: the model name must be a C identifier"),
    (["fmus", "build", "nowhere_dir"], "DIR: no such model folder"),
    (["scenario", "new", "--fmu", "missing.fmu"], "missing.fmu: no such FMU file"),
    (["info", "missing.fmu"], "missing.fmu: no such FMU file"),
]


@pytest.mark.parametrize("argv,words", CLI_MISTAKES, ids=[" ".join(a) for a, _ in CLI_MISTAKES])
def test_cli_mistakes_are_one_line(tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosim: error: ") and err.count("\n") == 1 and words in err, err
    assert not any(tmp_path.iterdir())  # nothing written


def test_existing_folders_and_files_are_not_overwritten(plant, tmp_path, monkeypatch, capsys):
    root, fmus = plant
    monkeypatch.chdir(root)
    before = (root / "Plant" / "model.c").read_text()
    assert main(["fmus", "new", "Plant"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Plant: already exists" in err
    assert (root / "Plant" / "model.c").read_text() == before
    (tmp_path / "notmodel").mkdir()
    assert main(["fmus", "build", str(tmp_path / "notmodel")]) == 2
    assert "not a model folder: it has no variables.toml" in capsys.readouterr().err
    target = tmp_path / "x.toml"
    target.write_text("keep")
    assert main(["scenario", "new", "--fmu", str(fmus[2]), "--out", str(target)]) == 2
    assert "already exists" in capsys.readouterr().err and target.read_text() == "keep"


def test_info_on_a_path_lists_what_a_scenario_needs(plant, capsys):
    assert main(["info", str(plant[1][3])]) == 0
    out = capsys.readouterr().out
    assert "default experiment: start 0, stop 10, step 0.001" in out
    rows = [line.split() for line in out.splitlines()]
    assert ["F", "input", "Float64", "N", "0", "Force", "on", "the", "mass"] in rows
    assert ["m", "parameter", "Float64", "kg", "1", "Mass"] in rows
    assert "direct feedthrough: none" in out


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_skeleton_of_another_fmu_runs_without_edits(two_mass_fmu, tmp_path, fmi_version):
    """Any FMU, here the project's plant: its default experiment (25 s, 1 ms), its
    parameters commented with starts and units, every output recorded."""
    scenario = tmp_path / "tm.toml"
    assert main(["scenario", "new", "--fmu", str(two_mass_fmu[fmi_version]),
                 "--out", str(scenario)]) == 0
    text = scenario.read_text()
    assert "# m1 = 1.06238  # [kg] Mass 1" in text and "stop = 25.0" in text
    s = cosim.load_scenario(scenario)
    r = s.with_overrides({"simulation.stop": 0.5}).run()
    assert r.ok and [n for n in r.names if n != "time"] == [
        f"plant.{o}" for o in ("x1", "x2", "v1", "v2", "Fd1", "Fd2", "f", "delta")]
