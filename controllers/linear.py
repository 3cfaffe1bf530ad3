"""A linear discrete controller in state-space form, ``xc+ = A xc + B y``,
``u = C xc + D y`` (the controller of the exact cost of :mod:`cosim.analysis`).

In a scenario::

    [components.ctrl]
    class = "controllers.linear:LinearController"
    sample_period = 0.1
    parameters = { D = [[-1.5, -0.8]] }      # a static gain u = -K y; A, B, C: a state

Ports: inputs ``y`` (one measurement) or ``y1 .. yp``, outputs ``u`` (one) or
``u1 .. um``; the state starts at zero.  The output at ``t_k`` depends on the inputs at
``t_k`` only when ``D`` is not zero (direct feedthrough).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.components.controller_base import Parameter, SampledController
from cosim.errors import ConfigError

__all__ = ["LinearController", "port_names"]


def _is_matrix(value: Any) -> bool:
    return (isinstance(value, list) and all(isinstance(r, list) for r in value)
            and len({len(r) for r in value}) <= 1
            and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                    and np.isfinite(v) for r in value for v in r))


_MATRIX = "a matrix: a list of rows of finite numbers"


def port_names(prefix: str, count: int) -> tuple[str, ...]:
    """``(prefix,)`` for one port, else ``prefix1 .. prefixN``.

    Parameters
    ----------
    prefix : str
    count : int

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> port_names("u", 1), port_names("y", 2)
    (('u',), ('y1', 'y2'))
    """
    return (prefix,) if count == 1 else tuple(f"{prefix}{i + 1}" for i in range(count))


class LinearController(SampledController):
    """``xc_{k+1} = A xc_k + B y_k``, ``u_k = C xc_k + D y_k`` (state zero at the start).

    Parameters (``A``, ``B``, ``C``, ``D``: lists of rows) are given in the scenario; an
    empty ``A`` (the default) is a static gain ``u = D y``.
    """

    PARAMETERS = {
        "A": Parameter([], list, "state matrix (nc x nc)", _is_matrix, _MATRIX),
        "B": Parameter([], list, "input matrix (nc x p)", _is_matrix, _MATRIX),
        "C": Parameter([], list, "output matrix (m x nc)", _is_matrix, _MATRIX),
        "D": Parameter([[0.0]], list, "feedthrough matrix (m x p)", _is_matrix, _MATRIX),
    }

    def _configure(self) -> None:
        D = np.array(self.params["D"], dtype=float)
        if D.ndim != 2 or D.size == 0:
            raise ConfigError("parameter 'D' must be a non-empty m x p matrix",
                              key=f"components.{self.name}.parameters.D", value=self.params["D"])
        m, p = D.shape
        nc = len(self.params["A"])
        shapes = {"A": (nc, nc), "B": (nc, p), "C": (m, nc)}
        mats = {}
        for key, shape in shapes.items():
            raw = self.params[key]
            arr = np.array(raw, dtype=float).reshape(shape) if nc == 0 and not raw else \
                np.array(raw, dtype=float)
            if arr.shape != shape:
                raise ConfigError(
                    f"parameter {key!r} must be {shape[0]} x {shape[1]} (nc = {nc} states "
                    f"from A, {p} inputs and {m} outputs from D), got shape {arr.shape}",
                    key=f"components.{self.name}.parameters.{key}", value=raw)
            mats[key] = arr
        self._A, self._B, self._C, self._D = mats["A"], mats["B"], mats["C"], D
        self.input_names = port_names("y", p)
        self.output_names = port_names("u", m)
        self.input_start = {}
        deps = frozenset(self.input_names) if np.any(D != 0) else frozenset()
        self.direct_feedthrough = {name: deps for name in self.output_names}

    def _reset(self, start_time: float) -> None:
        self._state = {"xc": np.zeros(self._A.shape[0])}

    def _outputs(self, inputs: np.ndarray) -> np.ndarray:
        return self._C @ self._state["xc"] + self._D @ inputs

    def _advance(self, inputs: np.ndarray, time: float, step_size: float) -> None:
        self._state["xc"] = self._A @ self._state["xc"] + self._B @ inputs
