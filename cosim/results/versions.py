"""The versions of the software a result depends on (its metadata and report)."""

from __future__ import annotations

import platform
import sys

__all__ = ["versions"]


def versions() -> dict[str, str]:
    """Versions of the software a result depends on."""
    import fmpy
    import numpy
    import scipy

    from cosim import __version__

    return {"cosim": __version__, "fmpy": fmpy.__version__, "numpy": numpy.__version__,
            "scipy": scipy.__version__, "python": sys.version.split()[0],
            "platform": platform.platform()}
