"""docs/master.md, "Timing models", against the code: its examples load and mean what
it says, its key table is the set of keys, its quoted messages are the ones raised, its
timing.csv columns are the ones written."""

from __future__ import annotations

import pathlib
import re
import tomllib

import numpy as np
import pytest

import cosim
from cosim.errors import ConfigError
from cosim.timing.options import TIMING_KEYS
from cosim.timing.samples import TIMING_COLUMNS
from timing_components import scenario_text

ROOT = pathlib.Path(__file__).parents[2]
SECTION = (ROOT / "docs" / "master.md").read_text().split("\n## Timing models\n", 1)[1] \
    .split("\n## ", 1)[0]
BLOCKS = [tomllib.loads(b) for b in re.findall(r"```toml\n(.*?)```", SECTION, re.S)]


def fig6_with(ctrl: dict, extra: dict | None = None) -> cosim.Scenario:
    """The Fig. 6 scenario (plant FMU, SMC) for one second, its controller replaced."""
    path = ROOT / "scenarios" / "rascon2012_fig6.toml"
    doc = cosim.load_scenario(path).document
    for k in ("variants", "plots"):
        doc.pop(k)
    doc["simulation"]["stop"] = 1.0
    doc["components"]["ctrl"] = ctrl
    doc.update(extra or {})
    return cosim.Scenario.from_dict(doc, base_dir=path.parent)


def test_component_example_loads_with_the_values_shown():
    ctrl = BLOCKS[0]["components"]["ctrl"]
    master = fig6_with(ctrl).build_master()
    s = master.timing_schedules["ctrl"]
    t = fig6_with(ctrl).spec.components[-1].timing
    assert t.seed == 1 and t.drift_ppm == 50.0 and t.actuation_rounding == "next"
    assert t.actuator_loss.p_bg == pytest.approx(1 / 3) and t.actuator_loss.on_loss == "zero"
    assert s.n_samples == 201                        # 1 s of 5 ms samples, 50 ppm fast
    assert (s.delay >= 5e-4 - 1e-12).all() and (s.delay <= 3e-3 + 1e-12).all()
    assert np.abs(s.nominal_time - np.arange(201) * 5e-3 / (1 + 50e-6)).max() <= 5e-4 + 1e-12


def test_processor_and_network_example_gives_execution_plus_frame_plus_latency():
    shared = BLOCKS[1]
    ctrl = {**BLOCKS[0]["components"]["ctrl"], "timing": {
        "cpu": "cpu", "priority": 1, "actuator_network": "can", "frame_bytes": 8,
        "execution_time": {"distribution": "constant", "value": 1e-3}}}
    s = fig6_with(ctrl, shared).build_master().timing_schedules["ctrl"]
    # one task: no preemption, no queueing; the frame takes 8/125000 s, then 1e-4 s
    np.testing.assert_allclose(s.delay, 1e-3 + 8 / 125000 + 1e-4, rtol=0, atol=1e-12)
    assert 0 <= s.actuation_lost.sum() <= 3          # p = 0.001 over 201 frames


def test_key_table_lists_every_timing_key():
    table = re.findall(r"^\| `([^|]+)` \|", SECTION, re.M)
    documented = {k.strip("` ") for row in table for k in row.split(",")}
    assert documented == set(TIMING_KEYS)


def test_timing_csv_columns_are_the_documented_ones():
    m = re.search(r"columns `(component, sample, [^.]*?)`", SECTION.replace("\n", " "))
    assert m is not None
    assert tuple(c.strip() for c in m.group(1).split(",")) == TIMING_COLUMNS


@pytest.mark.parametrize("timing, quoted", [
    ({"delay": {"distribution": "uniform", "low": -1.0, "high": 0.004}},
     "components.ctrl.timing.delay.low: expected a number >= 0 (got -1.0)"),
    ({"sensor_loss": {"model": "bernoulli", "p": 1.5}},
     "timing.sensor_loss.p: expected a probability in [0, 1] (got 1.5)"),
    ({"delay": {"distribution": "gamma"}},
     'timing.delay.distribution: expected one of "constant", "uniform", "pmf", "normal", '
     "\"empirical\" (got 'gamma')"),
])
def test_quoted_messages_are_the_ones_raised(tmp_path, timing, quoted):
    assert quoted in " ".join(SECTION.split())
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(timing))
    with pytest.raises(ConfigError) as exc:
        cosim.load_scenario(path)
    assert str(exc.value).endswith(quoted)


def test_schedule_table_has_the_timing_csv_columns():
    master = fig6_with(BLOCKS[0]["components"]["ctrl"]).build_master()
    table = master.timing_schedules["ctrl"].table()
    assert tuple(table) == TIMING_COLUMNS
    assert all(len(col) == 201 for col in table.values())
