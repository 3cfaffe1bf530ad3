"""String and Binary signals carried beside the numeric ones.

The master exchanges float64 vectors.  A String or Binary port carries, in its slot, the
*code* of its value: a whole number naming the value in this process's table of texts
(:data:`TEXTS`).  A value is entered once (the same text always has the same code), so
hold, delays, ``break_loop`` and Jacobi carry texts as they carry numbers, and two
codes are equal exactly when the texts are.  Codes are private to the process: they are
turned back into text when a result is made (``RunResult.data``: Python ``str`` for a
String, ``bytes`` for a Binary) and written (the CSV: the text, quoted; a Binary as
hexadecimal digits).
"""

from __future__ import annotations

import threading

__all__ = ["TEXT_TYPES", "TextTable", "TEXTS", "csv_field"]

#: The FMI types carried as texts
TEXT_TYPES = ("String", "Binary")


class TextTable:
    """Codes of texts: ``code(value)`` enters a ``str`` (String) or ``bytes`` (Binary)
    value and returns its code; ``value(code)`` gives it back."""

    def __init__(self) -> None:
        self._codes: dict[tuple[type, str | bytes], float] = {}
        self._values: list[str | bytes] = []
        self._lock = threading.Lock()

    def code(self, value: str | bytes) -> float:
        """The code of ``value`` (entered if new).

        Parameters
        ----------
        value : str or bytes
            A String or a Binary value.

        Returns
        -------
        float
            A whole number >= 0.
        """
        key = (type(value), value)
        c = self._codes.get(key)
        if c is None:
            with self._lock:
                c = self._codes.get(key)
                if c is None:
                    c = float(len(self._values))
                    self._values.append(value)
                    self._codes[key] = c
        return c

    def value(self, code: float) -> str | bytes:
        """The text of ``code``.

        Parameters
        ----------
        code : float
            A code returned by :meth:`code`.

        Returns
        -------
        str or bytes

        Raises
        ------
        ValueError
            Not a code of this table (a number that is no text).
        """
        k = int(code) if code == code and float(code).is_integer() else -1
        if not 0 <= k < len(self._values):
            raise ValueError(f"{code!r} is not the code of a text")
        return self._values[k]


#: The texts of this process
TEXTS = TextTable()


def csv_field(value: str | bytes) -> str:
    """A text as one CSV field: quoted, ``"`` doubled (RFC 4180); Binary as hex digits.

    Parameters
    ----------
    value : str or bytes
        A String or a Binary value.

    Returns
    -------
    str
    """
    text = value.hex() if isinstance(value, bytes) else value
    return '"' + text.replace('"', '""') + '"'
