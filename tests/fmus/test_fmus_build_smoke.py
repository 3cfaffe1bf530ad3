"""The plant FMUs build from source, pass fmpy's validation (FMI 2 and 3) and carry
their sources (simulation with fmpy, CS and ME: test_fmus_accuracy.py)."""

import zipfile

import pytest
from fmpy.validation import validate_fmu

PLANTS = ["two_mass_fmu", "arm_fmu"]


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", [2, 3])
def test_validate_clean(request, plant, version):
    assert validate_fmu(str(request.getfixturevalue(plant)[version])) == []


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("version", [2, 3])
def test_sources_included(request, plant, version):
    names = set(zipfile.ZipFile(request.getfixturevalue(plant)[version]).namelist())
    expected = {"sources/model.c", "documentation/readme.md", "sources/core.c", "sources/solver.c", "sources/model_vars.c",
                "sources/model_vars.h", f"sources/fmi{version}_glue.c"}
    assert expected <= names
    assert ("sources/buildDescription.xml" in names) == (version == 3)
    assert not any(n.startswith("sources/fmi2Functions") or n.startswith("sources/fmi3Functions")
                   for n in names)
