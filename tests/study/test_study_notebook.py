"""A sweep's result in a notebook, through IPython's display formatter: a short text
repr, an HTML display with the critical values, SweepResult.plot, to_pandas."""

import pytest
from IPython.core.formatters import DisplayFormatter

from cosim.errors import ConfigError


def shown(obj) -> dict:
    data, _ = DisplayFormatter().format(obj)
    return data


def test_sweep_result_in_a_notebook(loop_sweep, tmp_path):
    from cosim.study.sweep import load_sweep

    result = load_sweep(loop_sweep()).run(tmp_path / "out", workers=1, progress=False)
    data = shown(result)
    lines = data["text/plain"].splitlines()
    assert lines[0].startswith("<SweepResult loop: 16 points (7 ok, 1 diverged, 8 failed)")
    assert len(lines) <= 5 and len(data["text/plain"]) < 600
    assert "critical" in data["text/html"] and "ctrl.sample_period" in data["text/html"]
    fig = result.plot("max_e_last5")
    (ax,) = fig.axes
    assert ax.get_ylabel() == "max |x - r|, last 5 s"
    assert "image/png" in shown(fig)
    with pytest.raises(ConfigError, match="metric: not a metric of the sweep"):
        result.plot("nope")
    frame = result.to_pandas()
    assert list(frame.columns) == result.columns and len(frame) == 16
