"""Plots: PNG/PDF of chosen signals, several runs overlaid in shared panels."""

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.results.plotting import plot_signals
from cosim.results.run_result import RunResult


def result(scale):
    data = np.zeros(11, dtype=[("time", float), ("a.y", float), ("b.y", float)])
    data["time"] = np.linspace(0, 1, 11)
    data["a.y"] = scale * data["time"]
    data["b.y"] = -scale * data["time"]
    return RunResult(data)


@pytest.mark.parametrize("suffix,magic", [(".pdf", b"%PDF"), (".png", b"\x89PNG")])
def test_overlay_of_variants(tmp_path, suffix, magic):
    path = plot_signals({"base": result(1.0), "fast": result(2.0)}, [["a.y"], ["a.y", "b.y"]],
                        tmp_path / f"p{suffix}", title="overlay")
    assert path.read_bytes()[:4] == magic


def test_overlay_lines_and_labels(tmp_path, monkeypatch):
    import matplotlib.figure

    saved = {}
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, p, **kw: saved.setdefault("fig", self))
    plot_signals({"base": result(1.0), "fast": result(2.0)}, [["a.y"], ["a.y", "b.y"]],
                 tmp_path / "p.png")
    axes = saved["fig"].axes
    assert [len(ax.lines) for ax in axes] == [2, 4]           # two runs in each panel
    assert [ln.get_label() for ln in axes[0].lines] == ["base", "fast"]   # the runs
    assert [ln.get_label() for ln in axes[1].lines] == ["y, base", "y, fast", "y, base",
                                                         "y, fast"]
    styles = [(ln.get_color(), ln.get_linestyle()) for ln in axes[1].lines]
    assert len(set(styles)) == 4                                # every line distinct
    assert len({ls for _, ls in styles}) == 2                   # style per run too (grey)
    assert axes[0].get_ylabel() == "y" and axes[1].get_xlabel() == "time t [s]"
    np.testing.assert_array_equal(axes[0].lines[1].get_ydata(), 2.0 * np.linspace(0, 1, 11))


def test_unknown_signal(tmp_path):
    with pytest.raises(ConfigError, match="signal not recorded"):
        plot_signals({"base": result(1.0)}, [["c.y"]], tmp_path / "p.png")


def test_scenario_labels_name_the_runs_in_legends(tmp_path, monkeypatch):
    import matplotlib.figure

    import cosim

    figs = []
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, p, **kw: figs.append(self))
    doc = {"label": "SMC", "simulation": {"stop": 0.002, "step": 1e-3},
           "components": {"s": {"source": "constant", "value": 1.0}},
           "plots": [{"file": "p.png", "signals": ["s.y"]}],
           "variants": {"two": {"label": "SMC + H-infinity", "components": {"s": {"value": 2.0}}},
                        "three": {"components": {"s": {"value": 3.0}}}}}
    sc = cosim.Scenario.from_dict(doc)
    assert (sc.label, sc.with_variant("two").label, sc.with_variant("three").label) \
        == ("SMC", "SMC + H-infinity", "three")           # default: the variant's name
    key = sc.key()
    assert cosim.Scenario.from_dict({k: v for k, v in doc.items() if k != "label"}).key() == key
    results = sc.run_all(tmp_path)
    assert list(results) == ["base", "two", "three"]     # results stay keyed by name
    assert [ln.get_label() for ln in figs[-1].axes[0].lines] == [
        "SMC", "SMC + H-infinity", "three"]
    unlabelled = cosim.Scenario.from_dict({k: v for k, v in doc.items() if k != "label"})
    assert unlabelled.label == "base"
    with pytest.raises(ConfigError, match="label: expected a string"):
        cosim.Scenario.from_dict({**doc, "label": 3})
