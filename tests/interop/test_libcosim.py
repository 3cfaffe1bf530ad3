"""The plant FMUs (TwoMassContact, ConstrainedArm) in libcosim (libcosimpy), against
fmpy's low-level loop.

libcosim supports FMI 1.0 and 2.0 only: an FMI 3.0 FMU is refused when the slave is
created ("Unsupported FMI version"), which ``test_fmi3_is_refused`` asserts.

Python drives every step: the per-step inputs (``u_k``; ``tau1_k, tau2_k``) go through
libcosim's override manipulator (applied when the next step commences), the outputs are read from a
last-value observer after the step.

Tolerance: bit for bit (``assert_array_equal``) against fmpy fed libcosim's own
communication points (integer nanoseconds converted per call, see
``fmpy_loop.libcosim_grid``); against fmpy's ``t_k = k H`` the points differ by an ulp,
the embedded solver's step sequence with them, so there ``atol = 1e-9`` (observed
about 5e-13, the embedded solver's tolerance is 1e-8 relative).
"""

from __future__ import annotations

import numpy as np
import pytest

libcosim_execution = pytest.importorskip("libcosimpy.CosimExecution")
from libcosimpy._internal import get_last_error_message  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimManipulator import CosimManipulator  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from fmpy_loop import PLANTS, fmpy_outputs, libcosim_grid, multiplied_grid  # noqa: E402

CosimExecution = libcosim_execution.CosimExecution

STEP_NS = 1_000_000  # H = 1e-3 s
N_STEPS = 2000       # 2 s


def variable_references(execution, index) -> dict[str, int]:
    """Name -> value reference, as libcosim reads them from the model description."""
    return {v.name.decode(): v.reference for v in execution.slave_variables(index)}


def run_libcosim(fmu_path, plant, u, start_values=None) -> np.ndarray:
    """Plant alone in libcosim, the inputs ``u[k]`` of ``plant`` (a ``fmpy_loop.Plant``)
    overridden before step ``k``; start values (Integer if ``int``, else Real) set as
    initial values; outputs after each step, ``(len(u), len(plant.outputs))``."""
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(STEP_NS)
    slave = CosimLocalSlave(fmu_path=str(fmu_path), instance_name="plant")
    index = execution.add_local_slave(slave)
    assert index >= 0, get_last_error_message()
    vr = variable_references(execution, index)
    for name, value in (start_values or {}).items():
        if isinstance(value, int):
            assert execution.integer_initial_value(index, vr[name], value)
        else:
            assert execution.real_initial_value(index, vr[name], value)
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    override = CosimManipulator.create_override()
    assert execution.add_manipulator(override)
    in_vrs = [vr[n] for n in plant.inputs]
    out_vrs = [vr[n] for n in plant.outputs]
    rows = np.empty((len(u), len(plant.outputs)))
    for k, uk in enumerate(u):
        assert override.slave_real_values(index, in_vrs, [float(x) for x in uk])
        assert execution.step(), get_last_error_message()
        rows[k] = observer.last_real_values(index, out_vrs)
    assert execution.status().current_time == len(u) * STEP_NS
    return rows


@pytest.fixture(scope="module")
def grid():
    return libcosim_grid(N_STEPS, STEP_NS)


def _fmpy(fmu, plant, t, h, u, start_values=None):
    return fmpy_outputs(fmu, t, h, u, start_values, plant.inputs, plant.outputs)


@pytest.mark.parametrize("model", sorted(PLANTS))
def test_fmi2_per_step_input_bit_for_bit(request, model, grid):
    plant = PLANTS[model]
    fmu = request.getfixturevalue(plant.fixture)[2]
    t, h = grid
    u = plant.u(t)
    got = run_libcosim(fmu, plant, u)
    want = _fmpy(fmu, plant, t, h, u)
    # the contact force acts (TwoMassContact), lambda varies (ConstrainedArm)
    assert np.ptp(want[:, plant.outputs.index(plant.moving)]) > plant.min_range
    np.testing.assert_array_equal(got, want)
    # libcosim's grid is not fmpy's t_k = k H, but the same steps up to an ulp
    t_mul, h_mul = multiplied_grid(N_STEPS, STEP_NS * 1e-9)
    np.testing.assert_allclose(got, _fmpy(fmu, plant, t_mul, h_mul, u), rtol=0, atol=1e-9)


@pytest.mark.parametrize("model", sorted(PLANTS))
def test_fmi2_start_values_of_parameter_and_input(request, model, grid):
    """Start values set as initial values reach the FMU as they do through fmpy
    (TwoMassContact: the Integer contact model 3, a constant disturbance input w1 and
    m2; ConstrainedArm: m2, r and the initial position q2_0)."""
    plant = PLANTS[model]
    fmu = request.getfixturevalue(plant.fixture)[2]
    t, h = grid
    u = plant.u(t)
    got = run_libcosim(fmu, plant, u, plant.start_values)
    want = _fmpy(fmu, plant, t, h, u, plant.start_values)
    default = _fmpy(fmu, plant, t, h, u)
    assert np.abs(want - default).max() > 1e-3  # the start values matter
    np.testing.assert_array_equal(got, want)


def test_fmi3_is_refused(two_mass_fmu):
    """libcosim (libcosimpy 0.0.6) has no FMI 3.0 importer: creating the slave fails
    with an 'unsupported feature' error naming the FMU, and no slave pointer."""
    slave = CosimLocalSlave(fmu_path=str(two_mass_fmu[3]), instance_name="plant")
    message = get_last_error_message()
    assert not slave.ptr()
    assert "Unsupported FMI version" in message
    assert str(two_mass_fmu[3]) in message


@pytest.mark.parametrize("model", sorted(PLANTS))
def test_fmi1_build_runs_bit_for_bit_as_the_fmi2_build(request, model):
    """libcosim imports FMI 1.0 Co-Simulation (FMI Library): the toolchain's FMI 1.0
    build of each plant (``fmus.build.locate(name, 1)``), start values included, gives
    bit for bit the FMI 2.0 build's outputs, which equal fmpy's (above)."""
    from fmus.build import locate

    plant = PLANTS[model]
    fmu2 = request.getfixturevalue(plant.fixture)[2]
    t, h = libcosim_grid(500, STEP_NS)
    u = plant.u(t)
    got = run_libcosim(locate(model, 1), plant, u, plant.start_values)
    want = run_libcosim(fmu2, plant, u, plant.start_values)
    # the contact force acts (TwoMassContact), lambda varies (ConstrainedArm)
    assert np.ptp(want[:, plant.outputs.index(plant.moving)]) > plant.min_range
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(want, _fmpy(fmu2, plant, t, h, u, plant.start_values))
