"""Clock drift (sampling instants against the plant's time), sampling jitter, and
network links (FIFO frames at a bandwidth, latency, losses) against hand-computed and
analytic values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import cosim
from cosim.errors import ConfigError
from cosim.master import Connection, MasterOptions
from cosim.timing import LossModel, NetworkOptions, TimingConfig, TimingOptions
from cosim.timing.distributions import Constant, Uniform
from timing_components import FirstOrderPlant, Proportional


def loop(names=("ctrl",), period=1e-2, step=1e-4, stop=2.0):
    comps, conns = [], []
    for n in names:
        comps += [FirstOrderPlant(f"plant_{n}"), Proportional(n, sample_period=period)]
        conns += [Connection(f"plant_{n}", "x", n, "x"), Connection(n, "u", f"plant_{n}", "u")]
    return comps, conns, MasterOptions(stop=stop, step=step)


@pytest.mark.parametrize("ppm", [250.0, -400.0])
def test_drift_moves_the_sampling_instants_against_plant_time(ppm):
    comps, conns, opts = loop(period=1e-2, step=1e-4, stop=0.5)
    m = cosim.Master(comps, conns, opts,
                     timing=TimingConfig({"ctrl": TimingOptions(drift_ppm=ppm)}))
    s = m.timing_schedules["ctrl"]
    # sample k when the controller's clock (1 + ppm*1e-6)(t - t0) reads k*T
    k = np.arange(s.n_samples)
    np.testing.assert_allclose(s.nominal_time * (1 + ppm * 1e-6), k * 1e-2, rtol=0, atol=1e-15)
    assert s.n_samples == {250.0: 51, -400.0: 50}[ppm]  # 0.5 s of the clock: 50.0125, 49.98
    # read at the nearest communication point: within half a step of the instant
    assert np.abs(s.sample_time - s.nominal_time).max() <= 0.5e-4 + 1e-15
    assert s.sample_point.tolist() == np.rint(s.nominal_time / 1e-4).astype(int).tolist()
    # ... and the controller is stepped from there in the run (from every sample but
    # the last, whose next instant is past the stop time)
    m.run()
    assert m.components[1].instants == s.sample_time[:-1].tolist()


def test_drift_accumulates_to_whole_samples():
    # a clock 5000 ppm fast gains 50 ms in 10 s: 5 samples of 10 ms more than the
    # nominal 1001; 5000 ppm slow loses them
    for ppm, n in ((5000.0, 1006), (-5000.0, 996)):
        comps, conns, opts = loop(period=1e-2, step=1e-3, stop=10.0)
        m = cosim.Master(comps, conns, opts,
                         timing=TimingConfig({"ctrl": TimingOptions(drift_ppm=ppm)}))
        assert m.timing_schedules["ctrl"].n_samples == n


def test_jitter_offsets_the_sampling_instants_by_the_distribution():
    comps, conns, opts = loop(period=1e-2, step=1e-5, stop=50.0)
    m = cosim.Master(comps, conns, opts, timing=TimingConfig(
        {"ctrl": TimingOptions(jitter=Uniform(0.0, 2e-3))}))
    s = m.timing_schedules["ctrl"]
    offset = s.nominal_time - np.arange(s.n_samples) * 1e-2
    assert offset[0] == 0.0                                # sample 0 at the start time
    assert stats.kstest(offset[1:], stats.uniform(0.0, 2e-3).cdf).pvalue > 0.01
    assert np.abs(s.sample_time - s.nominal_time).max() <= 0.5e-5 + 1e-12


def test_jitter_that_makes_two_samples_meet_is_refused():
    comps, conns, opts = loop(period=1e-3, step=1e-3, stop=1.0)
    with pytest.raises(ConfigError, match="fall on the same communication point"):
        cosim.Master(comps, conns, opts, timing=TimingConfig(
            {"ctrl": TimingOptions(jitter=Uniform(-1e-3, 1e-3))}))


def test_shared_network_queues_frames_fifo_at_its_bandwidth():
    # two loops send 1000-byte frames on one 1 MB/s link at the same instants:
    # frame time 1 ms; c1 is served first (declaration order), c2 waits for it;
    # latency 0.5 ms after the transmission
    comps, conns, opts = loop(names=("c1", "c2"), period=1e-2, step=1e-4, stop=0.1)
    net = NetworkOptions(latency=Constant(5e-4), bandwidth=1e6)
    timing = TimingConfig({n: TimingOptions(delay=Constant(2e-3), actuator_network="net",
                                            frame_bytes=1000.0) for n in ("c1", "c2")},
                          networks={"net": net})
    m = cosim.Master(comps, conns, opts, timing=timing)
    s1, s2 = m.timing_schedules["c1"], m.timing_schedules["c2"]
    np.testing.assert_allclose(s1.delay, 2e-3 + 1e-3 + 5e-4, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s2.delay, 2e-3 + 2e-3 + 5e-4, rtol=0, atol=1e-12)


def test_network_sensor_path_delays_the_job_and_its_losses_count():
    comps, conns, opts = loop(period=1e-2, step=1e-4, stop=200.0)
    net = NetworkOptions(latency=Uniform(1e-3, 3e-3), loss=LossModel("bernoulli", p=0.2),
                         seed=7)
    timing = TimingConfig({"ctrl": TimingOptions(delay=Constant(1e-3), sensor_network="net")},
                          networks={"net": net})
    s = cosim.Master(comps, conns, opts, timing=timing).timing_schedules["ctrl"]
    assert stats.binomtest(int(s.sample_lost.sum()), s.n_samples, 0.2).pvalue > 0.01
    got = s.delay[~s.sample_lost] - 1e-3             # the sensor frames' latencies
    assert stats.kstest(got, stats.uniform(1e-3, 2e-3).cdf).pvalue > 0.01
    # a lost measurement: the job runs at the sampling instant on the held value
    np.testing.assert_allclose(s.delay[s.sample_lost], 1e-3, rtol=0, atol=1e-12)


def test_unknown_network_or_processor_is_refused_naming_the_key():
    comps, conns, opts = loop()
    with pytest.raises(ConfigError, match=r"components\.ctrl\.timing\.actuator_network: "
                                          r"no network 'lan' is declared"):
        cosim.Master(comps, conns, opts, timing=TimingConfig(
            {"ctrl": TimingOptions(actuator_network="lan")}))
    with pytest.raises(ConfigError, match=r"components\.ctrl\.timing\.cpu: no processor"):
        TimingConfig({"ctrl": TimingOptions(cpu="cpu0", execution_time=Constant(1e-3))})


def test_fifo_transmission_equals_a_frame_by_frame_queue():
    from cosim.timing.network import transmit

    rng = np.random.default_rng(0)
    sent = [np.sort(rng.uniform(0, 1, 300)), np.sort(rng.uniform(0, 1, 200))]
    sizes, bandwidth = [400.0, 900.0], 2e5            # 2 ms and 4.5 ms per frame: queues
    latency = rng.uniform(0, 1e-3, 500)
    frames = sorted((t, i, k) for i, s in enumerate(sent) for k, t in enumerate(s))
    busy, expected = -np.inf, [np.empty(300), np.empty(200)]
    for m, (t, i, k) in enumerate(frames):            # the queue, one frame after another
        busy = max(busy, t) + sizes[i] / bandwidth
        expected[i][k] = busy + latency[m]
    got = transmit(sent, sizes, bandwidth, latency, np.zeros(500, dtype=bool))
    for g, e in zip(got, expected, strict=True):
        np.testing.assert_allclose(g.arrival, e, rtol=0, atol=1e-12)
    assert max(np.max(g.arrival - s) for g, s in zip(got, sent, strict=True)) > 0.05  # queued
