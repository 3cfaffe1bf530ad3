"""Fixtures of the SSP tests: the test FMUs of tests/ssp/models/ (built once with the
project's toolchain, cached like the plants: :func:`fmus.build.build_cached`) and the
hand-written Loop system of :mod:`ssp_systems`."""

from __future__ import annotations

import pathlib

import pytest

from fmus.build import build_cached
from ssp_systems import pack, write_loop

MODELS = pathlib.Path(__file__).parent / "models"


@pytest.fixture(scope="session", autouse=True)
def _private_ssp_cache(tmp_path_factory):
    """Archives are unpacked into a folder of this run (``COSIM_SSP_CACHE``, inherited
    by the ``cosim`` subprocesses), not into the user's FMU cache."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_SSP_CACHE", str(tmp_path_factory.mktemp("ssp_cache")))
        yield


@pytest.fixture(scope="session")
def ssp_fmus() -> dict[str, pathlib.Path]:
    """``{"Lag": path, "Gain": path}``: the FMI 2.0 test FMUs."""
    return {name: build_cached(MODELS / name, 2) for name in ("Lag", "Gain")}


@pytest.fixture(scope="session")
def loop_system(ssp_fmus, tmp_path_factory) -> dict[str, pathlib.Path]:
    """The Loop system as written by hand: ``{"ssd": Loop.ssd, "ssp": Loop.ssp}`` (the
    same files, unpacked and zipped)."""
    folder = tmp_path_factory.mktemp("loop")
    ssd = write_loop(folder, ssp_fmus["Lag"], ssp_fmus["Gain"])
    return {"ssd": ssd, "ssp": pack(folder, ssd, folder / "Loop.ssp")}
