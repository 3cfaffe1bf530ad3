"""The hand-written Loop system in fmpy's SSP simulation (``fmpy.ssp.simulation.simulate_ssp``,
fmpy 0.3), against ``cosim`` on the same ``.ssp``.

What fmpy's SSP simulation does (read from ``fmpy/ssp/simulation.py`` and checked
here):

- it reads the ``.ssp`` archive (validated against the SSP 1.0 XSD) and traces the
  connections of nested systems to the FMU outputs that feed them: the nested system
  runs;
- it applies neither the SSD's parameter bindings (only a ``parameter_set`` passed to
  ``simulate_ssp``, named by the components' dotted paths) nor a connection's linear
  transformation or unit conversion (``test_fmpy_ignores_transformations_and_bindings``);
- each step it sets every input, steps every FMU, then reads every output and copies
  it to the connected inputs: each input over ``[t_k, t_{k+1})`` is its source's output
  read after the previous step, ``y(t_k^-)`` in the words of docs/master.md, which is
  what ``break_loop = true`` on a connection delivers in cosim; over the first step
  every input is 0.0;
- its row ``k`` holds the values after step ``k``, at ``t_{k+1}``, labelled ``t_k``.

So on a system whose outputs are 0 at ``t0`` (both lags start at 0, driven by lag1's
constant ``d``) and without transformations, cosim with ``break_loop = true`` on every
connection out of an FMU gives fmpy's numbers: ``atol = 1e-12`` (observed 4e-16: fmpy
accumulates ``t += h``, cosim computes ``t0 + n h``).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet

import cosim
import ssp_systems as S
from cosim.ssp.read import read_ssp

DRIVE = 1.0  # lag1.d: the loop's excitation, its outputs all 0 at t0


def fmpy_parameters(x0: tuple[float, float], d1: float) -> ParameterSet:
    """The loop's parameters as one fmpy ParameterSet named by dotted paths."""
    values = {"lag1.tau": S.TAU1, "lag1.x0": x0[0], "lag1.d": d1, "sub.lag2.x0": x0[1],
              "sub.gain.k": S.K_GAIN, "sub.lag2.tau": S.TAU2}
    ps = ParameterSet(name="loop")
    ps.parameters += [Parameter(name=k, type="Real", value=repr(v)) for k, v in values.items()]
    return ps


def loop_ssp(tmp_path, fmus, **options):
    ssd = S.write_loop(tmp_path, fmus["Lag"], fmus["Gain"], **options)
    return S.pack(tmp_path, ssd, tmp_path / "Loop.ssp")


def run_fmpy(ssp, parameter_set=None) -> np.ndarray:
    result = simulate_ssp(str(ssp), stop_time=S.STOP, step_size=S.STEP,
                          parameter_set=parameter_set)
    return np.column_stack([result["lag1.x"], result["sub.lag2.x"]])


def run_cosim_as_fmpy(ssp) -> np.ndarray:
    """cosim on the imported system, ``break_loop = true`` on every connection out of
    an FMU (an input gets ``y(t_n^-)``, as fmpy delivers it); states at ``t_1 .. t_N``."""
    imported = read_ssp(ssp)
    doc = copy.deepcopy(imported.doc)
    fmus = {n for n, t in doc["components"].items() if "fmu" in t}
    conns = []
    for c in doc["connections"]:
        a, b = c.split(" -> ")
        conns.append({"from": a, "to": b, "break_loop": a.split(".")[0] in fmus})
    doc["connections"] = conns
    result = cosim.Scenario.from_dict(doc, base_dir=imported.base_dir).run(plots=False)
    return np.column_stack([result["lag1.x"], result["sub__lag2.x"]])[1:]


def test_fmpy_runs_the_nested_system_to_cosims_numbers(tmp_path, ssp_fmus):
    options = dict(transformation=False, units=False, x0=(0.0, 0.0), d1=DRIVE)
    ssp = loop_ssp(tmp_path, ssp_fmus, **options)
    got = run_fmpy(ssp, fmpy_parameters((0.0, 0.0), DRIVE))
    assert got.shape == (round(S.STOP / S.STEP), 2)
    assert np.ptp(got[:, 0]) > 0.5 and np.ptp(got[:, 1]) > 1e-3  # both lags move
    np.testing.assert_allclose(got, run_cosim_as_fmpy(ssp), rtol=0, atol=1e-12)


def test_fmpy_ignores_transformations_and_bindings(tmp_path, ssp_fmus):
    params = fmpy_parameters((0.0, 0.0), DRIVE)
    plain = run_fmpy(loop_ssp(tmp_path / "a", ssp_fmus, transformation=False, units=False,
                              x0=(0.0, 0.0), d1=DRIVE), params)
    full = loop_ssp(tmp_path / "b", ssp_fmus, x0=(0.0, 0.0), d1=DRIVE)
    # the linear transformation and the m -> mm conversion change nothing in fmpy ...
    np.testing.assert_array_equal(run_fmpy(full, params), plain)
    # ... while cosim applies them
    assert np.abs(run_cosim_as_fmpy(full) - plain).max() > 0.1
    # without parameter_set the SSD's own bindings (params.ssv, ...) are not applied:
    # lag1.d stays 0 and nothing moves
    np.testing.assert_array_equal(run_fmpy(full), 0.0)


def test_fmpy_feeds_zero_inputs_over_the_first_step(tmp_path, ssp_fmus):
    """With lag2 starting at x2(0) = -0.1, cosim's lag1 sees u = x2(0) over the first
    step, fmpy's u = 0: fmpy's first value is the lag's exact step from x1(0) with u = 0."""
    x0 = (S.X1_0, S.X2_0)
    ssp = loop_ssp(tmp_path, ssp_fmus, transformation=False, units=False, x0=x0, d1=DRIVE)
    got = run_fmpy(ssp, fmpy_parameters(x0, DRIVE))
    first_zero = S.lag_step(x0[0], 0.0, S.TAU1, S.STEP, d=DRIVE)
    first_cosim = S.lag_step(x0[0], x0[1], S.TAU1, S.STEP, d=DRIVE)
    assert got[0, 0] == pytest.approx(first_zero, abs=1e-9)
    assert abs(first_zero - first_cosim) > 1e-4
    assert run_cosim_as_fmpy(ssp)[0, 0] == pytest.approx(first_cosim, abs=1e-9)


def test_fmpy_reads_no_default_experiment(loop_system):
    """The Loop system's DefaultExperiment says 0 .. 2 s with a step of 0.01 s; fmpy's
    ``simulate_ssp`` takes its own defaults instead (stop 1 s, step stop / 100)."""
    result = simulate_ssp(str(loop_system["ssp"]))
    assert len(result) == 100
    np.testing.assert_allclose(result["time"], np.arange(100) * 0.01, rtol=0, atol=1e-12)
