"""The model description, the compiled value-reference table and the spec agree."""

import math

import numpy as np
import pytest

import fmus_reference as ref
from fmus.build import FMUS_DIR
from fmus.spec import load_spec
from fmus_driver import Driver

ISSUE_NAMES = dict(
    inputs=["u", "w1", "w2", "w3", "w4"],
    outputs=["x1", "x2", "v1", "v2", "Fd1", "Fd2", "f", "delta"],
    parameters=["m1", "m2", "sigma01", "sigma02", "sigma11", "sigma12", "fc1", "fc2", "k", "a",
                "b", "c", "contact_model", "x1_0", "x2_0", "v1_0", "v2_0", "Fd1_0", "Fd2_0",
                "rel_tol", "abs_tol", "max_step"],
)


@pytest.mark.parametrize("version", [2, 3])
def test_interface_names(two_mass_fmu, version):
    d = Driver(two_mass_fmu[version])
    try:
        assert d.md.modelName == "TwoMassContact"
        by = {c: [v.name for v in d.md.modelVariables if v.causality == c]
              for c in ("input", "output", "parameter")}
        assert by["input"] == ISSUE_NAMES["inputs"]
        assert by["output"] == ISSUE_NAMES["outputs"]
        assert sorted(by["parameter"]) == sorted(ISSUE_NAMES["parameters"])
        for v in d.md.modelVariables:
            assert v.description, v.name
            if v.type in ("Real", "Float64") and v.causality != "independent":
                assert v.unit or v.declaredType, f"{v.name} has no unit"
        units = {u.name for u in d.md.unitDefinitions}
        assert {v.unit for v in d.md.modelVariables if v.unit} <= units
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_start_values_through_binary_by_vr(two_mass_fmu, version):
    """Every variable with a start value: the binary returns it for its value reference."""
    d = Driver(two_mass_fmu[version])
    try:
        d.init()
        checked = 0
        for v in d.md.modelVariables:
            if v.start is None:
                continue
            got = d.get(v.name)[0]
            expected = float(v.start) if v.type not in ("Boolean",) else v.start in ("true", "1")
            assert got == expected, f"{v.name} (vr {v.valueReference}): {got} != {expected}"
            checked += 1
        assert checked >= 27
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_outputs_and_derivatives_by_vr(two_mass_fmu, version):
    """Distinct initial states come back on the right outputs, derivatives on the right VRs."""
    d = Driver(two_mass_fmu[version])
    try:
        init = dict(x1_0=0.011, x2_0=0.2, v1_0=0.3, v2_0=-0.4, Fd1_0=0.5, Fd2_0=-0.6)
        d.init(u=1.25, w1=0.1, w2=0.2, w3=0.3, w4=0.4, contact_model=1, **init)
        assert d.get(*ref.STATES) == [init[s + "_0"] for s in ref.STATES]
        y = [init[s + "_0"] for s in ref.STATES]
        expected_der = ref.rhs(0.0, y, 1.25, (0.1, 0.2, 0.3, 0.4), 1)
        got_der = d.get(*[f"der({s})" for s in ref.STATES])
        for name, g, e in zip(ref.STATES, got_der, expected_der, strict=True):
            assert math.isclose(g, e, rel_tol=1e-14, abs_tol=1e-14), (name, g, e)
        delta = ref.deflection(y[0], y[1])
        f, dl = d.get("f", "delta")
        assert math.isclose(dl, delta, rel_tol=1e-15, abs_tol=1e-16)
        assert math.isclose(f, ref.contact_force(delta, 1), rel_tol=1e-13)
    finally:
        d.close()


def test_defaults_are_the_papers():
    spec = load_spec(FMUS_DIR / "TwoMassContact")
    for name, value in ref.PAPER.items():
        assert spec.by_name(name).start == value, name
    for name, value in zip(("x1_0", "x2_0", "v1_0", "v2_0", "Fd1_0", "Fd2_0"), ref.Y0,
                           strict=True):
        assert math.isclose(spec.by_name(name).start, value, rel_tol=0, abs_tol=1e-15), name
    assert spec.by_name("contact_model").start == 1


@pytest.mark.parametrize("version", [2, 3])
def test_model_structure(two_mass_fmu, version):
    d = Driver(two_mass_fmu[version])
    try:
        md = d.md
        assert [u.variable.name for u in md.outputs] == ISSUE_NAMES["outputs"]
        assert [u.variable.name for u in md.derivatives] == [f"der({s})" for s in ref.STATES]
        assert [u.variable.derivative.name for u in md.derivatives] == list(ref.STATES)
        assert md.numberOfEventIndicators == 2
        assert md.coSimulation.canHandleVariableCommunicationStepSize
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
        assert md.modelExchange is not None
        assert md.guid == load_spec(FMUS_DIR / "TwoMassContact").token
    finally:
        d.close()


@pytest.mark.parametrize("plant", ["two_mass_fmu", "arm_fmu"])
@pytest.mark.parametrize("version", [2, 3])
def test_generated_header_matches_model_description(request, plant, version):
    """The VR_<name> constants compiled into the binary (sources/model_vars.h) agree
    with the model description, name by name (every plant of fmus/)."""
    import re
    import zipfile
    fmu = request.getfixturevalue(plant)[version]
    with zipfile.ZipFile(fmu) as z:
        header = z.read("sources/model_vars.h").decode()
    defines = dict((m.group(1), int(m.group(2)))
                   for m in re.finditer(r"#define VR_(\w+) (\d+)", header))
    d = Driver(fmu)
    try:
        listed = {re.sub(r"\W+", "_", v.name).strip("_"): v.valueReference
                  for v in d.md.modelVariables}
    finally:
        d.close()
    for cname, vr in listed.items():
        assert defines[cname] == vr, cname
    assert set(defines) - set(listed) <= {"time"}  # FMI 2 does not list the time variable


@pytest.mark.parametrize("version", [2, 3])
def test_state_outputs_declare_no_direct_feedthrough(two_mass_fmu, version):
    """State outputs depend on their own state only; f and delta on the positions x1, x2.

    None of the plant's outputs depends on an input at the same instant (no direct
    feedthrough), so a master evaluates the plant once per communication point."""
    d = Driver(two_mass_fmu[version])
    try:
        deps = {u.variable.name: u.dependencies for u in d.md.outputs}
    finally:
        d.close()
    for s in ref.STATES:
        assert [x.name for x in deps[s]] == [s]
    for name in ("f", "delta"):
        assert [x.name for x in deps[name]] == ["x1", "x2"]


def test_declared_dependencies_are_emitted(tmp_path):
    from fmus import codegen
    (tmp_path / "variables.toml").write_text("""
[model]
name = "D"
[units]
[[variable]]
name = "u"
vr = 1
causality = "input"
start = 0.0
description = "in"
[[variable]]
name = "x"
vr = 2
causality = "output"
state = true
description = "state"
[[variable]]
name = "der(x)"
vr = 3
derivative_of = "x"
description = "dx/dt"
[[variable]]
name = "y"
vr = 4
causality = "output"
dependencies = ["x"]
description = "2 x"
[[variable]]
name = "z"
vr = 5
causality = "output"
dependencies = []
description = "constant"
""")
    spec = load_spec(tmp_path)
    md2 = codegen.model_description(spec, 2, [])
    md3 = codegen.model_description(spec, 3, [])
    assert '<Unknown index="4" dependencies="2" />' in md2      # y -> x (index 2 in FMI 2)
    assert '<Unknown index="5" dependencies="" />' in md2
    assert '<Output valueReference="4" dependencies="2" />' in md3
    assert '<Output valueReference="5" dependencies="" />' in md3


def test_local_states_are_initial_unknowns(tmp_path):
    """A continuous state that is not an output (ConstrainedArm's theta, omega) is
    calculated during initialization, so FMI 2.0 and 3.0 list it in InitialUnknowns."""
    from fmus import codegen
    (tmp_path / "variables.toml").write_text("""
[model]
name = "L"
[units]
[[variable]]
name = "x"
vr = 1
state = true
description = "local state"
[[variable]]
name = "der(x)"
vr = 2
derivative_of = "x"
description = "dx/dt"
[[variable]]
name = "y"
vr = 3
causality = "output"
dependencies = ["x"]
description = "2 x"
""")
    spec = load_spec(tmp_path)
    md2 = codegen.model_description(spec, 2, [])
    md3 = codegen.model_description(spec, 3, [])
    initial2 = md2.split("<InitialUnknowns>")[1].split("</InitialUnknowns>")[0]
    assert [line.strip() for line in initial2.strip().splitlines()] == [
        '<Unknown index="1" />', '<Unknown index="2" />', '<Unknown index="3" />']
    for vr in (1, 2, 3):
        assert f'<InitialUnknown valueReference="{vr}" />' in md3


#: the session fixture of each plant of fmus/ (the parametrized tests cover them all)
PLANT_FIXTURES = {"ConstrainedArm": "arm_fmu", "TwoMassContact": "two_mass_fmu"}


def test_every_plant_has_a_fixture():
    from fmus.build import list_models
    assert list_models() == sorted(PLANT_FIXTURES)


# ---- ConstrainedArm: the interface the controllers rely on

ARM_INTERFACE = dict(
    inputs={"tau1": "N", "tau2": "N"},
    outputs={"q1": "m", "q2": "m", "dq1": "m/s", "dq2": "m/s", "lambda": "N/m"},
    parameters={"m1": ("kg", 1.0), "m2": ("kg", 1.0), "g": ("m/s2", 9.81), "r": ("m", 1.0),
                "q2_0": ("m", 0.1), "dq2_0": ("m/s", 0.0), "rel_tol": ("1", 1e-8),
                "abs_tol": ("1", 1e-10), "max_step": ("s", 0.01)},
)
#: outputs -> the states and inputs they depend on (lambda: direct feedthrough)
ARM_DEPENDENCIES = {"q1": ["theta"], "q2": ["theta"], "dq1": ["theta", "omega"],
                    "dq2": ["theta", "omega"], "lambda": ["theta", "omega", "tau1", "tau2"]}


@pytest.mark.parametrize("version", [2, 3])
def test_arm_interface(arm_fmu, version):
    d = Driver(arm_fmu[version])
    try:
        assert d.md.modelName == "ConstrainedArm"
        by = {c: {v.name: v for v in d.md.modelVariables if v.causality == c}
              for c in ("input", "output", "parameter")}
        assert {n: v.unit for n, v in by["input"].items()} == ARM_INTERFACE["inputs"]
        assert {n: v.unit for n, v in by["output"].items()} == ARM_INTERFACE["outputs"]
        assert {n: (v.unit, float(v.start)) for n, v in by["parameter"].items()} \
            == ARM_INTERFACE["parameters"]
        assert all(float(v.start) == 0.0 for v in by["input"].values())
        assert all(v.variability == "fixed" for v in by["parameter"].values())
        description = by["output"]["lambda"].description
        assert "A^T lambda [N]" in description and "lambda > 0 pushes the arm outward" in description
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_arm_model_structure_declares_exactly_the_feedthrough(arm_fmu, version):
    d = Driver(arm_fmu[version])
    try:
        md = d.md
        deps = {u.variable.name: [x.name for x in u.dependencies] for u in md.outputs}
        assert deps == ARM_DEPENDENCIES
        assert [u.variable.derivative.name for u in md.derivatives] == ["theta", "omega"]
        assert md.numberOfEventIndicators == 0
        assert md.coSimulation.canHandleVariableCommunicationStepSize
        assert md.coSimulation.canGetAndSetFMUstate and md.modelExchange is not None
        assert md.guid == load_spec(FMUS_DIR / "ConstrainedArm").token
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_arm_states_outputs_and_derivatives_by_vr(arm_fmu, version):
    """Distinct parameters and torques: the binary's state, outputs and derivatives at
    t = 0 agree with the reduced dynamics of arm_reference (q2'' maps to omega')."""
    import arm_reference as aref
    p = aref.ArmParams(m1=0.7, m2=1.3, g=9.0, r=1.6, q2_0=-0.4, dq2_0=0.9)
    tau = (21.0, -2.5)
    d = Driver(arm_fmu[version])
    try:
        d.init(tau1=tau[0], tau2=tau[1], **p.start_values())
        theta, omega = d.get("theta", "omega")
        assert math.isclose(theta, math.asin(p.q2_0 / p.r), rel_tol=1e-15)
        assert math.isclose(p.r * omega * math.cos(theta), p.dq2_0, rel_tol=1e-14)
        got = d.get(*aref.OUTPUTS)
        want = aref.reduced_outputs(np.array([p.q2_0, p.dq2_0]), tau, p)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14)
        # q2 = r sin(theta): q2'' = r (omega' cos - omega^2 sin)
        dtheta, domega = d.get("der(theta)", "der(omega)")
        assert dtheta == omega
        q2dd = p.r * (domega * math.cos(theta) - omega ** 2 * math.sin(theta))
        assert math.isclose(q2dd, aref.reduced_q2dd(p.q2_0, p.dq2_0, tau, p), rel_tol=1e-12)
    finally:
        d.close()


@pytest.mark.parametrize("version", [2, 3])
def test_arm_start_values_through_binary_by_vr(arm_fmu, version):
    d = Driver(arm_fmu[version])
    try:
        d.init()
        starts = [v for v in d.md.modelVariables if v.start is not None]
        assert len(starts) == 11
        for v in starts:
            assert d.get(v.name)[0] == float(v.start), v.name
    finally:
        d.close()


_ENUM_MODEL = """
[model]
name = "E"
[units]
[enumerations]
Level = ["low", "medium", "high"]
Switch = {{off = 0, on = 5}}
[[variable]]
name = "mode"
vr = 1
causality = "parameter"
type = "Enumeration"
declared_type = "{declared}"
start = {start}
description = "an Enumeration"
"""


def test_enumerations_are_declared_types(tmp_path):
    """``[enumerations]`` gives the TypeDefinitions (FMI 2 SimpleType, FMI 3
    EnumerationType); an Enumeration variable is an Integer in FMI 2's C table and an
    Int64 in FMI 3's; its range defaults to its items'."""
    from fmus import codegen

    (tmp_path / "variables.toml").write_text(_ENUM_MODEL.format(declared="Switch", start=5))
    spec = load_spec(tmp_path)
    assert spec.enumerations == {"Level": (("low", 1), ("medium", 2), ("high", 3)),
                                 "Switch": (("off", 0), ("on", 5))}
    mode = spec.by_name("mode")
    assert (mode.type, mode.declared_type, mode.start, mode.min, mode.max) == (
        "Enumeration", "Switch", 5, 0, 5)
    md2 = codegen.model_description(spec, 2, [])
    assert ('<SimpleType name="Switch">\n      <Enumeration>\n        <Item name="off" '
            'value="0" />\n        <Item name="on" value="5" />') in md2
    assert '<Enumeration declaredType="Switch" start="5" min="0" max="5" />' in md2
    md3 = codegen.model_description(spec, 3, [])
    assert '<EnumerationType name="Level">' in md3
    assert 'causality="parameter" variability="fixed" declaredType="Switch" start="5"' in md3
    assert "    int32_t mode;" in codegen.c_header(spec, 2)
    assert "    int64_t mode;" in codegen.c_header(spec, 3)
    assert '{"mode", 1, VT_INTEGER,' in codegen.c_source(spec, 2)
    assert '{"mode", 1, VT_INT64,' in codegen.c_source(spec, 3)


@pytest.mark.parametrize("declared,start,message", [
    ("Nope", 1, "declared_type: an Enumeration needs the name of a type of [enumerations] "
                "(Level, Switch) (got 'Nope')"),
    ("Level", 4, "start: expected the value of an item of Level (low = 1, medium = 2, "
                 "high = 3) (got 4)"),
])
def test_enumeration_mistakes_are_one_line(tmp_path, declared, start, message):
    from cosim.errors import ConfigError

    (tmp_path / "variables.toml").write_text(_ENUM_MODEL.format(declared=declared,
                                                                start=start))
    with pytest.raises(ConfigError) as exc:
        load_spec(tmp_path)
    assert str(exc.value) == (f"{tmp_path / 'variables.toml'}: variable[0] (mode).{message}")
