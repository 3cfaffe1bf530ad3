"""The public API of the modules added for the exact cost, replicates and maps:
explicit __all__, docstrings, numpydoc Parameters on public functions that take any
(the rules of tests/master/test_api_docs.py)."""

import importlib
import inspect

import pytest

MODULES = ["cosim.analysis", "cosim.analysis.intervals", "cosim.analysis.jump_linear",
           "cosim.analysis.loop", "cosim.analysis.maps", "cosim.study.replicates",
           "cosim.study.replicate_rows", "controllers.linear"]


@pytest.mark.parametrize("name", MODULES)
def test_public_names_documented(name):
    module = importlib.import_module(name)
    assert module.__doc__ and module.__doc__.strip()
    assert isinstance(module.__all__, list)
    for attr in module.__all__:
        obj = getattr(module, attr)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert obj.__doc__ and obj.__doc__.strip(), f"{name}.{attr} has no docstring"
            if inspect.isfunction(obj) and inspect.signature(obj).parameters:
                assert "Parameters\n----------" in inspect.getdoc(obj), \
                    f"{name}.{attr}: no numpydoc Parameters section"
            if inspect.isclass(obj):
                for meth_name, meth in vars(obj).items():
                    if inspect.isfunction(meth) and not meth_name.startswith("_"):
                        assert inspect.getdoc(getattr(obj, meth_name)), \
                            f"{name}.{attr}.{meth_name} has no docstring"


@pytest.mark.parametrize("name", ["controllers.linear", "cosim.study.replicates"])
def test_docstring_examples(name):
    import doctest

    assert doctest.testmod(importlib.import_module(name)).failed == 0
