"""A Python component called by the compiled loop through a C callback.

Every component without a native interface or a kernel the engine uses
(:class:`cosim.components.component.Component`) is run by the master's engine
(:mod:`cosim.master.compiled`) through :class:`Callback`: one
ctypes function of the kernel's C signature
(:func:`cosim.components.kernel.kernel_signature`) that calls the component's own
Python methods, at the instants the Python loop calls them and with the same values:

- :data:`SET_INPUTS`: the inputs (laid out as ``input_names``) copied into the run
  state's input vector of the component, which ``set_inputs`` receives (the same array
  object the Python loop hands it);
- :data:`~cosim.components.kernel.OUTPUTS`: ``evaluate_into(outputs)`` where the
  component offers it, else ``outputs[:] = evaluate()``;
- :data:`~cosim.components.kernel.ADVANCE`: ``step(t, h)``;
- :data:`TIME`: ``set_time(t)``, at the start of each point where the component is
  due, where it offers ``set_time`` (:func:`~cosim.components.component.offers`).

The compiled loop stops where Python is involved anyway, so the component sees exactly
the calls of the Python loop; what it raises is kept (:attr:`Callback.error`) and the
callback returns :data:`FAILED`, upon which the compiled loop stops and the master
raises the failure the Python loop raises for it (the same
:func:`cosim.master.loop.component_failure`).  ctypes takes the GIL for each call: the
compiled stretch itself runs without it.
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from cosim.components.component import Component
from cosim.components.kernel import ADVANCE, OUTPUTS

__all__ = ["Callback", "SET_INPUTS", "TIME", "FAILED", "C_KERNEL"]

#: ``action`` of a callback: ``set_inputs`` with the inputs.
SET_INPUTS = 2
#: ``action`` of a callback: ``set_time(t)`` (where the component offers it).
TIME = 3
#: What a callback returns when the component raised (above an FMU's Warning status).
FAILED = 3

_P = ctypes.c_void_p
#: The kernel's C signature as a ctypes function type (the ``double *`` arguments as
#: ``void *``: the callback receives addresses, and views them through :func:`_view`).
C_KERNEL = ctypes.CFUNCTYPE(ctypes.c_int32, _P, ctypes.c_int64, _P, ctypes.c_int64, _P,
                            ctypes.c_int64, ctypes.c_double, ctypes.c_double, ctypes.c_int32)

#: The arrays :func:`_view` made, by (address, length).
_VIEWS: dict[tuple[int, int], np.ndarray] = {}


def _view(address: int, n: int) -> np.ndarray:
    """The ``n`` doubles at ``address`` as an array (made once per address and length:
    the compiled loop passes the same slots of its vectors at every call)."""
    view = _VIEWS.get((address, n))
    if view is None:
        if len(_VIEWS) > 4096:
            _VIEWS.clear()
        view = _VIEWS[address, n] = np.ctypeslib.as_array(
            (ctypes.c_double * n).from_address(address))
    return view


class Callback:
    """The C callback of one component (see the module docstring).

    Parameters
    ----------
    component : Component
        The component.
    inputs : numpy.ndarray
        The run state's input vector of the component (``set_inputs`` receives it).

    Attributes
    ----------
    error : BaseException or None
        What the component raised in the last failing call.
    address : int
        The C address of the callback.
    """

    def __init__(self, component: Component, inputs: np.ndarray) -> None:
        self.component = component
        self.error: BaseException | None = None
        n_in, n_out = len(component.input_names), len(component.output_names)
        set_inputs, evaluate, step = component.set_inputs, component.evaluate, component.step
        set_time = component.set_time
        into = (component.evaluate_into if type(component).evaluate_into
                is not Component.evaluate_into else None)

        def call(data: Any, n_data: int, u: Any, n_u: int, y: Any, n_y: int, t: float,
                 h: float, action: int) -> int:
            try:
                if action == ADVANCE:
                    step(t, h)
                elif action == OUTPUTS:
                    if n_out:
                        out = _view(y, n_out)
                        if into is not None:
                            into(out)
                        else:
                            out[:] = evaluate()
                    else:
                        evaluate()
                elif action == SET_INPUTS:
                    inputs[:] = _view(u, n_in)
                    set_inputs(inputs)
                elif action == TIME:
                    set_time(t)
                return 0
            except BaseException as exc:  # noqa: BLE001 - raised by the master, after the stretch
                self.error = exc
                return FAILED

        #: the Python function ctypes calls (names the callback in ``sys.unraisablehook``)
        self.function = call
        self._function = C_KERNEL(call)   # kept alive with the callback
        address = ctypes.cast(self._function, ctypes.c_void_p).value
        assert address is not None
        self.address: int = address

    def take_error(self) -> BaseException:
        """The component's exception of the failing call (and forget it).

        Returns
        -------
        BaseException
        """
        error, self.error = self.error, None
        assert error is not None, "the callback did not fail"
        return error
