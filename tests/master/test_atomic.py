"""cosim.atomic.atomic_path: the one way result and store files are replaced."""

import doctest
import errno
import os

import pytest

from cosim import atomic
from cosim.atomic import atomic_path


def test_docstring_example():
    result = doctest.testmod(atomic)
    assert result.attempted > 0 and result.failed == 0


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old\n")
    with pytest.raises(OSError) as info:
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert info.value.errno == errno.ENOSPC
    assert target.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["table.csv"]


def test_the_sweep_store_leaves_no_temporary_on_a_full_disk(tmp_path, monkeypatch):
    from cosim.study.store import PointStore

    store = PointStore(tmp_path / "points")
    store.put({"key": "a", "status": "ok", "reason": None, "metrics": {"m": 1.0}})

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError):
        store.put({"key": "b", "status": "ok", "reason": None, "metrics": {"m": 2.0}})
    monkeypatch.undo()
    assert sorted(p.name for p in (tmp_path / "points").rglob("*") if p.is_file()) == \
        sorted(p.name for p in [store.path("a")])
