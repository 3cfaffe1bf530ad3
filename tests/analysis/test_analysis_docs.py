"""docs/analysis.md: its example prints the numbers the page shows."""

from __future__ import annotations

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_example_prints_the_numbers_of_the_page(capsys):
    text = (ROOT / "docs" / "analysis.md").read_text()
    code = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    shown = re.findall(r"```text\n(.*?)```", text, flags=re.S)
    assert len(code) == 1 and len(shown) == 1
    exec(compile(code[0], "docs/analysis.md", "exec"), {})
    assert capsys.readouterr().out == shown[0]


def test_the_stability_bound_the_page_states():
    """Without delay and dropouts the example loop is stable up to h = ln(2)/0.5."""
    import math

    from cosim.analysis import jump_linear_cost

    plant = ([[0.5]], [[1.0]], [[1.0]], [[0.0]])
    h_star = math.log(2.0) / 0.5
    assert f"{h_star:.3f}" == "1.386"
    kw = dict(Q=1.0, R=0.2, noise=1.0)
    assert jump_linear_cost(plant, [[-1.5]], 0.999 * h_star, **kw).stable
    assert not jump_linear_cost(plant, [[-1.5]], 1.001 * h_star, **kw).stable


def test_sweep_file_blocks_of_docs_study_md_are_valid(tmp_path):
    """The quadratic_cost, [replicates] and probabilistic [critical] blocks of
    docs/study.md, in a sweep of one axis, parse as described."""
    import tomllib

    from cosim.study.config import parse_sweep_config

    text = (ROOT / "docs" / "study.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    metric = next(b for b in blocks if 'kind = "quadratic_cost"' in b)
    reps = next(b for b in blocks if b.startswith("[replicates]"))
    crit = next(b for b in blocks if "probability = 0.9" in b)
    head = 'runner = "noisy_pointfns:noisy_level"\n[[axis]]\nkey = "h"\nvalues = [0.1, 0.2]\n'
    cfg = parse_sweep_config(tomllib.loads(head + metric + reps + crit),
                             tmp_path / "sweep.toml")
    q = dict(cfg.metrics[0].options)
    assert q["states"] == ("plant.x1", "plant.x2") and q["Q"] == ((1.0, 0.0), (0.0, 0.5))
    assert q["R"] == ((0.1,),) and q["input_rule"] == "hold" and cfg.metrics[0].last == 200.0
    assert cfg.replicates.count == 10 and cfg.replicates.quantiles == (0.05, 0.5, 0.95)
    c = cfg.criteria[0]
    assert (c.probability, c.confidence, c.max_replicates) == (0.9, 0.95, 40)
    assert c.describe() == "J < 2 with probability >= 0.9 (95 % confidence)"


def test_the_timing_block_is_the_scenario_the_monte_carlo_test_runs(tmp_path):
    """The [components.ctrl] block of the page's Monte-Carlo section is the controller
    lti_scenario writes for a uniform delay over [0, h] and 10 % lost outputs at
    h = 0.4."""
    import sys
    import tomllib

    sys.path.insert(0, str(ROOT / "tests" / "analysis"))
    try:
        from lti_scenario import Loop, loop_scenario
    finally:
        sys.path.pop(0)
    text = (ROOT / "docs" / "analysis.md").read_text()
    block = next(b for b in re.findall(r"```toml\n(.*?)```", text, flags=re.S)
                 if "[components.ctrl.timing]" in b)
    shown = tomllib.loads(block)["components"]["ctrl"]
    loop = Loop(A=((0.5,),), B=((1.0,),), K=(1.5,), W=(1.0,), Q=((1.0,),), R=((0.2,),))
    doc = loop_scenario(tmp_path / "p.fmu", loop, h=0.4, step=0.1, stop=10.0, timing={
        "delay": {"distribution": "uniform", "low": 0.0, "high": 0.4},
        "actuator_loss": {"model": "bernoulli", "p": 0.1, "on_loss": "hold"}})
    assert shown == doc["components"]["ctrl"]


def test_held_noise_integral_between_the_points():
    """The page: between the points the held noise's E x^2 integrates to W H^2/6 less
    per step than white noise's (to leading order; dx = a x dt + noise, from the same
    stationary-like start P)."""
    import math

    import pytest

    a, W, H, P = -0.5, 1.0, 0.1, 0.8
    # E x(s)^2 = e^{2as} P + noise part: white W (e^{2as} - 1)/(2a); held
    # (W/H) ((e^{as} - 1)/a)^2
    n = 20001
    s = [H * i / (n - 1) for i in range(n)]
    white = [math.exp(2 * a * t) * P + W * (math.exp(2 * a * t) - 1) / (2 * a) for t in s]
    held = [math.exp(2 * a * t) * P + W / H * ((math.exp(a * t) - 1) / a) ** 2 for t in s]

    def integral(f):
        return sum((f[i] + f[i + 1]) / 2 for i in range(n - 1)) * H / (n - 1)

    assert (integral(white) - integral(held)) / (W * H * H / 6) == pytest.approx(1.0, rel=0.05)
