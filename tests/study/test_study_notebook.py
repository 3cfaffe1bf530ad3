"""A sweep's result in a notebook, through IPython's display formatter: a short text
repr, an HTML display with the critical values, SweepResult.plot, to_pandas."""

import pytest
from IPython.core.formatters import DisplayFormatter

from cosim.errors import ConfigError

#: no test here looks at the sweeps' [[plot]] figures (tests/study/conftest.py):
#: SweepResult.plot draws its own
SWEEP_PLOTS = False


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


def test_sweep_result_to_xarray(loop_sweep, tmp_path):
    """The summary over the grid: dimensions variant x sample period x gain, the axes'
    values as coordinates, each metric at its grid point (the table's numbers)."""
    pytest.importorskip("xarray")
    import math

    from cosim.study.sweep import load_sweep

    result = load_sweep(loop_sweep()).run(tmp_path / "out", workers=1, progress=False)
    ds = result.to_xarray()
    assert dict(ds.sizes) == {"variant": 1, "ctrl.sample_period": 8, "ctrl.gain": 2}
    assert list(ds["ctrl.gain"].values) == [2.0, -1.0]
    for row in result.rows:
        point = ds.sel({"ctrl.sample_period": row["ctrl.sample_period"],
                        "ctrl.gain": row["ctrl.gain"], "variant": row["variant"]})
        assert str(point["status"].values) == row["status"]
        for metric in ("iae", "max_e_last5"):
            value = float(point[metric])
            assert (math.isnan(value) if row[metric] is None or math.isnan(row[metric])
                    else value == row[metric])
    assert ds["diverged_time"].attrs["units"] == "s"
    meets = [c for c in result.columns if c.startswith("meets_")]
    assert meets and all(ds[c].dtype == bool for c in meets)
    row = result.rows[0]
    assert bool(ds[meets[0]].values.ravel()[0]) == bool(row[meets[0]])


def test_zipped_axes_share_one_dimension(loop_sweep, tmp_path):
    pytest.importorskip("xarray")
    from cosim.study.sweep import load_sweep

    path = loop_sweep(num=2, gains="[2.0, 1.0]")
    text = path.read_text()
    text = text[:text.index("[critical]")]                     # no search (and no plot)
    path.write_text(text.replace('key = "ctrl.gain"',
                                             'key = "ctrl.gain"\ngroup = "g"').replace(
        'key = "ctrl.sample_period"', 'key = "ctrl.sample_period"\ngroup = "g"'))
    result = load_sweep(path).run(tmp_path / "out", workers=1, progress=False)
    ds = result.to_xarray()
    assert dict(ds.sizes) == {"variant": 1, "group:g": 2}
    assert list(ds["ctrl.gain"].values) == [2.0, 1.0]
    assert [float(v) for v in ds["iae"].values[0]] == [r["iae"] for r in result.rows]
