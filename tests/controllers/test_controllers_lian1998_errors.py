"""Bad input to the Lian & Lin (1998) scenarios: one-line errors, exit code 2."""

from __future__ import annotations

import pathlib

import pytest

from cosim.cli import main as cosim_main

FIG = pathlib.Path(__file__).resolve().parents[2] / "scenarios" / "lian1998_fig2_4.toml"


def _run(capsys, tmp_path, *sets):
    args = ["run", str(FIG), "--base", "--no-plots", "--out", str(tmp_path),
            "--set", "simulation.stop=0.002"]
    for s in sets:
        args += ["--set", s]
    code = cosim_main(args)
    err = capsys.readouterr().err.strip()
    return code, err


@pytest.mark.parametrize("setting, expected", [
    # a controller parameter outside its range
    ("components.ctrl.parameters.Lambda=-5.0",
     "components.ctrl.parameters.Lambda: parameter 'Lambda' must be > 0 (position error "
     "gain Lambda [1/s]) (got -5.0)"),
    ("components.ctrl.parameters.switching=\"tanh\"",
     "components.ctrl.parameters.switching: parameter 'switching' must be one of 'sgn', "
     "'boundary_layer', 'linear' (got 'tanh')"),
    # controller and plant disagree where the controller needs the plant's values
    ("components.plant.parameters.r=1.2",
     "components.ctrl.parameters.r: must equal parameter 'r' of the connected FMU "
     "'plant' (1.2) (got 1.0)"),
    ("components.ctrl.parameters.g=9.8",
     "components.ctrl.parameters.g: must equal parameter 'g' of the connected FMU "
     "'plant' (9.81) (got 9.8)"),
])
def test_configuration_errors_name_file_key_and_value(capsys, tmp_path, setting, expected):
    code, err = _run(capsys, tmp_path, setting)
    assert code == 2
    assert err == f"cosim: error: {FIG}: {expected}"


def test_a_plant_parameter_outside_its_range(capsys, tmp_path):
    code, err = _run(capsys, tmp_path, "components.plant.parameters.m1=-1.0")
    assert code == 2 and "\n" not in err
    assert "plant" in err and "m1" in err and "-1" in err


def test_an_initial_position_off_the_branch_is_rejected_by_the_plant(capsys, tmp_path):
    code, err = _run(capsys, tmp_path, "components.plant.parameters.q2_0=1.0")
    assert code == 2 and "\n" not in err
    assert "q2_0" in err and "branch q1 > 0" in err


def test_a_measured_initial_position_off_the_circle_is_rejected_by_the_controller(
        capsys, tmp_path):
    # the q1 measurement saturated at 0.9 m: (0.9, 0.1) is 0.094 m inside the circle
    conns = ('connections=[{from = "plant.q1", to = "ctrl.q1", saturation = [-1.0, 0.9]}, '
             '"plant.q2 -> ctrl.q2", "plant.dq1 -> ctrl.dq1", "plant.dq2 -> ctrl.dq2", '
             '"plant.lambda -> ctrl.lambda", "ctrl.tau1 -> plant.tau1", '
             '"ctrl.tau2 -> plant.tau2"]')
    code, err = _run(capsys, tmp_path, conns)
    assert code == 2
    assert err == ("cosim: error: ctrl: at t = 0: measured position (q1, q2) = (0.9, 0.1) m "
                   "is off the circle of radius r = 1 m by -0.0945 m (tolerance 1e-06 m)")
