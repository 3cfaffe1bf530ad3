"""The Python API: load_scenario, overrides, variants, key, pickling, determinism,
results on disk (CSV read back by fmpy, metadata JSON), plots."""

import json
import pickle
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv

import cosim
from cosim.cli import main

TEXT = """
title = "api test"
connections = ["src.y -> plant.u", {{from = "plant.x", to = "ctrl.u", quantization = 0.01}}]

[simulation]
stop = 0.4995               # 135 steps
step = 0.0037

[components.src]
source = "sine"
amplitude = 2.0
frequency = 1.5

[components.plant]
fmu = "{fmu}"
parameters = {{ a = 3.0, x0 = 0.25 }}

[components.ctrl]
class = "cosim.components.mock:MockComponent"
sample_period = 0.0074
parameters = {{ a = -1.0, b = 0.5 }}

[recording]
every = 2

[[plots]]
file = "signals.png"
panels = [["src.y"], ["plant.x", "ctrl.y"]]

[variants.fast_decay]
"components.plant.parameters.a" = 6.0

[variants.slow_ctrl.components.ctrl]
sample_period = 0.0148
"""


@pytest.fixture
def scenario_path(build_test_fmu, write_scenario):
    return write_scenario(TEXT.format(fmu=build_test_fmu("LinearODE", 2)))


def test_load_run_and_results(scenario_path, tmp_path):
    s = cosim.load_scenario(scenario_path)
    assert s.variants == ("fast_decay", "slow_ctrl")
    r = s.run(tmp_path / "out")
    assert r.status == "ok" and r.ok
    n = np.arange(0, 135 + 1, 2)
    np.testing.assert_array_equal(r["time"], n * 0.0037)
    np.testing.assert_allclose(r["src.y"], 2.0 * np.sin(2 * np.pi * 1.5 * r["time"]),
                               rtol=0, atol=1e-15)
    # CSV written with 17 digits: fmpy reads back the same numbers exactly
    back = read_csv(tmp_path / "out" / "result.csv")
    assert back.dtype.names == r.data.dtype.names
    for name in r.names:
        np.testing.assert_array_equal(back[name], r.data[name])
    meta = json.loads((tmp_path / "out" / "result.json").read_text())
    assert meta["status"] == "ok" and meta["key"] == s.key()
    assert meta["parameters"]["plant"] == {"a": 3.0, "x0": 0.25}
    assert set(meta["versions"]) >= {"cosim", "fmpy", "numpy", "python"}
    assert meta["components"]["plant"]["model_name"] == "LinearODE"
    assert meta["wall_time_s"] > 0
    # one run of a scenario with variants: its own figure, named and titled for it
    assert (tmp_path / "out" / "signals_base.png").stat().st_size > 1000
    assert not (tmp_path / "out" / "signals.png").exists()


def test_overrides_key_and_immutability(scenario_path):
    s = cosim.load_scenario(scenario_path)
    s2 = s.with_overrides({"components.plant.parameters.a": 4.0})
    s3 = cosim.load_scenario(scenario_path, {"components.plant.parameters.a": 4.0})
    assert s.key() != s2.key() == s3.key()
    assert s.key() == cosim.load_scenario(scenario_path).key()   # stable
    assert s.spec.components[1].parameters["a"] == 3.0            # original unchanged
    with pytest.raises(AttributeError):
        s.file = "x"
    r2, r3 = s2.run(), s3.run()
    np.testing.assert_array_equal(r2.data, r3.data)


def test_variants(scenario_path, tmp_path):
    s = cosim.load_scenario(scenario_path)
    fast = s.with_variant("fast_decay")
    assert fast.spec.components[1].parameters["a"] == 6.0 and fast.variant == "fast_decay"
    assert s.with_variant("slow_ctrl").spec.components[2].sample_period == 0.0148
    results = s.run_all(tmp_path / "o")
    assert list(results) == ["base", "fast_decay", "slow_ctrl"]
    for name in ("result.csv", "result_fast_decay.csv", "result_slow_ctrl.csv", "signals.png"):
        assert (tmp_path / "o" / name).is_file()
    # x0 = 0.25 decays faster with a = 6
    assert results["fast_decay"]["plant.x"][5] < results["base"]["plant.x"][5]
    with pytest.raises(cosim.errors.ConfigError, match="unknown variant"):
        s.with_variant("nope")


def test_pickle_and_determinism(scenario_path):
    s = cosim.load_scenario(scenario_path)
    s2 = pickle.loads(pickle.dumps(s))
    assert s2.key() == s.key() and s2 == s
    a, b, c = s.run(), s.run(), s2.run()
    assert a.data.tobytes() == b.data.tobytes() == c.data.tobytes()  # bit-identical


def test_determinism_across_processes(scenario_path):
    code = ("import cosim, sys; r = cosim.load_scenario(sys.argv[1]).run(); "
            "sys.stdout.write(r.data.tobytes().hex())")
    here = cosim.load_scenario(scenario_path).run().data.tobytes().hex()
    out = subprocess.run([sys.executable, "-c", code, str(scenario_path)], check=True,
                         capture_output=True, text=True).stdout
    assert out == here


def test_from_dict(tmp_path):
    doc = {"simulation": {"stop": 0.004, "step": 0.001},
           "components": {"s": {"source": "step", "time": 0.002, "final": 3.0}}}
    r = cosim.Scenario.from_dict(doc, base_dir=tmp_path).run()
    np.testing.assert_array_equal(r["s.y"], [0.0, 0.0, 3.0, 3.0, 3.0])


def test_cli_run_with_set_and_variant(scenario_path, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["run", str(scenario_path), "--out", str(out), "--set",
                 "simulation.stop=0.037", "--variant", "fast_decay"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("[fast_decay] api test: ok: 6 points, t = 0 .. 0.037")
    assert (out / "result_fast_decay.csv").is_file()
    assert len(read_csv(out / "result_fast_decay.csv")) == 6


def test_open_loop_scenario_of_the_repository(tmp_path, capsys):
    """scenarios/two_mass_open_loop.toml runs end to end (shortened) through the CLI."""
    import pathlib

    path = pathlib.Path(__file__).parents[2] / "scenarios" / "two_mass_open_loop.toml"
    out = tmp_path / "ol"
    assert main(["run", str(path), "--out", str(out), "--set", "simulation.stop=0.5"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and all(": ok: 51 points" in ln for ln in lines)
    data = read_csv(out / "result.csv")
    assert {"plant.x1", "plant.x2", "plant.f", "force.y"} <= set(data.dtype.names)
    np.testing.assert_allclose(data["force.y"], 3 * np.sin(2 * data["time"]) + 2, atol=1e-15)
    assert data["plant.x1"][-1] > data["plant.x1"][0]  # pushed forward
    assert (out / "two_mass_open_loop.png").is_file()


def test_pickle_keeps_non_finite_numbers_and_strings_apart():
    import math

    doc = {"simulation": {"stop": 0.003, "step": 0.001, "divergence_limit": math.inf},
           "components": {"s": {"source": "expression", "expression": "inf"}}}
    s = pickle.loads(pickle.dumps(cosim.Scenario.from_dict(doc)))
    assert s.document["simulation"]["divergence_limit"] == math.inf
    assert s.document["components"]["s"]["expression"] == "inf"
