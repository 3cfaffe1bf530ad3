"""One logger callback for the FMI 1.0 and 2.0 FMUs of the process, routed per FMU.

fmpy's logger proxy (``fmpy.logging.addLoggerProxy``, a C function that formats the
printf-style message of an FMU with its variadic arguments, which ctypes cannot pass to
Python) keeps a single C-level target for every callback structure it is given: the
logger of the structure registered last.  Registering a logger per FMU therefore sent
every FMU's messages to the FMU set up last (an FMU's own error missing from its
``StepFailed``), and to freed memory once that component was gone.

Here one logger, alive for the whole process, is the proxy's target; it routes each
message by its first argument, the FMI 2.0 ``componentEnvironment`` (a key per
component, set in its callback structure) or the FMI 1.0 instance pointer, else by the
instance name, to the component's log function (held weakly).  A message of no
registered FMU (fmpy's own default callbacks, e.g. ``fmpy.simulate_fmu``) is printed as
fmpy prints it.
"""

from __future__ import annotations

import ctypes
import itertools
import threading
import weakref
from collections.abc import Callable
from typing import Any

__all__ = ["register", "alias", "unregister", "callbacks1", "callbacks2"]

_LABELS = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
_lock = threading.Lock()
_keys = itertools.count(1)
_targets: dict[int, weakref.WeakMethod] = {}   # key or FMI 1.0 instance pointer -> log
_names: dict[bytes, int] = {}                  # instance name -> key (the latest)


def _dispatch(first: int | None, instance: bytes | None, status: int,
              category: bytes | None, message: bytes | None) -> None:
    with _lock:
        ref = _targets.get(first or 0)
        if ref is None and instance is not None and instance in _names:
            ref = _targets.get(_names[instance])
    log = ref() if ref is not None else None
    if log is not None:
        log(status, category, message)
        return
    label = _LABELS[status] if 0 <= status < len(_LABELS) else str(status)
    print(f"[{label}] {(message or b'').decode('utf-8', 'replace')}")


_LOGGER_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                                ctypes.c_char_p, ctypes.c_char_p)
#: the proxy's one target, for the life of the process
_DISPATCH = _LOGGER_TYPE(_dispatch)


def register(name: str, log: Callable[[int, bytes | None, bytes | None], None]) -> int:
    """Route the messages of a component's FMU to ``log(status, category, message)``.

    Parameters
    ----------
    name : str
        The FMU's instance name (messages carrying no known key are routed by it).
    log : bound method
        Receives the messages; held weakly.

    Returns
    -------
    int
        The key: the FMI 2.0 ``componentEnvironment`` of :func:`callbacks2`.
    """
    key = next(_keys)
    with _lock:
        for k in [k for k, ref in _targets.items() if ref() is None]:  # never terminated
            del _targets[k]
        for n in [n for n, k in _names.items() if k not in _targets]:
            del _names[n]
        _targets[key] = weakref.WeakMethod(log)
        _names[name.encode("utf-8")] = key
    return key


def alias(key: int, instance: Any) -> None:
    """Route the messages that carry the FMI 1.0 instance pointer ``instance`` (the
    first argument of an FMI 1.0 logger) as those of ``key``.

    Parameters
    ----------
    key : int
        What :func:`register` returned.
    instance : int or ctypes.c_void_p
        The instance.
    """
    pointer = getattr(instance, "value", instance) or 0
    with _lock:
        if key in _targets and pointer:
            _targets[pointer] = _targets[key]


def unregister(key: int, instance: Any = None) -> None:
    """Stop routing to a component (after its FMU instance is freed).

    Parameters
    ----------
    key : int
        What :func:`register` returned.
    instance : int or ctypes.c_void_p, optional
        Its FMI 1.0 instance pointer given to :func:`alias`.
    """
    pointer = getattr(instance, "value", instance) or 0
    with _lock:
        _targets.pop(key, None)
        if pointer:
            _targets.pop(pointer, None)
        for name in [n for n, k in _names.items() if k == key]:
            del _names[name]


def _proxied(cb) -> None:
    """Give ``cb`` fmpy's formatting proxy (its target: the dispatcher)."""
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # noqa: BLE001 - without the proxy, messages are unformatted
        pass


def callbacks2(key: int):
    """The ``fmi2CallbackFunctions`` of an FMI 2.0 instantiation routed to ``key``.

    Parameters
    ----------
    key : int
        What :func:`register` returned (the ``componentEnvironment``).

    Returns
    -------
    fmpy.fmi2.fmi2CallbackFunctions
    """
    from fmpy.fmi1 import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    cb = fmi2CallbackFunctions()
    cb.logger = ctypes.cast(_DISPATCH, fmi2CallbackLoggerTYPE)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb.componentEnvironment = key
    _proxied(cb)
    return cb


def callbacks1():
    """The ``fmi1CallbackFunctions`` of an FMI 1.0 instantiation (routed by the instance
    pointer once :func:`alias` names it, by the instance name before).

    Returns
    -------
    fmpy.fmi1.fmi1CallbackFunctions
    """
    from fmpy.fmi1 import (
        calloc,
        fmi1CallbackAllocateMemoryTYPE,
        fmi1CallbackFreeMemoryTYPE,
        fmi1CallbackFunctions,
        fmi1CallbackLoggerTYPE,
        free,
    )

    cb = fmi1CallbackFunctions()
    cb.logger = ctypes.cast(_DISPATCH, fmi1CallbackLoggerTYPE)
    cb.allocateMemory = fmi1CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi1CallbackFreeMemoryTYPE(free)
    cb.stepFinished = None
    _proxied(cb)
    return cb
