"""Sample losses: Bernoulli and Gilbert-Elliott (two-state Markov) dropout processes.

``bernoulli``: every value is lost independently with probability ``p``.

``gilbert-elliott``: a Markov chain over the values sent, in a good state G and a bad
state B; from G it moves to B with probability ``p_gb`` per value, from B back to G with
``p_bg`` (or give ``mean_burst`` = ``1/p_bg``, the mean number of values in a bad
spell); a value is lost with probability ``loss_bad`` (default 1) in B and ``loss_good``
(default 0) in G.  The first value's state is drawn from the stationary distribution
``P(B) = p_gb/(p_gb + p_bg)``, so the loss rate is ``P(B)*loss_bad + (1 - P(B))*loss_good``
from the start; with the defaults the lengths of the loss bursts are geometric with mean
``1/p_bg``.  The chain is drawn exactly from its sojourn times (geometric, of means
``1/p_gb`` in G and ``1/p_bg`` in B), vectorised.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bernoulli_losses", "gilbert_elliott_losses", "gilbert_elliott_stationary"]


def bernoulli_losses(rng: np.random.Generator, n: int, p: float) -> np.ndarray:
    """``n`` independent losses of probability ``p``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator.
    n : int
        Number of values sent.
    p : float
        Loss probability, in [0, 1].

    Returns
    -------
    numpy.ndarray
        bool, True where the value is lost.
    """
    return rng.random(n) < p


def gilbert_elliott_stationary(p_gb: float, p_bg: float) -> float:
    """The stationary probability of the bad state, ``p_gb/(p_gb + p_bg)``.

    Parameters
    ----------
    p_gb, p_bg : float
        Transition probabilities G -> B and B -> G (not both 0).

    Returns
    -------
    float
    """
    return p_gb / (p_gb + p_bg)


def gilbert_elliott_states(rng: np.random.Generator, n: int, p_gb: float,
                           p_bg: float) -> np.ndarray:
    """The chain's states for ``n`` values (True: bad).

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator.
    n : int
        Number of values.
    p_gb, p_bg : float
        Transition probabilities per value (``p_gb + p_bg > 0``).

    Returns
    -------
    numpy.ndarray
        bool, shape ``(n,)``.
    """
    if n == 0:
        return np.zeros(0, dtype=bool)
    bad = bool(rng.random() < gilbert_elliott_stationary(p_gb, p_bg))
    if (p_bg == 0.0 and bad) or (p_gb == 0.0 and not bad):
        return np.full(n, bad)        # an absorbing state from the start
    runs: list[np.ndarray] = []
    total = 0
    while total < n:  # alternating sojourns G, B, G, ... (or B, G, ...): geometric lengths
        m = max(16, 2 * (n - total) // 8)
        p_first, p_second = (p_bg, p_gb) if bad else (p_gb, p_bg)
        first = rng.geometric(p_first, m) if p_first > 0 else np.full(m, n + 1)
        second = rng.geometric(p_second, m) if p_second > 0 else np.full(m, n + 1)
        pair = np.empty(2 * m, dtype=np.int64)
        pair[0::2], pair[1::2] = first, second
        runs.append(pair)
        total += int(pair.sum())
    lengths = np.concatenate(runs)
    ends = np.cumsum(lengths)
    k = int(np.searchsorted(ends, n)) + 1       # runs covering the n values
    flags = np.zeros(k, dtype=bool)
    flags[(0 if bad else 1)::2] = True
    return np.repeat(flags, lengths[:k])[:n]


def gilbert_elliott_losses(rng: np.random.Generator, n: int, p_gb: float, p_bg: float,
                           loss_good: float = 0.0, loss_bad: float = 1.0) -> np.ndarray:
    """``n`` losses of a Gilbert-Elliott channel (see the module docstring).

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator.
    n : int
        Number of values sent.
    p_gb, p_bg : float
        Transition probabilities G -> B and B -> G per value.
    loss_good, loss_bad : float, optional
        Loss probability in each state (defaults 0 and 1: Gilbert's channel).

    Returns
    -------
    numpy.ndarray
        bool, True where the value is lost.
    """
    states = gilbert_elliott_states(rng, n, p_gb, p_bg)
    u = rng.random(n)
    return np.where(states, u < loss_bad, u < loss_good)
