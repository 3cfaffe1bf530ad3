"""The sliding-mode controllers' compiled kernels against their Python methods.

Each kernel (``compiled_kernel()``, protocol :mod:`cosim.components.kernel`) is called through
ctypes at its C address, sample after sample, side by side with the Python object's
``set_inputs`` / ``evaluate`` / ``step`` on the same inputs: a seeded generator of
physical measurements (positions near the set points with the contact deflection
crossing the dead band, velocities, friction forces within the Coulomb levels), 2,000
samples per mode in blocks of sample periods 1e-4, 1e-3, 1e-2, 1e-1 s and a jittered
one, with the master's call patterns mixed in (outputs once, twice, for other inputs
first, an advance with no outputs before it).  Statements checked:

* classical SMC and state feedback, every mode: outputs and, after ``store``,
  ``get_state()`` bit-identical (the kernel does the Python methods' floating-point
  operations in the same order; numba without fastmath neither reassociates nor fuses,
  and both call the C library's ``tanh``);
* output feedback: the filter state ``xi`` and everything else not touched by ``u_inf``
  bit-identical (both paths integrate the filter by the same compiled
  ``filter_kernel.integrate_sample``); ``u_inf = -g^T xi`` is a BLAS dot product on both
  paths (numpy's BLAS, scipy's in the kernel): where the two sum alike, which
  :func:`blas_sum_alike` checks first (true for the numpy and scipy wheels: OpenBLAS
  builds of the same kernels), the outputs are bit-identical too; else ``u_inf`` within
  ``2e-15 sum |g_i xi_i|`` (two 8-term sums: ``2 * 8 * 2**-53`` relative to the sum of
  magnitudes), and ``u``, ``zeta`` within that error carried through their formulas
  plus one rounding of each of their sums; ``zeta`` is then re-synchronised after every
  sample so that each sample is checked against the bound of one sample (measured with
  a first-to-last sum in the kernel instead of BLAS: <= 0.18, 0.13 and 0.96 of the
  bounds);
* fed the plant outputs recorded in closed-loop runs of the Python path (2 s of Fig. 6,
  classical SMC and state feedback, and of Fig. 4, output feedback in the sliding phase,
  where s changes sign at most samples, and 25 s of the sample-rate study's most
  rounding-sensitive run, RK4 filter at h = 0.1 s with the exact contact), the kernel
  gives the recorded controller outputs, bit for bit (output feedback: as above);
* against the numpy filter path: ``xi`` within ``1e-13 max|xi|`` per sample (as
  ``filter_kernel`` states; measured 3.4e-15);
* the Python object continues bit for bit where the kernel left off (``store``), the
  wrong array lengths are an error code, and there is no kernel with ``COSIM_NUMBA=0``,
  without numba, when compiling fails, or for a subclass that changes the law.
"""

from __future__ import annotations

import builtins
import ctypes
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import controllers.smc_kernel as sk
from controllers.smc import SlidingModeController
from controllers.smc_hinf import SMCHinfController
from cosim.components.kernel import ADVANCE, OUTPUTS, numba_enabled

# the kernels exist with numba installed and not disabled (a run of the suite with
# COSIM_NUMBA=0 tests the Python paths alone)
pytestmark = pytest.mark.skipif(not numba_enabled(),
                                reason="numba not installed or COSIM_NUMBA=0")

ROOT = pathlib.Path(__file__).resolve().parents[2]
XD2 = 0.2269
XD1 = XD2 - 0.14647 - 0.05151 - 0.0126 / 2
PERIODS = (1e-4, 1e-3, 1e-2, 1e-1)
SAMPLES = 2000

SMC_MODES = [
    {},
    {"switching": "sat", "phi": 0.02, "s0": 0.0},
    {"integration": "rectangle"},
    {"contact_model": "corrected", "lambda": 5.0, "beta": 0.3, "s0": 0.2},
    {"switching": "sat", "phi": 0.005, "integration": "rectangle", "contact_model": "corrected",
     "xd1": 0.02, "xd2": 0.25, "m1": 0.8},
]
STATE_MODES = [
    {"feedback": "state"},
    {"feedback": "state", "switching": "sat", "integration": "rectangle",
     "contact_model": "corrected"},
]
OUTPUT_MODES = [
    {},
    {"filter_integration": "euler"},
    {"filter_model": "linear"},
    {"contact_model": "corrected", "switching": "sat", "integration": "rectangle"},
    {"filter_substeps": 3},
    {"filter_integration": "euler", "filter_substeps": 2},
]
CASES = ([(SlidingModeController, kw) for kw in SMC_MODES]
         + [(SMCHinfController, kw) for kw in STATE_MODES + OUTPUT_MODES])

# the arrays' addresses as void pointers (the C ABI of double *): passed as the integers
# ``ndarray.ctypes.data``, no pointer object made at each call
_P = ctypes.c_void_p
_KERNEL_TYPE = ctypes.CFUNCTYPE(ctypes.c_int32, _P, ctypes.c_int64, _P, ctypes.c_int64, _P,
                                ctypes.c_int64, ctypes.c_double, ctypes.c_double,
                                ctypes.c_int32)


class Caller:
    """Calls a kernel's cfunc through ctypes, at its C address."""

    def __init__(self, kernel, n_outputs):
        self.kernel = kernel
        self.function = _KERNEL_TYPE(kernel.address)
        self.out = np.full(n_outputs, np.nan)
        self._out_address = self.out.ctypes.data
        self._data = self._data_address = None

    def call(self, inputs, t, h, action, n_outputs=None):
        x = np.ascontiguousarray(inputs, dtype=float)   # alive until the call returns
        d = self.kernel.data
        if d is not self._data:  # the address of the kernel's data, read once per array
            assert d.dtype == float and d.flags.c_contiguous
            self._data, self._data_address = d, d.ctypes.data
        n_out = self.out.size if n_outputs is None else n_outputs
        return self.function(self._data_address, d.size, x.ctypes.data, x.size,
                             self._out_address, n_out, t, h, action)

    def outputs(self, inputs, t):
        assert self.call(inputs, t, 0.0, OUTPUTS) == 0
        return self.out.copy()

    def advance(self, inputs, t, h):
        assert self.call(inputs, t, h, ADVANCE) == 0


def measurements(n, n_inputs, seed):
    """Physical plant outputs (and measurement errors w5, w6) for ``n`` samples."""
    rng = np.random.default_rng(seed)
    y = np.zeros((n, n_inputs))

    def wander():  # AR(1), stationary standard deviation 15 mm
        e = rng.normal(0, 0.015 * math.sqrt(1 - 0.99**2), n)
        q = np.empty(n)
        q[0] = e[0]
        for k in range(1, n):
            q[k] = 0.99 * q[k - 1] + e[k]
        return q

    y[:, 0] = XD1 + wander()
    y[:, 1] = rng.normal(0, 0.05, n)
    y[:, 2] = rng.uniform(-1.0, 1.0, n)
    y[:, 3] = XD2 + wander()
    y[:, 4] = rng.normal(0, 0.05, n)
    y[:, 5] = rng.uniform(-1.0, 1.0, n)
    if n_inputs == 8:
        y[:, 6:] = rng.normal(0, 1e-4, (n, 2))
    return y


def periods(n, seed):
    """Sample lengths: blocks at 1e-4, 1e-3, 1e-2 s, 1e-2 s with 10 % jitter, 1e-1 s
    (last: one Euler step of the filter over 0.1 s diverges, as in the paper's study)."""
    block = n // (len(PERIODS) + 1)
    jitter = 1e-2 * (1.0 + np.random.default_rng(seed).uniform(-0.1, 0.1, block))
    last = np.full(n - block * len(PERIODS), PERIODS[-1])
    return np.concatenate([np.repeat(PERIODS[:-1], block), jitter, last])


_BLAS: list = []


def blas_sum_alike():
    """Whether numba's ``np.dot`` (scipy's BLAS) sums 8-vectors as numpy's ``@`` does,
    on 20,000 random pairs of magnitudes 1e-3 .. 1e3 (decided once)."""
    if not _BLAS:
        import numba

        dot = numba.njit(lambda a, b: np.dot(a, b))
        rng = np.random.default_rng(0)
        g = rng.normal(size=(20000, 8)) * 10.0 ** rng.uniform(-3, 3, (20000, 8))
        xi = rng.normal(size=(20000, 8))
        _BLAS.append(all(dot(a, b) == float(a @ b) for a, b in zip(g, xi, strict=True)))
    return _BLAS[0]


def test_the_blas_of_numpy_and_scipy_are_checked():
    # the answer decides whether output feedback must be bit-identical (module notes)
    assert blas_sum_alike() in (True, False)


def output_feedback(ctrl):
    return isinstance(ctrl, SMCHinfController) and ctrl._output_feedback


def assert_equal(a, b, err_msg=""):
    """Bit for bit (a bytes comparison first: numpy.testing is slow per call), or
    ``assert_array_equal``'s verdict (nan equal to nan) with its message."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes():
        return
    np.testing.assert_array_equal(a, b, err_msg=err_msg)


def assert_states_equal(a, b):
    assert a.keys() == b.keys() and a["state"].keys() == b["state"].keys()
    for key, value in a["state"].items():
        assert type(value) is type(b["state"][key]), key
        assert_equal(value, b["state"][key], err_msg=key)
    assert_equal(a["inputs"], b["inputs"])


class Tolerance:
    """The bounds of the output-feedback kernel against the Python path (module notes)."""

    def __init__(self, ctrl):
        self.ctrl = ctrl
        self.exact = blas_sum_alike()
        self.gain = np.abs(np.asarray(ctrl._gain_list))
        self.worst = {"u_inf": 0.0, "u": 0.0, "zeta": 0.0}
        self.largest_xi = 0.0
        self.last_u_inf = 0.0
        self.diverged = False

    def close(self, name, got, ref, tol):
        """``|got - ref| <= tol``, or bit for bit where the BLAS sum alike; a diverged
        filter (inf, nan) must diverge alike."""
        finite = math.isfinite(ref) and math.isfinite(tol)
        self.diverged |= not finite
        if self.exact:
            assert_equal(got, ref, err_msg=name)
            return
        if not finite:
            assert got == ref or (math.isnan(got) and math.isnan(ref)), (name, got, ref)
            return
        err = abs(got - ref)
        assert err <= tol, (name, err, tol)
        self.worst[name] = max(self.worst[name], err / max(tol, 1e-300))

    def u_inf(self, xi):
        return 2e-15 * float(self.gain @ np.abs(xi))

    def check_outputs(self, got, ref, xi, x):
        c = self.ctrl
        names = c.output_names
        exact = [i for i, n in enumerate(names) if n not in ("u", "u_inf")]
        assert_equal(got[exact], ref[exact])
        b = self.u_inf(xi)
        iu, iuinf, i_s = names.index("u"), names.index("u_inf"), names.index("s")
        # u = sigma01 v1 + Fd1 + f_c + m1 (-v1 - q6 - v2 + u_inf - lambda s - beta sw):
        # u_inf's error times m1, plus one rounding of each of the sums
        delta = x[0] - x[3] + c._delta_offset
        terms = (abs(c._sigma01 * x[1]) + abs(x[2]) + abs(c._k) * (abs(delta) + c._c)
                 + c._m1 * (abs(x[1]) + abs(x[3] - c.xd2) + abs(x[4]) + abs(ref[iuinf])
                            + c._lam * abs(ref[i_s]) + c._beta))
        tol_u = c._m1 * b + 8 * 2.0**-53 * terms
        self.close("u_inf", got[iuinf], ref[iuinf], b)
        self.last_u_inf = max(abs(got[iuinf]), abs(ref[iuinf]))
        self.close("u", got[iu], ref[iu], tol_u)
        if np.isfinite(xi).all():
            self.largest_xi = max(self.largest_xi, float(np.abs(xi).max()))

    def check_zeta(self, got, ref, xi, h):
        # zeta + h u_inf: h times u_inf's error, plus one rounding
        # fl(zeta + fl(h u_inf)): h times u_inf's bound, plus the two roundings
        tol = (h * self.u_inf(xi) * (1 + 2.0**-52) + 2.0**-52 * h * abs(self.last_u_inf)
               + 2.0**-52 * max(abs(got), abs(ref)))
        self.close("zeta", got, ref, tol)


def side_by_side(cls, kw, seed=7, numpy_filter=False):
    """Run the kernel and the Python object over ``SAMPLES`` samples; return both
    controllers, the kernel and the per-sample comparisons' worst ratios."""
    py = cls("py", sample_period=1e-3, **kw)
    kc = cls("kc", sample_period=1e-3, **kw)
    if numpy_filter:
        py._kernel = None
    for c in (py, kc):
        c.setup(0.0)
    kernel = kc.compiled_kernel()
    assert kernel is not None
    caller = Caller(kernel, len(kc.output_names))
    n_in = len(py.input_names)
    ys = measurements(SAMPLES, n_in, seed)
    probes = measurements(SAMPLES, n_in, seed + 1)
    hs = periods(SAMPLES, seed)
    patterns = np.random.default_rng(seed + 2).integers(0, 5, SAMPLES)
    tol = Tolerance(py) if output_feedback(py) else None
    xi_err = 0.0
    t = 0.0
    for y, probe, h, pattern in zip(ys, probes, hs, patterns, strict=True):
        xi0 = py._state["xi"].copy() if tol else None
        calls = {0: [y], 1: [probe, y], 2: [y, probe], 3: [], 4: [y, y]}[pattern]
        for x in calls:                       # OUTPUTS, as the master may call it
            py.set_inputs(x)
            ref = py.evaluate()
            got = caller.outputs(x, t)
            if tol is None:
                assert_equal(got, ref)
            else:
                tol.check_outputs(got, ref, xi0, x)
        py.set_inputs(y)
        py.step(t, h)
        caller.advance(y, t, h)
        t += h
        kernel.store(kernel.data)
        if tol is None:
            assert_states_equal(kc.get_state(), py.get_state())
            continue
        a, b = kc.get_state(), py.get_state()
        tol.check_zeta(a["state"]["zeta"], b["state"]["zeta"], xi0, h)
        if numpy_filter:
            if not np.isfinite(b["state"]["xi"]).all():
                break                 # diverged (Euler over 0.1 s): rounding is moot
            err = np.abs(a["state"]["xi"] - b["state"]["xi"]).max()
            assert err <= 1e-13 * np.abs(b["state"]["xi"]).max()
            xi_err = max(xi_err, err / np.abs(b["state"]["xi"]).max())
            kernel.data[sk.XI:sk.XI + 8] = b["state"]["xi"]
            a["state"]["xi"] = b["state"]["xi"]
        a["state"]["zeta"] = b["state"]["zeta"]
        assert_states_equal(a, b)
        kernel.data[sk.ZETA] = b["state"]["zeta"]  # each sample from the same state
    return py, kc, kernel, tol, xi_err


DIVERGED = "ignore:invalid value encountered:RuntimeWarning"  # Euler over 0.1 s: nan


@pytest.mark.filterwarnings(DIVERGED)
@pytest.mark.parametrize("cls,kw", CASES)
def test_kernel_matches_the_python_methods(cls, kw):
    py, kc, kernel, tol, _ = side_by_side(cls, kw)
    kernel.store(kernel.data)
    assert np.isfinite(py.evaluate()).all() or (tol is not None and tol.diverged)
    if tol is not None:
        assert tol.largest_xi > 1e-4                        # the filter moves
        assert max(tol.worst.values()) <= 1.0
    # the Python object continues where the kernel left off, bit for bit
    if tol is not None:
        kc._state["zeta"] = py._state["zeta"]
    for k, y in enumerate(measurements(50, len(py.input_names), 99)):
        for c in (py, kc):
            c.set_inputs(y)
        np.testing.assert_array_equal(kc.evaluate(), py.evaluate())
        for c in (py, kc):
            c.step(10.0 + k * 1e-3, 1e-3)
    assert_states_equal(kc.get_state(), py.get_state())


def test_samples_cover_the_law():
    # the samples of the boundary-layer case reach both sides of the contact's dead band
    # and of the boundary layer, and move u
    y = measurements(SAMPLES, 6, 7)
    delta = y[:, 0] - y[:, 3] + 0.14647 + 0.05151 + 0.0126 / 2
    assert (delta > 0.0126).any() and (delta < -0.0126).any() and (abs(delta) < 0.005).any()
    ctrl = SlidingModeController("c", sample_period=1e-3, **SMC_MODES[1])
    ctrl.setup(0.0)
    s, u = [], []
    for k, (x, h) in enumerate(zip(y, periods(SAMPLES, 7), strict=True)):
        ctrl.set_inputs(x)
        out = ctrl.evaluate()
        s.append(out[1])
        u.append(out[0])
        ctrl.step(k * 1e-3, h)
    s = np.abs(s)
    assert (s > 0.02).sum() > 100 and (s < 0.02).sum() > 100 and np.ptp(u) > 1.0


_HINF = "controllers.smc_hinf:SMCHinfController"
#: (scenario, controller class, its parameters, overrides, sign changes of s at least)
RECORDED = [
    ("rascon2012_fig6.toml", SlidingModeController, {}, {}, 5),
    ("rascon2012_fig6.toml", SMCHinfController, {"feedback": "state"},
     {"components.ctrl.class": _HINF, "components.ctrl.parameters.feedback": "state"}, 5),
    ("rascon2012_fig4.toml", SMCHinfController, {}, {}, 1000),
    # the sample-rate study's most rounding-sensitive run (docs/rascon2012.md, "Speed"):
    # RK4 filter, h = 0.1 s, exact contact, 25 s
    ("rascon2012_fig6.toml", SMCHinfController, {},
     {"components.ctrl.class": _HINF, "components.ctrl.parameters.feedback": "output",
      "components.ctrl.sample_period": 0.1, "simulation.step": 0.1, "simulation.stop": 25.0,
      "components.plant.parameters.contact_model": 1}, 5),
]


@pytest.mark.parametrize("scenario,cls,kw,overrides,changes", RECORDED)
def test_kernel_reproduces_a_recorded_closed_loop_run(scenario, cls, kw, overrides, changes):
    # the Python path's closed loop (plant FMU + controller, 2 s of Figs. 6 and 4, the
    # reaching phase and, in Fig. 4, the sliding phase with s changing sign at most
    # samples; 25 s of the study's h = 0.1 s run): fed the recorded plant outputs, the
    # kernel gives the recorded controller outputs, bit for bit (output feedback where
    # the BLAS sum apart: u_inf and u within the bounds, zeta re-synchronised from the
    # record after every sample)
    import cosim

    ctrl = cls("ctrl", sample_period=overrides.get("simulation.step", 1e-3), **kw)
    names = ctrl.output_names
    # the scenario's figures draw the disturbances of Fig. 6 (w1.y, w2.y): recorded too
    plotted = ["w1.y", "w2.y"] if scenario == "rascon2012_fig6.toml" else []
    over = {"simulation.stop": 2.0,
            "recording.signals": [f"plant.{n}" for n in SlidingModeController.INPUTS]
            + [f"ctrl.{n}" for n in names] + plotted, **overrides}
    run = cosim.load_scenario(ROOT / "scenarios" / scenario, overrides=over).run()
    assert run.status == "ok"
    time = np.asarray(run.time)
    x = np.zeros((time.size, len(ctrl.input_names)))       # w5 = w6 = 0: unconnected
    x[:, :6] = np.column_stack([run[f"plant.{n}"] for n in SlidingModeController.INPUTS])
    recorded = np.column_stack([np.asarray(run[f"ctrl.{n}"]) for n in names])
    ctrl.setup(0.0)
    caller = Caller(ctrl.compiled_kernel(), len(names))
    tol = Tolerance(ctrl) if output_feedback(ctrl) else None
    h = np.diff(time)                                        # the master's step sizes
    for k in range(time.size):
        got = caller.outputs(x[k], time[k])
        if tol is None:
            assert_equal(got, recorded[k], err_msg=f"t = {time[k]}")
        else:
            xi = recorded[k, names.index("xi1"):]
            tol.check_outputs(got, recorded[k], xi, x[k])
        if k + 1 < time.size:
            caller.advance(x[k], time[k], h[k])
            if tol is not None:
                z = recorded[k + 1, names.index("zeta")]
                tol.check_zeta(caller.kernel.data[sk.ZETA], z, xi, h[k])
                caller.kernel.data[sk.ZETA] = z
    s = recorded[:, names.index("s")]
    assert np.count_nonzero(np.diff(np.sign(s))) >= changes  # sliding / reaching


@pytest.mark.filterwarnings(DIVERGED)
@pytest.mark.parametrize("kw", [OUTPUT_MODES[0], OUTPUT_MODES[1]])
def test_output_feedback_kernel_against_the_numpy_filter(kw):
    *_, tol, xi_err = side_by_side(SMCHinfController, kw, seed=3, numpy_filter=True)
    assert 0.0 <= xi_err <= 1e-13 and max(tol.worst.values()) <= 1.0


@pytest.mark.parametrize("cls,kw", [CASES[0], CASES[1],
                                    (SMCHinfController, {"feedback": "state"})])
def test_outputs_twice_before_advance(cls, kw):
    # the kernel's kept law is for the last inputs; ADVANCE with the first recomputes it
    py = cls("py", sample_period=1e-2, **kw)
    kc = cls("kc", sample_period=1e-2, **kw)
    for c in (py, kc):
        c.setup(0.0)
    caller = Caller(kc.compiled_kernel(), len(kc.output_names))
    y = measurements(6, len(py.input_names), 5)
    for k in range(3):
        a, b = y[2 * k], y[2 * k + 1]
        for x in (a, b):
            py.set_inputs(x)
            np.testing.assert_array_equal(caller.outputs(x, 0.0), py.evaluate())
        py.set_inputs(a)
        py.step(k * 1e-2, 1e-2)
        caller.advance(a, k * 1e-2, 1e-2)
    caller.kernel.store(caller.kernel.data)
    assert_states_equal(kc.get_state(), py.get_state())


@pytest.mark.parametrize("cls,kw", [CASES[0], CASES[2], (SMCHinfController, {}),
                                    (SMCHinfController, {"filter_integration": "euler"})])
def test_a_kernel_packed_mid_run_continues_the_python_run(cls, kw):
    # the master asks for a kernel again after a stretch of Python calls: packed from
    # the state reached (integrals, zeta, the filter), the kernel continues bit for bit
    py = cls("py", sample_period=1e-3, **kw)
    kc = cls("kc", sample_period=1e-3, **kw)
    if output_feedback(py) and not blas_sum_alike():
        pytest.skip("numpy's and scipy's BLAS sum apart here: u_inf within its bound only "
                    "(checked by test_kernel_matches_the_python_methods)")
    y = measurements(400, len(py.input_names), 21)
    for c in (py, kc):
        c.setup(0.0)
        for k in range(200):
            c.set_inputs(y[k])
            c.evaluate()
            c.step(k * 1e-3, 1e-3)
    caller = Caller(kc.compiled_kernel(), len(kc.output_names))
    for k in range(200, 400):
        py.set_inputs(y[k])
        assert_equal(caller.outputs(y[k], k * 1e-3), py.evaluate(), err_msg=f"k = {k}")
        py.step(k * 1e-3, 1e-3)
        caller.advance(y[k], k * 1e-3, 1e-3)
    caller.kernel.store(caller.kernel.data)
    assert_states_equal(kc.get_state(), py.get_state())


def test_store_right_after_packing_keeps_the_state():
    ctrl = SMCHinfController("c", sample_period=1e-3)
    ctrl.setup(0.0)
    ctrl.set_inputs(measurements(1, 8, 1)[0])
    ctrl.step(0.0, 1e-3)
    before = ctrl.get_state()
    kernel = ctrl.compiled_kernel()
    kernel.store(kernel.data)
    assert_states_equal(ctrl.get_state(), before)


def test_nan_inputs_give_what_python_gives():
    py = SlidingModeController("py", sample_period=1e-3, switching="sat")
    kc = SlidingModeController("kc", sample_period=1e-3, switching="sat")
    for c in (py, kc):
        c.setup(0.0)
    caller = Caller(kc.compiled_kernel(), 9)
    x = [XD1, math.nan, 0.0, XD2, 0.0, 0.0]
    py.set_inputs(x)
    np.testing.assert_array_equal(caller.outputs(x, 0.0), py.evaluate())


def test_wrong_lengths_are_an_error_code():
    ctrl = SlidingModeController("c", sample_period=1e-3)
    ctrl.setup(0.0)
    kernel = ctrl.compiled_kernel()
    caller = Caller(kernel, 9)
    assert caller.call(np.zeros(5), 0.0, 1e-3, ADVANCE) == sk.WRONG_SIZES
    assert caller.call(np.zeros(6), 0.0, 1e-3, OUTPUTS, n_outputs=8) == sk.WRONG_SIZES
    assert "wrong lengths" in kernel.describe_error(sk.WRONG_SIZES)
    assert caller.call(np.zeros(6), 0.0, 1e-3, OUTPUTS) == 0


@pytest.mark.parametrize("value", ["0", "off"])
def test_cosim_numba_0_means_no_kernel(monkeypatch, value):
    monkeypatch.setenv("COSIM_NUMBA", value)
    for ctrl in (SlidingModeController("a", sample_period=1e-3),
                 SMCHinfController("b", sample_period=1e-3, feedback="state")):
        ctrl.setup(0.0)
        assert ctrl.compiled_kernel() is None


def test_without_numba_no_kernel(monkeypatch):
    real_import = builtins.__import__

    def hiding(name, *args, **kwargs):
        if name == "numba" or name.startswith("numba."):
            raise ImportError("No module named 'numba' (hidden by the test)")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", hiding)
    for mod in [m for m in sys.modules if m == "numba" or m.startswith("numba.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setattr(sk, "_FUNCTION", [])
    ctrl = SlidingModeController("a", sample_period=1e-3)
    ctrl.setup(0.0)
    assert ctrl.compiled_kernel() is None
    assert sk._FUNCTION == []                     # not even tried


def test_a_failing_compilation_warns_and_gives_no_kernel(monkeypatch):
    monkeypatch.setattr(sk, "_FUNCTION", [])
    monkeypatch.setitem(sys.modules, "controllers.smc_kernel_compiled", None)
    ctrl = SlidingModeController("a", sample_period=1e-3)
    ctrl.setup(0.0)
    with pytest.warns(RuntimeWarning, match="sliding-mode kernel.*Python methods"):
        assert ctrl.compiled_kernel() is None


def test_a_subclass_changing_the_law_gets_no_kernel():
    class Offset(SlidingModeController):
        def _u_inf(self, q):
            return 0.1

    class Renamed(SMCHinfController):
        def describe(self):
            return {"renamed": True, **super().describe()}

    class Faster(SMCHinfController):
        def integrate_filter(self, xi, b, h):
            return xi

    for cls, has_kernel in ((Offset, False), (Renamed, True), (Faster, False)):
        ctrl = cls("c", sample_period=1e-3)
        ctrl.setup(0.0)
        assert (ctrl.compiled_kernel() is not None) == has_kernel, cls.__name__
    patched = SlidingModeController("p", sample_period=1e-3)
    patched.setup(0.0)
    assert patched.compiled_kernel() is not None
    patched._coordinates = lambda values: (0.0,) * 9     # an instance's own law
    assert patched.compiled_kernel() is None


def test_importing_the_controllers_does_not_import_numba():
    code = ("import sys, controllers, controllers.smc_kernel; "
            "from controllers.smc import SlidingModeController as S; "
            "c = S('c', sample_period=1e-3); c.setup(0.0); "
            "assert 'numba' not in sys.modules, 'numba imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
