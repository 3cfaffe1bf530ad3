"""The FMUs' log messages reach their own component (cosim.fmi.fmu_logging): fmpy's logger
proxy has one target for the whole process, which sent every FMI 1.0 / 2.0 FMU's
messages to the component set up last (and to freed memory once it was gone)."""

from __future__ import annotations

import ctypes
import gc

import fmpy
import pytest
from fmpy.fmi1 import FMU1Slave

from cosim.errors import StepFailed
from cosim.fmi.fmu_component import FMUComponent
from fmus.build import locate

MESSAGE = "DoStep: expected currentCommunicationPoint = 0 but was 0.5."


@pytest.mark.parametrize("fmi_version", [1, 2])
def test_an_fmu_error_is_in_its_own_components_log(fmi_version, two_mass_fmu):
    """Two plants set up in turn; the first one's refused step (a communication point
    that is not its time) names the FMU's message in its StepFailed and log, the second
    component's log stays empty."""
    path = locate("TwoMassContact", 1) if fmi_version == 1 else two_mass_fmu[2]
    a, b = FMUComponent("a", path), FMUComponent("b", path)
    a.setup(0.0)
    b.setup(0.0)
    try:
        with pytest.raises(StepFailed) as exc:
            a.step(0.5, 0.1)
        assert MESSAGE in exc.value.log and MESSAGE in a.recent_log()
        assert b.recent_log() == ""
    finally:
        a.terminate()
        b.terminate()


def test_messages_of_no_component_are_printed_as_fmpy_prints_them(tmp_path, capsys):
    """After the components are gone, an FMU instantiated with fmpy's default callbacks
    logs an error: printed as fmpy prints it (it was a call into freed memory)."""
    comp = FMUComponent("gone", locate("TwoMassContact", 1))
    comp.setup(0.0)
    comp.terminate()
    del comp
    gc.collect()
    path = locate("TwoMassContact", 1)
    md = fmpy.read_model_description(str(path))
    fmu = FMU1Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path), str(tmp_path)),
                    modelIdentifier="TwoMassContact", instanceName="plain")
    fmu.instantiate()
    cancel = fmu.dll["TwoMassContact_fmiCancelStep"]
    cancel.argtypes, cancel.restype = (ctypes.c_void_p,), ctypes.c_int
    assert cancel(fmu.component) == 3
    fmu.freeInstance()
    assert "[ERROR] fmiCancelStep: fmiDoStep is synchronous." in capsys.readouterr().out
