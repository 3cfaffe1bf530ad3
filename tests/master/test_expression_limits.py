"""Expressions and scenario numbers cannot hang or crash the loader (issue 12): bounded
size and depth, floating-point evaluation with overflow checked when the scenario
loads, huge integer literals a one-line error.  Each case runs ``cosim run`` in a child
process with a timeout (forked from pytest: ``cli_in_fork``; one of them as a command of
its own), so a hang is a failure, not a hung suite."""

import math
import subprocess
import sys

import pytest

from cosim.errors import ConfigError
from cosim.expressions.expression import compile_expression

SCENARIO = """connections = ["src.y -> m.u"]
[simulation]
stop = 0.01
step = 0.001
[components.src]
source = "expression"
expression = "{expression}"
[components.m]
class = "cosim.components.mock:MockComponent"
parameters = {{ a = 2.0 }}
"""


def _cosim_run(tmp_path, expression="t", *extra, cli=None):
    """``cosim run`` of the scenario with ``expression``: in a fork of this process
    (``cli``, the ``cli_in_fork`` fixture), else as a command of its own."""
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(expression=expression))
    argv = ["run", str(path), "--out", str(tmp_path / "out"), *extra]
    if cli is not None:
        return cli(argv, timeout=60), path
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", *argv], capture_output=True,
                          text=True, timeout=60)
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
def test_hostile_expression_is_a_one_line_error_at_load(tmp_path, cli_in_fork, expression,
                                                       words):
    proc, path = _cosim_run(tmp_path, expression, cli=cli_in_fork)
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
def test_huge_integer_is_a_one_line_error(tmp_path, cli_in_fork, how):
    digits = "1" * 4400
    if how == "set":
        proc, path = _cosim_run(tmp_path, "t", "--set", f"simulation.stop={digits}",
                                cli=cli_in_fork)
        prefix = "cosim: error: --set: "
    else:
        path = tmp_path / "s.toml"
        path.write_text(SCENARIO.format(expression="t").replace("stop = 0.01",
                                                                f"stop = {digits}"))
        proc = cli_in_fork(["run", str(path)], timeout=60)
        prefix = f"cosim: error: {path}: "
    err = proc.stderr
    assert proc.returncode == 2, err[-500:]
    assert err.startswith(prefix) and err.count("\n") == 1 and "Traceback" not in err
    assert "4400 digits" in err and "at most 4300" in err


# ---- the documented limits (docs/master.md, source "expression"): 10,000 characters,
# 2,000 terms, 100 levels of nesting; a flat sum or product of any length is one level

def _sum(n, term="t"):
    return "+".join([term] * n)


def _grid_matches(expression):
    import numpy as np

    from cosim.expressions.expression import evaluate_on_grid
    times = np.linspace(0.0, 2.0, 9)
    f = compile_expression(expression)
    expected = np.array([f(x) for x in times])
    return np.array_equal(evaluate_on_grid(expression, times), expected)


@pytest.mark.parametrize("n", [99, 2000])
def test_a_flat_sum_of_up_to_2000_terms_is_accepted(n):
    f = compile_expression(_sum(n))
    assert f(1.5) == 1.5 * n and _grid_matches(_sum(n))


def test_2000_terms_and_100_levels_at_once_are_accepted():
    """The two limits together: a 2,000-term sum inside 98 calls is 100 levels deep (a
    syntax tree 2,100 nodes deep, beyond Python's own recursive tools)."""
    import ast

    from cosim.expressions.limits import measure
    expression = "sin(" * 98 + _sum(1000, "t") + "-" + _sum(1000, "0.5") + ")" * 98
    assert measure(ast.parse(expression, mode="eval")) == (2000, 100)
    f = compile_expression(expression)
    value = 1000 * 1.5 - 0.5 + 0.5 * 999     # every partial sum is exact
    for _ in range(98):
        value = math.sin(value)
    assert f(1.5) == value and _grid_matches(expression)


@pytest.mark.parametrize("expression,terms", [
    (_sum(2001), 2001),
    (_sum(1000, "t") + "*" + _sum(1001, "2"), 2001),
    ("max(" + ",".join(["t"] * 2001) + ")", 2001),
    (_sum(4999, "1") + "+t", 5000),     # too many for Python's parser on some versions
])
def test_more_than_2000_terms_are_refused(expression, terms):
    with pytest.raises(ConfigError) as info:
        compile_expression(expression, key="components.src.expression")
    assert str(info.value).endswith(f"': {terms} terms (numbers, t, pi, e, inf), at most "
                                    "2000 are accepted"), str(info.value)
    assert "components.src.expression" in str(info.value)


def test_max_terms_are_accepted_in_a_call_and_a_product():
    assert compile_expression("max(" + ",".join(["t"] * 1999) + ", 7)")(1.5) == 7.0
    assert compile_expression("*".join(["t"] * 2000))(1.0) == 1.0
    assert _grid_matches("*".join(["t"] * 1000 + ["1.001"] * 1000))


def _alternating(k):
    """((t + t) * t + t) * ...: each operator the left operand of one of another
    precedence, k levels above t."""
    expression = "t"
    for i in range(k):
        expression = f"({expression} {'+*'[i % 2]} t)"
    return expression


@pytest.mark.parametrize("nest", [
    lambda k: "-" * k + "t",                              # unary minuses
    lambda k: "sin(" * k + "t" + ")" * k,                 # calls
    lambda k: "t-(" * k + "t" + ")" * k,                  # right operands
    lambda k: "2**" * k + "t",                            # a power tower
    lambda k: _alternating(k),                            # left operands of another precedence
], ids=["unary", "calls", "right-operands", "power-tower", "left-operands"])
def test_nesting_at_100_levels_is_accepted_and_at_101_refused(nest):
    import ast

    from cosim.expressions.limits import measure
    at_limit, over = nest(99), nest(100)
    assert measure(ast.parse(at_limit, mode="eval"))[1] == 100
    assert measure(ast.parse(over, mode="eval"))[1] == 101
    compile_expression(at_limit)
    with pytest.raises(ConfigError) as info:
        compile_expression(over)
    assert str(info.value).endswith("': nested more than 100 levels deep"), str(info.value)


def test_the_documented_example_of_levels():
    import ast

    from cosim.expressions.limits import measure
    assert measure(ast.parse("-(t*(t+1))", mode="eval")) == (3, 4)
    assert measure(ast.parse("t", mode="eval")) == (1, 1)
    assert measure(ast.parse("t - 1 + t*2/3 - sin(t)", mode="eval")) == (6, 3)


def test_a_parenthesized_left_chain_is_one_level():
    import ast

    from cosim.expressions.limits import measure
    expression = "(" * 150 + "t" + "*t)" * 150       # ((t*t)*t)...: the same tree as t*t*t
    assert measure(ast.parse(expression, mode="eval")) == (151, 2)
    assert compile_expression(expression)(1.0) == 1.0


def test_10000_characters_are_accepted_and_10001_refused():
    at_limit = "t*1." + "0" * 9996
    assert len(at_limit) == 10_000 and compile_expression(at_limit)(2.0) == 2.0
    with pytest.raises(ConfigError) as info:
        compile_expression(at_limit + "0")
    assert str(info.value).endswith("': 10001 characters, at most 10000 are accepted")


def test_limits_are_refused_on_the_command_line_in_one_line(tmp_path, cli_in_fork):
    proc, path = _cosim_run(tmp_path, _sum(2001))
    err = proc.stderr
    assert proc.returncode == 2, err[-500:]
    assert err.startswith(f"cosim: error: {path}: components.src.expression: expression ")
    assert err.endswith(": 2001 terms (numbers, t, pi, e, inf), at most 2000 are "
                        "accepted\n") and "Traceback" not in err
    proc, _ = _cosim_run(tmp_path, _sum(2000), cli=cli_in_fork)
    assert proc.returncode == 0, proc.stderr[-500:]
