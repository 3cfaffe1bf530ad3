"""What the other tools do with the hand-written Loop system (a nested system): the
facts of the tool columns of the SSP table in docs/master.md that the export tests
(tests/ssp/test_ssp_export.py, flat systems) do not show."""

from __future__ import annotations

import zipfile

import pytest
from fmpy.ssp.simulation import simulate_ssp

from optional_tools import import_ecospy


def test_libcosim_refuses_a_nested_system(loop_system):
    """libcosim's SSP parser takes every element of the system for an FMU component: a
    nested ssd:System has no ``source`` attribute."""
    pytest.importorskip("libcosimpy.CosimExecution")
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    with pytest.raises(AssertionError, match="Unable to create execution"):
        CosimExecution.from_ssp_file(str(loop_system["ssp"]))
    assert get_last_error_message() == "No such node (<xmlattr>.source)"


def test_ecos_refuses_a_nested_system(loop_system):
    ecospy = import_ecospy()
    ecospy.EcosLib.set_log_level("off")
    with pytest.raises(Exception, match="No element named: lag1"):
        ecospy.EcosSimulation(ssp_path=str(loop_system["ssp"]), step_size=0.01)


def test_fmpy_reads_archives_only(loop_system):
    """fmpy's ``read_ssd`` opens the file as a zip: an unpacked .ssd is not read."""
    with pytest.raises(zipfile.BadZipFile):
        simulate_ssp(str(loop_system["ssd"]), stop_time=0.1, step_size=0.01)
