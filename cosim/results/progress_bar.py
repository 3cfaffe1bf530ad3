"""The progress bar (tqdm) of runs and sweeps: count, rate and ETA on a terminal; silent
otherwise."""

from __future__ import annotations

import os
import sys

from tqdm import tqdm

__all__ = ["progress_enabled", "make_progress"]


def progress_enabled() -> bool:
    """True when stderr is a terminal and no ``CI`` environment variable is set."""
    if os.environ.get("CI"):
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


#: The size assumed for a terminal that reports none (columns, lines).
FALLBACK_SIZE = (80, 24)


def _unknown_size_fallback() -> tuple[int | None, int | None]:
    """``(ncols, nrows)`` for tqdm: ``None`` (tqdm asks the terminal) where stderr's
    terminal reports its size, :data:`FALLBACK_SIZE` where it reports 0.

    A pseudo-terminal nobody sized (``pty.openpty()``, ``docker exec -t``, some CI
    runners and ``script`` without a terminal of its own) is 0 x 0: tqdm then takes the
    height for ``-1`` rows and hides every bar, and its width for 0 columns.
    """
    try:
        columns, lines = os.get_terminal_size(sys.stderr.fileno())
    except (AttributeError, ValueError, OSError):
        return None, None
    return (None if columns > 0 else FALLBACK_SIZE[0]), (None if lines > 0 else FALLBACK_SIZE[1])


def make_progress(total: int, desc: str, enabled: bool | None = None,
                  leave: bool = True, unit: str = "run", delay: float = 0.0) -> tqdm:
    """A tqdm bar over ``total`` runs (``enabled=None``: :func:`progress_enabled`).

    Parameters
    ----------
    total : int
        Number of items.
    desc : str
        Text before the bar.
    enabled : bool, optional
        Show it (default: :func:`progress_enabled`).
    leave : bool
        Keep the finished bar on the terminal.
    unit : str
        Name of an item (``"run"``, ``"step"``).
    delay : float
        Seconds before the bar appears (short tasks show none).

    Returns
    -------
    tqdm.tqdm
    """
    on = progress_enabled() if enabled is None else enabled
    ncols, nrows = _unknown_size_fallback()
    return tqdm(total=total, desc=desc, unit=unit, disable=not on, leave=leave, delay=delay,
                ncols=ncols, nrows=nrows,
                bar_format="{desc}: {n_fmt}/{total_fmt} |{bar}| "
                           "[{elapsed}<{remaining}, {rate_fmt}]")
