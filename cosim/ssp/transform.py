"""The linear transformation of an SSP connection, as a component of a scenario.

An SSP connection may carry ``<ssc:LinearTransformation factor offset>`` (and a unit
conversion, itself linear between units of the same dimension): the destination
receives ``factor * y + offset``.  A scenario's connections have no such key, so the
importer (:mod:`cosim.ssp.read`) puts this component between the two ends:
``src.y -> T.u``, ``T.y -> dst.u``, with ``y = factor * u + offset`` depending directly
on ``u``.  Under Gauss-Seidel (the default ordering) it is evaluated in the same
exchange as its source, so the destination sees ``factor * y(t_n) + offset`` at
``t_n`` exactly as if the connection itself scaled the value.  The exporter
(:mod:`cosim.scenario.ssp_export`) folds it back into the connection.
"""

from __future__ import annotations

import importlib
import math
import warnings
from typing import Any

import numpy as np

from cosim.components.component import Component
from cosim.components.kernel import CompiledKernel, numba_enabled, overrides_any
from cosim.errors import ConfigError

__all__ = ["LinearTransformation", "REFERENCE"]

#: The ``class`` of the component in a scenario.
REFERENCE = "cosim.ssp.transform:LinearTransformation"


class LinearTransformation(Component):
    """``y = factor * u + offset``: the transformation of one SSP connection.

    Parameters
    ----------
    name : str
        The component's name.
    sample_period : float, optional
        Ignored unless given (the transformation has no state); default: every step.
    factor : float
        The gain (``ssc:LinearTransformation/@factor``, times the unit conversion's).
    offset : float
        The offset, in the destination's unit.
    """

    input_names = ("u",)
    output_names = ("y",)
    input_start = {"u": 0.0}
    direct_feedthrough = {"y": frozenset({"u"})}

    def __init__(self, name: str, *, sample_period: float | None = None,
                 factor: float = 1.0, offset: float = 0.0) -> None:
        self.name = name
        self.sample_period = sample_period
        for key, value in (("factor", factor), ("offset", offset)):
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise ConfigError("expected a finite number", key=f"{name}.{key}", value=value)
        self.factor = float(factor)
        self.offset = float(offset)
        self._u = 0.0

    def setup(self, start_time: float) -> None:
        """Nothing to set up (no state)."""
        self._u = 0.0

    def set_inputs(self, values: np.ndarray) -> None:
        """Take ``u``."""
        self._u = float(values[0])

    def evaluate(self) -> np.ndarray:
        """``[factor * u + offset]``."""
        return np.array([self.factor * self._u + self.offset])

    def step(self, time: float, step_size: float) -> None:
        """Nothing to advance (no state)."""

    def compiled_kernel(self) -> CompiledKernel | None:
        """The transformation as one compiled function (:mod:`cosim.ssp.transform_kernel`),
        for the master's compiled loop: the same operations as :meth:`evaluate`.

        Returns
        -------
        cosim.components.kernel.CompiledKernel or None
            ``None`` when numba is not installed, ``COSIM_NUMBA=0``, compiling fails, or
            a subclass overrides :meth:`evaluate`, :meth:`set_inputs` or :meth:`step`.
        """
        if overrides_any(self, LinearTransformation, ("evaluate", "evaluate_into",
                                                      "set_inputs", "step")):
            return None
        if not numba_enabled():
            return None
        function = _kernel_function()
        if function is None:
            return None
        return CompiledKernel(function, np.array([self.factor, self.offset, self._u]),
                              self._store)

    def _store(self, data: np.ndarray) -> None:
        self._u = float(data[2])

    def get_state(self) -> object:
        """The input last set (the only state)."""
        return self._u

    def set_state(self, state: object) -> None:
        """Restore :meth:`get_state`'s value."""
        self._u = float(state)  # type: ignore[arg-type]  # a float from get_state


_FUNCTION: list[Any] = []


def _kernel_function() -> Any:
    """The compiled kernel (compiled or loaded from numba's cache at the first call)."""
    if not _FUNCTION:
        try:
            function = importlib.import_module(f"{__package__}.transform_kernel").transform_kernel
        except Exception as exc:  # noqa: BLE001 - any numba failure means: use Python
            warnings.warn(f"numba could not compile the linear transformation's kernel "
                          f"({exc}); it runs its Python methods", RuntimeWarning,
                          stacklevel=3)
            function = None
        _FUNCTION.append(function)
    return _FUNCTION[0]
