"""Source text of a checked expression tree, written without recursion.

A flat sum of 2,000 terms is a left-leaning chain of 2,000 ``ast.BinOp`` nodes: Python's
own recursive tools (``compile`` of a tree, ``ast.unparse``, ``copy.deepcopy``,
``ast.NodeTransformer``) exceed the interpreter's recursion limits on such a chain
(``compile`` of the tree already at about 1,000 terms on Python 3.11), while
``compile`` of the same expression as *text* does not.  :func:`unparse` writes the text
of a tree with an explicit stack, with the parentheses Python's precedence needs (none
for a left-leaning chain), the same text as :func:`ast.unparse` for the node types the
expression whitelist allows (:mod:`cosim.expressions.expression`).

With ``floats=True`` it writes the floating-point form evaluated at run time
(:mod:`cosim.expressions.limits`): integer literals as floats and ``a ** b`` as
``_pow(a, b)``.
"""

from __future__ import annotations

import ast
from typing import cast

__all__ = ["unparse"]

# Python's operator precedence, lowest first (as ast._Precedence)
_TEST, _CMP, _ARITH, _TERM, _FACTOR, _POWER, _ATOM = 0, 4, 10, 11, 12, 13, 15

_BINARY = {ast.Add: ("+", _ARITH), ast.Sub: ("-", _ARITH), ast.Mult: ("*", _TERM),
           ast.Div: ("/", _TERM), ast.FloorDiv: ("//", _TERM), ast.Mod: ("%", _TERM),
           ast.Pow: ("**", _POWER)}
_UNARY = {ast.USub: "-", ast.UAdd: "+"}
_COMPARE = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
            ast.NotEq: "!="}


def _constant(value, floats: bool) -> str:
    if floats and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)        # OverflowError for an integer too large: the caller's
    return repr(value)


def _pieces(node: ast.AST, floats: bool) -> tuple[int, list]:
    """The precedence of ``node`` and its text as strings and ``(child, required)``."""
    if isinstance(node, ast.Constant):
        return _ATOM, [_constant(node.value, floats)]
    if isinstance(node, ast.Name):
        return _ATOM, [node.id]
    if isinstance(node, ast.UnaryOp):
        return _FACTOR, [_UNARY[type(node.op)], (node.operand, _FACTOR)]
    if isinstance(node, ast.BinOp):
        symbol, prec = _BINARY[type(node.op)]
        if isinstance(node.op, ast.Pow):
            if floats:
                return _ATOM, ["_pow(", (node.left, _TEST), ", ", (node.right, _TEST), ")"]
            return prec, [(node.left, prec + 1), f" {symbol} ", (node.right, prec)]
        return prec, [(node.left, prec), f" {symbol} ", (node.right, prec + 1)]
    if isinstance(node, ast.Compare):
        out: list = [(node.left, _CMP + 1)]
        for op, right in zip(node.ops, node.comparators, strict=True):
            out += [f" {_COMPARE[type(op)]} ", (right, _CMP + 1)]
        return _CMP, out
    if isinstance(node, ast.Call):
        out = [cast(ast.Name, node.func).id, "("]  # calls of named functions only (parsed)
        for i, arg in enumerate(node.args):
            out += [", "] * (i > 0) + [(arg, _TEST)]
        return _ATOM, out + [")"]
    raise TypeError(f"unexpected node {type(node).__name__}")


def unparse(node: ast.AST, *, floats: bool = False) -> str:
    """The source text of an expression tree, at any depth.

    Parameters
    ----------
    node : ast.AST
        An ``ast.Expression`` or one of its expression nodes, made of the node types
        :mod:`cosim.expressions.expression` allows (numbers, names, unary, binary and comparison
        operators, calls of names).
    floats : bool
        Write integer literals as floats and ``a ** b`` as ``_pow(a, b)``.

    Returns
    -------
    str
        The text; ``ast.parse`` of it gives the same tree (with ``floats``, the
        floating-point tree).

    Raises
    ------
    OverflowError
        With ``floats``, an integer literal too large for a float.
    TypeError
        A node type outside the whitelist.

    Examples
    --------
    >>> unparse(ast.parse("(1+t)*t**2 - -t", mode="eval"))
    '(1 + t) * t ** 2 - -t'
    >>> unparse(ast.parse("2**t + 1", mode="eval"), floats=True)
    '_pow(2.0, t) + 1.0'
    """
    if isinstance(node, ast.Expression):
        node = node.body
    out: list[str] = []
    stack: list = [(node, _TEST)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
            continue
        child, required = item
        prec, pieces = _pieces(child, floats)
        if prec < required:
            pieces = ["(", *pieces, ")"]
        stack.extend(reversed(pieces))
    return "".join(out)
