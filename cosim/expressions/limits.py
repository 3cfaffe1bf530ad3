"""Bounds on safe expressions, checked when they are parsed (when the scenario loads).

:func:`cosim.expressions.expression.compile_expression` parses a whitelisted expression of ``t``;
this module bounds the work it can ask for, so that no expression can hang or crash the
run:

- size: at most :data:`MAX_CHARS` characters, :data:`MAX_TERMS` terms (numbers, ``t``,
  ``pi``, ``e``, ``inf``) and :data:`MAX_DEPTH` levels of nesting (:func:`measure`: a
  flat sum or product, however long, is one level; 1000 nested unary minuses or a
  200,000-term sum are a one-line :class:`~cosim.errors.ConfigError`, not a
  ``RecursionError``);
- floating point: integer literals become floats and ``**`` is a float power that gives
  ``inf`` on overflow, so ``9**9**9`` is ``inf`` (instantly), never a huge integer;
- constant parts (without ``t``) are evaluated once at parse time: one that overflows
  to ``inf`` or ``nan`` without the constant ``inf`` written in it is an error.

Every pass over a tree here is iterative and the expression is compiled from its text
(:func:`cosim.expressions.source.unparse`), so a 2,000-term sum, a left-leaning chain
2,000 nodes deep, stays within Python's recursion limits.
"""

from __future__ import annotations

import ast
import io
import math
import tokenize

from cosim.errors import ConfigError
from cosim.expressions.source import unparse

__all__ = ["MAX_CHARS", "MAX_TERMS", "MAX_DEPTH", "check_source", "parse_bounded",
           "measure", "to_float_source", "float_pow", "names_used"]

#: Longest expression accepted, in characters.
MAX_CHARS = 10_000
#: Most terms (numbers, ``t`` and the constants ``pi``, ``e``, ``inf``) in one expression.
MAX_TERMS = 2_000
#: Deepest nesting (:func:`measure`).
MAX_DEPTH = 100

#: Binary operators of one precedence that chain to the left without parentheses.
_CHAIN_GROUPS = {ast.Add: 0, ast.Sub: 0, ast.Mult: 1, ast.Div: 1, ast.FloorDiv: 1,
                 ast.Mod: 1}


def _error(expression: str, what: str, key, file) -> ConfigError:
    shown = expression if len(expression) <= 60 else expression[:57] + "..."
    return ConfigError(f"expression {shown!r}: {what}", file=file, key=key)


def _too_many_terms(n: int) -> str:
    return f"{n} terms (numbers, t, pi, e, inf), at most {MAX_TERMS} are accepted"


_TOO_DEEP = f"nested more than {MAX_DEPTH} levels deep"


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


def _continues_chain(parent: ast.AST, child: ast.AST) -> bool:
    """``child`` is the left operand of ``parent`` and of the same precedence (``a + b``
    in ``a + b - c``, ``a * b`` in ``a * b / c``): the same level of a flat chain."""
    return (isinstance(parent, ast.BinOp) and isinstance(child, ast.BinOp)
            and child is parent.left
            and _CHAIN_GROUPS.get(type(parent.op), -1) == _CHAIN_GROUPS.get(type(child.op), -2))


def measure(tree: ast.AST) -> tuple[int, int]:
    """The terms and the nesting depth of an expression tree.

    Parameters
    ----------
    tree : ast.AST
        A parsed expression (``ast.Expression`` or an expression node).

    Returns
    -------
    terms : int
        Numbers and names other than called functions (``t``, ``pi``, ``e``, ``inf``).
    depth : int
        Levels of nesting: a term is 1; an operator, a comparison or a call is one level
        above its deepest operand, except the left operand of an operator of the same
        precedence (``+ -``, or ``* / // %``), which is on its level: ``t`` is 1,
        ``t + 1`` and a flat sum of any length 2, ``sin(t)`` 2, ``-(t*(t+1))`` 4,
        ``2**2**t`` 3.

    Examples
    --------
    >>> measure(ast.parse("+".join(["t"] * 2000), mode="eval"))
    (2000, 2)
    >>> measure(ast.parse("-" * 99 + "t", mode="eval"))
    (1, 100)
    """
    if isinstance(tree, ast.Expression):
        tree = tree.body
    terms, depth = 0, 0
    stack = [(tree, 1)]
    while stack:                       # iterative: a deep tree must not recurse here
        node, level = stack.pop()
        depth = max(depth, level)
        if isinstance(node, ast.Call):
            children = node.args       # the function's name is not a term
        elif isinstance(node, (ast.Constant, ast.Name)):
            terms += 1
            continue
        else:
            children = [c for c in ast.iter_child_nodes(node) if isinstance(c, ast.expr)]
        stack.extend((c, level + (not _continues_chain(node, c))) for c in children)
    return terms, depth


def _terms_in_text(expression: str) -> int | None:
    """Terms counted from the tokens (numbers, names not followed by ``(``), for an
    expression too big for :func:`ast.parse`; ``None`` if it does not tokenize."""
    try:
        tokens = [t for t in tokenize.generate_tokens(io.StringIO(expression).readline)
                  if t.type not in (tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER)]
    except (tokenize.TokenError, SyntaxError):
        return None
    following = [t.string for t in tokens[1:]] + [""]
    return sum(t.type == tokenize.NUMBER or (t.type == tokenize.NAME and after != "(")
               for t, after in zip(tokens, following, strict=True))


def parse_bounded(expression: str, *, key: str | None = None,
                  file: str | None = None) -> ast.Expression:
    """Parse with :func:`ast.parse` and check the terms and depth of the tree.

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
        More than :data:`MAX_TERMS` terms (``"2001 terms (numbers, t, pi, e, inf), at
        most 2000 are accepted"``) or nested more than :data:`MAX_DEPTH` levels deep
        (``"nested more than 100 levels deep"``).
    """
    try:
        tree = ast.parse(expression.strip(), mode="eval")
    except (RecursionError, MemoryError):  # beyond the parser: thousands of terms deep
        terms = _terms_in_text(expression)
        what = _too_many_terms(terms) if terms and terms > MAX_TERMS else _TOO_DEEP
        raise _error(expression, what, key, file) from None
    terms, depth = measure(tree)
    if terms > MAX_TERMS:
        raise _error(expression, _too_many_terms(terms), key, file)
    if depth > MAX_DEPTH:
        raise _error(expression, _TOO_DEEP, key, file)
    return tree


def names_used(tree: ast.AST) -> dict[int, frozenset]:
    """For every node of ``tree`` (by ``id``), the names of terms below it or it.

    Parameters
    ----------
    tree : ast.AST

    Returns
    -------
    dict
        ``id(node) -> frozenset`` of the ``ast.Name`` ids at or below the node (function
        names of calls included), computed bottom-up without recursion.
    """
    order, stack = [], [tree]
    while stack:
        node = stack.pop()
        order.append(node)
        stack.extend(ast.iter_child_nodes(node))
    below: dict[int, frozenset] = {}
    for node in reversed(order):       # children before their parents
        names = frozenset((node.id,)) if isinstance(node, ast.Name) else frozenset()
        for child in ast.iter_child_nodes(node):
            names |= below[id(child)]
        below[id(node)] = names
    return below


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


def to_float_source(tree: ast.Expression, namespace: dict, *, expression: str,
                    key: str | None = None, file: str | None = None) -> str:
    """The floating-point text of a checked tree, its constant parts tested.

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
    str
        The expression with integer literals as floats and ``a ** b`` as
        ``_pow(a, b)`` (:func:`float_pow`), ready for :func:`compile` in ``namespace``.

    Raises
    ------
    ConfigError
        An integer literal too large for a float, or a constant part (without ``t``)
        that overflows to ``inf``/``nan`` or cannot be evaluated (e.g. ``1/0``).
    """
    namespace["_pow"] = float_pow
    _check_constant_parts(tree, namespace, expression, key, file)
    return _float_text(tree, expression, key, file)


def _float_text(node: ast.AST, expression, key, file) -> str:
    try:
        return unparse(node, floats=True)
    except OverflowError:
        raise _error(expression, "an integer too large for a float", key, file) from None


def _check_constant_parts(tree, namespace, expression, key, file) -> None:
    """Evaluate each largest subtree without ``t`` once (in floating point)."""
    below = names_used(tree)
    stack = [tree.body]
    while stack:
        node = stack.pop()
        names = below[id(node)]
        if "t" in names:
            stack.extend(c for c in ast.iter_child_nodes(node) if isinstance(c, ast.expr))
            continue
        if isinstance(node, (ast.Constant, ast.Name)):
            continue
        code = compile(_float_text(node, expression, key, file), "<constant part>", "eval")
        try:
            value = eval(code, {"__builtins__": {}, **namespace})  # noqa: S307 - whitelisted
        except (ArithmeticError, ValueError) as exc:
            raise _error(expression, f"its constant part {unparse(node)!r} cannot be "
                         f"evaluated ({exc})", key, file) from None
        if isinstance(value, float) and not math.isfinite(value) and "inf" not in names:
            what = "overflows" if math.isinf(value) else "is not a number"
            raise _error(expression, f"its constant part {unparse(node)!r} {what} "
                         f"({value})", key, file)
