"""The compiled form of a component: one C-callable function over flat float arrays.

A Python component (a controller) may offer, besides its Python methods, a *kernel*:
the same computation as one compiled function that the master's compiled loop
(:mod:`cosim.master.compiled`) calls at C speed, with no Python in between.  The kernel
is optional: a component without one, or any component when numba is not installed or
``COSIM_NUMBA=0``, runs through its Python methods, unchanged.

The protocol
------------
:meth:`cosim.components.component.Component.compiled_kernel` returns ``None`` (the default) or a
:class:`CompiledKernel`.  The master asks for it after :meth:`~Component.setup`, i.e.
with the component's state at the start of the run, and again each time the compiled
loop resumes after Python code may have changed the component (at the start of every
:meth:`~cosim.master.Master.advance`, after a rollback, after a point run in Python):
its ``data`` packs the component's state as it is at that moment (the function may be
the same object every time; returning ``None`` then makes the rest of that advance run
the Python loop).  Its :attr:`~CompiledKernel.function`
is a numba ``cfunc`` of the signature :func:`kernel_signature`::

    int32 kernel(float64 *data, int64 n_data,
                 float64 *inputs, int64 n_inputs,
                 float64 *outputs, int64 n_outputs,
                 float64 t, float64 h, int32 action)

- ``data``: the component's constants and state packed in one array
  (:attr:`CompiledKernel.data`, laid out as the component chooses); the kernel changes
  it in place.
- ``inputs``: the inputs at ``t`` (ordered as ``input_names``), read only.
- ``action`` :data:`OUTPUTS` (``h`` unused): write the outputs at ``t`` for these inputs
  and the committed state into ``outputs`` (what ``set_inputs(inputs); evaluate()``
  gives).  It may cache in ``data`` what :data:`ADVANCE` needs, but must not commit
  state: the master may call it several times with other inputs before advancing.
- ``action`` :data:`ADVANCE`: commit, advancing the state over ``[t, t + h]`` with
  the inputs held (what ``set_inputs(inputs); step(t, h)`` does).
- Returns ``0``, or a nonzero error code.  From :data:`OUTPUTS`, the compiled loop
  then runs that point in Python (so the component's own ``evaluate`` raises what it
  raises; the kernel has committed nothing).  From :data:`ADVANCE`,
  :attr:`CompiledKernel.describe_error` turns the code into the failure: a message
  (raised as a :class:`KernelError`) or the exception the Python ``step`` would raise
  (raised as it is); the master reports it as a failed ``step`` of the component, as
  the Python path does.

:attr:`CompiledKernel.store` writes ``data`` back into the component's Python state:
the master calls it whenever Python code looks at the component again (at the end of
a stretch of compiled points, before a snapshot, on a failure), so that ``get_state``,
``evaluate`` and the results see what the kernel computed.

Results: a kernel computes what the Python methods compute, with the same floating
point operations in the same order where it can (numba without ``fastmath`` neither
reassociates nor fuses), so that the compiled and the Python paths agree bit for bit;
where they cannot (numpy's BLAS sums in its own order), the component states the
tolerance, and its tests check it.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["OUTPUTS", "ADVANCE", "CompiledKernel", "numba_enabled", "kernel_signature",
           "KernelError", "compile_function", "compile_kernel", "overrides_any"]

#: ``action`` of a kernel call: write the outputs.
OUTPUTS = 0
#: ``action`` of a kernel call: advance the state over ``[t, t + h]``.
ADVANCE = 1


def numba_enabled() -> bool:
    """Whether compiled paths may be used: numba importable and ``COSIM_NUMBA`` not
    ``0`` / ``false`` / ``no`` / ``off``.

    Returns
    -------
    bool
    """
    if os.environ.get("COSIM_NUMBA", "").strip().lower() in ("0", "false", "no", "off"):
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def kernel_signature() -> Any:
    """The numba signature of a kernel (imports numba).

    Returns
    -------
    numba.core.typing.templates.Signature
        ``int32(float64*, int64, float64*, int64, float64*, int64, float64, float64,
        int32)``.
    """
    from numba import types

    p = types.CPointer(types.float64)
    return types.int32(p, types.int64, p, types.int64, p, types.int64,
                       types.float64, types.float64, types.int32)


def compile_function(py_func: Callable) -> Any:
    """``numba.njit(cache=True)(py_func)``, compiled in memory where no cache folder is
    writable (imports numba).

    Parameters
    ----------
    py_func : callable
        A function numba compiles in nopython mode (module-level, so that numba can cache
        it: a closure's cache key changes with every process).

    Returns
    -------
    numba.core.registry.CPUDispatcher
        Compiled at its first call.

    Notes
    -----
    numba caches a function by its own source file: a cached caller does not notice that
    a function it calls, defined in another file, has changed.  Keep the functions of
    one kernel in one file, or clear ``__pycache__/*.nbi`` after editing a callee's file.
    """
    import numba

    try:
        return numba.njit(cache=True)(py_func)
    except RuntimeError:  # no writable cache location: compile in memory
        return numba.njit(py_func)


def compile_kernel(py_func: Callable) -> Any:
    """``numba.cfunc(kernel_signature(), cache=True)(py_func)``: a kernel, compiled now
    (in memory where no cache folder is writable; imports numba).

    Parameters
    ----------
    py_func : callable
        ``kernel(data, n_data, inputs, n_inputs, outputs, n_outputs, t, h, action)`` on
        pointers (:func:`kernel_signature`), usually ``numba.carray(data, n_data)`` etc.
        handed to a :func:`compile_function` that works on arrays; module-level (see
        :func:`compile_function`).

    Returns
    -------
    numba.core.ccallback.CFunc
        The kernel; its ``address`` is the C function pointer.
    """
    import numba

    try:
        return numba.cfunc(kernel_signature(), cache=True)(py_func)
    except RuntimeError:  # no writable cache location: compile in memory
        return numba.cfunc(kernel_signature())(py_func)


class KernelError(Exception):
    """A kernel returned a nonzero code (raised by the compiled loop's caller)."""


def _code_only(code: int) -> str:
    """The default message of a nonzero return code: the code."""
    return f"the compiled kernel returned error code {code}"


@dataclass
class CompiledKernel:
    """A component's compiled form (see the module's docstring).

    Attributes
    ----------
    function : object
        A numba ``cfunc`` of :func:`kernel_signature` (its ``address`` is called).
    data : numpy.ndarray
        The packed constants and state (C-contiguous float64), changed in place by the
        kernel.
    store : callable
        ``store(data)`` writes the packed state back into the component.
    describe_error : callable
        ``describe_error(code) -> str or Exception``: the message of a nonzero return
        code of :data:`ADVANCE`, or the exception to raise for it.
    """

    function: Any
    data: np.ndarray
    store: Callable[[np.ndarray], None]
    describe_error: Callable[[int], str | Exception] = field(default=_code_only)

    def __post_init__(self) -> None:
        self.data = np.ascontiguousarray(self.data, dtype=np.float64)

    @property
    def address(self) -> int:
        """The C address of :attr:`function`.

        Returns
        -------
        int
        """
        return int(self.function.address)


def overrides_any(obj: Any, reference: type, names: tuple[str, ...]) -> bool:
    """Whether the class of ``obj``, or ``obj`` itself, replaces one of the methods
    ``names`` of ``reference`` (a kernel restating those methods then does not apply).

    Parameters
    ----------
    obj : object
        A component.
    reference : type
        The class whose methods the kernel restates.
    names : tuple of str
        Those methods.

    Returns
    -------
    bool
    """
    cls, own = type(obj), vars(obj)
    return any(getattr(cls, n) is not getattr(reference, n) or n in own for n in names)
