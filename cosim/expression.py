"""Safe arithmetic expressions of time ``t``.

An expression such as ``"0.4*sin(t)*exp(-0.2*t)"`` is parsed with :mod:`ast` and
checked against a whitelist of node types, names and functions before it is compiled;
nothing else (attributes, subscripts, calls of other names, comprehensions, lambdas,
strings) is accepted, so no arbitrary code can run.

Allowed: numbers, the variable ``t``, the constants ``pi``, ``e``, ``inf``, the binary
operators ``+ - * / // % **``, unary ``+ -``, comparisons (giving 0.0 or 1.0, usable as
switches: ``(t >= 1)*2``) and the functions ``sin cos tan asin acos atan atan2 sinh
cosh tanh exp log log10 sqrt abs min max sign floor ceil hypot``.

Bounded (:mod:`cosim.expression_limits`): at most 10,000 characters, 2,000 terms and
operators, 100 levels of nesting; evaluated in floating point (``9**9**9`` is ``inf``);
a constant part that overflows (``10.0**400``) or cannot be evaluated (``1/0``) is
refused when the expression is compiled.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable

from . import expression_limits as limits
from .errors import ConfigError

__all__ = ["compile_expression", "ALLOWED_FUNCTIONS", "ALLOWED_CONSTANTS"]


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


def compile_expression(expression: str, *, key: str | None = None,
                       file: str | None = None) -> Callable[[float], float]:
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
    # evaluated in floating point, constant parts checked (cosim/expression_limits.py)
    tree = limits.to_float_tree(tree, namespace, expression=expression, key=key, file=file)
    code = compile(tree, f"<expression {expression!r}>", "eval")

    def f(t: float) -> float:
        return float(eval(code, namespace, {"t": t}))  # noqa: S307 - whitelisted AST only

    f.expression = expression  # type: ignore[attr-defined]
    return f
