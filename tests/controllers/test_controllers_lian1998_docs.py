"""docs/lian1998.md: its figures exist, it cites nothing outside the repository, the
messages it quotes are the ones the command line prints, and the numbers it states are
those of the runs (the cheap ones here, the 20 s runs in the slow tests)."""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np
import pytest
from numpy.lib import recfunctions as rfn

import cosim
from cosim.cli import main as cosim_main
from cosim.study.config import MetricSpec
from cosim.study.metrics import select_window
from cosim.study.points import evaluate_metric

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "lian1998.md").read_text()


def test_figures_referenced_exist():
    figures = re.findall(r"\]\((figures/[^)]+)\)", DOC)
    assert len(figures) >= 7
    for fig in figures:
        assert (ROOT / "docs" / fig).is_file(), fig


def test_self_contained():
    for word in ("shared/", "spec/", "papers/", ".txt"):
        assert word not in DOC, word


def test_the_quoted_mismatch_message_is_printed(capsys, tmp_path, monkeypatch):
    quoted = re.search(r"^    (cosim: error: scenarios/lian1998_fig2_4\.toml: components\.ctrl"
                       r"\.parameters\.r: .*)$", DOC, flags=re.M).group(1)
    monkeypatch.chdir(ROOT)
    code = cosim_main(["run", "scenarios/lian1998_fig2_4.toml", "--base", "--no-plots",
                       "--out", str(tmp_path), "--set", "components.plant.parameters.r=1.2"])
    assert code == 2
    assert capsys.readouterr().err.strip() == quoted


def test_the_quoted_loop_failure_is_printed(capsys, tmp_path, monkeypatch):
    quoted = re.search(r"^    (cosim: run failed: algebraic loop did not converge at t = 0 .*)$",
                       DOC, flags=re.M).group(1)
    monkeypatch.chdir(ROOT)
    code = cosim_main(["run", "scenarios/lian1998_literal.toml", "--no-plots",
                       "--out", str(tmp_path)])
    assert code == 1
    assert capsys.readouterr().err.strip() == quoted


def test_python_block_runs_and_prints_what_the_page_says(capsys, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", DOC, flags=re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(ROOT)
    exec(compile(blocks[0], "docs/lian1998.md", "exec"), {})
    out = capsys.readouterr().out
    for promised in re.findall(r"^prints `(.*?)` and\n`(.*?)`\.$", DOC, flags=re.M)[0]:
        assert promised in out


# -- the numbers of "What reproduces" and of finding 3 ---------------------------------

FIG = ROOT / "scenarios" / "lian1998_fig2_4.toml"
LAST = (20.0 - 2 * math.pi, 20.0)          # the last period of the references


def _run(law, stop, **over):
    settings = {"simulation.stop": stop, "components.ctrl.parameters.switching": law,
                "plots": []}
    settings.update(over)
    return cosim.load_scenario(FIG, settings).run(plots=False)


def _agrees(shown: str, value: float) -> bool:
    """``value`` rounds to the number ``shown`` (to the digits shown); ``< X``: below X."""
    shown = shown.strip()
    if shown.startswith("< "):
        return abs(value) < float(shown[2:])
    mantissa = shown.lstrip("-").split("e")[0]
    digits = len(mantissa.replace(".", "").lstrip("0")) or 1
    exponent = math.floor(math.log10(abs(float(shown))))
    return abs(value - float(shown)) <= 0.5 * 10.0 ** (exponent - digits + 1) * (1 + 1e-9)


def test_agrees_helper():
    assert _agrees("9.6", 9.637) and not _agrees("9.8", 9.637)
    assert _agrees("2.0e-4", 2.02e-4) and not _agrees("2.0e-4", 2.06e-4)
    assert _agrees("-0.20", -0.2019) and _agrees("< 1e-6", -2.6e-8) and not _agrees("27.4", 27.30)


def test_boundary_layer_force_settles_as_the_page_says():
    """The 'Force, boundary layer' bullet, on the first second of the Fig. 2-4 run
    (h = 1e-4 s, recorded every 1 ms as the scenario does; the rest of the 20 s: the
    slow test below)."""
    bullet = re.search(r"\* \*\*Force, boundary layer\*\*: (.*?)\n\* ", DOC, flags=re.S).group(1)
    bullet = " ".join(bullet.split())
    assert ("e_lambda falls from 8.4 N/m through 0; from 20 to 35 ms it stays at -0.24 .. "
            "-0.29 N/m") in bullet
    assert ("After 0.1 s |e_lambda| is at most 4.1 mN/m (at t = 0.34 s), below 1 mN/m from "
            "t = 0.51 s on") in bullet
    r = _run("boundary_layer", 1.0)
    t, e = r.time, r["ctrl.e_lambda"]
    assert _agrees("8.4", e[0]) and e[11] < 0 < e[10]           # through 0 at 10-11 ms
    window = (t >= 0.02 - 1e-9) & (t <= 0.035 + 1e-9)
    assert -0.29 < e[window].min() and e[window].max() < -0.24
    late = t >= 0.1 - 1e-9
    k = np.argmax(np.abs(e[late]))
    assert _agrees("4.1e-3", abs(e[late][k])) and _agrees("0.34", t[late][k])
    above = np.flatnonzero(np.abs(e) >= 1e-3)
    assert _agrees("0.51", t[above[-1] + 1])


def test_between_samples_the_force_error_grows_with_h():
    """Finding 3: at the sample instants the boundary layer's force error does not depend
    on h; between them (communication step 1e-4 s) lambda_d(t) - lambda(t), lambda_d
    computed here at every step, grows like h.  2 s runs, window 1-2 s (the page's
    numbers, over the last period of 20 s runs: the slow test below)."""
    at_samples, between = {}, {}
    for h in (1e-3, 5e-3):
        r = _run("boundary_layer", 2.0, **{"simulation.step": 1e-4, "recording.every": 1,
                                           "components.ctrl.sample_period": h})
        data = rfn.append_fields(r.data, "ref.lambda_d", 10 + 5 * np.sin(r.time),
                                 usemask=False)
        at_samples[h] = evaluate_metric(MetricSpec("s", "rms", "ctrl.e_lambda",
                                                   window=(1.0, 2.0), at="samples"),
                                        data, r.metadata)
        between[h] = evaluate_metric(MetricSpec("a", "rms", "ref.lambda_d", "plant.lambda",
                                                window=(1.0, 2.0)), data, r.metadata)
    assert all(v < 1e-3 for v in at_samples.values())                  # N/m
    assert at_samples[5e-3] == pytest.approx(at_samples[1e-3], rel=0.05)
    assert 3.0 < between[5e-3] / between[1e-3] < 6.0                     # h ratio 5
    assert between[1e-3] > 2 * at_samples[1e-3]


def test_sgn_statistics_depend_on_which_samples_are_recorded():
    """The `sgn` bullet: over every sample the mean force error is ~0; over every 10th
    it depends on which of the ten is kept (2 s run, window 1-2 s)."""
    r = _run("sgn", 2.0, **{"recording.every": 1})
    t, e = r.time, r["ctrl.e_lambda"]
    every = metrics_mean(t, e)
    tenth = [metrics_mean(t[k::10], e[k::10]) for k in range(10)]
    assert abs(every) < 0.05                                            # N/m
    assert max(tenth) - min(tenth) > 0.2                                # the spread
    assert max(tenth) > 0.05 and min(tenth) < -0.05                     # either sign


def metrics_mean(t, e, window=(1.0, 1.99)):
    """Time mean of ``e`` over ``window`` (trapezoidal, as the RMS is)."""
    tw, ew = select_window(t, e, window)
    return float(np.sum(0.5 * (ew[1:] + ew[:-1]) * np.diff(tw)) / (tw[-1] - tw[0]))


def _table() -> dict[str, list[str]]:
    """The rows of the page's 'What reproduces' table: label -> [sgn, boundary, linear]."""
    block = DOC.split("| | `sgn` | `boundary_layer` | `linear` |\n|---|---|---|---|\n", 1)[1]
    rows = {}
    for line in block.split("\n\n", 1)[0].splitlines():
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        rows[cells[0].replace("\\|", "|")] = cells[1:]
    return rows


def _statistics(r, every: int, window=LAST) -> dict[str, float]:
    t, e = r.time[::every], r["ctrl.e_lambda"][::every]
    tw, ew = select_window(t, e, window)
    return {"rms": math.sqrt(np.sum(0.5 * (ew[1:] ** 2 + ew[:-1] ** 2) * np.diff(tw))
                             / (tw[-1] - tw[0])),
            "mean": float(np.sum(0.5 * (ew[1:] + ew[:-1]) * np.diff(tw)) / (tw[-1] - tw[0]))}


@pytest.mark.slow   # three 200,000-sample runs, recorded at every sample: ~8 s CPU
def test_the_what_reproduces_table():
    table = _table()
    assert len(table) == 10
    for column, law in enumerate(("sgn", "boundary_layer", "linear")):
        r = _run(law, 20.0, **{"recording.every": 1})
        rec = r.data[::10]                      # as the scenario records: every 1 ms
        t = rec["time"]
        cell = {label: cells[column] for label, cells in table.items()}
        last = (t >= LAST[0] - 1e-9)
        eq2 = np.abs(rec["ctrl.e_q2"])
        above = np.flatnonzero(eq2 >= 1e-3)
        if cell["|e_q2| below 1 mm from"].startswith("never"):
            assert above[-1] == len(t) - 1
            assert _agrees(re.search(r"floor ([\d.]+) mm", cell["|e_q2| below 1 mm from"])
                           .group(1), 1e3 * eq2[last].max())
        else:
            assert _agrees(cell["|e_q2| below 1 mm from"].split()[0], t[above[-1] + 1])
        assert _agrees(cell["max |e_q2|, last period [m]"], eq2[last].max())
        assert _agrees(cell["max |e_dq2|, last period [m/s]"],
                       np.abs(rec["ctrl.e_dq2"][last]).max())
        recorded, every = _statistics(r, 10), _statistics(r, 1)
        assert _agrees(cell["RMS of e_lambda, last period, recorded samples [N/m]"],
                       recorded["rms"])
        assert _agrees(cell["RMS of e_lambda, last period, every sample [N/m]"], every["rms"])
        assert _agrees(cell["max |e_lambda|, last period [N/m]"],
                       np.abs(rec["ctrl.e_lambda"][last]).max())
        assert _agrees(cell["mean of e_lambda, last period, recorded samples [N/m]"],
                       recorded["mean"])
        assert _agrees(cell["mean of e_lambda, last period, every sample [N/m]"],
                       every["mean"])
        low, high = cell["lambda, range over the run [N/m]"].split(" .. ")
        assert _agrees(low, rec["plant.lambda"].min()) and _agrees(high,
                                                                   rec["plant.lambda"].max())
        after = t >= 1.0 - 1e-9
        tau1, tau2 = cell["max |tau1|, |tau2| after 1 s [N]"].split(", ")
        assert _agrees(tau1, np.abs(rec["ctrl.tau1"][after]).max())
        assert _agrees(tau2, np.abs(rec["ctrl.tau2"][after]).max())
        if law == "boundary_layer":     # the bullet's claims over the whole run
            e = rec["ctrl.e_lambda"]
            above = np.flatnonzero(np.abs(e) >= 1e-3)     # below 1 mN/m from 0.51 s on
            assert _agrees("0.51", t[above[-1] + 1])
            assert _agrees("0.92e-3", np.abs(e[last]).max())


@pytest.mark.slow   # three 200,000-step runs: ~6 s CPU
def test_the_between_sample_numbers_of_finding_3():
    text = " ".join(DOC.split())
    quoted = re.search(r"is ([\d.]+) mN/m at h = 1 ms, ([\d.]+) at 2 ms and ([\d.]+) at 5 ms "
                       r"\(max ([\d.]+), ([\d.]+) and ([\d.]+) mN/m\), while at the samples it "
                       r"stays ([\d.]+) mN/m", text).groups()
    for i, h in enumerate((1e-3, 2e-3, 5e-3)):
        r = _run("boundary_layer", 20.0, **{"simulation.step": 1e-4, "recording.every": 1,
                                            "components.ctrl.sample_period": h})
        data = rfn.append_fields(r.data, "ref.lambda_d", 10 + 5 * np.sin(r.time),
                                 usemask=False)
        between = MetricSpec("a", "rms", "ref.lambda_d", "plant.lambda", window=LAST)
        at_samples = MetricSpec("s", "rms", "ctrl.e_lambda", window=LAST, at="samples")
        peak = MetricSpec("m", "max_abs", "ref.lambda_d", "plant.lambda", window=LAST)
        assert _agrees(quoted[i], 1e3 * evaluate_metric(between, data, r.metadata))
        assert _agrees(quoted[3 + i], 1e3 * evaluate_metric(peak, data, r.metadata))
        assert _agrees(quoted[6], 1e3 * evaluate_metric(at_samples, data, r.metadata))


def _phases(r) -> list[dict[str, float]]:
    """The RMS and mean of e_lambda over the last period for each of the ten sets of
    every 10th sample."""
    window = (LAST[0] - 1e-3, LAST[1] - 1e-3)      # every set has a sample at each end
    return [_statistics(type(r)(r.data[k:], r.metadata), 10, window) for k in range(10)]


@pytest.mark.slow   # the sgn run in both loops at every sample: ~2 min CPU (the Python loop)
def test_why_the_sgn_numbers_depend_on_the_recording_and_the_loop():
    pytest.importorskip("numba")
    text = " ".join(DOC.split())
    compiled = _run("sgn", 20.0, **{"recording.every": 1})
    python = _run("sgn", 20.0, **{"recording.every": 1, "simulation.compiled": False})
    # "over every 10th sample it is anything from -0.20 to +0.20 N/m ...; the RMS is
    # 9.84 N/m over every sample and 9.64-10.07 over every 10th"
    phases = _phases(compiled)
    means, rmss = [p["mean"] for p in phases], [p["rms"] for p in phases]
    assert "anything from -0.20 to +0.20 N/m" in text
    assert _agrees("-0.20", min(means)) and _agrees("0.20", max(means))
    assert "is 9.84 N/m over every sample and 9.64-10.07 over every 10th" in text
    assert _agrees("9.84", _statistics(compiled, 1)["rms"])
    assert _agrees("9.64", min(rmss)) and _agrees("10.07", max(rmss))
    # the Python loop: "RMS 9.71 N/m and mean -0.23 N/m over the recorded samples (9.86
    # and -0.0002 over every sample)"; its phases: -0.26 .. +0.39
    assert ("The Python loop gives RMS 9.71 N/m and mean -0.23 N/m over the recorded samples "
            "(9.86 and -0.0002 over every sample)") in text
    recorded, every = _statistics(python, 10), _statistics(python, 1)
    assert _agrees("9.71", recorded["rms"]) and _agrees("-0.23", recorded["mean"])
    assert _agrees("9.86", every["rms"]) and _agrees("-0.0002", every["mean"])
    py_means = [p["mean"] for p in _phases(python)]
    assert "-0.26 .. +0.39 in the Python loop" in text
    assert _agrees("-0.26", min(py_means)) and _agrees("0.39", max(py_means))
    # where they part: "agree to 1.4e-7 N in the torque up to t = 10.6205 s, where s2 is
    # +3.7e-9 m/s in one and -2.4e-9 m/s in the other"
    diff = np.abs(compiled["ctrl.tau1"] - python["ctrl.tau1"])
    k = int(np.argmax(diff > 1e-6))
    assert "agree to 1.4e-7 N in the torque up to t = 10.6205 s" in text
    assert _agrees("1.4e-7", diff[:k].max()) and _agrees("10.6205", compiled.time[k])
    assert _agrees("3.7e-9", compiled["ctrl.s2"][k]) and _agrees("-2.4e-9", python["ctrl.s2"][k])
