"""The embedded solver's step-size control (fmus/common/solver.c, dp5_step_factor),
compiled alone and called through ctypes: the step does not grow right after a
rejected step (it grew 5x), and otherwise follows 0.9 err^(-1/5) within [0.2, 5]."""

import ctypes
import subprocess

import pytest

from fmus.build import COMMON_DIR, find_compiler


@pytest.fixture(scope="module")
def step_factor(tmp_path_factory):
    d = tmp_path_factory.mktemp("solver")
    (d / "model_vars.h").write_text("#define NX 1\n")
    lib = d / "solver.so"
    cc = find_compiler().command
    subprocess.run([*cc, "-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Werror",
                    f"-I{d}", str(COMMON_DIR / "solver.c"), "-o", str(lib), "-lm"], check=True)
    f = ctypes.CDLL(str(lib)).dp5_step_factor
    f.argtypes, f.restype = [ctypes.c_double, ctypes.c_int], ctypes.c_double
    return f


@pytest.mark.parametrize("err", [0.0, 1e-12, 1e-3, 0.5, 1.0])
def test_no_growth_right_after_a_rejection(step_factor, err):
    assert step_factor(err, 1) <= 1.0
    expected = 5.0 if err == 0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
    assert step_factor(err, 1) == pytest.approx(min(1.0, expected), rel=1e-15)


@pytest.mark.parametrize("err,expected", [(0.0, 5.0), (1e-12, 5.0), (1.0, 0.9),
                                          (2.0, 0.9 * 2.0 ** -0.2), (1e6, 0.2)])
def test_factor_otherwise(step_factor, err, expected):
    assert step_factor(err, 0) == pytest.approx(expected, rel=1e-15)
    if err > 1.0:   # a rejected step shrinks the same way, whatever came before
        assert step_factor(err, 1) == pytest.approx(expected, rel=1e-15)
