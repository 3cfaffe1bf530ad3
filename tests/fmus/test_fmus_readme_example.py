"""fmus/README.md "Your own plant": its commands run as written, and the worked example
(the draining tank) builds into FMUs whose level follows Torricelli's law exactly as the
page states: sqrt(h) = sqrt(h0) - a sqrt(2 g) t / (2 A)."""

from __future__ import annotations

import math
import re
import shlex

import numpy as np
from fmpy.validation import validate_fmu

import cosim
from cosim.cli import main
from fmus.build import FMUS_DIR

PAGE = (FMUS_DIR / "README.md").read_text()
SECTION = PAGE.split("## Your own plant", 1)[1].split("## The plants of", 1)[0]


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
