"""The realised input-output delays of a timed controller against their distribution
(Kolmogorov-Smirnov or chi-square at a fixed seed, significance 1 %), the empirical
file formats, and the one-line refusals of bad distribution tables."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import cosim
from cosim.errors import ConfigError
from cosim.master import Connection, MasterOptions
from cosim.timing import TimingConfig, TimingOptions
from cosim.timing.distributions import Constant, Pmf, TruncatedNormal, Uniform
from timing_components import FirstOrderPlant, Proportional, scenario_text

ALPHA = 0.01          # significance of every goodness-of-fit test
H, T = 1e-4, 1e-3     # communication step, sample period
STOP = 5.0            # 5000 samples


def realised_delays(delay, seed: int = 0, stop: float = STOP) -> np.ndarray:
    """The delays ``actuation - sampling instant`` of the master's schedule (not run)."""
    master = cosim.Master(
        [FirstOrderPlant("plant"), Proportional("ctrl", sample_period=T)],
        [Connection("plant", "x", "ctrl", "x"), Connection("ctrl", "u", "plant", "u")],
        MasterOptions(stop=stop, step=H),
        timing=TimingConfig({"ctrl": TimingOptions(seed=seed, delay=delay)}))
    s = master.timing_schedules["ctrl"]
    assert s.n_samples == round(stop / T) + 1
    # the grid points t_n = t0 + n*H of every m-th point (m = T/H = 10)
    np.testing.assert_array_equal(s.sample_time, np.arange(s.n_samples) * 10 * H)
    return s.delay


def test_uniform_delays_pass_ks_against_the_uniform_cdf():
    d = realised_delays(Uniform(2e-4, 2.2e-3))
    assert d.min() >= 2e-4 and d.max() < 2.2e-3
    assert stats.kstest(d, stats.uniform(loc=2e-4, scale=2e-3).cdf).pvalue > ALPHA
    # the test can fail: the same delays against a uniform 10 % wider are rejected
    assert stats.kstest(d, stats.uniform(loc=2e-4, scale=2.2e-3).cdf).pvalue < ALPHA


def test_truncated_normal_delays_pass_ks_against_the_truncated_cdf():
    mean, std, lo, hi = 1e-3, 5e-4, 5e-4, 3e-3
    d = realised_delays(TruncatedNormal(mean, std, lo, hi))
    assert d.min() >= lo and d.max() <= hi
    phi = stats.norm(mean, std).cdf      # the truncated cdf written from the normal's

    def cdf(x):
        return (phi(np.clip(x, lo, hi)) - phi(lo)) / (phi(hi) - phi(lo))

    assert stats.kstest(d, cdf).pvalue > ALPHA
    assert stats.kstest(d, stats.norm(mean, std).cdf).pvalue < ALPHA   # untruncated: no


def test_pmf_delays_pass_chi_square_against_the_probabilities():
    values, probs = (1e-3, 2e-3, 3.5e-3), (0.5, 0.3, 0.2)
    d = realised_delays(Pmf(values, probs))
    # (actuation - sampling instant: the value up to the rounding of the subtraction)
    counts = [int(np.sum(np.isclose(d, v, rtol=0, atol=1e-12))) for v in values]
    assert sum(counts) == len(d)            # only the pmf's values occur
    expected = np.array(probs) * len(d)
    assert stats.chisquare(counts, expected).pvalue > ALPHA


def test_point_mass_gives_the_same_delay_every_sample():
    np.testing.assert_allclose(realised_delays(Constant(2.5e-3)), 2.5e-3, rtol=0, atol=1e-12)


def test_empirical_delays_are_the_files_values_in_their_frequencies(tmp_path):
    measured = [0.8, 1.1, 1.1, 1.4, 2.0, 2.0, 2.0, 3.2]       # ms, with repeats
    f = tmp_path / "lat.csv"
    f.write_text("run,latency_ms\n" + "".join(f"{j},{x}\n" for j, x in enumerate(measured)))
    s = tmp_path / "s.toml"
    s.write_text(scenario_text({"delay": {"distribution": "empirical", "file": "lat.csv",
                                          "column": "latency_ms", "scale": 1e-3}}, stop=20.0))
    d = cosim.load_scenario(s).build_master().timing_schedules["ctrl"].delay
    distinct = sorted(set(measured))
    counts = [int(np.sum(np.isclose(d, v * 1e-3, rtol=0, atol=1e-12))) for v in distinct]
    assert sum(counts) == len(d)
    expected = np.array([measured.count(v) for v in distinct]) / len(measured) * len(d)
    assert stats.chisquare(counts, expected).pvalue > ALPHA


def test_empirical_file_of_one_number_per_line(tmp_path):
    (tmp_path / "lat.txt").write_text("0.001\n\n0.003\n")
    s = tmp_path / "s.toml"
    s.write_text(scenario_text({"delay": {"distribution": "empirical", "file": "lat.txt"}}))
    d = cosim.load_scenario(s).build_master().timing_schedules["ctrl"].delay
    assert np.isclose(d, 0.001, rtol=0, atol=1e-12).sum() + \
        np.isclose(d, 0.003, rtol=0, atol=1e-12).sum() == len(d)
    assert 0.3 < np.isclose(d, 0.001, rtol=0, atol=1e-12).mean() < 0.7


@pytest.mark.parametrize("delay, key, expected", [
    ({"distribution": "gamma", "shape": 2}, "components.ctrl.timing.delay.distribution",
     "expected one of"),
    ({"distribution": "uniform", "low": -0.001, "high": 0.002},
     "components.ctrl.timing.delay.low", "expected a number >= 0"),
    ({"distribution": "uniform", "low": 0.003, "high": 0.002},
     "components.ctrl.timing.delay.high", "expected low <= high"),
    ({"distribution": "pmf", "values": [0.001, 0.002], "probabilities": [1.2, -0.2]},
     "components.ctrl.timing.delay.probabilities[0]", "expected a probability in [0, 1]"),
    ({"distribution": "pmf", "values": [0.001, 0.002], "probabilities": [0.5, 0.4]},
     "components.ctrl.timing.delay.probabilities", "must sum to 1"),
    ({"distribution": "constant", "value": -1e-3}, "components.ctrl.timing.delay.value",
     "expected a number >= 0"),
    ({"distribution": "empirical", "file": "nowhere.csv"}, "components.ctrl.timing.delay.file",
     "no such file"),
    ({"distribution": "uniform", "low": 0.001}, "components.ctrl.timing.delay.high",
     "missing key 'high'"),
])
def test_bad_distribution_is_one_line_naming_file_key_and_value(tmp_path, delay, key,
                                                                expected):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text({"delay": delay}))
    with pytest.raises(ConfigError) as exc:
        cosim.load_scenario(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{path}: {key}: ") and expected in msg, msg
    assert ("(got " in msg) != expected.startswith("missing key")  # the value, if any
