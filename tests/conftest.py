"""Session fixtures shared by all tests: the plant FMUs (built once into the FMU cache,
as `cosim run` builds them: `fmus.build.locate`), a private trust store."""

from __future__ import annotations

import pytest

from fmus.build import list_models, locate


@pytest.fixture(scope="session", autouse=True)
def _private_trust_store(tmp_path_factory):
    """No test reads or writes the user's trust store (``~/.config/cosim``): the whole
    run, its subprocesses included, uses a store of its own (``COSIM_TRUST_DIR``)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_TRUST_DIR", str(tmp_path_factory.mktemp("trust_store")))
        yield


@pytest.fixture(scope="session", autouse=True)
def _plants_built():
    """The plants of fmus/ built before any test: a test that runs ``cosim`` on a model
    name then finds them in the cache and sees no ``cosim: building ...`` line (on
    stderr, from the first command that compiles one: tests/master/test_build_notice.py)."""
    for name in list_models():
        for version in (2, 3):
            locate(name, version)


@pytest.fixture(scope="session")
def two_mass_fmu() -> dict[int, pathlib.Path]:  # noqa: F821
    """TwoMassContact built from source (or taken from the cache when its sources,
    the toolchain and the compiler are unchanged): ``{2: path, 3: path}``."""
    return {v: locate("TwoMassContact", v) for v in (2, 3)}


@pytest.fixture(scope="session")
def arm_fmu() -> dict[int, pathlib.Path]:  # noqa: F821
    """ConstrainedArm built from source (or taken from the cache, as TwoMassContact):
    ``{2: path, 3: path}``."""
    return {v: locate("ConstrainedArm", v) for v in (2, 3)}
