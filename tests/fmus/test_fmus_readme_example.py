"""fmus/README.md "Your own plant": its commands run as written, and the worked example
(the draining tank) builds into FMUs whose level follows Torricelli's law exactly as the
page states: sqrt(h) = sqrt(h0) - a sqrt(2 g) t / (2 A)."""

from __future__ import annotations

import math
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

import cosim
from cosim.cli import main
from fmus.build import FMUS_DIR

PAGE = (FMUS_DIR / "README.md").read_text()
SECTION = PAGE.split("## Your own plant", 1)[1].split("## The plants of", 1)[0]


@pytest.mark.slow  # heavy end-to-end (seconds of CPU): python -m pytest -m slow
def test_readme_commands_and_worked_example(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    commands = re.search(r"```sh\n(.*?)```", SECTION, re.S).group(1)
    for line in commands.splitlines():
        argv = shlex.split(line.split("#")[0])
        assert argv[0] == "cosim", line
        assert main(argv[1:]) == 0, line
    out = capsys.readouterr().out
    assert "fmus-build/fmi2/Tank.fmu\nfmus-build/fmi3/Tank.fmu\n" in out
    files = dict(re.findall(r"```\w+ file=(\S+)\n(.*?)```", SECTION, re.S))
    assert sorted(files) == ["model.c", "variables.toml"]
    for name, text in files.items():
        (tmp_path / "models" / "Tank" / name).write_text(text)
    assert main(["fmus", "build", "models/Tank", "--out", "fmus-build"]) == 0
    A, a, g, h0 = 1.0, 0.01, 9.81, 1.0
    empty = 2 * A * math.sqrt(h0) / (a * math.sqrt(2 * g))
    assert f"({empty:.1f} s with the values above)" in SECTION
    for v in (2, 3):
        fmu = tmp_path / "fmus-build" / f"fmi{v}" / "Tank.fmu"
        assert validate_fmu(str(fmu)) == []
        scenario = tmp_path / f"tank{v}.toml"
        assert main(["scenario", "new", "--fmu", str(fmu), "--out", str(scenario)]) == 0
        r = cosim.load_scenario(scenario).run()
        t = r.time
        assert t[-1] == 20.0  # the default experiment of variables.toml
        expected = (math.sqrt(h0) - a * math.sqrt(2 * g) * t / (2 * A)) ** 2
        np.testing.assert_allclose(r["plant.h"], expected, rtol=0, atol=1e-7)


BUILDING = PAGE.split("## Building", 1)[1].split("From Python:", 1)[0]


def test_building_commands_print_what_the_reference_says(tmp_path, monkeypatch, capsys):
    """The commands of "Building" run as written; the plants of fmus/ are not compiled
    here (tests/fmus/test_fmus_build.py does): which folders, versions and outputs."""
    import fmus.cli

    monkeypatch.chdir(tmp_path)
    real = fmus.cli.build_fmu

    def build(model_dir, out_dir, version, interface=None):
        if Path(model_dir).resolve().parent == FMUS_DIR.resolve():
            return Path(out_dir) / f"{Path(model_dir).name}.fmu"
        return real(model_dir, out_dir, version, interface)

    monkeypatch.setattr(fmus.cli, "build_fmu", build)
    commands = re.search(r"```sh\n(.*?)```", BUILDING, re.S).group(1).splitlines()
    outputs = []
    for line in commands:
        argv = shlex.split(line.split("#")[0])
        assert argv[0] == "cosim", line
        assert main(argv[1:]) == 0, line
        outputs.append(capsys.readouterr().out)
    plants = ["ConstrainedArm", "TwoMassContact"]

    def paths(models, versions=(2, 3)):
        return "".join(f"fmus-build/fmi{v}/{m}.fmu\n" for v in versions for m in models)

    assert outputs == [
        "ConstrainedArm\nTwoMassContact\n",
        "wrote models/Tank/variables.toml, models/Tank/model.c, models/Tank/readme.md; "
        "build with: cosim fmus build models/Tank\n",
        paths(["Tank"], (3,)), paths(["TwoMassContact"]), paths(["ConstrainedArm"]),
        paths(plants)]
    assert validate_fmu("fmus-build/fmi3/Tank.fmu") == []
    assert not Path("fmus-build/fmi2/Tank.fmu").exists()


def test_building_mistakes_are_one_line_errors(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    assert main(["fmus", "new", "Tank", "--dir", "models"]) == 0
    capsys.readouterr()
    for argv, words in [
            (["fmus", "build", "nope"], "DIR: no such model folder"),
            (["fmus", "build", "empty"], "DIR: not a model folder: it has no variables.toml"),
            (["fmus", "new", "Tank", "--dir", "models"], "models/Tank: already exists"),
            (["fmus", "new", "int"], "NAME: the model name must be a C identifier")]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"cosim: error: {words}") and "\n" not in err, err
    (tmp_path / "models" / "Tank" / "variables.toml").write_text(
        '[model]\nname = "Tank"\n[[variable]]\nname = "h"\nvr = 0\ndescription = "Level"\n')
    assert main(["fmus", "build", "models/Tank"]) == 2
    err = capsys.readouterr().err.strip()
    assert "variables.toml" in err and "vr" in err and "(got 0)" in err and "\n" not in err
    (tmp_path / "models" / "Tank" / "variables.toml").write_text(
        '[model]\nname = "Tank"\nstop_tme = 20.0\n')          # a misspelt key of [model]
    assert main(["fmus", "build", "models/Tank"]) == 2
    err = capsys.readouterr().err.strip()
    assert "variables.toml" in err and "model.stop_tme: unknown key; expected one of name, " \
        "description, start_time, stop_time, step_size" in err and "(got 20.0)" in err, err
    assert "\n" not in err
