"""When a side of process isolation spins on the shared memory, and for how long.

Each side of :mod:`cosim.fmi.isolation` waits for the other (the parent for a reply, the
child for the next request) either by watching the shared control word (spinning: no
system call, an answer seen within a microsecond) or by blocking in ``poll`` on its
wake-up pipe (a system call on each side and a wake-up that waits for the scheduler).
Spinning pays while both processes have a core of their own; when they do not (the
machine is loaded, the other side was descheduled) it burns the core the other side
needs and the wait ends by blocking anyway.  A spin policy decides before each wait:

- :class:`NeverSpin` (``spin=0``): always block;
- :class:`FixedSpin` (``spin=seconds``): spin that long, then block;
- :class:`AdaptiveSpin` (the default, ``spin=None`` or ``"adaptive"``): spin only while
  spinning pays.  It keeps the outcome of the last waits it spun in (a *hit*: the
  answer came within the window while the process kept its core; a *miss*: it had to
  block anyway, or lost its core while it spun: :data:`PREEMPTED_GAP`).  After
  :attr:`~AdaptiveSpin.misses_to_back_off` misses among them it stops spinning for a
  pause of :attr:`~AdaptiveSpin.first_pause` waits, then spins once (a probe): a hit
  resumes spinning, a miss doubles the pause (up to :attr:`~AdaptiveSpin.longest_pause`
  waits).  The window is :attr:`~AdaptiveSpin.factor` times the longest recent hit's
  latency, no longer than the median latency of the recent waits that blocked
  (spinning longer than blocking takes cannot pay), within ``[shortest, longest]``
  (100 us at most).  The child spins for a request only while the parent spins
  for its reply (:func:`cosim.fmi.isolation_child.serve`).  A process allowed on fewer
  than two cores never spins (:func:`make_spin_policy`).

A policy only reads what the waits tell it (:meth:`AdaptiveSpin.record`); it reads no
clock, so its state machine is deterministic (``tests/master/test_isolation.py``).
:func:`spin_until_changed` is the spin itself.
"""

from __future__ import annotations

import collections
import os
import time as _time

__all__ = ["ADAPTIVE", "HIT", "MISS", "PREEMPTED", "PREEMPTED_GAP", "NeverSpin",
           "FixedSpin", "AdaptiveSpin", "make_spin_policy", "spin_until_changed",
           "cores_available"]

#: The name of the default policy (``ProcessIsolated(..., spin="adaptive")``).
ADAPTIVE = "adaptive"
#: Outcomes of :func:`spin_until_changed`.
HIT, MISS, PREEMPTED = 1, 0, -1
#: Seconds between two readings of the clock in the spin loop (a fraction of a
#: microsecond apart while it runs) that mean the spinning process lost its core: on a
#: machine whose cores are taken spinning steals the time the other side needs, and
#: counts as a miss even if the answer was there when the process got its core back.
PREEMPTED_GAP = 2e-5


class NeverSpin:
    """Block at once, always (``spin=0``); the other side is always woken."""

    always_wake = True
    name = "never"

    def window(self) -> float:
        """Seconds to spin before the next wait blocks: 0."""
        return 0.0

    def record(self, spun: float, hit: bool, latency: float) -> None:
        """Nothing to learn."""


class FixedSpin:
    """Spin a fixed window, then block (``spin=seconds``).

    Parameters
    ----------
    seconds : float
        The window (> 0).
    """

    always_wake = False

    def __init__(self, seconds: float) -> None:
        self.seconds = float(seconds)
        self.name = f"fixed {seconds:g} s"

    def window(self) -> float:
        """Seconds to spin before the next wait blocks."""
        return self.seconds

    def record(self, spun: float, hit: bool, latency: float) -> None:
        """Nothing to learn."""


class AdaptiveSpin:
    """Spin while spinning pays (the default policy).

    Parameters
    ----------
    longest, shortest : float, optional
        Bounds of the spin window in seconds (100 us and 10 us).
    factor : float, optional
        The window is ``factor`` times the longest latency among the recent hits (4),
        at most the median latency of the recent waits that blocked.
    history : int, optional
        How many of the last spun waits are remembered (8).
    misses_to_back_off : int, optional
        Misses among them that stop spinning (2).
    first_pause, longest_pause : int, optional
        Waits without spinning after backing off (4), doubled after each probe that
        misses, up to ``longest_pause`` (512).

    Attributes
    ----------
    hits, misses, blocked : int
        Counts of the waits: spun and answered, spun then blocked, blocked without
        spinning.
    """

    always_wake = False
    name = ADAPTIVE

    def __init__(self, longest: float = 1e-4, shortest: float = 1e-5, factor: float = 4.0,
                 history: int = 8, misses_to_back_off: int = 2, first_pause: int = 4,
                 longest_pause: int = 512) -> None:
        if not 0 < shortest <= longest:
            raise ValueError(f"the spin window needs 0 < shortest <= longest "
                             f"(got {shortest!r}, {longest!r})")
        if not 1 <= misses_to_back_off <= history:
            raise ValueError(f"misses_to_back_off must be in [1, history = {history}] "
                             f"(got {misses_to_back_off!r})")
        if not 1 <= first_pause <= longest_pause:
            raise ValueError(f"the pause needs 1 <= first_pause <= longest_pause "
                             f"(got {first_pause!r}, {longest_pause!r})")
        self.longest, self.shortest, self.factor = float(longest), float(shortest), factor
        self.misses_to_back_off = misses_to_back_off
        self.first_pause, self.longest_pause = first_pause, longest_pause
        self._outcomes: collections.deque[bool] = collections.deque(maxlen=history)
        self._latencies: collections.deque[float] = collections.deque(maxlen=history)
        self._blocked_latencies: collections.deque[float] = collections.deque(maxlen=history)
        self._pause = first_pause      # the next back-off's length (waits)
        self._skip = 0                 # waits left to block without spinning
        self._probing = False          # the next spun wait is a probe after a pause
        self.hits = self.misses = self.blocked = 0

    @property
    def spinning(self) -> bool:
        """Whether the next wait spins."""
        return self._skip == 0

    def window(self) -> float:
        """Seconds to spin before the next wait blocks (0: block at once)."""
        if self._skip:
            return 0.0
        window = self.longest if not self._latencies else min(
            self.longest, self.factor * max(self._latencies))
        if self._blocked_latencies:   # no longer than blocking takes
            window = min(window, sorted(self._blocked_latencies)[
                len(self._blocked_latencies) // 2])
        return max(self.shortest, window)

    def record(self, spun: float, hit: bool, latency: float) -> None:
        """Learn from a wait.

        Parameters
        ----------
        spun : float
            The window the wait spun (what :meth:`window` returned; 0: it blocked).
        hit : bool
            Whether the answer came while spinning.
        latency : float
            Seconds from the start of the wait to the answer.
        """
        if not spun:
            self.blocked += 1
            self._blocked_latencies.append(latency)
            if self._skip:
                self._skip -= 1
                self._probing = self._skip == 0
            return
        if hit:
            self.hits += 1
            self._latencies.append(latency)
        else:
            self.misses += 1
        probe, self._probing = self._probing, False
        if probe:
            if hit:   # spinning pays again: remembered from here on
                self._outcomes.clear()
                self._outcomes.append(True)
            else:
                self._back_off(self._pause)
            return
        self._outcomes.append(hit)
        if self._outcomes.count(False) >= self.misses_to_back_off:
            self._back_off(self._pause)
        elif len(self._outcomes) == self._outcomes.maxlen and all(self._outcomes):
            self._pause = self.first_pause   # a whole history of hits: forgiven

    def _back_off(self, pause: int) -> None:
        self._skip = pause
        self._pause = min(2 * pause, self.longest_pause)
        self._outcomes.clear()
        self._latencies.clear()


def cores_available() -> int:
    """How many cores this process may run on (its affinity mask)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):   # pragma: no cover - not Linux
        return os.cpu_count() or 1


def make_spin_policy(spin):
    """The policy of a ``spin`` setting.

    Parameters
    ----------
    spin : None, "adaptive", or float
        ``None`` / ``"adaptive"``: :class:`AdaptiveSpin` (:class:`NeverSpin` on fewer
        than two cores); 0: :class:`NeverSpin`; seconds > 0: :class:`FixedSpin`.
    """
    if spin is None or spin == ADAPTIVE:
        return AdaptiveSpin() if cores_available() >= 2 else NeverSpin()
    return FixedSpin(spin) if spin > 0 else NeverSpin()


def spin_until_changed(control, word: int, old: int, seconds: float,
                       clock=_time.perf_counter, gap: float = PREEMPTED_GAP) -> int:
    """Watch ``control[word]`` for at most ``seconds`` while it equals ``old``.

    Parameters
    ----------
    control : memoryview
        The shared control words.
    word : int
        The index of the word watched.
    old : int
        Its value before.
    seconds : float
        The window.
    clock : callable, optional
        The clock (seconds).
    gap : float, optional
        Two readings of the clock further apart than this mean the process lost its
        core while it spun (:data:`PREEMPTED_GAP`).

    Returns
    -------
    int
        :data:`HIT` (the word changed while this process spun on its core),
        :data:`MISS` (the window passed) or :data:`PREEMPTED` (the process lost its
        core meanwhile: the word may have changed or not; the caller reads it).
    """
    if control[word] != old:
        return HIT
    last = clock()
    end = last + seconds
    while control[word] == old:
        now = clock()
        if now - last > gap:
            return PREEMPTED
        if now >= end:
            return MISS
        last = now
    return HIT if clock() - last <= gap else PREEMPTED
