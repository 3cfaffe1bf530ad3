"""Point runners: the Python functions a sweep file may name as ``runner``.

A sweep file comes from someone; ``runner = "module:function"`` must not be able to
call any function of any module (``"subprocess:run"`` would run a program with the
point's overrides as arguments).  Only functions declared with :func:`point_runner`
are accepted::

    from cosim.study import point_runner

    @point_runner
    def my_loop(overrides: dict):
        ...                # returns a structured array or a RunOutcome
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["point_runner", "is_point_runner"]

_MARK = "__cosim_point_runner__"


def point_runner(fn: Callable) -> Callable:
    """Declare ``fn(overrides: dict)`` a point runner that sweep files may name.

    Parameters
    ----------
    fn : callable
        The point function.

    Returns
    -------
    callable
        ``fn`` itself, marked.
    """
    setattr(fn, _MARK, True)
    return fn


def is_point_runner(fn: object) -> bool:
    """Was ``fn`` declared with :func:`point_runner`?

    Parameters
    ----------
    fn : object

    Returns
    -------
    bool
    """
    return callable(fn) and getattr(fn, _MARK, False) is True
