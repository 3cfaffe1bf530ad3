"""The H-infinity filter's compiled path against its numpy path, and without numba.

``controllers.filter_kernel.integrate_sample`` is the filter over one held sample written
as loops over floats; numba compiles it when installed.  Statements checked:

* interpreted loop vs the controller's numpy path (``integrate_filter``): equal to
  rounding, ``|difference| <= 1e-13 max|xi|`` (they sum the 8-term products of ``M xi``
  in different orders: BLAS vs first to last; measured <= 2e-15);
* compiled vs interpreted loop: bit-identical (numba without fastmath keeps the order of
  the floating-point operations);
* a closed loop (plant FMU + SMC + H-infinity output feedback, Fig. 4 for 2 s) on the
  compiled path vs the numpy path: ``max |q6 difference| <= 1e-12 m`` (measured ~3e-16 m
  over the 25 s of Fig. 4);
* without numba (import hidden), with ``COSIM_NUMBA=0``, or when compiling fails, the
  controller takes the numpy path, and the classical SMC never imports numba.
"""

from __future__ import annotations

import builtins
import pathlib
import sys
import types

import numpy as np
import pytest

import controllers.filter_kernel as fk
from controllers.smc import SlidingModeController
from controllers.smc_hinf import SMCHinfController

ROOT = pathlib.Path(__file__).resolve().parents[2]
FILTERS = [{}, {"filter_integration": "euler"}, {"filter_model": "linear"},
           {"contact_model": "corrected"}, {"filter_substeps": 3},
           {"filter_integration": "euler", "filter_substeps": 2}]

try:
    import numba  # noqa: F401
    HAVE_NUMBA = True
except ImportError:
    HAVE_NUMBA = False
needs_numba = pytest.mark.skipif(not (HAVE_NUMBA and fk.numba_enabled()),
                                 reason="numba not installed or COSIM_NUMBA=0")


def constants(ctrl, h):
    n = ctrl.substeps(h)
    return fk.pack_constants(ctrl._M, ctrl._L, n, h / n, ctrl._euler, ctrl._nonlinear,
                             ctrl._s11, ctrl._k_m2, ctrl._s12, *ctrl._eta_ab, ctrl.model.c)


def samples(n, seed=3):
    rng = np.random.default_rng(seed)
    return rng.normal(0, 0.05, (n, 8)), rng.normal(0, 0.01, (n, 2))


@pytest.fixture
def no_numba(monkeypatch):
    """numba hidden: ``import numba`` raises ImportError; the per-process choice reset."""
    real_import = builtins.__import__
    attempts = []

    def hiding(name, *args, **kwargs):
        if name == "numba" or name.startswith("numba."):
            attempts.append(name)
            raise ImportError("No module named 'numba' (hidden by the test)")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", hiding)
    monkeypatch.delenv("COSIM_NUMBA", raising=False)    # numba missing, not disabled
    for mod in [m for m in sys.modules if m == "numba" or m.startswith("numba.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setattr(fk, "_COMPILED", [])
    return attempts


@pytest.mark.parametrize("kw", FILTERS)
def test_loop_kernel_matches_the_numpy_path_to_rounding(kw):
    h = 0.02
    ctrl = SMCHinfController("c", sample_period=h, **kw)
    k = constants(ctrl, h).tolist()
    work = [0.0] * fk.WORK_SIZE
    for xi, y in zip(*samples(100), strict=True):
        ref = ctrl.integrate_filter(xi, ctrl._L @ y, h)
        x = xi.tolist()
        fk.integrate_sample(k, x, work, float(y[0]), float(y[1]))
        assert np.linalg.norm(ref - xi) > 1e-6              # the sample moves the filter
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@needs_numba
@pytest.mark.parametrize("kw", FILTERS)
def test_compiled_kernel_is_bit_identical_to_the_interpreted_one(kw):
    kernel = fk.compiled_kernel()
    assert kernel is not None
    h = 0.05
    ctrl = SMCHinfController("c", sample_period=h, **kw)
    k = constants(ctrl, h)
    for xi, y in zip(*samples(200, seed=5), strict=True):
        a, b = xi.copy(), xi.tolist()
        kernel(k, a, np.empty(fk.WORK_SIZE), float(y[0]), float(y[1]))
        fk.integrate_sample(k.tolist(), b, [0.0] * fk.WORK_SIZE, float(y[0]), float(y[1]))
        np.testing.assert_array_equal(a, b)


def _fig4(stop=2.0):
    import cosim

    return cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig4.toml",
                               overrides={"simulation.stop": stop})


@needs_numba
def test_closed_loop_compiled_vs_numpy_path(monkeypatch):
    fast = _fig4().run()
    assert fast.metadata["components"]["ctrl"]["filter_kernel"] == "numba"
    monkeypatch.setenv("COSIM_NUMBA", "0")
    monkeypatch.setattr(fk, "_COMPILED", [])
    slow = _fig4().run()
    assert slow.metadata["components"]["ctrl"]["filter_kernel"] == "numpy"
    q6_fast, q6_slow = np.asarray(fast["ctrl.q6"]), np.asarray(slow["ctrl.q6"])
    assert len(q6_fast) == 2001 and np.abs(q6_fast).max() > 1e-3
    assert np.abs(q6_fast - q6_slow).max() <= 1e-12
    np.testing.assert_allclose(fast["ctrl.u"], slow["ctrl.u"], rtol=0, atol=1e-9)


def test_without_numba_the_numpy_path_is_taken(no_numba):
    ctrl = SMCHinfController("c", sample_period=1e-3)
    assert ctrl._kernel is None and no_numba == ["numba"]
    assert ctrl.describe()["filter_kernel"] == "numpy"
    ref = SMCHinfController("r", sample_period=1e-3)      # decided once per process
    assert no_numba == ["numba"]
    xi, y = samples(1)
    for c in (ctrl, ref):
        c.setup(0.0)
        c._state["xi"] = xi[0].copy()
        c.set_inputs([0.02, 0, 0, 0.22, 0, 0, 0, 0])
        c.step(0.0, 1e-3)
    expected = ctrl.integrate_filter(xi[0], ctrl._L @ np.array(
        [0.02 - ctrl.xd1, 0.22 - ctrl.xd2]), 1e-3)
    np.testing.assert_array_equal(ctrl._state["xi"], expected)


def test_classical_smc_and_state_feedback_never_import_numba(no_numba):
    for ctrl in (SlidingModeController("a", sample_period=1e-3),
                 SMCHinfController("b", sample_period=1e-3, feedback="state")):
        ctrl.setup(0.0)
        ctrl.set_inputs(np.zeros(len(ctrl.input_names)))
        ctrl.evaluate()
        ctrl.step(0.0, 1e-3)
    assert no_numba == []


@pytest.mark.parametrize("value", ["0", "off"])
def test_cosim_numba_0_disables_the_compiled_path(monkeypatch, value):
    monkeypatch.setenv("COSIM_NUMBA", value)
    monkeypatch.setattr(fk, "_COMPILED", [])
    assert not fk.numba_enabled()
    assert SMCHinfController("c", sample_period=1e-3)._kernel is None


def test_a_failing_compilation_warns_and_falls_back(monkeypatch):
    fake = types.ModuleType("numba")

    def njit(*args, **kwargs):
        raise RuntimeError("no LLVM here")

    fake.njit = njit
    monkeypatch.setitem(sys.modules, "numba", fake)
    monkeypatch.delenv("COSIM_NUMBA", raising=False)
    monkeypatch.setattr(fk, "_COMPILED", [])
    with pytest.warns(RuntimeWarning, match="no LLVM here.*numpy path"):
        ctrl = SMCHinfController("c", sample_period=1e-3)
    assert ctrl._kernel is None


def _study_run(contact_model, x1_0=None):
    """One run of the sample-rate study: SMC + H-infinity output feedback (RK4 filter),
    h = 0.1 s, undisturbed; max |q6| over the last 5 s."""
    import cosim

    over = {"components.ctrl.sample_period": 0.1, "simulation.step": 0.1,
            "components.plant.parameters.contact_model": contact_model,
            "components.w1.expression": "0", "components.w2.expression": "0",
            "components.w3.expression": "0",
            "components.ctrl.class": "controllers.smc_hinf:SMCHinfController",
            "components.ctrl.parameters.feedback": "output"}
    if x1_0 is not None:
        over["components.plant.parameters.x1_0"] = x1_0
    r = cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig6.toml", overrides=over).run()
    t, q6 = np.asarray(r.time), np.asarray(r["ctrl.q6"])
    return float(np.abs(q6[t >= t[-1] - 5.0]).max())


@needs_numba
def test_exact_contact_at_long_periods_is_sensitive_to_rounding(monkeypatch):
    # docs/rascon2012.md, "Speed": with the exact contact at h = 0.1 s a 1e-15 m move of
    # the initial position changes max |q6| (last 5 s) visibly, and the two filter paths
    # differ by as much as such moves do; with the smooth contact both agree to 1e-12.
    # The exact contact makes the outcome a sensitive function of rounding, so the
    # paths are compared with the spread of an ensemble of 1e-15 m moves (numpy path),
    # not with a fraction of one run's value: the compiled path's run must fall inside
    # the ensemble's range widened by its own width.
    fast = {m: _study_run(m) for m in (1, 2)}
    monkeypatch.setenv("COSIM_NUMBA", "0")
    monkeypatch.setattr(fk, "_COMPILED", [])
    slow = {m: _study_run(m) for m in (1, 2)}
    moved = [slow[1]] + [_study_run(1, x1_0=0.00762 + k * 1e-15) for k in (1, 2, 3, 4, 5)]
    low, high = min(moved), max(moved)
    width = high - low
    assert width > 1e-3 * high                              # 1e-15 m: a visible change
    assert low - width <= fast[1] <= high + width           # the paths: the same spread
    assert abs(fast[2] - slow[2]) <= 1e-12 * slow[2]
