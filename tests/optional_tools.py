"""The other co-simulation tools the interop and SSP tests compare with, imported when
installed (they are optional: a test of one skips without it)."""

from __future__ import annotations

from types import ModuleType

import pytest


def import_ecospy() -> ModuleType:
    """``ecospy`` (ecos), else skip: the test, or the module when called at its import.

    Returns
    -------
    module
        ``ecospy``.

    Raises
    ------
    pytest.skip.Exception
        ecospy is not installed, or its wheel's binary cannot load its library (it
        needs Debian's libtbb12, which .ci/run installs).
    """
    try:
        return pytest.importorskip("ecospy")
    except OSError as exc:
        pytest.skip(f"ecospy cannot load its library: {exc} (apt-get install libtbb12)",
                    allow_module_level=True)
