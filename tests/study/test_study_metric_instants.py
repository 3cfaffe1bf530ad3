"""Metrics at a sampled component's sample instants only (``at = "samples"``) against
every recorded point (``at = "all"``, the default): analytic zero-order-hold errors,
the sweep file's validation, and a sweep of the scenario loop."""

import math
import pathlib

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.study import load_sweep
from cosim.study import metrics as m
from cosim.study.config import MetricSpec
from cosim.study.points import evaluate_metric

H, T = 1e-4, 2e-3          # communication step, sample period


def held_sine_error(stop=2 * math.pi, start=0.0):
    """sin(t) minus its zero-order hold at t0 + k T, recorded every H."""
    t = start + np.arange(round((stop - start) / H) + 1) * H
    tk = start + np.floor((t - start) / T + 1e-9) * T
    data = np.zeros(t.size, dtype=[("time", float), ("plant.y", float), ("ctrl.y_held", float)])
    data["time"], data["plant.y"], data["ctrl.y_held"] = t, np.sin(t), np.sin(tk)
    return data


def test_at_sample_instants_keeps_the_instants_of_the_grid():
    t = 0.5 + np.arange(1001) * H             # 0.5 .. 0.6 s
    ts, xs = m.at_sample_instants(t, 2 * t, T, t0=0.5)
    np.testing.assert_allclose(ts, 0.5 + np.arange(51) * T, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(xs, 2 * ts)
    with pytest.raises(m.MetricError, match="sample period must be a positive number"):
        m.at_sample_instants(t, t, 0.0)


def test_held_error_is_zero_at_the_samples_and_h_over_sqrt6_between():
    data = held_sine_error()
    meta = {"start": 0.0, "components": {"plant": {"sample_period": None},
                                         "ctrl": {"sample_period": T}}}
    spec = MetricSpec("e", "rms", "plant.y", reference="ctrl.y_held")
    at_all = evaluate_metric(spec, data, meta)
    at_samples = evaluate_metric(MetricSpec("e", "rms", "plant.y", "ctrl.y_held", at="samples"),
                                 data, meta)
    assert at_samples < 1e-15              # zero at every sample instant (to rounding)
    # between samples e = sin t - sin t_k ~ cos(t) (t - t_k): RMS -> T/sqrt(3) * 1/sqrt(2);
    # on the grid of H, (t - t_k) takes the values 0, H, ..., T - H (T/H = 20 of them)
    n = round(T / H)
    ramp_rms = math.sqrt(np.mean((np.arange(n) * H) ** 2))
    assert at_all == pytest.approx(ramp_rms / math.sqrt(2), rel=2e-2)
    assert at_all == pytest.approx(T / math.sqrt(6), rel=0.1)
    # max_abs and a window by `last` (from the run's last point) follow the same rule
    last = MetricSpec("e", "max_abs", "plant.y", "ctrl.y_held", last=1.0, at="samples")
    assert evaluate_metric(last, data, meta) < 1e-15
    assert evaluate_metric(MetricSpec("e", "max_abs", "plant.y", "ctrl.y_held", last=1.0),
                           data, meta) == pytest.approx((n - 1) * H, rel=1e-3)


def test_at_samples_needs_a_sampled_component():
    data = held_sine_error(stop=0.01)
    spec = MetricSpec("e", "rms", "plant.y", at="samples")
    with pytest.raises(m.MetricError, match="at = 'samples': plant has no sample period$"):
        evaluate_metric(spec, data, {"components": {"plant": {"sample_period": None}}})
    with pytest.raises(m.MetricError, match="needs the components' sample periods"):
        evaluate_metric(spec, data, {})


LOOP = pathlib.Path(__file__).resolve().parent / "loop_scenario.toml"

SWEEP = """
base = "{base}"
[[axis]]
key = "components.ctrl.sample_period"
values = [0.05, 0.1]
[[metric]]
name = "u_samples"
kind = "rms"
signal = "{signal}"
at = "{at}"
[[metric]]
name = "u_all"
kind = "rms"
signal = "ctrl.u"
"""


def _sweep(tmp_path, at="samples", signal="ctrl.u"):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.format(base=LOOP, at=at, signal=signal))
    return path


def test_the_sweep_file_names_a_wrong_at(tmp_path):
    with pytest.raises(ConfigError, match=r"s.toml: metric\[0\].at: expected \"all\" or "
                                          r"\"samples\" \(got 'sometimes'\)$"):
        load_sweep(_sweep(tmp_path, at="sometimes"))


def test_at_samples_of_a_continuous_signal_is_refused_before_anything_runs(tmp_path):
    with pytest.raises(ConfigError, match=r"metric\[0\].at: at = 'samples' evaluates at the "
                                          r"sample instants of the signal's or the reference's component, but plant has no "
                                          r"sample_period in the base scenario loop_scenario.toml"):
        load_sweep(_sweep(tmp_path, signal="plant.x"))
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConfigError) as info:
        load_sweep(_sweep(tmp_path, signal="plant.x"))
    doc = " ".join((pathlib.Path(__file__).parents[2] / "docs" / "study.md").read_text().split())
    assert str(info.value).split("s.toml: ", 1)[1] in doc          # as docs/study.md quotes it


def test_a_sweep_of_the_scenario_loop_at_the_controller_samples(tmp_path):
    """The integrator x' = u under u_k = 2 (1 - x_k) held over T (step 0.01 s, x0 = 0):
    at the samples u_k = 2 (1 - 2T)^k exactly; the RMS over the instants (trapezoid)
    against that sequence, and over every point against the staircase held between them."""
    result = load_sweep(_sweep(tmp_path)).run(tmp_path / "out", workers=1, progress=False)
    for row in result.rows:
        big_t = row["components.ctrl.sample_period"]
        k = np.arange(round(10.0 / big_t) + 1)
        u, tk = 2.0 * (1 - 2 * big_t) ** k, k * big_t
        at_samples = math.sqrt(np.sum(0.5 * (u[1:] ** 2 + u[:-1] ** 2) * np.diff(tk)) / tk[-1])
        t = np.arange(1001) * 0.01
        held = u[np.minimum(np.floor(t / big_t + 1e-9).astype(int), k[-1])]
        at_all = math.sqrt(np.sum(0.5 * (held[1:] ** 2 + held[:-1] ** 2) * 0.01) / 10.0)
        assert row["status"] == "ok"
        assert row["u_samples"] == pytest.approx(at_samples, rel=1e-9)
        assert row["u_all"] == pytest.approx(at_all, rel=1e-9)
        assert row["u_all"] > 1.03 * row["u_samples"]      # the held value weighs more
