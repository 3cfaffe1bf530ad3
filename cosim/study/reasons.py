"""Why points failed, in a few words: the most frequent reasons of the failed rows.

The summary line of a sweep says how many points failed and why::

    12 failed: 12 x "plant: fmi2DoStep returned Error at t = 0.5"
    8 failed: 5 x "ConfigError: ... gain must be a positive number (got -1.0)",
    3 x "plant: fmi2DoStep returned Error at t = ..."; 2 other reasons (summary.csv)

Reasons that differ only in the time of the failure (``at t = 0.5``, ``at t = 0.7``)
count as one, shown with ``t = ...``; a reason longer than :data:`MAX_CHARS` is cut.

Examples
--------
>>> frequent_reasons(["a at t = 0.5", "a at t = 0.7", "b"])
[(2, 'a at t = ...'), (1, 'b')]
>>> failure_text([{"status": "failed", "reason": "x"}] * 2 + [{"status": "ok", "reason": ""}])
'2 failed: 2 x "x"'
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable, Mapping

__all__ = ["frequent_reasons", "failure_text", "MAX_CHARS", "MOST"]

#: Characters of a reason shown at most.
MAX_CHARS = 160
#: Reasons shown at most.
MOST = 3

_TIME_RE = re.compile(r"\bt = [-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _cut(text: str) -> str:
    return text if len(text) <= MAX_CHARS else text[:MAX_CHARS - 3].rstrip() + "..."


def frequent_reasons(reasons: Iterable[str], most: int = MOST) -> list[tuple[int, str]]:
    """The most frequent reasons, with their counts, most frequent first.

    Parameters
    ----------
    reasons : iterable of str
        One reason per failed point.
    most : int
        How many to return at most.

    Returns
    -------
    list of (int, str)
        Count and text; reasons equal but for the failure time are one, their time
        shown as ``t = ...`` (the exact text when they are all the same).
    """
    groups: dict[str, Counter] = {}
    for reason in reasons:
        groups.setdefault(_TIME_RE.sub("t = ...", reason), Counter())[reason] += 1
    ranked = sorted(groups.items(), key=lambda item: -sum(item[1].values()))  # stable
    out = []
    for pattern, exact in ranked[:most]:
        text = next(iter(exact)) if len(exact) == 1 else pattern
        out.append((sum(exact.values()), _cut(text)))
    return out


def failure_text(rows: Iterable[Mapping]) -> str:
    """``"0 failed"``, or ``'12 failed: 12 x "reason"'`` with the most frequent reasons.

    Parameters
    ----------
    rows : iterable of mapping
        Rows with ``status`` and ``reason``.

    Returns
    -------
    str
    """
    reasons = [str(r["reason"]) for r in rows if r["status"] == "failed"]
    if not reasons:
        return "0 failed"
    shown = frequent_reasons(reasons)
    text = ", ".join(f'{n} x "{reason}"' for n, reason in shown)
    n_other = len({_TIME_RE.sub("t = ...", r) for r in reasons}) - len(shown)
    if n_other > 0:
        text += f"; {n_other} other reason{'s' if n_other > 1 else ''} (summary.csv)"
    return f"{len(reasons)} failed: {text}"
