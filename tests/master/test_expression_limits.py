"""Expressions and scenario numbers cannot hang or crash the loader (issue 12): bounded
size and depth, floating-point evaluation with overflow checked when the scenario
loads, huge integer literals a one-line error.  Each case runs ``cosim run`` in a child
process with a timeout, so a hang is a failure, not a hung suite."""

import math
import subprocess
import sys

import pytest

from cosim.errors import ConfigError
from cosim.expression import compile_expression

SCENARIO = """connections = ["src.y -> m.u"]
[simulation]
stop = 0.01
step = 0.001
[components.src]
source = "expression"
expression = "{expression}"
[components.m]
class = "cosim.mock:MockComponent"
parameters = {{ a = 2.0 }}
"""


def _cosim_run(tmp_path, expression="t", *extra):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(expression=expression))
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "--out",
                           str(tmp_path / "out"), *extra], capture_output=True, text=True,
                          timeout=60)
    return proc, path


@pytest.mark.parametrize("expression,words", [
    ("9**9**9", "its constant part '9 ** 9 ** 9' overflows (inf)"),
    ("10**10**10", "overflows (inf)"),
    ("-" * 1000 + "t", "nested more than 100 levels deep"),
    ("+".join(["t"] * 200_000), "399999 characters, at most 10000 are accepted"),
    ("exp(1000)*t", "its constant part 'exp(1000)' cannot be evaluated (math range error)"),
], ids=["power-tower-9", "power-tower-10", "deep-nesting", "long-sum", "exp-overflow"])
# explicit ids: pytest puts the test id in the environment (PYTEST_CURRENT_TEST), and a
# 400 kB id makes every subprocess fail with E2BIG ("Argument list too long")
def test_hostile_expression_is_a_one_line_error_at_load(tmp_path, expression, words):
    proc, path = _cosim_run(tmp_path, expression)
    assert proc.returncode == 2, proc.stderr[-500:]
    err = proc.stderr
    assert err.startswith(f"cosim: error: {path}: components.src.expression: expression ")
    assert words in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_expressions_are_evaluated_in_floating_point():
    # integer literals are floats: 2**t overflows to inf instead of growing an integer
    f = compile_expression("2**t")
    assert f(10.0) == 1024.0 and f(2000.0) == math.inf
    assert compile_expression("(-2)**t")(1025.0) == -math.inf
    assert compile_expression("7//2 + 0*t")(0.0) == 3.0
    assert isinstance(compile_expression("3 + 0*t")(0.0), float)
    # written with inf on purpose: accepted
    assert compile_expression("inf + 0*t")(0.0) == math.inf


def test_constant_part_not_a_number_is_refused():
    with pytest.raises(ConfigError, match=r"'\(-8\) \*\* \(1 / 3\)' is not a number"):
        compile_expression("(-8)**(1/3) * t")


@pytest.mark.parametrize("how", ["set", "toml"])
def test_huge_integer_is_a_one_line_error(tmp_path, how):
    digits = "1" * 4400
    if how == "set":
        proc, path = _cosim_run(tmp_path, "t", "--set", f"simulation.stop={digits}")
        prefix = "cosim: error: --set: "
    else:
        path = tmp_path / "s.toml"
        path.write_text(SCENARIO.format(expression="t").replace("stop = 0.01",
                                                                f"stop = {digits}"))
        proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path)],
                              capture_output=True, text=True, timeout=60)
        prefix = f"cosim: error: {path}: "
    err = proc.stderr
    assert proc.returncode == 2, err[-500:]
    assert err.startswith(prefix) and err.count("\n") == 1 and "Traceback" not in err
    assert "4400 digits" in err and "at most 4300" in err
