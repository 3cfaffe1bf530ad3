"""Chattering signals in figures: detecting them and smoothing them for display.

A sampled sliding-mode law switches from sample to sample: drawn as a line, its
trace is a solid band that hides every other trace of the panel.  :func:`chatters`
tells such a signal from a smooth one; :func:`moving_mean` and :func:`moving_envelope`
give what :mod:`cosim.results.plotting` draws in its place (the mean over a short window on top
of a faint band of the samples, or the band of the window's minimum and maximum).

>>> import numpy as np
>>> t = np.linspace(0.0, 1.0, 1001)
>>> chatters(np.sin(2 * np.pi * t))
False
>>> chatters(np.sin(2 * np.pi * t) + 0.2 * (-1.0) ** np.arange(t.size))
True
"""

from __future__ import annotations

import numpy as np

__all__ = ["DRAW_STYLES", "RUN_LAYOUTS", "chatters", "mean_window", "moving_mean",
           "moving_envelope", "FLIP_FRACTION", "STEP_FRACTION", "WINDOW_FRACTION"]

#: How a signal may be drawn (a ``[[plots]]`` table's ``style``, signal -> style):
#: ``auto`` (``band`` when :func:`chatters`, else ``line``), ``line`` (the samples
#: joined), ``band`` (the samples faint and thin, their moving mean on top),
#: ``envelope`` (the moving minimum..maximum filled, the moving mean on top),
#: ``reference`` (a dark dashed line drawn over the others: set points, disturbances).
DRAW_STYLES = ("auto", "line", "band", "envelope", "reference")

#: How the runs of a figure are laid out (a ``[[plots]]`` table's ``runs``):
#: ``overlay`` (every run in the same panels) or ``separate`` (one column of panels
#: per run, titled with its label; the panels of a row share their y axis).
RUN_LAYOUTS = ("overlay", "separate")

#: A signal chatters when more than this fraction of its successive non-zero
#: increments change sign ...
FLIP_FRACTION = 0.1
#: ... and its mean non-zero increment exceeds this fraction of its range (half a
#: percent: about a pixel of a panel; a finer chattering is not seen as a band).
STEP_FRACTION = 0.005
#: The moving mean's window, as a fraction of the samples drawn.
WINDOW_FRACTION = 0.01


def chatters(values: np.ndarray) -> bool:
    """Whether a sampled signal chatters (switches back and forth from sample to sample).

    The increments between samples (zero increments of a held signal left out) must
    change sign at more than :data:`FLIP_FRACTION` of the samples, and be on average
    larger than :data:`STEP_FRACTION` of the signal's range: a smooth oscillation
    changes the sign of its increments only at its extrema, and a chattering (or
    rounding noise) finer than a pixel of the panel does not hide anything.

    Parameters
    ----------
    values : numpy.ndarray
        The samples (non-finite ones are ignored).

    Returns
    -------
    bool
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    d = np.diff(x)
    d = d[d != 0.0]
    if d.size < 20:
        return False
    span = float(np.ptp(x))
    if span == 0.0:
        return False
    flips = float(np.mean(np.signbit(d[1:]) != np.signbit(d[:-1])))
    return flips > FLIP_FRACTION and float(np.abs(d).mean()) > STEP_FRACTION * span


def mean_window(n: int) -> int:
    """Samples in the moving window for ``n`` samples drawn (odd, at least 3).

    Parameters
    ----------
    n : int
        Samples drawn.

    Returns
    -------
    int
    """
    size = max(3, int(round(n * WINDOW_FRACTION)))
    return size + 1 - size % 2


def moving_mean(values: np.ndarray, size: int) -> np.ndarray:
    """The centred moving mean over ``size`` samples (ends: the edge values repeated).

    Parameters
    ----------
    values : numpy.ndarray
    size : int

    Returns
    -------
    numpy.ndarray
    """
    from scipy.ndimage import uniform_filter1d

    return uniform_filter1d(np.asarray(values, dtype=float), size, mode="nearest")


def moving_envelope(values: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The centred moving minimum and maximum over ``size`` samples.

    Parameters
    ----------
    values : numpy.ndarray
    size : int

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Lower and upper edge.
    """
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    x = np.asarray(values, dtype=float)
    return minimum_filter1d(x, size, mode="nearest"), maximum_filter1d(x, size, mode="nearest")
