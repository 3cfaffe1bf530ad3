"""The white_noise source: its grid values are its pointwise values, its samples have
the variance intensity / hold, and the approximation error stated in docs/master.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.components.sources import SOURCE_TYPES, WhiteNoise
from cosim.errors import ConfigError


def test_grid_values_are_the_pointwise_values_and_held():
    w = WhiteNoise("n", intensity=2.0, hold=0.01, seed=3)
    w.setup(0.0)
    t = np.arange(0, 401) * 0.005            # two communication points per hold
    grid = w.outputs_on_grid(t)[:, 0]
    assert np.array_equal(grid, np.array([w.value(x)[0] for x in t]))
    assert np.array_equal(grid[0:-1:2], grid[1::2])                    # held over 0.01 s
    fresh = WhiteNoise("n", intensity=2.0, hold=0.01, seed=3)
    fresh.setup(0.0)
    assert fresh.value(1.0)[0] == grid[200]                            # a function of j
    assert SOURCE_TYPES["white_noise"] is WhiteNoise


def test_sample_variance_is_intensity_over_hold():
    w = WhiteNoise("n", intensity=2.0, hold=0.01, seed=5, mean=1.0)
    w.setup(0.0)
    y = w.outputs_on_grid(np.arange(20000) * 0.01)[:, 0]
    # 20000 independent samples: the variance's relative s.e. is sqrt(2/n) = 1 %
    assert np.var(y) == pytest.approx(2.0 / 0.01, rel=0.05)
    assert abs(np.mean(y) - 1.0) < 4 * math.sqrt(200.0 / 20000)


def test_stated_approximation_error():
    """Held noise driving dx = a x dt + dw: per-interval variance W (e^{aH} - 1)^2 /
    (a^2 H) against white noise's W (e^{2aH} - 1) / (2a): relative -(aH)^2/12."""
    for aH in (0.01, 0.05, 0.1):
        a, H = aH / 0.1, 0.1
        held = (math.exp(a * H) - 1) ** 2 / (a * a * H)
        white = (math.exp(2 * a * H) - 1) / (2 * a)
        assert held / white - 1 == pytest.approx(-(aH ** 2) / 12, rel=0.02)


@pytest.mark.parametrize("kwargs, message", [
    (dict(intensity=-1.0), "n.intensity: intensity must be a finite number >= 0"),
    (dict(hold=0.0), "n.hold: hold must be a finite number > 0 [s]"),
    (dict(seed=-2), "n.seed: seed must be an integer >= 0"),
])
def test_bad_options(kwargs, message):
    with pytest.raises(ConfigError) as err:
        WhiteNoise("n", **kwargs)
    assert message in str(err.value)
