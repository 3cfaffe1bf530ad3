"""Session fixtures shared by all tests: the plant FMUs, built once per test run."""

from __future__ import annotations

import pytest

from fmus.build import FMUS_DIR, build_fmu


@pytest.fixture(scope="session", autouse=True)
def _private_trust_store(tmp_path_factory):
    """No test reads or writes the user's trust store (``~/.config/cosim``): the whole
    run, its subprocesses included, uses a store of its own (``COSIM_TRUST_DIR``)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_TRUST_DIR", str(tmp_path_factory.mktemp("trust_store")))
        yield


@pytest.fixture(scope="session")
def two_mass_fmu(tmp_path_factory) -> dict[int, "pathlib.Path"]:  # noqa: F821
    """TwoMassContact built from source for this run: ``{2: path, 3: path}``."""
    out = tmp_path_factory.mktemp("plant_fmus")
    return {v: build_fmu(FMUS_DIR / "TwoMassContact", out / f"fmi{v}", v) for v in (2, 3)}


@pytest.fixture(scope="session")
def arm_fmu(tmp_path_factory) -> dict[int, "pathlib.Path"]:  # noqa: F821
    """ConstrainedArm built from source for this run: ``{2: path, 3: path}``."""
    out = tmp_path_factory.mktemp("arm_fmus")
    return {v: build_fmu(FMUS_DIR / "ConstrainedArm", out / f"fmi{v}", v) for v in (2, 3)}
