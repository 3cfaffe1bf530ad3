"""The interpreted engine: :mod:`cosim.master.compiled_points` run as plain Python.

:func:`load` gives a copy of :mod:`cosim.master.compiled_points` executed with
``INTERPRETED = True``: the same source, hence the same step, whose functions are not
compiled and whose :func:`~cosim.master.compiled_points.call_c` calls the C functions
(the FMUs', the kernels', the callbacks') through ctypes.  The master uses it where numba
is not enabled (:func:`cosim.master.compiled.make_stepper`); with numba it is there for
the tests, which run it against the compiled loop and the Python loop.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["load"]

_NAME = "cosim.master._interpreted_points"


def load() -> ModuleType:
    """The interpreted copy of :mod:`cosim.master.compiled_points` (made once).

    Returns
    -------
    module
    """
    module = sys.modules.get(_NAME)
    if module is None:
        spec = importlib.util.spec_from_file_location(
            _NAME, Path(__file__).with_name("compiled_points.py"))
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        module.INTERPRETED = True  # type: ignore[attr-defined]
        sys.modules[_NAME] = module
        spec.loader.exec_module(module)
    return module
