"""The public API of the modules added for the exact cost, replicates and maps:
explicit __all__, docstrings, numpydoc Parameters on public functions that take any
(the rules of tests/api_docs.py)."""

import importlib

import pytest

from api_docs import assert_public_names_documented

MODULES = ["cosim.analysis", "cosim.analysis.intervals", "cosim.analysis.jump_linear",
           "cosim.analysis.loop", "cosim.analysis.maps", "cosim.study.replicates",
           "cosim.study.replicate_rows", "controllers.linear"]


@pytest.mark.parametrize("name", MODULES)
def test_public_names_documented(name):
    assert_public_names_documented(name)


@pytest.mark.parametrize("name", ["controllers.linear", "cosim.study.replicates"])
def test_docstring_examples(name):
    import doctest

    assert doctest.testmod(importlib.import_module(name)).failed == 0
