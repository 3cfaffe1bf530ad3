"""Times in messages, to the resolution of the communication step.

``t = 5.373`` for a step of 1 ms, not ``t = 5.373000000000001``: :func:`format_time`
prints as many decimals as the step needs (``0.0025`` needs 4), trailing zeros dropped
(``t = 0.5``, ``t = 2``); a time off that resolution (a state event, an FMU ending its
step early at ``t = 0.35`` with a step of 0.1) gets three decimals more, to a
thousandth of the step (``5.372946`` for ``5.372945638429999`` and 1 ms), so that no
message names a time that did not happen.  Messages made while a master runs (the exceptions of
:mod:`cosim.errors`) take the step from :func:`step_resolution`, which
:class:`cosim.master.Master` sets for its calls; without one, 12 significant digits.
"""

from __future__ import annotations

import contextlib
import contextvars
import math

__all__ = ["format_time", "decimals_for", "step_resolution", "current_step"]

_STEP: contextvars.ContextVar[float | None] = contextvars.ContextVar("cosim_time_step",
                                                                     default=None)


def decimals_for(step: float) -> int:
    """The number of decimals that write every multiple of ``step`` exactly (at most 15).

    Parameters
    ----------
    step : float
        The communication step, > 0.

    Returns
    -------
    int
        ``3`` for ``1e-3``, ``4`` for ``0.0025``, ``0`` for ``1`` or ``5``.
    """
    for d in range(16):
        if math.isclose(round(step, d), step, rel_tol=1e-9, abs_tol=0.0):
            return d
    return 15


def format_time(t: float, step: float | None = None) -> str:
    """``t`` with the decimals ``step`` needs, trailing zeros dropped.

    Parameters
    ----------
    t : float
        A time in s.
    step : float, optional
        The communication step (default: :func:`current_step`; none: 12 significant
        digits).

    Returns
    -------
    str
        ``"5.373"`` for ``(5.373000000000001, 1e-3)``, ``"5.372946"`` for
        ``(5.372945638429999, 1e-3)``, ``"0.35"`` for ``(0.35, 0.1)``, ``"0.5"`` for
        ``(0.5, 1e-3)``.
    """
    t = float(t)
    step = current_step() if step is None else step
    if step is None or not (step > 0 and math.isfinite(step)) or not math.isfinite(t):
        return f"{t:.12g}"
    d = decimals_for(step)
    if abs(round(t, d) - t) > 1e-9 * max(1.0, abs(t)):
        # off the step's resolution (an event, an early return inside a step): to a
        # thousandth of the step, never rounded onto a time that did not happen
        d = min(d + 3, 15)
    text = f"{t:.{d}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def current_step() -> float | None:
    """The step set by the innermost :func:`step_resolution`, else ``None``."""
    return _STEP.get()


@contextlib.contextmanager
def step_resolution(step: float | None):
    """Format the times of the messages made inside with ``step``'s resolution."""
    token = _STEP.set(step)
    try:
        yield
    finally:
        _STEP.reset(token)
