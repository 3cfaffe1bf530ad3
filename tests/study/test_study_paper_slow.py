"""The reduced paper study end to end (slow: about 1-3 minutes on 2 cores).

Checks the statements docs/study.md makes from the study, on the quick grid
(h = 1e-3 ... 1e-1 s, smooth contact): they must hold on a fresh run.
"""

import itertools
from pathlib import Path

import pytest

from cosim.study import load_sweep

ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]  # the study: minutes


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    return load_sweep(ROOT / "scenarios" / "rascon2012_sample_rate_quick.toml").run(out, workers=2)


def _rows(result, variant, **axes):
    keys = {"delay": "components.ctrl.computation_delay", "dist": "components.w1.expression"}
    return [r for r in result.rows if r["variant"] == variant
            and all(r[keys[k]] == v for k, v in axes.items())]


def _critical(result, name, variant, delay, dist):
    for c in result.critical:
        if (c["criterion_name"] == name and c["variant"] == variant
                and c["others"]["components.ctrl.computation_delay"] == delay
                and c["others"]["components.w1.expression"] == dist):
            return c["result"]
    raise KeyError((name, variant, delay, dist))


def test_quick_study_statements(quick):
    assert len(quick.rows) == 60 and quick.count("failed") == 0
    # forward Euler over the sample destabilises the filter at large h; RK4 does not
    for r in _rows(quick, "hinf_euler"):
        assert (r["status"] == "diverged") == (r["components.ctrl.sample_period"] > 0.03)
    assert all(r["status"] == "ok" for r in _rows(quick, "hinf_rk4") + _rows(quick, "smc"))
    # undisturbed classical SMC: a one-sample delay lowers the critical period (1 mm)
    free = _critical(quick, "q6_1mm", "smc", 0, "0")
    delayed = _critical(quick, "q6_1mm", "smc", 1, "0")
    assert delayed.status == "bracketed" and free.critical > delayed.critical
    # disturbed: no controller keeps max |q6| over the last 5 s below 1 mm
    for v in ("smc", "hinf_rk4", "hinf_euler"):
        for d in (0, 1):
            assert _critical(quick, "q6_1mm", v, d, "1.5*cos(0.5*t)").status == "none"
    # chattering: TV(u)/s falls as h grows (fewer, larger switching steps per second)
    tv = [r["tv_u_per_s"] for r in sorted(_rows(quick, "smc", delay=0, dist="0"),
                                          key=lambda r: r["components.ctrl.sample_period"])]
    assert all(a > b for a, b in itertools.pairwise(tv))
