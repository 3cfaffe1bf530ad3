"""Fixtures of the timing-model tests: the LinearODE test FMU (``dx/dt = -a x + b u``,
``y = x``; built once into the FMU cache) and small Python components."""

from __future__ import annotations

import pathlib

import pytest

from fmus.build import build_cached

MODELS = pathlib.Path(__file__).parents[1] / "master" / "models"


@pytest.fixture(scope="session")
def linear_ode_fmu() -> pathlib.Path:
    """LinearODE (FMI 2), with canHandleVariableCommunicationStepSize."""
    return build_cached(MODELS / "LinearODE", 2)


@pytest.fixture(scope="session")
def linear_ode_fmu3() -> pathlib.Path:
    """LinearODE (FMI 3), with canHandleVariableCommunicationStepSize."""
    return build_cached(MODELS / "LinearODE", 3)
