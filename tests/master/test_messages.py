"""The one-line messages of natural mistakes, with their exact text (cosim run)."""

import logging
import pathlib
import re

import pytest

import cosim
from cosim.cli import configure_logging, main

ROOT = pathlib.Path(__file__).parents[2]
FIG5 = ROOT / "scenarios" / "rascon2012_fig5.toml"
QUICK = ROOT / "scenarios" / "rascon2012_sample_rate_quick.toml"


@pytest.fixture(autouse=True)
def _quiet_logging_after():
    yield
    configure_logging(0)


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out.strip().splitlines(), err.strip().splitlines()


def test_fmu_rejecting_a_parameter_prints_one_line(tmp_path, capsys):
    args = ["run", str(FIG5), "--base", "--out", str(tmp_path), "--set", "simulation.stop=0.1",
            "--set", "components.plant.parameters.m1=-1"]
    code, out, err = run(capsys, *args)
    assert code == 2
    assert err == [f"cosim: error: {FIG5}: components.plant: the FMU rejected its parameters "
                   "or start values (fmi2ExitInitializationMode returned Error): [Error] "
                   "ExitInitializationMode: invalid parameter: m1 = -1 kg: expected m1 > 0"]
    code, out, err = run(capsys, "-v", *args)                # the FMU's own line with -v
    assert ("ERROR cosim.fmu.plant: [Error logStatusError] ExitInitializationMode: "
            "invalid parameter: m1 = -1 kg: expected m1 > 0") in err
    assert err[-1].startswith(f"cosim: error: {FIG5}: components.plant: ")


def test_sweep_file_given_to_run(capsys):
    code, out, err = run(capsys, "run", str(QUICK))
    assert code == 2
    assert err == [f"cosim: error: {QUICK}: base: this is a sweep file (it has 'base', 'set', "
                   f"'axis'), not a scenario: run it with 'cosim sweep {QUICK}'"]


def test_set_of_an_unknown_table_names_the_key_once(capsys):
    code, out, err = run(capsys, "run", str(FIG5), "--set", "simulaton.step=1")
    assert code == 2
    assert err == [f"cosim: error: {FIG5}: simulaton.step: there is no table 'simulaton' in "
                   f"the scenario; its tables: components, recording, simulation, variants "
                   f"(got 1)"]
    code, out, err = run(capsys, "run", str(FIG5), "--set", "components.ctl.sample_period=1")
    assert err == [f"cosim: error: {FIG5}: components.ctl.sample_period: there is no table "
                   f"'components.ctl' in 'components'; its tables: ctrl, plant (got 1)"]


def test_divergence_at_the_first_point_says_so(tmp_path, capsys):
    code, out, err = run(capsys, "run", str(FIG5), "--base", "--out", str(tmp_path),
                         "--set", "simulation.stop=0.1",
                         "--set", "simulation.divergence_limit=0.5")
    assert code == 1 and err == []
    title = cosim.load_scenario(FIG5).title
    (line,) = out
    assert re.fullmatch(
        re.escape(f"{title}: diverged at t = 0, the first point: nothing recorded, ")
        + r"[0-9.e-]+ s wall"
        + re.escape(f"; ctrl.u = 2.56248 at t = 0 exceeds the divergence limit 0.5 -> "
                    f"{tmp_path}"), line), line


def test_stop_time_not_a_whole_number_of_steps(capsys):
    code, out, err = run(capsys, "run", str(FIG5), "--set", "simulation.stop=0.0105")
    assert code == 2
    assert err == [f"cosim: error: {FIG5}: simulation.stop: stop - start = 0.0105 s is not a "
                   f"whole number of steps of 0.001 s (10.5 steps); the run would end at 0.01: "
                   f"use stop = 0.01 or 0.011 (got 0.0105)"]
    with pytest.raises(cosim.errors.ConfigError, match="not a whole number of steps"):
        cosim.load_scenario(FIG5, {"simulation.start": 0.0003, "simulation.stop": 0.01})
    # within the master's relative 1e-9 of a step: accepted
    cosim.load_scenario(FIG5, {"simulation.stop": 0.1 + 1e-15})


def test_verbose_shows_cosim_and_fmu_logs_not_third_party(tmp_path, capsys):
    logging.getLogger("matplotlib.font_manager").debug("font noise")  # would show at root
    code, out, err = run(capsys, "-vv", "run", str(FIG5), "--out", str(tmp_path),
                         "--set", "simulation.stop=0.01", "--no-report")
    assert code == 0
    assert err, "cosim logs nothing at -vv"
    assert all(re.match(r"(DEBUG|INFO|WARNING|ERROR) (cosim|fmus|controllers)[.:]", ln)
               for ln in err), err
    assert any(ln.startswith("INFO cosim.scenario: SMC: 10 steps of 0.001 s, t = 0 .. 0.01;")
               for ln in err)
    assert any(ln.startswith("DEBUG cosim.scenario: SMC + H-infinity: evaluation order")
               for ln in err)
    assert logging.getLogger("matplotlib").getEffectiveLevel() >= logging.WARNING
    code, out, err = run(capsys, "run", str(FIG5), "--out", str(tmp_path),
                         "--set", "simulation.stop=0.01", "--no-report")
    assert err == []                                    # default: quiet
