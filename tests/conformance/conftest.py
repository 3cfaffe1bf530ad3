"""Fixtures of the conformance suite: the test FMUs of tests/conformance/models/, built
from source with the project's toolchain.

The builds are cached like the plants of ``fmus/`` (:func:`fmus.build.build_cached`:
under ``$COSIM_FMU_CACHE``, keyed by a hash of the model's sources, the toolchain's
sources and the compiler), so a run rebuilds exactly the models whose sources or
toolchain changed.  The first request starts the builds of every model (and FMI version
it supports) on two worker threads (the compiler runs as a subprocess, so they overlap
with each other and with the tests); each request waits for its own FMU only.
"""

from __future__ import annotations

import concurrent.futures
import pathlib

import pytest

from fmus.build import build_cached
from fmus.spec import FMI3_ONLY_TYPES, load_spec

MODELS = pathlib.Path(__file__).parent / "models"


def _versions(model_dir: pathlib.Path) -> tuple[int, ...]:
    """(2, 3), or (3,) for a model with an FMI 3.0 only type or an array."""
    spec = load_spec(model_dir)
    fmi3_only = any(v.type in FMI3_ONLY_TYPES or v.dimensions for v in spec.variables)
    return (3,) if fmi3_only else (2, 3)


@pytest.fixture(scope="session")
def conformance_fmu():
    """``conformance_fmu(name, fmi_version) -> path`` of a built conformance FMU."""
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=2)
    futures: dict[tuple[str, int], concurrent.futures.Future] = {}

    def start_all() -> None:
        for model_dir in sorted(p.parent for p in MODELS.glob("*/variables.toml")):
            for v in _versions(model_dir):
                futures[(model_dir.name, v)] = pool.submit(build_cached, model_dir, v)

    def build(name: str, fmi_version: int = 2) -> pathlib.Path:
        if not futures:
            start_all()
        key = (name, fmi_version)
        if key not in futures:  # a model added to a test but not found above
            futures[key] = pool.submit(build_cached, MODELS / name, fmi_version)
        return futures[key].result()

    yield build
    pool.shutdown(wait=True, cancel_futures=True)


@pytest.fixture(scope="session")
def fmi1_fmu():
    """``fmi1_fmu(name, interface) -> path`` of an FMI 1.0 build (``interface``
    ``"co-simulation"`` or ``"model-exchange"``: an FMI 1.0 FMU offers one) of a model of
    tests/conformance/models/ or a plant of fmus/, built on first request and cached
    (:func:`fmus.build.build_cached`)."""
    from fmus.build import FMUS_DIR

    built: dict[tuple[str, str], pathlib.Path] = {}

    def build(name: str, interface: str = "co-simulation") -> pathlib.Path:
        if (name, interface) not in built:
            folder = MODELS / name if (MODELS / name).is_dir() else FMUS_DIR / name
            built[(name, interface)] = build_cached(folder, 1, interface)
        return built[(name, interface)]

    return build
