"""Fixtures of the conformance suite: the test FMUs of tests/conformance/models/, each
built from source once per test run (per FMI version), with the project's toolchain."""

from __future__ import annotations

import pathlib

import pytest

from fmus.build import build_fmu

MODELS = pathlib.Path(__file__).parent / "models"


@pytest.fixture(scope="session")
def conformance_fmu(tmp_path_factory):
    """``conformance_fmu(name, fmi_version) -> path``: built on first use, then reused."""
    out = tmp_path_factory.mktemp("conformance_fmus")
    cache: dict[tuple[str, int], pathlib.Path] = {}

    def build(name: str, fmi_version: int = 2) -> pathlib.Path:
        key = (name, fmi_version)
        if key not in cache:
            cache[key] = build_fmu(MODELS / name, out / f"fmi{fmi_version}", fmi_version)
        return cache[key]

    return build
