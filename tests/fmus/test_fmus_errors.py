"""Bad input: invalid parameters, bad value references, illegal call sequences return
an error status and log a message naming the variable and the value."""

import ctypes
import math

import numpy as np
import pytest

from fmus.build import FMUS_DIR
from fmus.spec import load_spec
from fmus_driver import Driver, FMICallException

VERSIONS = [2, 3]


@pytest.fixture(params=VERSIONS)
def plant(request, two_mass_fmu):
    d = Driver(two_mass_fmu[request.param])
    yield d
    d.close()


def _fails(d, fn, *args, **kwargs):
    n = len(d.log)
    with pytest.raises(FMICallException):
        fn(*args, **kwargs)
    new = [m for s, m in d.log[n:]]
    assert new, "an error status must come with a log message"
    assert all(s >= 3 for s, _ in d.log[n:])
    return "\n".join(new)


@pytest.mark.parametrize("name,value,expected", [
    ("m1", 0.0, "m1 = 0 kg: expected m1 > 0"),
    ("m1", -1.0, "m1 = -1 kg: expected m1 > 0"),
    ("m2", -2.5, "m2 = -2.5 kg: expected m2 > 0"),
    ("fc1", 0.0, "fc1 = 0 N: expected fc1 > 0"),
])
def test_invalid_parameter_rejected_at_exit_init(plant, name, value, expected):
    plant.init(**{name: value})
    msg = _fails(plant, plant.exit_init)
    assert expected in msg and "ExitInitializationMode" in msg


def test_smooth_model_needs_positive_gap(plant):
    plant.init(c=0.0, contact_model=2)
    msg = _fails(plant, plant.exit_init)
    assert "c = 0 m with contact_model = 2: the smooth contact models need c > 0" in msg


@pytest.mark.parametrize("name,value,expected", [
    ("c", -0.01, "variable c (value reference 31): value -0.01 is outside [0, inf]"),
    ("contact_model", 4, "variable contact_model (value reference 32): value 4 is outside [1, 3]"),
    ("contact_model", 0, "variable contact_model (value reference 32): value 0 is outside [1, 3]"),
    ("x1_0", math.nan, "variable x1_0 (value reference 33): value nan is not finite"),
    ("v2_0", math.inf, "variable v2_0 (value reference 36): value inf is not finite"),
    ("u", math.nan, "variable u (value reference 1): value nan is not finite"),
])
def test_invalid_value_rejected_on_set(plant, name, value, expected):
    plant.init()
    msg = _fails(plant, plant.set, **{name: value})
    assert expected in msg
    # the rejected value did not stick: initialization still succeeds
    plant.exit_init()


def test_bad_value_reference(plant):
    plant.setup()
    get = plant.fmu.getReal if plant.version == 2 else plant.fmu.getFloat64
    msg = _fails(plant, get, [999])
    assert "unknown value reference 999" in msg


def test_wrong_type_for_value_reference(plant):
    plant.setup()
    get = plant.fmu.getReal if plant.version == 2 else plant.fmu.getFloat64
    msg = _fails(plant, get, [plant.vr("contact_model")])
    assert "variable contact_model (value reference 32) is of type Integer/Int32" in msg


def test_output_cannot_be_set(plant):
    plant.setup()
    msg = _fails(plant, plant.set, x1=1.0)
    assert "variable x1 (value reference 10) cannot be set" in msg


def test_fixed_parameter_cannot_be_set_after_initialization(plant):
    plant.setup()
    msg = _fails(plant, plant.set, m1=2.0)
    assert "Illegal call sequence: variable m1 (value reference 20) cannot be set in Step Mode" in msg


def test_do_step_before_initialization_is_illegal(plant):
    plant.init()
    msg = _fails(plant, plant.step, 0.0, 0.01)
    assert "DoStep: Illegal call sequence: not allowed in Initialization Mode" in msg


def test_get_before_initialization_is_illegal(plant):
    get = plant.fmu.getReal if plant.version == 2 else plant.fmu.getFloat64
    msg = _fails(plant, get, [plant.vr("x1")])
    assert "Illegal call sequence: not allowed in Instantiated" in msg


def test_do_step_at_wrong_time(plant):
    plant.setup()
    plant.step(0.0, 0.01)
    msg = _fails(plant, plant.step, 0.03, 0.01)
    assert "expected currentCommunicationPoint = 0.01 but was 0.03" in msg
    plant.step(0.01, 0.01)  # the instance is still usable at the right time


@pytest.mark.parametrize("h", [0.0, -0.1, math.nan])
def test_do_step_with_bad_step_size(plant, h):
    plant.setup()
    msg = _fails(plant, plant.step, 0.0, h)
    assert "communicationStepSize = " in msg and "must be > 0" in msg


def test_exit_initialization_twice_is_illegal(plant):
    plant.setup()
    msg = _fails(plant, plant.exit_init)
    assert "Illegal call sequence: not allowed in Step Mode" in msg


def test_invalid_solver_setting(plant):
    plant.init(rel_tol=0.0)
    msg = _fails(plant, plant.exit_init)
    assert "rel_tol = 0" in msg


@pytest.mark.parametrize("version", VERSIONS)
def test_model_exchange_illegal_calls(two_mass_fmu, version):
    d = Driver(two_mass_fmu[version], kind="ME")
    try:
        d.init()
        x = np.zeros(6)
        px = x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        set_x = d.fmu.fmi2SetContinuousStates if version == 2 else d.fmu.fmi3SetContinuousStates
        msg = _fails(d, set_x, d.fmu.component, px, 6)
        assert "SetContinuousStates: Illegal call sequence: not allowed in Initialization Mode" in msg
        d.exit_init()
        get_dx = (d.fmu.fmi2GetDerivatives if version == 2
                  else d.fmu.fmi3GetContinuousStateDerivatives)
        msg = _fails(d, get_dx, d.fmu.component, px, 5)
        assert "GetDerivatives: nx = 5 but the model has 6" in msg
    finally:
        d.close()


@pytest.mark.parametrize("given,shown", [
    ("{00000000-0000-0000-0000-000000000000}", "{00000000-0000-0000-0000-000000000000}"),
    ("{%s%n}", "{?s?n}"),   # '%' is not passed on to a printf-like logger
])
@pytest.mark.parametrize("version", VERSIONS)
def test_wrong_instantiation_token(two_mass_fmu, version, given, shown):
    """The message names the token given and the one expected."""
    d = Driver(two_mass_fmu[version])
    try:
        d.md.guid = given
        d.fmu.guid = d.md.guid
        with pytest.raises(Exception, match="instantiate"):
            d.instantiate()
        token = load_spec(FMUS_DIR / "TwoMassContact").token
        assert f"wrong {'GUID' if version == 2 else 'instantiationToken'} {shown}: " \
               f"expected {token}." in d.messages()
    finally:
        d.close()


@pytest.mark.parametrize("function,name", [
    ("fmi3GetFloat64", "x1"), ("fmi3GetInt32", "contact_model"), ("fmi3GetBoolean", None),
    ("fmi3SetFloat64", "u"), ("fmi3SetInt32", "contact_model"),
])
def test_fmi3_null_values_is_an_error_not_a_crash(two_mass_fmu, function, name):
    """A NULL values array with nValues > 0 returns Error and names the argument (the
    Int32 and Boolean calls convert through a buffer: the caller's array is checked)."""
    d = Driver(two_mass_fmu[3])
    try:
        d.setup()
        vr = (ctypes.c_uint32 * 1)(d.vr(name) if name else 0)
        msg = _fails(d, getattr(d.fmu, function), d.fmu.component, vr, 1, None, 1)
        assert f"{function}: argument values must not be NULL" in msg
    finally:
        d.close()


@pytest.mark.parametrize("version,function", [
    (2, "fmi2EnterEventMode"), (2, "fmi2EnterContinuousTimeMode"),
    (3, "fmi3EnterContinuousTimeMode"),
])
def test_model_exchange_mode_call_on_co_simulation_is_logged(two_mass_fmu, version, function):
    """A Model Exchange mode change on a Co-Simulation instance returns Error with a
    message (it returned Error silently)."""
    d = Driver(two_mass_fmu[version])
    try:
        d.setup()
        fn = getattr(d.fmu.dll, function)   # fmpy's FMU2Slave binds no ME functions
        fn.argtypes, fn.restype = [ctypes.c_void_p], ctypes.c_int
        n = len(d.log)
        assert fn(d.fmu.component) == 3     # Error
        msg = "\n".join(m for _, m in d.log[n:])
        assert f"{function}: Illegal call sequence: not allowed in Step Mode" in msg
    finally:
        d.close()


def test_fmi2_get_real_status_null_value(two_mass_fmu):
    """fmi2GetRealStatus(fmi2LastSuccessfulTime, NULL) is an Error naming the argument
    (it was reported as an unsupported status kind)."""
    from fmpy.fmi2 import fmi2LastSuccessfulTime

    d = Driver(two_mass_fmu[2])
    try:
        d.setup()
        msg = _fails(d, d.fmu.fmi2GetRealStatus, d.fmu.component, fmi2LastSuccessfulTime,
                     None)
        assert "fmi2GetRealStatus: argument value must not be NULL" in msg
    finally:
        d.close()


# ---- ConstrainedArm: the parameter ranges of fmus/ConstrainedArm/readme.md

@pytest.fixture(params=VERSIONS)
def arm(request, arm_fmu):
    d = Driver(arm_fmu[request.param])
    yield d
    d.close()


@pytest.mark.parametrize("name,value,vr,expected", [
    ("m1", 0.0, 20, "value 0 is outside [1e-06, 1000000]."),
    ("m1", 2e6, 20, "value 2000000 is outside [1e-06, 1000000]."),
    ("m2", -1.0, 21, "value -1 is outside [1e-06, 1000000]."),
    ("m2", 5e-7, 21, "value 5e-07 is outside [1e-06, 1000000]."),
    ("g", 2e3, 22, "value 2000 is outside [-1000, 1000]."),
    ("g", math.nan, 22, "value nan is not finite."),
    ("r", 0.0, 23, "value 0 is outside [1e-06, 1000000]."),
    ("r", -1.0, 23, "value -1 is outside [1e-06, 1000000]."),
    ("q2_0", math.inf, 24, "value inf is not finite."),
    ("dq2_0", -math.inf, 25, "value -inf is not finite."),
    ("dq2_0", 1.5e6, 25, "value 1500000 is outside [-1000000, 1000000]."),
    ("tau1", math.nan, 1, "value nan is not finite."),
])
def test_arm_parameter_out_of_range_rejected_on_set(arm, name, value, vr, expected):
    arm.init()
    msg = _fails(arm, arm.set, **{name: value})
    setter = "fmi2SetReal" if arm.version == 2 else "fmi3SetFloat64"
    assert msg == f"{setter}: variable {name} (value reference {vr}): {expected}"
    arm.exit_init()  # the rejected value did not stick


@pytest.mark.parametrize("values,expected", [
    (dict(q2_0=1.0), "q2_0 = 1 m: expected |q2_0| < r = 1 m"),
    (dict(q2_0=-1.0), "q2_0 = -1 m: expected |q2_0| < r = 1 m"),
    (dict(q2_0=3.0, r=2.5), "q2_0 = 3 m: expected |q2_0| < r = 2.5 m"),
    (dict(r=0.05), "q2_0 = 0.1 m: expected |q2_0| < r = 0.05 m"),
])
def test_arm_initial_position_off_the_branch_rejected_at_exit_init(arm, values, expected):
    arm.init(**values)
    msg = _fails(arm, arm.exit_init)
    assert msg == (f"ExitInitializationMode: invalid parameter: {expected} "
                   "(a start on the branch q1 > 0 of the circle)")


def test_arm_limits_of_the_ranges_are_accepted(arm):
    """The admissible ranges are closed at the stated bounds (|q2_0| < r open)."""
    arm.setup(m1=1e-6, m2=1e6, g=-1e3, r=1e6, q2_0=-0.999999e6, dq2_0=1e6)
    assert all(math.isfinite(x) for x in arm.get("q1", "q2", "dq1", "dq2", "lambda"))
    arm.step(0.0, 1e-3)
    assert all(math.isfinite(x) for x in arm.get("q1", "q2", "dq1", "dq2", "lambda"))
