"""Fixtures of the master tests: test FMUs built from tests/master/models/ into the FMU
cache (``fmus.build.build_cached``: rebuilt when their sources or the toolchain change)."""

from __future__ import annotations

import pathlib

import pytest

from fmus.build import build_cached

MODELS = pathlib.Path(__file__).parent / "models"


@pytest.fixture(scope="session")
def build_test_fmu(tmp_path_factory):
    """``build_test_fmu(name, fmi_version) -> path``: builds on first use, then cached."""
    cache: dict[tuple[str, int], pathlib.Path] = {}

    def build(name: str, fmi_version: int = 2) -> pathlib.Path:
        key = (name, fmi_version)
        if key not in cache:
            cache[key] = build_cached(MODELS / name, fmi_version)
        return cache[key]

    return build


@pytest.fixture
def write_scenario(tmp_path):
    """``write_scenario(text, name="s.toml") -> path`` of a scenario file in tmp_path."""

    def write(text: str, name: str = "s.toml") -> pathlib.Path:
        p = tmp_path / name
        p.write_text(text)
        return p

    return write
