"""The documentation rules of the public API, checked module by module by the api-docs
tests of each part (tests/master/test_api_docs.py, tests/ssp/test_ssp_docs.py,
tests/analysis/test_analysis_api_docs.py)."""

from __future__ import annotations

import importlib
import inspect


def assert_public_names_documented(name: str) -> None:
    """Assert that module ``name`` has a docstring and an explicit ``__all__`` list,
    that every class and function it exports has a docstring, a function that takes
    parameters a numpydoc ``Parameters`` section, and every public method of an
    exported class a docstring.

    Parameters
    ----------
    name : str
        The dotted module name.
    """
    module = importlib.import_module(name)
    assert module.__doc__ and module.__doc__.strip(), f"{name} has no docstring"
    assert isinstance(module.__all__, list), f"{name}.__all__ is not a list"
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
