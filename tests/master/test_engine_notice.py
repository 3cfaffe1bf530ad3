"""The first-use notice of the engine's compilation: given once per process, only where
numba has no cached machine code of the engine yet, and printed by the ``cosim``
command at every verbosity (as the FMU builds' notices)."""

from __future__ import annotations

import logging
import pathlib
import sys
import types

import pytest

from cosim.cli import NOTICE_LOGGERS
from cosim.master import compiled


def run_points():
    """A function to stand for the engine's (the index file's name is made of its module,
    qualified name and first line)."""


def dispatcher(folder):
    """An object shaped as numba's dispatcher where the notice looks: its cache folder
    (``stats.cache_path``) and its Python function (``py_func``)."""
    return types.SimpleNamespace(py_func=run_points,
                                 stats=types.SimpleNamespace(cache_path=str(folder)))


def index_name():
    version = f"py{sys.version_info[0]}{sys.version_info[1]}"
    return f"test_engine_notice.run_points-{run_points.__code__.co_firstlineno}.{version}.nbi"


@pytest.fixture
def fresh_process(monkeypatch):
    monkeypatch.setattr(compiled, "_NOTICED", [])


def test_notice_once_where_nothing_is_cached(tmp_path, fresh_process, caplog):
    with caplog.at_level(logging.INFO, logger="cosim.master.notice"):
        assert compiled.notice_first_compile(dispatcher(tmp_path))
        assert not compiled.notice_first_compile(dispatcher(tmp_path))
    notices = [r for r in caplog.records if r.name == "cosim.master.notice"]
    assert [r.getMessage() for r in notices] == [
        "compiling the master's engine for this machine (first run after installing or "
        "updating: up to a minute of CPU, cached for later runs) ..."]


def test_no_notice_where_the_engine_is_cached(tmp_path, fresh_process, caplog):
    (tmp_path / index_name()).write_bytes(b"")
    with caplog.at_level(logging.INFO, logger="cosim.master.notice"):
        assert not compiled.notice_first_compile(dispatcher(tmp_path))
        # numba's cache attributes moved (another numba): no notice rather than a failure
        assert not compiled.notice_first_compile(object())
    assert not [r for r in caplog.records if r.name == "cosim.master.notice"]


def test_the_command_prints_the_notice():
    assert compiled.notice.name in NOTICE_LOGGERS


def test_the_index_name_is_numbas(monkeypatch, tmp_path):
    """The file the notice looks for is the index numba itself names for the engine (read
    from numba's private cache object here, in the test only), in its cache folder."""
    pytest.importorskip("numba")
    from cosim.components.kernel import numba_enabled

    if not numba_enabled():
        pytest.skip("COSIM_NUMBA=0")
    from cosim.master import compiled_points

    engine = compiled_points.run_points
    numbas = pathlib.Path(engine._cache._cache_file._index_path)
    assert numbas.parent == pathlib.Path(engine.stats.cache_path)
    # the notice's answer follows exactly that file: a copy of the dispatcher's view on a
    # folder of the test's, with and without numba's index name in it
    view = types.SimpleNamespace(py_func=engine.py_func,
                                 stats=types.SimpleNamespace(cache_path=str(tmp_path)))
    monkeypatch.setattr(compiled, "_NOTICED", [])
    (tmp_path / numbas.name).write_bytes(b"")
    assert not compiled.notice_first_compile(view)
    (tmp_path / numbas.name).unlink()
    assert compiled.notice_first_compile(view)
