"""Bounds on safe expressions, checked when they are parsed (when the scenario loads).

:func:`cosim.expression.compile_expression` parses a whitelisted expression of ``t``;
this module bounds the work it can ask for, so that no expression can hang or crash the
run:

- size: at most :data:`MAX_CHARS` characters and :data:`MAX_NODES` syntax nodes, nesting
  at most :data:`MAX_DEPTH` deep (1000 nested unary minuses or a 200,000-term sum are a
  one-line :class:`~cosim.errors.ConfigError`, not a ``RecursionError``);
- floating point: integer literals become floats and ``**`` is a float power that gives
  ``inf`` on overflow, so ``9**9**9`` is ``inf`` (instantly), never a huge integer;
- constant parts (without ``t``) are evaluated once at parse time: one that overflows
  to ``inf`` or ``nan`` without the constant ``inf`` written in it is an error.
"""

from __future__ import annotations

import ast
import copy
import math

from .errors import ConfigError

__all__ = ["MAX_CHARS", "MAX_NODES", "MAX_DEPTH", "check_source", "parse_bounded",
           "to_float_tree", "float_pow"]

#: Longest expression accepted, in characters.
MAX_CHARS = 10_000
#: Most syntax nodes in one expression.
MAX_NODES = 2_000
#: Deepest nesting of the syntax tree.
MAX_DEPTH = 100


def _error(expression: str, what: str, key, file) -> ConfigError:
    shown = expression if len(expression) <= 60 else expression[:57] + "..."
    return ConfigError(f"expression {shown!r}: {what}", file=file, key=key)


def check_source(expression: str, *, key: str | None = None, file: str | None = None) -> None:
    """Refuse an expression longer than :data:`MAX_CHARS` before it is parsed.

    Parameters
    ----------
    expression : str
        The expression text.
    key, file : str, optional
        Where it came from (for the message).

    Raises
    ------
    ConfigError
        The expression is too long.
    """
    if len(expression) > MAX_CHARS:
        raise _error(expression, f"{len(expression)} characters, at most {MAX_CHARS} are "
                     "accepted", key, file)


def parse_bounded(expression: str, *, key: str | None = None,
                  file: str | None = None) -> ast.Expression:
    """Parse with :func:`ast.parse` and check the size and depth of the tree.

    Parameters
    ----------
    expression : str
        The expression text (already checked by :func:`check_source`).
    key, file : str, optional
        Where it came from (for the message).

    Returns
    -------
    ast.Expression

    Raises
    ------
    SyntaxError
        As :func:`ast.parse` (the caller reports it).
    ConfigError
        Nested too deeply or too many nodes.
    """
    too_deep = f"nested more than {MAX_DEPTH} levels deep"
    try:
        tree = ast.parse(expression.strip(), mode="eval")
    except (RecursionError, MemoryError):
        raise _error(expression, too_deep, key, file) from None
    count, stack = 0, [(tree, 1)]
    while stack:                       # iterative: a deep tree must not recurse here
        node, depth = stack.pop()
        count += 1
        if depth > MAX_DEPTH:
            raise _error(expression, too_deep, key, file)
        if count > MAX_NODES:
            raise _error(expression, f"more than {MAX_NODES} terms and operators", key, file)
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return tree


def float_pow(base: float, exponent: float) -> float:
    """``base ** exponent`` in floating point; ``+-inf`` where it overflows.

    Parameters
    ----------
    base, exponent : float

    Returns
    -------
    float
        As :func:`math.pow`; on overflow ``inf`` with the sign of the result (negative
        for a negative base and an odd integer exponent).  A negative base with a
        non-integer exponent gives ``nan`` (no complex numbers).
    """
    base, exponent = float(base), float(exponent)
    try:
        return math.pow(base, exponent)
    except OverflowError:
        odd = exponent.is_integer() and math.fmod(exponent, 2.0) != 0.0
        return -math.inf if (base < 0 and odd) else math.inf
    except ValueError:   # negative base, fractional exponent; 0 ** negative
        if base == 0.0:
            return math.inf
        return math.nan


class _ToFloat(ast.NodeTransformer):
    """Integer constants -> floats, ``a ** b`` -> ``_pow(a, b)``."""

    def __init__(self, expression, key, file):
        self.where = (expression, key, file)

    def visit_Constant(self, node):
        if isinstance(node.value, int) and not isinstance(node.value, bool):
            try:
                return ast.copy_location(ast.Constant(float(node.value)), node)
            except OverflowError:
                raise _error(self.where[0], "an integer too large for a float", *self.where[1:])
        return node

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if isinstance(node.op, ast.Pow):
            call = ast.Call(func=ast.Name("_pow", ast.Load()), args=[node.left, node.right],
                            keywords=[])
            return ast.copy_location(call, node)
        return node


def _uses_t_or_inf(node: ast.AST) -> tuple[bool, bool]:
    names = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
    return "t" in names, "inf" in names


def to_float_tree(tree: ast.Expression, namespace: dict, *, expression: str,
                  key: str | None = None, file: str | None = None) -> ast.Expression:
    """Rewrite a checked tree for floating-point evaluation and test its constant parts.

    Parameters
    ----------
    tree : ast.Expression
        A tree that passed the whitelist and :func:`parse_bounded`.
    namespace : dict
        The evaluation namespace (functions and constants); ``_pow`` is added to it.
    expression : str
        The text (for messages).
    key, file : str, optional
        Where it came from.

    Returns
    -------
    ast.Expression
        The rewritten tree, ready for :func:`compile`.

    Raises
    ------
    ConfigError
        An integer literal too large for a float, or a constant part (without ``t``)
        that overflows to ``inf``/``nan`` or cannot be evaluated (e.g. ``1/0``).
    """
    namespace["_pow"] = float_pow
    _check_constant_parts(tree, namespace, expression, key, file)
    return ast.fix_missing_locations(_ToFloat(expression, key, file).visit(tree))


def _check_constant_parts(tree, namespace, expression, key, file) -> None:
    """Evaluate each largest subtree without ``t`` once (in floating point)."""
    stack = [tree.body]
    while stack:
        node = stack.pop()
        uses_t, uses_inf = _uses_t_or_inf(node)
        if uses_t:
            stack.extend(c for c in ast.iter_child_nodes(node) if isinstance(c, ast.expr))
            continue
        if isinstance(node, (ast.Constant, ast.Name)):
            continue
        part = _ToFloat(expression, key, file).visit(copy.deepcopy(node))
        code = compile(ast.fix_missing_locations(ast.Expression(part)), "<constant part>",
                       "eval")
        try:
            value = eval(code, {"__builtins__": {}, **namespace})  # noqa: S307 - whitelisted
        except (ArithmeticError, ValueError) as exc:
            raise _error(expression, f"its constant part {ast.unparse(node)!r} cannot be "
                         f"evaluated ({exc})", key, file) from None
        if isinstance(value, float) and not math.isfinite(value) and not uses_inf:
            what = "overflows" if math.isinf(value) else "is not a number"
            raise _error(expression, f"its constant part {ast.unparse(node)!r} {what} "
                         f"({value})", key, file)
