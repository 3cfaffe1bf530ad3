"""Sample dropouts: the loss rate and burst lengths of Bernoulli and Gilbert-Elliott
losses against their stationary formulas (tolerances of 4 standard errors at a fixed
seed), and what a controller receives and publishes on a loss (hold / zero)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

import cosim
from cosim.master import Connection, MasterOptions
from cosim.timing import LossModel, TimingConfig, TimingOptions
from cosim.timing.distributions import Constant
from timing_components import FirstOrderPlant, Proportional

H = T = 1e-3


def master_with(timing: TimingOptions, stop: float) -> cosim.Master:
    return cosim.Master(
        [FirstOrderPlant("plant", a=1.0, x0=1.0), Proportional("ctrl", sample_period=T)],
        [Connection("plant", "x", "ctrl", "x"), Connection("ctrl", "u", "plant", "u")],
        MasterOptions(stop=stop, step=H), timing=TimingConfig({"ctrl": timing}))


def bursts(lost: np.ndarray, value: bool = True) -> np.ndarray:
    """The lengths of the runs of ``value`` in ``lost``."""
    x = np.concatenate(([False], lost == value, [False])).astype(np.int8)
    d = np.diff(x)
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


def test_bernoulli_loss_rate_is_p_on_both_paths_independently():
    p, n = 0.1, 100_001
    s = master_with(TimingOptions(sensor_loss=LossModel("bernoulli", p=p),
                                  actuator_loss=LossModel("bernoulli", p=p)),
                    stop=(n - 1) * T).timing_schedules["ctrl"]
    assert s.n_samples == n
    for lost in (s.sample_lost, s.actuation_lost):
        assert stats.binomtest(int(lost.sum()), n, p).pvalue > 0.01
        # independent losses: bursts geometric with mean 1/(1 - p)
        b = bursts(lost)
        assert abs(b.mean() - 1 / (1 - p)) < 4 * math.sqrt(p) / (1 - p) / math.sqrt(len(b))
    assert (s.sample_lost != s.actuation_lost).any()        # two streams, not one


@pytest.mark.parametrize("seed", [3, 4])
def test_gilbert_elliott_rate_and_bursts_match_the_stationary_formulas(seed):
    p_gb, p_bg, n = 0.02, 0.25, 100_001
    loss = LossModel("gilbert-elliott", p_gb=p_gb, p_bg=p_bg)
    s = master_with(TimingOptions(seed=seed, sensor_loss=loss), stop=(n - 1) * T) \
        .timing_schedules["ctrl"]
    lost = s.sample_lost
    pi_bad = p_gb / (p_gb + p_bg)                       # stationary P(bad) = loss rate
    lam = 1 - p_gb - p_bg                               # the chain's second eigenvalue
    se_rate = math.sqrt(pi_bad * (1 - pi_bad) * (1 + lam) / (1 - lam) / n)
    assert abs(lost.mean() - pi_bad) < 4 * se_rate, (lost.mean(), pi_bad)
    b = bursts(lost)                                    # bad spells: geometric(p_bg)
    se_burst = math.sqrt(1 - p_bg) / p_bg / math.sqrt(len(b))
    assert abs(b.mean() - 1 / p_bg) < 4 * se_burst, (b.mean(), 1 / p_bg)
    gaps = bursts(lost, False)[1:-1]                    # good spells: geometric(p_gb)
    assert abs(gaps.mean() - 1 / p_gb) < 4 * math.sqrt(1 - p_gb) / p_gb / math.sqrt(len(gaps))
    # the whole burst-length histogram against the geometric pmf (chi-square, 1 %)
    edges = np.arange(1, 12)
    observed = [int(np.sum(b == k)) for k in edges[:-1]] + [int(np.sum(b >= edges[-1]))]
    pmf = stats.geom(p_bg)
    expected = np.array([pmf.pmf(k) for k in edges[:-1]] + [pmf.sf(edges[-1] - 1)]) * len(b)
    assert stats.chisquare(observed, expected).pvalue > 0.01


def test_loss_in_the_good_state_and_in_the_bad_state():
    p_gb, p_bg, k, h, n = 0.05, 0.2, 0.1, 0.6, 100_001
    loss = LossModel("gilbert-elliott", p_gb=p_gb, p_bg=p_bg, loss_good=k, loss_bad=h)
    lost = master_with(TimingOptions(actuator_loss=loss), stop=(n - 1) * T) \
        .timing_schedules["ctrl"].actuation_lost
    pi_bad = p_gb / (p_gb + p_bg)
    rate = pi_bad * h + (1 - pi_bad) * k
    assert rate == pytest.approx(loss.loss_rate)
    assert abs(lost.mean() - rate) < 0.01     # ~4 standard errors of the correlated mean


@pytest.mark.parametrize("on_loss", ["hold", "zero"])
def test_lost_measurement_is_held_or_zero(on_loss):
    stop = 0.5
    m = master_with(TimingOptions(delay=Constant(T), sensor_loss=LossModel(
        "bernoulli", p=0.3, on_loss=on_loss)), stop=stop)
    ctrl = m.components[1]
    result = m.run()
    s = m.timing_schedules["ctrl"]
    x = result.data["plant.x"]
    assert s.sample_lost.sum() > 50
    received = np.array(ctrl.received)          # what the controller had at each sample
    expected, last = [], 0.0                    # the input's start value before any sample
    for k in range(len(received)):
        if s.sample_lost[k]:
            expected.append(last if on_loss == "hold" else 0.0)
        else:
            last = float(x[s.sample_point[k]])
            expected.append(last)
    np.testing.assert_array_equal(received, expected)


@pytest.mark.parametrize("on_loss", ["hold", "zero"])
def test_lost_output_is_held_or_zero(on_loss):
    m = master_with(TimingOptions(delay=Constant(T), actuator_loss=LossModel(
        "bernoulli", p=0.3, on_loss=on_loss)), stop=0.5)
    ctrl = m.components[1]
    result = m.run()
    s = m.timing_schedules["ctrl"]
    u = result.data["ctrl.u"]
    computed = -2.0 * np.array(ctrl.received)     # u_k = -k x_k, acting one step later
    expected, last = [0.0], 0.0
    for k in range(len(u) - 1):
        if s.actuation_lost[k]:
            last = last if on_loss == "hold" else 0.0
        else:
            last = computed[k]
        expected.append(last)
    np.testing.assert_array_equal(u, expected)
    # the plant received what the controller published: u held over each step
    plant = m.components[0]
    np.testing.assert_array_equal([st[2] for st in plant.steps], expected[:-1])
