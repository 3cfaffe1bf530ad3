"""Sweep files: grid expansion and validation messages (file, key, value)."""

import textwrap

import pytest

from cosim.errors import ConfigError, UserError
from cosim.study.config import read_sweep_config
from cosim.study.grid import expand_grid

HEAD = 'runner = "study_pointfns:integrator_loop"\n'
AXIS = '[[axis]]\nkey = "ctrl.sample_period"\nvalues = [0.1, 0.2]\n'
METRIC = '[[metric]]\nname = "iae"\nkind = "iae"\nsignal = "plant.x"\n'


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_product_zip_variants_and_derived(tmp_path):
    p = _write(tmp_path, HEAD + '''
        set = { "sim.stop" = 2.0 }
        [[axis]]
        key = "a.h"
        log = { start = 1e-4, stop = 1e-1, num = 4 }
        [[axis]]
        key = "a.delay"
        values = [0.0, 1.0]
        group = "g"
        [[axis]]
        key = "a.model"
        values = ["smooth", "exact"]
        group = "g"
        [derived]
        "sim.step" = "${a.h}"
        "a.half" = { from = "a.h", scale = 0.5 }
        [[variant]]
        name = "one"
        [[variant]]
        name = "two"
        set = { "a.tau" = "${a.h}", "a.k" = 3 }
    ''')
    cfg = read_sweep_config(p)
    assert cfg.axes[0].values == (1e-4, 1e-3, 1e-2, 1e-1)  # exact decimal end and inner points
    pts = expand_grid(cfg)
    assert len(pts) == 2 * 4 * 2  # variants x h x zipped (delay, model)
    assert [p.index for p in pts] == list(range(16))
    first = dict(pts[0].overrides)
    assert first == {"sim.stop": 2.0, "a.h": 1e-4, "a.delay": 0.0, "a.model": "smooth",
                     "sim.step": 1e-4, "a.half": 5e-5}
    assert pts[1].axis_values == (1e-4, 1.0, "exact")
    last = dict(pts[-1].overrides)
    assert pts[-1].variant == "two" and last["a.tau"] == 0.1 and last["a.k"] == 3
    assert last["sim.step"] == 0.1
    assert pts[0].line(cfg.axis_keys, "a.h") == ("one", 0.0, "smooth")


def test_combine_zip(tmp_path):
    p = _write(tmp_path, HEAD + 'combine = "zip"\n' + AXIS
               + '[[axis]]\nkey = "ctrl.gain"\nvalues = [1.0, 2.0]\n')
    pts = expand_grid(read_sweep_config(p))
    assert [pt.axis_values for pt in pts] == [(0.1, 1.0), (0.2, 2.0)]


@pytest.mark.parametrize("text, key, value, expected", [
    ("colour = 1\n" + HEAD + AXIS, "colour", "1", "unknown key"),
    (HEAD + AXIS + "colour = 1\n", "axis[0].colour", "1", "unknown key"),
    (AXIS, "base", None, "give exactly one of base"),
    ('base = "missing.toml"\n' + AXIS, "base", "'missing.toml'", "base scenario not found"),
    (HEAD + 'combine = "cross"\n' + AXIS, "combine", "'cross'", '"product" or "zip"'),
    (HEAD, "axis", None, "at least one [[axis]]"),
    (HEAD + '[[axis]]\nkey = "h"\nlog = { start = 0.0, stop = 1.0, num = 3 }\n',
     "axis[0].log.start", "0.0", "expected a number > 0"),
    (HEAD + '[[axis]]\nkey = "h"\nlinspace = { start = 0.0, stop = 1.0, num = 0 }\n',
     "axis[0].linspace.num", "0", "integer >= 1"),
    (HEAD + '[[axis]]\nkey = "h"\nvalues = []\n', "axis[0].values", "[]", "non-empty list"),
    (HEAD + 'combine = "zip"\n' + AXIS + '[[axis]]\nkey = "g"\nvalues = [1, 2, 3]\n',
     "axis g", "3", 'combine = "zip": ctrl.sample_period has 2 values'),
    (HEAD + '[[axis]]\nkey = "a"\nvalues = [1, 2]\ngroup = "z"\n'
     '[[axis]]\nkey = "b"\nvalues = [1, 2, 3]\ngroup = "z"\n', "axis b", "3", "same length"),
    (HEAD + AXIS + '[[metric]]\nname = "m"\nkind = "median"\nsignal = "x"\n',
     "metric[0].kind", "'median'", "unknown metric kind"),
    (HEAD + AXIS + '[[metric]]\nname = "m"\nkind = "iae"\nsignal = "x"\nband = 0.1\n',
     "metric[0].band", "0.1", "unknown key"),
    (HEAD + AXIS + '[[metric]]\nname = "m"\nkind = "settling_time"\nsignal = "x"\n',
     "metric[0].band", None, "needs band"),
    (HEAD + AXIS + '[[metric]]\nname = "m"\nkind = "iae"\nsignal = "x"\nwindow = [2.0, 1.0]\n',
     "metric[0].window", "[2.0, 1.0]", "after its start"),
    (HEAD + AXIS + METRIC + '[critical]\nmetric = "nope"\nbelow = 1.0\n',
     "critical.metric", "'nope'", "not a metric"),
    (HEAD + AXIS + METRIC + '[critical]\nmetric = "iae"\nbelow = 1.0\nabove = 0.0\n',
     "critical", None, "exactly one of below, above"),
    (HEAD + '[[axis]]\nkey = "m"\nvalues = ["a", "b"]\n' + METRIC
     + '[critical]\nmetric = "iae"\nbelow = 1.0\n', "axis m", "'a'", "positive numbers"),
    (HEAD + 'combine = "zip"\n' + AXIS + '[[axis]]\nkey = "ctrl.gain"\nvalues = [1.0, 2.0]\n'
     + METRIC + '[critical]\nmetric = "iae"\nbelow = 1.0\n', "axis ctrl.sample_period",
     "'ctrl.gain'", "cannot be zipped"),
    (HEAD + AXIS + 'group = "g"\n[[axis]]\nkey = "ctrl.gain"\nvalues = [1.0, 2.0]\ngroup = "g"\n'
     + METRIC + '[critical]\nmetric = "iae"\nbelow = 1.0\n', "axis ctrl.sample_period",
     "'ctrl.gain'", "cannot be zipped"),
    (HEAD + AXIS + '[derived]\n"sim.step" = "${ctrl.period}"\n',
     "derived.sim.step", "'ctrl.period'", "neither an axis"),
    (HEAD + AXIS + '[derived]\n"sim.step" = "ctrl.sample_period"\n',
     "derived.sim.step", "'ctrl.sample_period'", "${dotted.key}"),
    (HEAD + AXIS + METRIC + '[[plot]]\nmetric = "iae"\nfile = "../x.png"\n',
     "plot[0].file", "'../x.png'", "file name ending"),
    (HEAD + AXIS + METRIC + '[[plot]]\nmetric = "iae"\nx = "zz"\n', "plot[0].x", "'zz'",
     "not an axis"),
])
def test_mistakes_name_file_key_and_value(tmp_path, text, key, value, expected):
    p = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        read_sweep_config(p)
    msg = str(info.value)
    assert isinstance(info.value, UserError)
    assert msg.startswith(f"{p}: ")
    assert expected in msg
    assert info.value.key == key
    if value is not None:
        assert f"(got {value})" in msg


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read the sweep file"):
        read_sweep_config(tmp_path / "absent.toml")
    p = _write(tmp_path, "base = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        read_sweep_config(p)


def test_log_axis_snapped_to_divisors_of_the_stop_time(tmp_path):
    p = _write(tmp_path, HEAD + '''
        [[axis]]
        key = "h"
        log = { start = 1e-4, stop = 1e-1, num = 13, divisor_of = 25.0 }
    ''')
    values = read_sweep_config(p).axes[0].values
    assert values[0] == 1e-4 and values[-1] == 0.1 and len(values) == 13
    for v, ideal in zip(values, [10 ** (-4 + 0.25 * i) for i in range(13)], strict=True):
        n = 25.0 / v
        assert abs(n - round(n)) <= 1e-9 * n  # what the master requires of stop/step
        assert abs(v / ideal - 1) <= 0.5 * v / 25.0 + 1e-12  # nearest 25/N


def test_axis_labels_and_plot_filters_are_checked(tmp_path):
    base = HEAD + AXIS + METRIC
    p = _write(tmp_path, HEAD + '[[axis]]\nkey = "d"\nvalues = [0, 1]\nlabels = ["none"]\n')
    with pytest.raises(ConfigError, match=r"axis\[0\].labels: expected a list of 2 strings"):
        read_sweep_config(p)
    p = _write(tmp_path,
               base + '[[plot]]\nmetric = "iae"\nwhere = { "ctrl.sample_period" = 0.3 }\n')
    with pytest.raises(ConfigError, match=r"plot\[0\].where.ctrl.sample_period: not a value"):
        read_sweep_config(p)
    p = _write(tmp_path, base + '[[plot]]\nmetric = "iae"\nvariants = ["nope"]\n')
    with pytest.raises(ConfigError, match=r"plot\[0\].variants: expected a list of variant names"):
        read_sweep_config(p)
