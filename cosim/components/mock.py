"""A mock component for testing the master without any FMU.

:class:`MockComponent` computes ``y_k = a*u_k + b`` (elementwise; with no inputs,
``y = b``), either with direct feedthrough (outputs follow the inputs at the same
instant) or latched (``feedthrough=False``: ``step`` stores ``a*u + b`` and the
outputs show it from the next instant on, a unit delay).  It records every call in
:attr:`MockComponent.calls` so tests can assert the call sequence.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import cast

import numpy as np

from cosim.errors import ConfigError

from .component import Component

__all__ = ["MockComponent"]


class MockComponent(Component):
    """Configurable ``y = a*u + b`` component recording its calls.

    Parameters
    ----------
    name : str
        Component name.
    sample_period : float, optional
        Own period (``None``: every communication step).
    inputs, outputs : sequence of str
        Port names.  With inputs, there must be as many outputs as inputs.
    a, b : float
        Gain and offset.
    feedthrough : bool
        ``True``: outputs depend on the inputs at the same instant.
        ``False``: outputs are latched at ``step`` (unit delay).
    input_start : float
        Start value of every input.
    nan_at : float, optional
        From this time on (``t >= nan_at``) the outputs are NaN.

    Attributes
    ----------
    calls : list of tuple
        ``("setup", t0)``, ``("set_inputs", (u...))``, ``("evaluate",)``,
        ``("step", t, h)``, ``("terminate",)`` in call order.
    """

    def __init__(self, name: str, *, sample_period: float | None = None,
                 inputs: Sequence[str] = ("u",), outputs: Sequence[str] = ("y",),
                 a: float = 1.0, b: float = 0.0, feedthrough: bool = True,
                 input_start: float = 0.0, nan_at: float | None = None) -> None:
        self.name = name
        self.sample_period = sample_period
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        if self.input_names and len(self.input_names) != len(self.output_names):
            raise ConfigError("a mock with inputs needs as many outputs as inputs",
                              key=f"{name}.outputs", value=list(outputs))
        self.a = float(a)
        self.b = float(b)
        self.feedthrough = bool(feedthrough)
        self.input_start = {n: float(input_start) for n in self.input_names}
        self.direct_feedthrough = (
            {o: frozenset([i]) for o, i in zip(self.output_names, self.input_names, strict=False)}
            if self.feedthrough else {})
        self.nan_at = nan_at
        self.calls: list[tuple] = []
        self._u = np.full(len(self.input_names), float(input_start))
        self._latched = self._f(self._u)
        self._t = 0.0

    def _f(self, u: np.ndarray) -> np.ndarray:
        if not self.input_names:
            return np.full(len(self.output_names), self.b)
        return self.a * u + self.b

    def setup(self, start_time: float) -> None:
        self.calls.append(("setup", start_time))
        self._t = start_time

    def set_inputs(self, values: np.ndarray) -> None:
        self.calls.append(("set_inputs", tuple(float(v) for v in values)))
        self._u = np.array(values, dtype=float)

    def evaluate(self) -> np.ndarray:
        self.calls.append(("evaluate",))
        y = self._f(self._u) if self.feedthrough else self._latched.copy()
        if self.nan_at is not None and self._t >= self.nan_at - 1e-12 * max(1.0, abs(self.nan_at)):
            y[:] = math.nan
        return y

    def step(self, time: float, step_size: float) -> None:
        self.calls.append(("step", time, step_size))
        self._latched = self._f(self._u)
        self._t = time + step_size

    def terminate(self) -> None:
        self.calls.append(("terminate",))

    def get_state(self) -> object:
        return (self._u.copy(), self._latched.copy(), self._t)

    def set_state(self, state: object) -> None:
        u, latched, t = cast(tuple[np.ndarray, np.ndarray, float], state)  # get_state's
        self._u, self._latched, self._t = u.copy(), latched.copy(), t
