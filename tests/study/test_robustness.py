"""The robustness studies of docs/robustness.md (scenarios/robustness_*.toml).

- Every robustness file loads and validates (sweeps: every grid point against the base
  scenario); the sweeps carry replicates with independent seeds of the timing models
  and probabilistic criteria.
- The ``*_ideal`` lines of the jitter study (the timed loop with a delay and a jitter of
  zero) move the plant exactly as the untimed loop of rascon2012_fig6.toml does (bit
  for bit); the controller's recorded outputs are those of the untimed loop one
  communication step later (a timed component's outputs act after the exchange).
- The drawn timing is what the files say: delays on the grid h/100 within [0, h],
  sampling instants h/4 early, on time or late; on the shared CPU the higher-priority
  job starts at its release and the lower-priority one when it finishes (the
  hand-computed fixed-priority schedule of two tasks released together), with the
  priorities swapped by the variants; the force sensor of the Lian & Lin study
  delays by 1 to 5 tenths of h.
- A very small run of each study (1 s runs, one sample period, 2 replicates, no
  bisection) writes the metrics with their CI columns: the interval contains the mean,
  is zero for the deterministic ideal lines and not for the timed ones; every
  replicate of the Lian & Lin study diverges within 15 samples (docs/lian1998.md,
  finding 2: the force loop's gain 2.96 per sample).
"""

from __future__ import annotations

import csv
import math
import pathlib
import re

import numpy as np
import pytest

from cosim.scenario import load_scenario
from cosim.study import load_sweep

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
FILES = sorted(SCENARIOS.glob("robustness_*.toml"))
SWEEPS = [p for p in FILES if re.search(r'^base = "', p.read_text(), re.M)]


def test_the_robustness_files_are_there():
    assert {p.stem for p in SWEEPS} == {"robustness_rascon_jitter", "robustness_rascon_dropouts",
                                        "robustness_rascon_cpu", "robustness_lian_force_delay"}
    assert {p.stem for p in FILES} - {p.stem for p in SWEEPS} == {"robustness_rascon_two_loops"}


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_every_robustness_file_loads_and_validates(path):
    if path in SWEEPS:
        sweep = load_sweep(path)                  # checks every grid point against the base
        config = sweep.config
        assert config.replicates is not None and config.replicates.count >= 8
        assert config.replicates.confidence == 0.95
        assert all(k.endswith(".timing.seed") for k in config.replicates.seed_keys)
        assert config.criteria and all(c.probability == 0.9 for c in config.criteria)
        assert all(c.axis.endswith(".sample_period") for c in config.criteria)
    else:
        scenario = load_scenario(path)
        assert scenario.spec is not None


def _point_scenario(sweep_file: str, variant: str, h: float, disturbance: str = "0"):
    sweep = load_sweep(SCENARIOS / sweep_file)
    for point in sweep.points():
        values = dict(zip(sweep.config.axis_keys, point.axis_values, strict=True))
        h_key = next(k for k in values if k.endswith(".sample_period"))
        if (point.variant == variant and math.isclose(values[h_key], h)
                and values.get("components.w1.expression", "0") == disturbance):
            return load_scenario(sweep.config.base, dict(point.overrides))
    raise AssertionError(f"no point {variant}, h = {h}")


def test_the_ideal_lines_move_the_plant_as_the_untimed_loop(two_mass_fmu):
    h = 0.025
    ideal = _point_scenario("robustness_rascon_jitter.toml", "smc_ideal", h)
    ideal = ideal.with_overrides({"simulation.stop": 0.5, "recording.signals": [
        "ctrl.q6", "ctrl.u", "plant.x1", "plant.x2", "plant.f"]})
    untimed = load_scenario(SCENARIOS / "rascon2012_fig6.toml", {
        "simulation.stop": 0.5, "simulation.step": h / 4, "components.ctrl.sample_period": h,
        "simulation.compiled": False,                # the same (Python) loop as the timed run
        "components.w1.expression": "0", "components.w2.expression": "0",
        "components.w3.expression": "0", "plots": [],
        "recording.signals": ["ctrl.q6", "ctrl.u", "plant.x1", "plant.x2", "plant.f"]})
    a, b = untimed.run(None), ideal.run(None)
    assert a.ok and b.ok and a.rows == b.rows == 81
    for name in ("plant.x1", "plant.x2", "plant.f"):
        assert np.array_equal(a[name], b[name]), name
    for name in ("ctrl.q6", "ctrl.u"):
        assert np.array_equal(a[name][:-1], b[name][1:]), name
        assert b[name][0] == 0.0                     # zero until the first output acts


def test_the_jitter_study_draws_the_documented_delays_and_instants():
    h = 0.0125
    scenario = _point_scenario("robustness_rascon_jitter.toml", "smc", h)
    sched = scenario.build_master().timing_schedules["ctrl"]
    table = sched.table()
    n = len(table["sample"])
    assert n == 2001                                 # t = 0, h, ..., 25 s
    delay = np.asarray(table["delay"], dtype=float)
    offset = np.asarray(table["sample_time"], dtype=float) - np.arange(n) * h
    k = delay / (h / 100)
    assert np.allclose(k, np.round(k), atol=1e-6) and k.min() >= 0 and k.max() <= 100.0 + 1e-6
    # uniform over 101 values: mean h/2, variance (h/100)^2 (101^2 - 1)/12
    assert abs(delay.mean() - h / 2) < 4 * h * 0.2887 / math.sqrt(n)
    j = np.round(offset[1:] / (h / 4))               # sample 0 stays at the start time
    assert np.allclose(offset[1:], j * h / 4, atol=1e-9 * h) and set(j) == {-1.0, 0.0, 1.0}
    share = np.mean(j == 0)                          # P = 1/2, 1/4, 1/4
    assert abs(share - 0.5) < 4 * 0.5 / math.sqrt(n)


@pytest.mark.parametrize("variant, first, second", [("smc_first", "ctrl_a", "ctrl_b"),
                                                     ("hinf_first", "ctrl_b", "ctrl_a")])
def test_the_shared_cpu_runs_the_higher_priority_job_first(variant, first, second):
    h = 0.025
    schedules = _point_scenario("robustness_rascon_cpu.toml", variant, h).build_master() \
        .timing_schedules
    hi, lo = schedules[first].table(), schedules[second].table()
    col = {name: {c: np.asarray(t[c], dtype=float) for c in ("sample_time", "start", "finish",
                                                              "delay")}
           for name, t in (("hi", hi), ("lo", lo))}
    release = col["hi"]["sample_time"]
    assert np.array_equal(release, col["lo"]["sample_time"])   # released together
    c_hi = col["hi"]["finish"] - col["hi"]["start"]
    c_lo = col["lo"]["finish"] - col["lo"]["start"]
    for c in (c_hi, c_lo):                           # execution times in [0.1 h, 0.45 h]
        assert c.min() >= 0.1 * h * (1 - 1e-9) and c.max() <= 0.45 * h * (1 + 1e-9)
    # by hand: the higher-priority job starts at its release and runs to completion;
    # the lower-priority one starts when it finishes (no preemption: both done by 0.9 h)
    assert np.allclose(col["hi"]["start"], release, rtol=0, atol=1e-12)
    assert np.allclose(col["lo"]["start"], col["hi"]["finish"], rtol=0, atol=1e-12)
    assert np.allclose(col["hi"]["delay"], c_hi, rtol=0, atol=1e-12)
    assert np.allclose(col["lo"]["delay"], c_hi + c_lo, rtol=0, atol=1e-12)
    # the lower-priority loop waits, on average, for the other job: 0.275 h more
    assert abs(col["lo"]["delay"].mean() - col["hi"]["delay"].mean() - 0.275 * h) < 0.01 * h


def test_the_force_sensor_delays_by_one_to_five_tenths_of_h():
    h = 1.0e-2
    schedule = _point_scenario("robustness_lian_force_delay.toml", "sgn", h).build_master() \
        .timing_schedules["fsensor"]
    delay = np.asarray(schedule.table()["delay"], dtype=float)
    assert set(np.round(delay / (h / 10), 9)) == {1.0, 2.0, 3.0, 4.0, 5.0}


def tiny_sweep(name: str, folder: pathlib.Path) -> pathlib.Path:
    """The study ``name`` cut down: 1 s runs at h = 0.1 s (Lian & Lin: 1e-2 s),
    undisturbed, 2 replicates, no bisection (rtol 100), no plots; metrics over the last
    0.5 s."""
    text = (SCENARIOS / f"{name}.toml").read_text()
    base = re.search(r'^base = "([^"]+)"', text, re.M).group(1)
    text = text.replace(f'base = "{base}"', f'base = "{(SCENARIOS / base).as_posix()}"')
    text, n_axis = re.subn(r"^(log = \{[^}]*\}|values = \[1\.0e-3, 1\.0e-2\])",
                           "values = [0.1]" if "rascon" in name else "values = [1.0e-2]",
                           text, count=1, flags=re.M)
    text = text.replace("count = 8", "count = 2").replace("rtol = 0.05", "rtol = 100.0")
    text = text.replace("last = 5.0", "last = 0.5")
    for values in ('["0", "1.5*cos(0.5*t)"]', '["0", "0.2*sin(3*t)"]',
                   '["0", "0.4*sin(t)*exp(-0.2*t)"]'):      # undisturbed only
        text = text.replace(values, '["0"]')
    text = text.replace('labels = ["none", "eq. 39"]', 'labels = ["none"]')
    text = text.replace("[set]\n", '[set]\n"simulation.stop" = 1.0\n', 1)
    text = text.split("[[plot]]")[0]
    assert n_axis == 1 and '"simulation.stop" = 1.0' in text and "count = 2" in text
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("name", ["robustness_rascon_jitter", "robustness_rascon_dropouts",
                                  "robustness_rascon_cpu"])
def test_a_tiny_rascon_study_writes_means_and_confidence_intervals(name, tmp_path, two_mass_fmu,
                                                                    monkeypatch):
    monkeypatch.setenv("CI", "1")
    sweep = load_sweep(tiny_sweep(name, tmp_path))
    result = sweep.run(tmp_path / "out", workers=1)
    rows = _rows(tmp_path / "out" / "summary.csv")
    assert len(rows) == len(sweep.points()) and result.count("ok") == len(rows)
    assert len(_rows(tmp_path / "out" / "replicates.csv")) == 2 * len(rows)
    for row in rows:
        assert row["replicates_ok"] == "2"
        for m in sweep.config.metrics:
            mean, lo, hi = (float(row[m.name + s]) for s in ("", "_ci_low", "_ci_high"))
            assert lo <= mean <= hi, (row["variant"], m.name)
            if row["variant"].endswith("_ideal"):
                assert lo == mean == hi          # the same run twice: no spread
            elif name != "robustness_rascon_dropouts" and m.name.startswith(("iae", "max_q6")):
                # another seed, other delays, another run (the 10 samples of a dropout
                # run may lose nothing in both replicates)
                assert hi - lo > 0, (row["variant"], m.name)
        for c in sweep.config.criteria:
            p, lo, hi = (float(row[f"p_{c.name}{s}"]) for s in ("", "_low", "_high"))
            assert 0 <= lo <= p <= hi <= 1
    critical = _rows(tmp_path / "out" / "critical.csv")
    assert {r["status"] for r in critical} <= {"all", "none"}   # one grid value per line


def test_a_tiny_lian_study_diverges_in_every_replicate(tmp_path, arm_fmu, monkeypatch):
    monkeypatch.setenv("CI", "1")
    sweep = load_sweep(tiny_sweep("robustness_lian_force_delay", tmp_path))
    sweep.run(tmp_path / "out", workers=1)
    reps = _rows(tmp_path / "out" / "replicates.csv")
    assert len(reps) == 3 * 2
    for r in reps:
        assert r["status"] == "diverged"
        samples = float(r["diverged_time"]) / 1.0e-2
        assert 5 <= samples <= 15, r            # gain 2.96 per sample: ~10 samples to 1e6
    assert {r["status"] for r in _rows(tmp_path / "out" / "critical.csv")} == {"none"}
