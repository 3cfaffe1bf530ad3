"""Safe arithmetic expressions of time ``t``.

An expression such as ``"0.4*sin(t)*exp(-0.2*t)"`` is parsed with :mod:`ast` and
checked against a whitelist of node types, names and functions before it is compiled;
nothing else (attributes, subscripts, calls of other names, comprehensions, lambdas,
strings) is accepted, so no arbitrary code can run.

Allowed: numbers, the variable ``t``, the constants ``pi``, ``e``, ``inf``, the binary
operators ``+ - * / // % **``, unary ``+ -``, comparisons (giving 0.0 or 1.0, usable as
switches: ``(t >= 1)*2``) and the functions ``sin cos tan asin acos atan atan2 sinh
cosh tanh exp log log10 sqrt abs min max sign floor ceil hypot``.

Bounded (:mod:`cosim.expressions.limits`): at most 10,000 characters, 2,000 terms
(numbers, ``t``, ``pi``, ``e``, ``inf``) and 100 levels of nesting (a flat sum or product
of any length is one level); evaluated in floating point (``9**9**9`` is ``inf``); a
constant part that overflows (``10.0**400``) or cannot be evaluated (``1/0``) is refused
when the expression is compiled.

:func:`evaluate_on_grid` evaluates an expression at many times at once (a source on the
whole communication grid), bit-identical to evaluating it at each time: ``+ - * /``
on float vectors are numpy's (the same IEEE operations as Python's floats), the
functions are ``math``'s applied to each element (numpy's own ``exp``, ``tan``,
``sinh`` ... may differ from the C library in the last bit), and anything whose
Python semantics numpy does not share (``// %``, ``**`` as ``float_pow``, comparisons,
integers, an error at some time) is evaluated element by element with Python's own
operators and functions.
"""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable
from itertools import repeat
from typing import Any, Protocol, TypeGuard, cast

import numpy as np

from cosim.errors import ConfigError
from cosim.expressions import limits
from cosim.expressions.source import unparse

__all__ = ["compile_expression", "evaluate_on_grid", "ALLOWED_FUNCTIONS",
           "ALLOWED_CONSTANTS"]


def _sign(x: float) -> float:
    return float(x > 0) - float(x < 0)


ALLOWED_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan,
    "asin": math.asin, "acos": math.acos, "atan": math.atan, "atan2": math.atan2,
    "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh,
    "exp": math.exp, "log": math.log, "log10": math.log10, "sqrt": math.sqrt,
    "abs": abs, "min": min, "max": max, "sign": _sign,
    "floor": math.floor, "ceil": math.ceil, "hypot": math.hypot,
}

ALLOWED_CONSTANTS: dict[str, float] = {"pi": math.pi, "e": math.e, "inf": math.inf}

_ALLOWED_NODES = (
    ast.Expression, ast.BinOp, ast.UnaryOp, ast.Compare, ast.Call, ast.Name, ast.Load,
    ast.Constant, ast.Add, ast.Sub, ast.Mult, ast.Div, ast.FloorDiv, ast.Mod, ast.Pow,
    ast.UAdd, ast.USub, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq, ast.NotEq,
)


def _reject(expression: str, what: str, key: str | None, file: str | None) -> ConfigError:
    return ConfigError(f"expression {expression!r}: {what} is not allowed; use numbers, t, "
                       f"+ - * / ** and the functions {', '.join(sorted(ALLOWED_FUNCTIONS))}",
                       file=file, key=key)


def _check(tree: ast.AST, expression: str, key: str | None, file: str | None) -> None:
    nodes = list(ast.walk(tree))
    for node in nodes:  # first the kinds of syntax, then names, then calls
        if not isinstance(node, _ALLOWED_NODES):
            raise _reject(expression, f"'{type(node).__name__}'", key, file)
    for node in nodes:
        if isinstance(node, ast.Constant) and (
                isinstance(node.value, bool) or not isinstance(node.value, (int, float))):
            raise _reject(expression, f"the constant {node.value!r}", key, file)
        if isinstance(node, ast.Name) and node.id != "t" and node.id not in ALLOWED_CONSTANTS \
                and node.id not in ALLOWED_FUNCTIONS:
            raise _reject(expression, f"the name {node.id!r}", key, file)
    called = set()
    for node in nodes:
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in ALLOWED_FUNCTIONS:
                raise _reject(expression, "this call", key, file)
            if node.keywords:
                raise _reject(expression, "a keyword argument", key, file)
            called.add(id(node.func))
    for node in nodes:
        if isinstance(node, ast.Name) and node.id in ALLOWED_FUNCTIONS and id(node) not in called:
            raise _reject(expression, f"the function {node.id!r} used without a call", key, file)


class _CompiledExpression(Protocol):
    """What :func:`compile_expression` returns: ``f(t) -> float``, with the text and
    namespace it evaluates (read by :func:`evaluate_on_grid`)."""

    expression: str
    source: str
    namespace: dict[str, Any]

    def __call__(self, t: float) -> float: ...


def compile_expression(expression: str, *, key: str | None = None,
                       file: str | None = None) -> _CompiledExpression:
    """Compile a safe expression of ``t`` into a function ``f(t) -> float``.

    Parameters
    ----------
    expression : str
        The expression, e.g. ``"1.5*cos(0.5*t)"``.
    key, file : str, optional
        Where the expression came from (used in error messages).

    Returns
    -------
    callable
        ``f(t)`` returning a float.

    Raises
    ------
    ConfigError
        If the expression does not parse or uses anything outside the whitelist;
        the message names the expression.

    Examples
    --------
    >>> f = compile_expression("3*sin(2*t)+2")
    >>> round(f(0.0), 12)
    2.0
    """
    if not isinstance(expression, str):
        raise ConfigError("expected an expression string", file=file, key=key, value=expression)
    limits.check_source(expression, key=key, file=file)
    try:
        tree = limits.parse_bounded(expression, key=key, file=file)
    except SyntaxError as exc:
        raise ConfigError(f"expression {expression!r} is not valid: {exc.msg}",
                          file=file, key=key) from None
    _check(tree, expression, key, file)
    namespace = {"__builtins__": {}, **ALLOWED_FUNCTIONS, **ALLOWED_CONSTANTS}
    # evaluated in floating point, constant parts checked (cosim/expressions/limits.py);
    # compiled from text: compile() of a tree 2,000 nodes deep exceeds Python's limits
    source = limits.to_float_source(tree, namespace, expression=expression, key=key,
                                    file=file)
    code = compile(source, f"<expression {expression!r}>", "eval")

    def f(t: float) -> float:
        return float(eval(code, namespace, {"t": t}))  # noqa: S307 - whitelisted AST only

    compiled = cast(_CompiledExpression, f)  # the function, with its attributes below
    compiled.expression = expression
    compiled.source, compiled.namespace = source, namespace
    return compiled


# ------------------------------------------------------------------ on a grid
_NUMPY_OPS = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
              ast.Div: np.divide}
_PYTHON_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
               ast.Div: operator.truediv, ast.FloorDiv: operator.floordiv,
               ast.Mod: operator.mod, ast.Pow: operator.pow}
_COMPARE_OPS = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt,
                ast.GtE: operator.ge, ast.Eq: operator.eq, ast.NotEq: operator.ne}

# A value on the grid is one of: a Python number (the same at every time), a float64
# vector (every element a Python float in the per-time evaluation), or a list of
# Python objects (ints, bools, floats: the per-time values themselves).
_Value = float | int | bool | np.ndarray | list


def evaluate_on_grid(expression: str, times: np.ndarray) -> np.ndarray | None:
    """Evaluate an expression of ``t`` at every element of ``times`` at once.

    Parameters
    ----------
    expression : str
        A valid expression (see :func:`compile_expression`).
    times : numpy.ndarray
        The times (float64).

    Returns
    -------
    numpy.ndarray or None
        ``[f(t) for t in times]`` as a float64 vector, bit for bit what
        ``compile_expression(expression)`` returns at each time; ``None`` when the
        expression raises at some time (division by zero, a math domain error, an
        overflow, a complex power): evaluate it time by time then, to fail where it
        fails.

    Raises
    ------
    ConfigError
        The expression is not valid.
    """
    f = compile_expression(expression)  # the text and namespace the per-time path runs
    tree = ast.parse(f.source, mode="eval")
    t = np.ascontiguousarray(times, dtype=float)
    uses_t = {k for k, names in limits.names_used(tree).items() if "t" in names}
    try:
        with np.errstate(all="ignore"):  # IEEE results, as Python's floats give them
            value = _on_grid(tree.body, t, f.namespace, uses_t)
        if isinstance(value, np.ndarray):
            return value
        if isinstance(value, list):
            return np.array([float(v) for v in value])
        return np.full(len(t), float(value))
    except (ArithmeticError, ValueError, TypeError):
        return None


def _on_grid(node: ast.AST, t: np.ndarray, namespace: dict, uses_t: set) -> _Value:
    """The value of ``node`` on the grid; ``uses_t``: the ids of the nodes with ``t``.
    Recurses only into real nesting: a left-leaning chain (a flat sum) is a loop."""
    if id(node) not in uses_t:  # the same at every time: Python evaluates it, once
        code = compile(unparse(node), "<constant>", "eval")
        return eval(code, namespace)  # noqa: S307 - the checked tree
    if isinstance(node, ast.Name):  # t
        return t
    if isinstance(node, ast.UnaryOp):
        x = _on_grid(node.operand, t, namespace, uses_t)
        if isinstance(node.op, ast.UAdd):
            return x
        return -x if isinstance(x, np.ndarray) else _elementwise(operator.neg, x)
    if isinstance(node, ast.BinOp):
        chain = [node]             # a - b + c: evaluated as (a - b) + c, left to right
        while isinstance(chain[-1].left, ast.BinOp) and id(chain[-1].left) in uses_t:
            chain.append(chain[-1].left)
        value = _on_grid(chain[-1].left, t, namespace, uses_t)
        for link in reversed(chain):
            value = _binary(type(link.op), value,
                            _on_grid(link.right, t, namespace, uses_t))
        return value
    if isinstance(node, ast.Compare):
        left = _on_grid(node.left, t, namespace, uses_t)
        result: _Value = True
        for op, right_node in zip(node.ops, node.comparators, strict=True):
            right = _on_grid(right_node, t, namespace, uses_t)
            result = _elementwise(_and_compare(_COMPARE_OPS[type(op)]), result, left, right)
            left = right
        return result
    if isinstance(node, ast.Call):
        args = [_on_grid(a, t, namespace, uses_t) for a in node.args]
        assert isinstance(node.func, ast.Name)  # the whitelist calls names only
        return _elementwise(namespace[node.func.id], *args)  # math's, or float_pow
    raise TypeError(f"unexpected node {type(node).__name__}")  # pragma: no cover - checked


def _binary(op: type[ast.operator], a: _Value, b: _Value) -> _Value:
    """``a op b`` on the grid: numpy's ``+ - * /`` on floats, else Python's at each time."""
    if op in _NUMPY_OPS and _is_float(a) and _is_float(b):
        a, b = _as_float(a), _as_float(b)
        if op is ast.Div and np.any(np.asarray(b) == 0.0):
            raise ZeroDivisionError("float division by zero")
        return _NUMPY_OPS[op](a, b)
    return _elementwise(_PYTHON_OPS[op], a, b)


def _is_float(x: _Value) -> TypeGuard[np.ndarray | int | float]:
    """A float vector, or a number Python turns into a float in ``+ - * /`` with one."""
    return isinstance(x, (np.ndarray, int, float))


def _as_float(x: np.ndarray | float) -> np.ndarray | float:
    return x if isinstance(x, np.ndarray) else float(x)


def _and_compare(compare: Callable) -> Callable:
    """The step of a chained comparison: ``r and compare(x, y)``."""
    return lambda r, x, y: r and compare(x, y)


def _elementwise(f: Callable, *args: _Value) -> _Value:
    """``f`` applied at each time with Python's semantics; a float vector when every
    result is a float."""
    n = next(len(a) for a in args if isinstance(a, (np.ndarray, list)))
    columns = [a.tolist() if isinstance(a, np.ndarray) else a if isinstance(a, list)
               else repeat(a, n) for a in args]
    values = list(map(f, *columns))
    if all(type(v) is float for v in values):
        return np.array(values, dtype=float)
    return values
