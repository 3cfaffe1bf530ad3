"""The one TOML mistake :mod:`tomllib` reports with a bare ``ValueError``: an integer
literal longer than Python converts (4300 digits, ``sys.get_int_max_str_digits``)."""

from __future__ import annotations

import re
import sys

__all__ = ["integer_too_long"]


def integer_too_long(exc: ValueError) -> str:
    """The one-line reason for a ``ValueError`` raised by :func:`tomllib.loads`.

    Parameters
    ----------
    exc : ValueError
        What :mod:`tomllib` raised (it raises ``TOMLDecodeError`` for syntax errors and a
        plain ``ValueError`` for an integer literal too long to convert).

    Returns
    -------
    str
        E.g. ``"an integer of 4400 digits: at most 4300 digits are accepted (write a
        float, e.g. 1e4399)"``.
    """
    limit = sys.get_int_max_str_digits() or 4300
    m = re.search(r"value has (\d+) digits", str(exc))
    if not m:
        return f"a value TOML cannot convert ({exc})"
    n = int(m.group(1))
    return (f"an integer of {n} digits: at most {limit} digits are accepted (write a float, "
            f"e.g. 1e{n - 1})")
