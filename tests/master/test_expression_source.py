"""cosim.expressions.source.unparse: the text of an expression tree written without
recursion is the text Python's own ast.unparse writes, and parses back to the same tree
(floats=True: to the floating-point tree the expression is evaluated as)."""

import ast
import random

import pytest

from cosim.expressions.expression import compile_expression
from cosim.expressions.source import unparse

_BINARY = ["+", "-", "*", "/", "//", "%", "**"]
_COMPARE = ["<", "<=", ">", ">=", "==", "!="]


def _random_expression(rng, depth=0):
    r = rng.random()
    if depth > 5 or r < 0.25:
        return rng.choice(["t", "pi", "e", "2", "3", "0.5", "1e-3", "10"])
    if r < 0.55:
        a, b = _random_expression(rng, depth + 1), _random_expression(rng, depth + 1)
        return f"{a} {rng.choice(_BINARY)} {b}" if rng.random() < 0.5 else \
            f"({a}) {rng.choice(_BINARY)} ({b})"
    if r < 0.7:
        operand = _random_expression(rng, depth + 1)
        return rng.choice("-+") + (f"({operand})" if rng.random() < 0.5 else operand)
    if r < 0.8:
        return (f"{_random_expression(rng, depth + 1)} {rng.choice(_COMPARE)} "
                f"{_random_expression(rng, depth + 1)}")
    name, n = rng.choice([("sin", 1), ("atan2", 2), ("max", 3), ("hypot", 2)])
    return f"{name}(" + ", ".join(_random_expression(rng, depth + 1) for _ in range(n)) + ")"


class _OldFloatTree(ast.NodeTransformer):
    """The floating-point tree as the expression module built it before (recursively)."""

    def visit_Constant(self, node):
        return ast.Constant(float(node.value)) if type(node.value) is int else node

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if isinstance(node.op, ast.Pow):
            return ast.Call(func=ast.Name("_pow", ast.Load()), args=[node.left, node.right],
                            keywords=[])
        return node


def test_unparse_is_ast_unparse_and_round_trips():
    rng = random.Random(2024)
    for _ in range(800):
        source = _random_expression(rng)
        tree = ast.parse(source, mode="eval")
        text = unparse(tree)
        assert text == ast.unparse(tree), source
        assert ast.dump(ast.parse(text, mode="eval")) == ast.dump(tree), source
        floats = ast.parse(unparse(tree, floats=True), mode="eval")
        assert ast.dump(floats) == ast.dump(_OldFloatTree().visit(tree)), source


def test_compiled_from_text_equals_the_tree_compiled_directly():
    """compile_expression compiles the text: the same values, bit for bit, as compile()
    of the floating-point tree (the way before), at times where they are finite."""
    from cosim.expressions.expression import ALLOWED_CONSTANTS, ALLOWED_FUNCTIONS
    from cosim.expressions.limits import float_pow
    rng = random.Random(7)
    namespace = {"__builtins__": {}, "_pow": float_pow, **ALLOWED_FUNCTIONS,
                 **ALLOWED_CONSTANTS}
    checked = 0
    for _ in range(400):
        source = _random_expression(rng)
        try:
            f = compile_expression(source)
        except Exception:       # a constant part that overflows or fails: refused
            continue
        tree = ast.fix_missing_locations(_OldFloatTree().visit(ast.parse(source, mode="eval")))
        code = compile(tree, "<old>", "eval")
        for t in (0.0, 0.37, 2.5):
            try:
                old = float(eval(code, namespace, {"t": t}))
            except (ArithmeticError, ValueError, TypeError):
                with pytest.raises((ArithmeticError, ValueError, TypeError)):
                    f(t)
                continue
            new = f(t)
            assert new == old or (new != new and old != old), source
            checked += 1
    assert checked > 500


def test_a_2000_node_chain_is_written_without_recursion():
    tree = ast.parse("-".join(["t"] * 2000), mode="eval")
    assert unparse(tree) == " - ".join(["t"] * 2000)
