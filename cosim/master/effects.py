"""Sampled-data effects on connections.

A connection ``src.y -> dst.u`` may carry, applied in this fixed order:

1. **delay** of a whole number ``d`` of communication steps: ``dst.u(t_n) =
   src.y(t_{n-d})``.  Before the first delayed sample arrives (``n < d``) the
   destination receives the start value of its input.  A delayed connection is not
   a same-instant dependency, so it also breaks algebraic loops.
2. **noise**: additive Gaussian noise of standard deviation ``noise_std``, one draw
   per communication point from ``numpy.random.default_rng(noise_seed)``; the
   sequence only depends on the seed and the step index, so runs are deterministic.
3. **quantization** to the nearest multiple of ``quantization`` (ties to even).
4. **saturation** to ``[lo, hi]``.
5. **rounding to an integer** (ties to even), on a connection with ``convert = "round"``
   into an integer or Boolean input (:mod:`cosim.master.conversions`).

The computation delay of a sampled component (``computation_delay = N`` samples:
``u_k`` computed from ``y(t_k)`` applied from ``t_{k+N}``) is a component option
handled by the master (:mod:`cosim.master`), not a connection effect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.validation import Boolean, Bounds, Integer, Number, check_fields

__all__ = ["EffectConfig", "EffectChain"]


@dataclass(frozen=True)
class EffectConfig:
    """Effects of one connection (all off by default).

    Attributes
    ----------
    delay_steps : int
        Transport delay in whole communication steps.
    noise_std : float
        Standard deviation of additive Gaussian noise (0: none).
    noise_seed : int
        Seed of the noise generator.
    quantization : float or None
        Quantization step (``None``: none).
    saturation : tuple of float or None
        ``(lo, hi)`` bounds (``None``: none).
    to_integer : bool
        Round to the nearest integer (ties to even) after the other effects: a
        connection with ``convert = "round"`` into an integer or Boolean input.
    """

    delay_steps: int = 0
    noise_std: float = 0.0
    noise_seed: int = 0
    quantization: float | None = None
    saturation: tuple[float, float] | None = None
    to_integer: bool = False

    def __post_init__(self) -> None:
        check_fields(self, FIELDS, "EffectConfig")

    @property
    def active(self) -> bool:
        """True if the connection changes the signal at all."""
        return (self.delay_steps > 0 or self.noise_std > 0.0 or self.quantization is not None
                or self.saturation is not None or self.to_integer)


#: The fields of :class:`EffectConfig` (a scenario's connection tables check theirs,
#: of the same names, against these).
FIELDS = {"delay_steps": Integer(minimum=0), "noise_std": Number(minimum=0.0),
          "noise_seed": Integer(minimum=0), "quantization": Number(positive=True, optional=True),
          "saturation": Bounds(optional=True), "to_integer": Boolean()}


class EffectChain:
    """Runtime state of the effects of one connection.

    Parameters
    ----------
    config : EffectConfig
        The effects.
    initial : float
        Value delivered before the first delayed sample arrives.
    """

    def __init__(self, config: EffectConfig, initial: float) -> None:
        self.config = config
        self.initial = float(initial)
        self.reset()

    def reset(self) -> None:
        """Restore the state at the start of a run."""
        d = self.config.delay_steps
        self._buffer = np.full(d, self.initial) if d else None
        self._rng = np.random.default_rng(self.config.noise_seed) if self.config.noise_std else None
        self._noise_n = -1
        self._noise = 0.0

    @property
    def rng(self) -> np.random.Generator | None:
        """The noise generator (``None`` without noise): the compiled loop draws a
        stretch's values from it ahead (:mod:`cosim.master.compiled`)."""
        return self._rng

    def value(self, n: int, raw: float) -> float:
        """Value delivered at communication point ``n`` for the current source value ``raw``.

        May be called several times at one point (loop iterations); it does not
        change the delay line (see :meth:`commit`).
        """
        c = self.config
        x = raw if self._buffer is None else float(self._buffer[n % c.delay_steps])
        if self._rng is not None:
            if n != self._noise_n:
                self._noise = float(self._rng.standard_normal()) * c.noise_std
                self._noise_n = n
            x = x + self._noise
        if c.quantization is not None:
            x = c.quantization * float(np.round(x / c.quantization))
        if c.saturation is not None:
            lo, hi = c.saturation
            x = min(max(x, lo), hi)
        if c.to_integer:
            x = float(np.round(x))
        return x

    def get_state(self) -> tuple[Any, ...]:
        """The runtime state (delay line, noise generator, current draw), for rollback."""
        return (None if self._buffer is None else self._buffer.copy(),
                None if self._rng is None else self._rng.bit_generator.state,
                self._noise_n, self._noise)

    def set_state(self, state: tuple[Any, ...]) -> None:
        """Restore a state returned by :meth:`get_state`."""
        buffer, rng, self._noise_n, self._noise = state
        if buffer is not None:
            assert self._buffer is not None  # saved from this chain: it has a delay line
            self._buffer[:] = buffer
        if rng is not None:
            assert self._rng is not None  # saved from this chain: it has noise
            self._rng.bit_generator.state = rng

    def commit(self, n: int, raw: float) -> None:
        """Store the final source value of point ``n`` in the delay line."""
        if self._buffer is not None:
            self._buffer[n % self.config.delay_steps] = raw
