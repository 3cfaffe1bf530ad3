"""The point store: one JSON file per completed run, written atomically, checksummed.

``DIR/points/<key>.json`` where ``key`` is the resolved run's key
(``Scenario.key()``).  A record is written to a temporary file in the same
directory, flushed and fsynced, then moved into place with :func:`os.replace`, so
that a reader (or a rerun after ``kill -9``) sees either nothing or a complete
record.  A record whose fingerprint differs from the sweep's (other metric
definitions, or other code: :mod:`cosim.study.provenance`) counts as missing.

Each record carries a ``checksum``: the SHA-256 of its canonical JSON without the
checksum.  A record that does not parse, lacks a field the sweep reads (``key``,
``status``, ``reason``, ``metrics``), or whose checksum does not match (it was edited
or damaged) is *corrupt*: it counts as missing, so the point is recomputed, and it is
listed in :attr:`PointStore.corrupt` for the sweep to report.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from ..atomic import atomic_path

__all__ = ["PointStore", "record_checksum"]

#: Fields a stored record must have, with their types.
_REQUIRED: dict[str, type | tuple[type, ...]] = {
    "key": str, "status": str, "reason": (str, type(None)), "metrics": dict}


def record_checksum(record: dict) -> str:
    """SHA-256 of ``record`` without its ``checksum`` field (canonical JSON).

    Parameters
    ----------
    record : dict

    Returns
    -------
    str
        Hex digest.
    """
    body = {k: v for k, v in record.items() if k != "checksum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class PointStore:
    """Completed point records under ``root``.

    Parameters
    ----------
    root : str or Path
        Directory of the records (created when missing).

    Attributes
    ----------
    corrupt : dict
        ``{key: reason}`` of the corrupt records met by :meth:`get` (they were treated
        as missing).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.corrupt: dict[str, str] = {}

    def path(self, key: str) -> Path:
        """File of the record ``key``."""
        return self.root / f"{key}.json"

    def get(self, key: str, fingerprint: str | None = None) -> dict | None:
        """The record ``key``, or ``None`` when missing, of other metrics, or corrupt
        (then noted in :attr:`corrupt`)."""
        try:
            with open(self.path(key), encoding="utf-8") as f:
                record = json.load(f)
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            self._corrupt(key, f"unreadable ({type(exc).__name__})")
            return None
        if not isinstance(record, dict):
            self._corrupt(key, "not a JSON object")
            return None
        if fingerprint is not None and record.get("fingerprint") != fingerprint:
            return None
        for field, kind in _REQUIRED.items():
            if not isinstance(record.get(field), kind):
                self._corrupt(key, f"no valid {field!r}")
                return None
        if record.get("checksum") != record_checksum(record):
            self._corrupt(key, "checksum mismatch (edited or damaged)"
                          if "checksum" in record else "no checksum")
            return None
        if record["key"] != key:
            self._corrupt(key, f"holds the record of {record['key']!r}")
            return None
        return record

    def _corrupt(self, key: str, reason: str) -> None:
        self.corrupt[key] = reason

    def put(self, record: dict) -> None:
        """Store ``record`` (which has a ``key``) atomically, with its checksum."""
        record = {**record, "checksum": None}
        record["checksum"] = record_checksum(record)
        final = self.path(record["key"])
        with atomic_path(final) as tmp, open(tmp, "w", encoding="utf-8") as f:
            json.dump(record, f, indent=1, sort_keys=True)
            f.flush()
            os.fsync(f.fileno())
        self.corrupt.pop(record["key"], None)

    def keys(self) -> set[str]:
        """Keys of every stored record (not the hidden temporary files of a write in
        progress or cut short, ``.KEY.json.PID.XXXX.tmp``, from older versions
        ``.KEY.json.PID.XXXX.tmp.json``)."""
        return {p.stem for p in self.root.glob("*.json") if not p.name.startswith(".")}
