"""Fixtures of the study tests: sweep files over the analytic point function.

The sweeps of ``loop_sweep`` and ``scenario_sweep`` have a ``[[plot]]`` (a PNG drawn at
every run, about 0.5 s of CPU) unless the test module sets ``SWEEP_PLOTS = False`` (no
test of it looks at the figures) or the test passes ``plot=False``."""

import os
import sys
import textwrap
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

#: A sweep of study_pointfns.integrator_loop: 8 sample periods (the last unstable,
#: h = 1.5 > 2/k) x 2 gains (the negative one invalid).
LOOP_SWEEP = """
runner = "study_pointfns:integrator_loop"
set = {{ "sim.stop" = 10.0{extra} }}
[[axis]]
key = "ctrl.sample_period"
log = {{ start = 0.01, stop = 1.5, num = {num} }}
[[axis]]
key = "ctrl.gain"
values = {gains}
[[metric]]
name = "iae"
kind = "iae"
signal = "plant.x"
reference = "ref.r"
[[metric]]
name = "max_e_last5"
kind = "max_abs"
signal = "plant.x"
reference = "ref.r"
last = 5.0
[[metric]]
name = "tv_u"
kind = "total_variation_rate"
signal = "ctrl.u"
[[metric]]
name = "period"
kind = "final_value"
signal = "ctrl.period"
[critical]
metric = "{crit_metric}"
below = {crit_below}
rtol = 0.01
[[plot]]
metric = "iae"
"""


@pytest.fixture(autouse=True)
def _importable_pointfns(monkeypatch):
    """Workers (pool, dask, subprocesses) import study_pointfns from this folder."""
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE)] + sys.path))
    monkeypatch.setenv("CI", "1")  # no progress bar in tests


def _plots_wanted(request) -> bool:
    return getattr(request.module, "SWEEP_PLOTS", True)


def _without_plots(text: str) -> str:
    """The sweep file without its ``[[plot]]`` table (the last one of the templates)."""
    return text[:text.index("[[plot]]")]


@pytest.fixture
def loop_sweep(tmp_path, request):
    """Write a sweep file of the integrator loop; returns its path."""

    def make(num=8, gains="[2.0, -1.0]", extra="", crit_metric="max_e_last5", crit_below=1e-3,
             name="loop.toml", plot=None):
        path = tmp_path / name
        text = textwrap.dedent(LOOP_SWEEP.format(
            num=num, gains=gains, extra=extra, crit_metric=crit_metric, crit_below=crit_below))
        if not (_plots_wanted(request) if plot is None else plot):
            text = _without_plots(text)
        path.write_text(text)
        return path

    return make


SCENARIO_SWEEP = """
base = "loop_scenario.toml"
set = {{ {set} }}
[[axis]]
key = "components.ctrl.sample_period"
values = {periods}
[[axis]]
key = "components.ctrl.computation_delay"
values = [0, 1]
[derived]
"simulation.step" = "${{components.ctrl.sample_period}}"
[[variant]]
name = "k2"
{bad}
[[metric]]
name = "iae"
kind = "iae"
signal = "plant.x"
reference = 1.0
[[metric]]
name = "max_e_last5"
kind = "max_abs"
signal = "plant.x"
reference = 1.0
last = 5.0
[[metric]]
name = "tv_u"
kind = "total_variation_rate"
signal = "ctrl.u"
[critical]
metric = "max_e_last5"
below = 1e-3
rtol = 0.01
divisor_of = 10.0
[[plot]]
metric = "max_e_last5"
"""


@pytest.fixture(scope="session")
def _compiled_loop_loaded(tmp_path_factory):
    """loop_scenario.toml run for three steps in this process, with and without a
    computation delay: numba loads the master's compiled loop for its plans here (from
    its cache, or compiles it on a fresh clone), once, and every process forked from
    this one to run a sweep's points (a pool's worker, a point's supervised process)
    inherits it instead of loading it again (about 0.1 s of CPU a point, 0.7 s a
    worker)."""
    import cosim

    folder = tmp_path_factory.mktemp("compiled_loop")
    for delay in (0, 1):
        path = folder / f"loop{delay}.toml"
        path.write_text((HERE / "loop_scenario.toml").read_text().replace(
            "stop = 10.0", "stop = 0.03").replace(
            "sample_period = 0.01", f"sample_period = 0.01\ncomputation_delay = {delay}"))
        assert cosim.load_scenario(path).run().status == "ok"


@pytest.fixture
def scenario_sweep(tmp_path, request, _compiled_loop_loaded):
    """Write a sweep over the Python-component scenario loop_scenario.toml; returns its
    path (the compiled loop loaded in this process: :func:`_compiled_loop_loaded`)."""

    def make(periods="[0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.25]", bad=True, set="",
             name="scenario_sweep.toml", plot=None):
        (tmp_path / "loop_scenario.toml").write_text((HERE / "loop_scenario.toml").read_text())
        bad_variant = ('[[variant]]\nname = "bad"\n'
                       'set = { "components.ctrl.parameters.gain" = -1.0 }') if bad else ""
        path = tmp_path / name
        text = SCENARIO_SWEEP.format(periods=periods, bad=bad_variant, set=set)
        if not (_plots_wanted(request) if plot is None else plot):
            text = _without_plots(text)
        path.write_text(text)
        return path

    return make
