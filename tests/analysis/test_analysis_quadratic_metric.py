"""The quadratic_cost metric: against integrals done by hand, its sweep-file options
(one-line mistakes naming the field), and evaluate_metric on recorded columns."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.study.config import parse_sweep_config
from cosim.study.metrics import quadratic_cost
from cosim.study.points import evaluate_metric


def test_against_closed_form_integrals():
    """x = (sin t, cos t), Q = diag(2, 1): x'Qx = 1 + sin^2 t, mean over [0, 2 pi] 1.5;
    u held at 1 on [0, pi), -2 on [pi, 2 pi): u'Ru with R = 0.5 averages 1.25."""
    t = np.linspace(0.0, 2 * math.pi, 4001)
    x = np.column_stack([np.sin(t), np.cos(t)])
    u = np.where(t < math.pi - 1e-12, 1.0, -2.0)[:, None]
    j = quadratic_cost(t, x, u, [[2.0, 0.0], [0.0, 1.0]], [[0.5]])
    assert j == pytest.approx(1.5 + 1.25, abs=1e-6)
    # trapezoid on u instead: the jump costs half a step of the difference
    jt = quadratic_cost(t, x, u, [[2.0, 0.0], [0.0, 1.0]], [[0.5]], input_rule="trapezoid")
    assert jt - j == pytest.approx(0.5 * (0.5 * 4 - 0.5 * 1) * (t[1] - t[0]) / (2 * math.pi),
                                   rel=1e-6)
    # a window: the second half only
    jw = quadratic_cost(t, x, u, np.diag([2.0, 1.0]), [[0.5]], window=(math.pi, None))
    assert jw == pytest.approx(1.5 + 2.0, abs=1e-6)


BASE = """
runner = "noisy_pointfns:noisy_level"
[[axis]]
key = "ctrl.sample_period"
values = [0.1]
[[metric]]
name = "J"
kind = "quadratic_cost"
{metric}
"""


@pytest.mark.parametrize("metric, message", [
    ('states = ["p.x1", "p.x2"]\nQ = [[1.0]]',
     "metric[0].Q: expected a 2 x 2 matrix (a list of 2 rows of 2 numbers) or a list of 2 "
     "numbers (its diagonal), one per signal of p.x1, p.x2 (got [[1.0]])"),
    ('states = ["p.x1"]\nQ = [[1.0]]\ninputs = ["c.u"]\nR = [[1, 2], [3, 4]]',
     "metric[0].R: expected a 1 x 1 matrix"),
    ('states = ["p.x1", "p.x2"]\nQ = [[1, 2], [0, 1]]', "metric[0].Q: expected a symmetric"),
    ('states = ["p.x1"]\nQ = [-1.0]', "metric[0].Q: expected a positive semi-definite"),
    ('states = ["p.x1"]\nQ = [1.0]\ninputs = ["c.u"]', "metric[0].R: quadratic_cost with "
     "inputs needs R"),
    ('signal = "p.x1"\nstates = ["p.x1"]\nQ = [1.0]', "metric[0].signal: quadratic_cost takes "
     "states"),
    ('Q = [1.0]', "metric[0].states: quadratic_cost needs states"),
])
def test_sweep_file_mistakes(tmp_path, metric, message):
    import tomllib

    raw = tomllib.loads(textwrap.dedent(BASE.format(metric=metric)))
    with pytest.raises(ConfigError) as err:
        parse_sweep_config(raw, tmp_path / "sweep.toml")
    assert message in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith(str(tmp_path / "sweep.toml"))


def test_evaluate_metric_on_recorded_columns(tmp_path):
    import tomllib

    raw = tomllib.loads(BASE.format(metric='states = ["p.x"]\nQ = [4.0]\ninputs = ["c.u"]\n'
                                    'R = [[1.0]]\nlast = 1.0'))
    spec = parse_sweep_config(raw, tmp_path / "sweep.toml").metrics[0]
    data = np.zeros(3, dtype=[("time", float), ("p.x", float), ("c.u", float)])
    data["time"], data["p.x"], data["c.u"] = [0.0, 1.0, 2.0], [9.0, 1.0, 3.0], [5.0, 2.0, 7.0]
    # last 1 s: 4 * trapezoid(1, 9) = 20, plus u held at 2 over [1, 2): 4
    assert evaluate_metric(spec, data) == pytest.approx(24.0)
