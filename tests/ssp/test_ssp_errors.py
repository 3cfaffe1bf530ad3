"""What the SSP importer does not support, or a mistake in an SSP file: one line
(:class:`cosim.errors.SSPError`) naming the file, the line and the element; on the
command line exit code 2 and no traceback."""

from __future__ import annotations

import pytest

import ssp_systems as S
from cosim.cli import main
from cosim.errors import SSPError
from cosim.ssp.read import read_ssp


def broken(tmp_path, fmus, old: str, new: str):
    """The Loop system with ``old`` replaced by ``new`` in Loop.ssd; the SSD and the
    line of the first line of ``new``."""
    ssd = S.write_loop(tmp_path, fmus["Lag"], fmus["Gain"])
    text = ssd.read_text()
    assert text.count(old) == 1
    text = text.replace(old, new)
    ssd.write_text(text)
    return ssd, text[:text.index(new)].count("\n") + 1


GAIN_ELEMENT = '<ssd:Component name="gain" source="resources/Gain.fmu">'
FEEDBACK = f'<ssc:LinearTransformation factor="{S.FACTOR!r}" offset="{S.OFFSET!r}"/>'

CASES = {
    "signal dictionary": (
        GAIN_ELEMENT,
        '<ssd:SignalDictionaryReference name="bus" dictionary="d"/>\n' + GAIN_ELEMENT,
        "ssd:SignalDictionaryReference 'bus': signal dictionaries are not supported"),
    "mapping transformation": (
        FEEDBACK,
        '<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
        '</ssc:BooleanMappingTransformation>',
        "ssc:BooleanMappingTransformation: mapping transformations are not supported "
        "(linear transformations are)"),
    "component type": (
        GAIN_ELEMENT,
        '<ssd:Component name="gain" source="resources/Gain.fmu" type="application/x-ssp-package">',
        "ssd:Component 'gain': components of type 'application/x-ssp-package' are not "
        "supported (FMUs, type 'application/x-fmu-sharedlibrary', are)"),
    "unknown variable": (
        '<ssd:Connection startElement="gain" startConnector="y"',
        '<ssd:Connection startElement="gain" startConnector="z"',
        "ssd:Connection: the FMU Gain.fmu has no variable 'z'"),
    "units of different dimensions": (
        '<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>',
        '<ssc:Unit name="mm"><ssc:BaseUnit s="1" factor="0.001"/></ssc:Unit>',
        None),   # the line is that of the connection, checked below
    "schema": (
        '<ssd:Connection startConnector="in" endElement="gain" endConnector="u"/>',
        '<ssd:Connection startConnector="in" endElement="gain"/>',
        "not valid against the SSP 1.0 schema SystemStructureDescription.xsd: Element "
        "'{http://ssp-standard.org/SSP1/SystemStructureDescription}Connection': The "
        "attribute 'endConnector' is required but missing."),
    "parameter connection": (
        '<ssd:Connection startElement="sub" startConnector="out" endElement="lag1"\n'
        '                      endConnector="u">',
        '<ssd:Connection startElement="sub" startConnector="out" endElement="lag1"\n'
        '                      endConnector="tau">',
        "ssd:Connection: connector 'lag1.tau' is of kind 'parameter': only input and output "
        "connectors can be connected (parameter connections are not supported)"),
    "files relative to a component": (
        '<ssd:ParameterBinding source="resources/params.ssv"/>',
        '<ssd:ParameterBinding source="resources/params.ssv" sourceBase="component"/>',
        'ssd:ParameterBinding: sourceBase="component" is not supported (files relative to '
        'the .ssd are)'),
    "enumeration value": (
        f'<ssv:Real value="{S.K_GAIN!r}"/>',
        '<ssv:Enumeration value="high"/>',
        "ssv:Parameter 'k': ssv:Enumeration parameter values are not supported (Real, "
        "Integer, Boolean, String and Binary are)"),
    "undefined unit": (
        '<ssc:Real unit="m"/>', '<ssc:Real unit="cm"/>',
        "ssd:Connector 'x': unit 'cm' is not defined in ssd:Units (defined: m, mm)"),
    "connected twice": (
        '<ssd:Connection startElement="gain" startConnector="y"',
        '<ssd:Connection startElement="lag2" startConnector="x" endElement="gain" '
        'endConnector="u"/>\n<ssd:Connection startElement="gain" startConnector="y"',
        "ssd:Connection: 'sub.gain.u' is connected twice (also at line {first})"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_unsupported_or_wrong_ssp_is_one_line_with_element_and_line(tmp_path, ssp_fmus, case):
    old, new, message = CASES[case]
    ssd, line = broken(tmp_path, ssp_fmus, old, new)
    with pytest.raises(SSPError) as info:
        read_ssp(ssd)
    text = str(info.value)
    assert "\n" not in text
    if message is None:   # the connection lag1.x [m] -> sub.in [mm] (a tag over two lines,
        # named by its first), now of other dimensions
        line = ssd.read_text().splitlines().index(
            '      <ssd:Connection startElement="lag1" startConnector="x" endElement="sub"') + 1
        message = ("ssd:Connection: connects 'm' to 'mm': units of different dimensions "
                   "(set suppressUnitConversion=\"true\" to connect them as they are)")
    first = 1 + next(i for i, t in enumerate(ssd.read_text().splitlines())
                     if '<ssd:Connection startConnector="in"' in t)
    assert text == f"{ssd}:{line}: {message.replace('{first}', str(first))}"
    assert info.value.line == line


def test_parameter_naming_no_element_names_the_parameter_file_and_line(tmp_path, ssp_fmus):
    ssd = S.write_loop(tmp_path, ssp_fmus["Lag"], ssp_fmus["Gain"])
    ssv = tmp_path / "resources" / "params.ssv"
    ssv.write_text(ssv.read_text().replace('name="sub.lag2.x0"', 'name="sub.lag3.x0"'))
    line = ssv.read_text().splitlines().index(
        next(s for s in ssv.read_text().splitlines() if "sub.lag3.x0" in s)) + 1
    with pytest.raises(SSPError) as info:
        read_ssp(ssd)
    assert str(info.value) == (
        f"{tmp_path}/resources/params.ssv:{line}: ssv:Parameter 'sub.lag3.x0': 'sub.lag3.x0' "
        f"names no element of system 'sub' (its elements: gain, lag2; parameters of a "
        f"system are named element.variable)")


def test_command_line_exit_code_2_and_one_line(tmp_path, ssp_fmus, capsys):
    old, new, message = CASES["signal dictionary"]
    ssd, line = broken(tmp_path, ssp_fmus, old, new)
    code = main(["scenario", "from-ssp", str(ssd), "--out", str(tmp_path / "x.toml")])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f"cosim: error: {ssd}:{line}: {message}\n"
    assert not (tmp_path / "x.toml").exists()


def test_a_file_inside_an_archive_is_named_by_the_archive_and_its_member(tmp_path, ssp_fmus):
    old, new, message = CASES["signal dictionary"]
    ssd, line = broken(tmp_path, ssp_fmus, old, new)
    archive = S.pack(tmp_path, ssd, tmp_path / "Loop.ssp")
    with pytest.raises(SSPError) as info:
        read_ssp(archive)
    assert str(info.value) == f"{archive}!SystemStructure.ssd:{line}: {message}"
    ssd.write_text(ssd.read_text().replace(new, old))
    ssv = tmp_path / "resources" / "params.ssv"
    ssv.write_text(ssv.read_text().replace('name="lag1.x0"', 'name="lag1.y0"'))
    archive = S.pack(tmp_path, ssd, tmp_path / "Loop2.ssp")
    with pytest.raises(SSPError, match=rf"^{archive}!resources/params.ssv:\d+: ssv:Parameter "
                                       r"'lag1.y0': the FMU Lag.fmu of 'lag1' has no "
                                       r"variable 'y0'$"):
        read_ssp(archive)
