"""``cosim sweep`` of the LTI loop as a scenario with replicates and the quadratic_cost
metric: summary.csv carries the confidence interval of the mean cost, which contains the
exact cost of cosim.analysis at both periods; a mistyped seed key is one line naming
replicates.seed_keys, found before anything runs."""

from __future__ import annotations

import csv
import textwrap

import pytest

from cosim.analysis import jump_linear_cost
from cosim.cli import main as cosim_main
from cosim.errors import ConfigError
from cosim.study import load_sweep

SCENARIO = """
title = "LTI loop: dx = (0.5 x + u) dt + dw, u_k = -1.5 x_k"
[simulation]
stop = 100.0
step = 0.1
on_failure = "diverged"
divergence_limit = 1000.0
[components.plant]
fmu = "{fmu}"
parameters = {{ a11 = 0.5, a12 = 0.0, a21 = 0.0, a22 = -1.0, b1 = 1.0, b2 = 0.0 }}
[components.ctrl]
class = "controllers.linear:LinearController"
sample_period = 0.4
parameters = {{ D = [[-1.5]] }}
[components.noise]
source = "white_noise"
intensity = 1.0
hold = 0.1
[[connections]]
from = "plant.x1"
to = "ctrl.y"
[[connections]]
from = "ctrl.u"
to = "plant.u"
[[connections]]
from = "noise.y"
to = "plant.w1"
[recording]
signals = ["plant.x1", "ctrl.u"]
"""

SWEEP = """
base = "lti.toml"
[[axis]]
key = "components.ctrl.sample_period"
name = "h [s]"
values = [0.2, 0.4]
[derived]
"simulation.step" = {{ from = "components.ctrl.sample_period", scale = 0.25 }}
"components.noise.hold" = {{ from = "components.ctrl.sample_period", scale = 0.25 }}
[replicates]
count = 5
seed_keys = ["{seed_key}"]
seed = 11
confidence = 0.975          # Bonferroni: two points at a family-wise 95 %
[[metric]]
name = "J"
kind = "quadratic_cost"
states = ["plant.x1"]
Q = [1.0]
inputs = ["ctrl.u"]
R = [0.2]
window = [10.0, 100.0]
[[plot]]
metric = "J"
"""


def _files(tmp_path, fmu, seed_key="components.noise.seed"):
    (tmp_path / "lti.toml").write_text(textwrap.dedent(SCENARIO.format(fmu=fmu)))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(textwrap.dedent(SWEEP.format(seed_key=seed_key)))
    return sweep


def test_cosim_sweep_with_replicates_brackets_the_exact_cost(lti_fmu, tmp_path, capsys,
                                                             monkeypatch):
    monkeypatch.setenv("CI", "1")
    sweep = _files(tmp_path, lti_fmu)
    out = tmp_path / "out"
    # serial (the pool is not what is tested): the points run in this process, on the
    # compiled loop lti_fmu loaded
    assert cosim_main(["sweep", str(sweep), "--out", str(out), "--workers", "1"]) == 0
    assert "2 points (2 ok, 0 diverged, 0 failed)" in capsys.readouterr().out
    with open(out / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        h = float(row["components.ctrl.sample_period"])
        exact = jump_linear_cost(([[0.5]], [[1.0]], [[1.0]], [[0.0]]), [[-1.5]], h, Q=1.0,
                                 R=0.2, noise=1.0).cost
        lo, hi, mean = float(row["J_ci_low"]), float(row["J_ci_high"]), float(row["J"])
        assert hi - lo < 0.6 * mean                       # narrow enough to mean something
        assert lo <= exact <= hi, (h, exact, lo, hi)
        assert row["replicates_ok"] == "5"
    with open(out / "replicates.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 10
    assert (out / "J.png").is_file()


def test_mistyped_seed_key_is_one_line(lti_fmu, tmp_path):
    sweep = _files(tmp_path, lti_fmu, seed_key="components.noise.sed")
    with pytest.raises(ConfigError) as err:
        load_sweep(sweep)
    text = str(err.value)
    assert text.startswith(f"{sweep}: replicates.seed_keys: rejected by the base scenario "
                           "lti.toml: ") and "\n" not in text
    assert "sed" in text


def test_a_state_the_scenario_does_not_record_is_one_line(lti_fmu, tmp_path):
    sweep = _files(tmp_path, lti_fmu)
    sweep.write_text(sweep.read_text().replace('states = ["plant.x1"]',
                                               'states = ["plant.x3"]'))
    with pytest.raises(ConfigError) as err:
        load_sweep(sweep)
    text = str(err.value)
    assert text.startswith(f"{sweep}: metric[0].states[0]: not a signal recorded by the base "
                           "scenario lti.toml") and "\n" not in text
    assert "did you mean 'plant.x1'?" in text
