"""The motion/force controller's compiled kernel against its Python methods.

The kernel (``MotionForceSMC.compiled_kernel()``, protocol :mod:`cosim.components.kernel`) is called
through ctypes at its C address, sample after sample, side by side with the Python
object's ``set_time`` / ``set_inputs`` / ``evaluate`` / ``step`` on the same inputs:
positions on the circle (q2 in -0.9 .. 0.9 m), velocities, forces of either sign and
zero velocities (``sgn(0)``), in blocks of sample periods 1e-4 .. 0.1 s, every
formulation and switching law.  Outputs and ``z`` bit for bit (module notes of
:mod:`controllers.motion_force_kernel`); ``store`` hands the state back; an inadmissible
position is the code ``OFF_CIRCLE`` (the master then runs the point in Python, which
raises); wrong lengths are an error code; no kernel for a subclass that changes the law.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

import controllers.motion_force_kernel as mk
from controllers.motion_force import FORMULATIONS, SWITCHING_LAWS, MotionForceSMC
from cosim.components.kernel import ADVANCE, OUTPUTS, CompiledKernel, numba_enabled

pytestmark = pytest.mark.skipif(not numba_enabled(),
                                reason="numba not installed or COSIM_NUMBA=0")

_P = ctypes.POINTER(ctypes.c_double)
_KERNEL_TYPE = ctypes.CFUNCTYPE(ctypes.c_int32, _P, ctypes.c_int64, _P, ctypes.c_int64, _P,
                                ctypes.c_int64, ctypes.c_double, ctypes.c_double,
                                ctypes.c_int32)


class Caller:
    """Calls a kernel's cfunc through ctypes, at its C address."""

    def __init__(self, kernel):
        self.kernel = kernel
        self.function = _KERNEL_TYPE(kernel.address)
        self.out = np.full(11, np.nan)

    def call(self, x, t, h, action, n_outputs=11):
        x = np.ascontiguousarray(x, dtype=float)
        d = self.kernel.data
        return self.function(d.ctypes.data_as(_P), d.size, x.ctypes.data_as(_P), x.size,
                             self.out.ctypes.data_as(_P), n_outputs, t, h, action)


def measurements(n, seed):
    rng = np.random.default_rng(seed)
    q2 = rng.uniform(-0.9, 0.9, n)
    x = np.column_stack([np.sqrt(1.0 - q2 * q2), q2, rng.normal(0, 1, n),
                         rng.normal(0, 1, n), rng.normal(10, 10, n)])
    x[::7, 2:4] = 0.0
    return x


@pytest.mark.parametrize("law", SWITCHING_LAWS)
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_kernel_is_bit_identical_to_the_python_methods(formulation, law):
    ctrl = MotionForceSMC("ctrl", sample_period=1e-3, formulation=formulation, switching=law,
                          z0=0.3)
    ctrl.setup(0.0)
    kernel = ctrl.compiled_kernel()
    assert isinstance(kernel, CompiledKernel)
    caller = Caller(kernel)
    xs = measurements(2000, seed=len(formulation) + 7 * len(law))
    hs = np.repeat([1e-4, 1e-3, 1e-2, 0.1], 500)
    t = 0.0
    differing = 0
    for k, (x, h) in enumerate(zip(xs, hs, strict=True)):
        ctrl.set_time(t)
        ctrl.set_inputs(x)
        y = np.asarray(ctrl.evaluate())
        if k % 5 == 0:      # the master may evaluate for other inputs first
            assert caller.call(x + [0, 0, 0.25, 0.25, 0.25], t, 0.0, OUTPUTS) == mk.OK
        assert caller.call(x, t, 0.0, OUTPUTS) == mk.OK
        differing += caller.out.tobytes() != y.tobytes()
        ctrl.step(t, h)
        assert caller.call(x, t, h, ADVANCE) == mk.OK
        assert kernel.data[mk.Z] == ctrl._state["z"]
        t += h
    assert differing == 0
    # the Python object continues where the kernel left off
    twin = MotionForceSMC("twin", sample_period=1e-3, formulation=formulation, switching=law)
    twin.setup(0.0)
    kernel.store(kernel.data)
    state = ctrl.get_state()
    twin.set_state(state)
    mk.store(twin, kernel.data)
    assert twin.get_state()["state"] == state["state"]
    assert twin._time == ctrl._time == t
    np.testing.assert_array_equal(twin._inputs, xs[-1])


def test_an_inadmissible_position_is_left_to_python():
    ctrl = MotionForceSMC("ctrl", sample_period=1e-3)
    ctrl.setup(0.0)
    caller = Caller(ctrl.compiled_kernel())
    before = caller.kernel.data.copy()
    for x in ([0.9, 0.1, 0, 0, 10], [-0.99 ** 0.5, 0.1, 0, 0, 10]):   # off, wrong branch
        caller.out[:] = 7.0
        assert caller.call(x, 0.0, 0.0, OUTPUTS) == mk.OFF_CIRCLE
        assert np.all(caller.out == 7.0)
        np.testing.assert_array_equal(caller.kernel.data, before)
    # within the tolerance: computed
    assert caller.call([math.sqrt(0.99) + 5e-7, 0.1, 0, 0, 10], 0.0, 0.0, OUTPUTS) == mk.OK


def test_wrong_lengths_are_an_error_code():
    ctrl = MotionForceSMC("ctrl", sample_period=1e-3)
    ctrl.setup(0.0)
    caller = Caller(ctrl.compiled_kernel())
    assert caller.call([0.99 ** 0.5, 0.1, 0, 0], 0.0, 0.0, OUTPUTS) == mk.WRONG_SIZES
    assert caller.call([0.99 ** 0.5, 0.1, 0, 0, 10], 0.0, 0.0, OUTPUTS, 10) == mk.WRONG_SIZES
    assert "wrong lengths" in mk.describe_error(mk.WRONG_SIZES)


def test_no_kernel_for_a_subclass_that_changes_the_law(monkeypatch):
    class Tuned(MotionForceSMC):
        def _switching(self, s1, s2, a, qr2_dd, om1):
            return 0.0, 0.0, 0.0, 0.0

    ctrl = Tuned("ctrl", sample_period=1e-3)
    ctrl.setup(0.0)
    assert ctrl.compiled_kernel() is None
    plain = MotionForceSMC("ctrl", sample_period=1e-3)
    plain.setup(0.0)
    monkeypatch.setenv("COSIM_NUMBA", "0")
    assert plain.compiled_kernel() is None
