"""Clock drift: a controller whose clock runs fast or slow against the plant's time.

A clock fast by ``drift_ppm`` parts per million reads ``c(t) = (1 + rho)(t - t0)`` at
plant time ``t`` (``rho = drift_ppm * 1e-6``); its sample ``k``, due when the clock reads
``k*T``, is taken at plant time ``t0 + k*T/(1 + rho)``.  A negative ``drift_ppm`` is a slow
clock.
"""

from __future__ import annotations

import numpy as np

__all__ = ["nominal_instants"]


def nominal_instants(t0: float, period: float, n: int, drift_ppm: float = 0.0) -> np.ndarray:
    """The plant times of samples ``0..n-1`` of a clock with drift.

    Parameters
    ----------
    t0 : float
        The start time (sample 0; the clocks agree there).
    period : float
        The sample period on the controller's clock.
    n : int
        Number of samples.
    drift_ppm : float, optional
        Clock rate error in ppm (> 0: fast, samples come early).

    Returns
    -------
    numpy.ndarray
        ``t0 + k*period/(1 + drift_ppm*1e-6)``, float64.
    """
    k = np.arange(n, dtype=float)
    if drift_ppm == 0.0:
        return t0 + k * period
    return t0 + k * (period / (1.0 + drift_ppm * 1e-6))
