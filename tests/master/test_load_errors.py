"""FMU load failures are load errors (exit 2, one line), not "run failed" (exit 1);
an unknown model name keeps its scenario key; jitter is checked against the interface
actually used; inputs sharing a value reference are refused (issue 12)."""

import re
import zipfile

import pytest

from cosim import load_scenario
from cosim.cli import main
from cosim.errors import ConfigError, FMULoadError
from cosim.fmi.fmu_component import FMUComponent

SCENARIO = """connections = []
[simulation]
stop = 0.01
step = 0.001
[components.plant]
fmu = "{fmu}"
{extra}
"""


def _rewrite(src, dst, member=None, binary=None):
    """Copy the FMU ``src`` to ``dst``, passing modelDescription.xml through ``member``
    and the shared libraries through ``binary``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml" and member:
                data = member(data.decode()).encode()
            elif item.filename.endswith(".so") and binary:
                data = binary(data)
            zout.writestr(item.filename, data)
    return dst


def _cli_load_error(tmp_path, capsys, fmu, expected, extra=""):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(fmu=fmu, extra=extra))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosim: error: ") and err.count("\n") == 1, err
    assert "run failed" not in err and "Traceback" not in err
    assert expected in err, err
    return err


@pytest.mark.parametrize("version", [2, 3])
def test_damaged_archive_member(tmp_path, capsys, build_test_fmu, version):
    src = build_test_fmu("LinearODE", version)
    data = bytearray(src.read_bytes())
    with zipfile.ZipFile(src) as z:
        info = next(i for i in z.infolist() if i.filename.endswith(".so"))
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 100
    data[start:start + 64] = bytes(b ^ 0xFF for b in data[start:start + 64])
    bad = tmp_path / "damaged.fmu"
    bad.write_bytes(bytes(data))
    _cli_load_error(tmp_path, capsys, bad, f"{bad}: cannot extract the FMU: the archive is "
                                           f"damaged")


@pytest.mark.parametrize("version", [2, 3])
def test_binary_that_does_not_load(tmp_path, capsys, build_test_fmu, version):
    bad = _rewrite(build_test_fmu("LinearODE", version), tmp_path / "badbin.fmu",
                   binary=lambda data: b"\x7fELF this is no shared library")
    _cli_load_error(tmp_path, capsys, bad, f"{bad}: cannot load the FMU's binary")


@pytest.mark.parametrize("version", [2, 3])
def test_wrong_model_identifier(tmp_path, capsys, build_test_fmu, version):
    bad = _rewrite(build_test_fmu("LinearODE", version), tmp_path / "wrongid.fmu",
                   member=lambda xml: xml.replace('modelIdentifier="LinearODE"',
                                                  'modelIdentifier="Other"'))
    with pytest.raises(FMULoadError, match=r"model identifier 'Other' names no binary of this "
                                           r"platform \(expected binaries/.*/Other\.so"):
        FMUComponent("plant", bad)
    _cli_load_error(tmp_path, capsys, bad, "model identifier 'Other' names no binary")


def test_unknown_model_name_keeps_the_key(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(fmu="NoSuchPlant", extra=""))
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    assert exc.value.key == "components.plant.fmu"
    assert str(exc.value).startswith(f"{path}: components.plant.fmu: unknown FMU model name")
    assert "(got 'NoSuchPlant')" in str(exc.value)


def _without_cs(xml: str) -> str:
    xml = re.sub(r"<CoSimulation\b[^>]*/>", "", xml)
    return re.sub(r"<CoSimulation\b.*?</CoSimulation>", "", xml, flags=re.S)


JITTER = 'sample_period = 0.002\njitter = 0.001\ninterface = "{interface}"'


@pytest.mark.parametrize("version", [2, 3])
def test_jitter_on_a_model_exchange_only_fmu_is_accepted(tmp_path, build_test_fmu, version):
    """The Co-Simulation flag does not apply to the Model Exchange wrapper (it was
    refused because the FMU has no Co-Simulation element)."""
    me_only = _rewrite(build_test_fmu("LinearODE", version), tmp_path / "me.fmu",
                       member=_without_cs)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(fmu=me_only, extra=JITTER.format(interface="auto")))
    result = load_scenario(path).run()
    assert result.status == "ok"


def test_jitter_on_a_fixed_step_co_simulation_fmu_is_refused(tmp_path, build_test_fmu):
    fixed = _rewrite(build_test_fmu("LinearODE", 2), tmp_path / "fixed.fmu",
                     member=lambda xml: xml.replace(
                         'canHandleVariableCommunicationStepSize="true"',
                         'canHandleVariableCommunicationStepSize="false"'))
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(fmu=fixed, extra=JITTER.format(interface="co-simulation")))
    with pytest.raises(ConfigError, match="components.plant.jitter: jitter needs variable "
                                          "communication steps"):
        load_scenario(path)
    # the same FMU through its Model Exchange interface takes the jitter
    path.write_text(SCENARIO.format(fmu=fixed, extra=JITTER.format(interface="model-exchange")))
    assert load_scenario(path).run().status == "ok"


@pytest.mark.parametrize("version,other,kind", [(2, "w1", "input"), (3, "w1", "input"),
                                                (2, "x1", "output")])
def test_input_sharing_a_value_reference_is_refused(tmp_path, two_mass_fmu, version, other,
                                                    kind):
    """A third-party FMU whose input u shares its value reference with another input
    (or an output) would silently overwrite one with the other.  (FMI 3 output case not
    built: its model structure names outputs by value reference.)"""
    vr = {"w1": 2, "x1": 10}[other]

    def alias(xml):
        pattern = rf'(name="{other}"[^>]*?valueReference=")\d+"'
        new, n = re.subn(pattern, r'\g<1>1"', xml, count=1)
        assert n == 1
        return new

    bad = _rewrite(two_mass_fmu[version], tmp_path / "alias.fmu", member=alias)
    with pytest.raises(FMULoadError) as exc:
        FMUComponent("plant", bad)
    msg = str(exc.value)
    assert f"input 'u' and {kind} '{other}' share the value reference 1 (Real)" in msg, msg
    assert vr != 1


@pytest.mark.parametrize("version", [2, 3])
def test_failure_before_the_first_step_reports_the_start_time(build_test_fmu, version):
    """An FMU call failing at the first point names the start time (it said t = 0
    whatever the start): y = g u overflows, the FMU returns Discard for y = inf."""
    import numpy as np

    from cosim.errors import StepFailed

    plant = FMUComponent("plant", build_test_fmu("Feedthrough", version),
                         parameters={"g": 1e308})
    plant.setup(5.0)
    try:
        plant.set_inputs(np.array([10.0]))
        with pytest.raises(StepFailed) as exc:
            plant.evaluate()
        assert exc.value.time == 5.0 and exc.value.status == "Discard"
        assert "at t = 5;" in str(exc.value) and "is not finite at t = 5" in str(exc.value)
    finally:
        plant.terminate()
