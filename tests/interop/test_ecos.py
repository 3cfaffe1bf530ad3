"""The plant FMUs (TwoMassContact, ConstrainedArm) in ecos (ecospy), FMI 2.0 and FMI 3.0,
against fmpy's low-level loop.

ecos imports FMUs through fmi4c and runs both FMI 2.0 and FMI 3.0 Co-Simulation FMUs.
Python drives every step: ``set_real("plant::u", u_k)`` (ConstrainedArm: ``plant::tau1``,
``plant::tau2``; applied when the next step starts), ``step()``, then ``get_real`` of
each output (read after the step).

Tolerance: bit for bit (``assert_array_equal``) against fmpy fed ecos's own
communication points (time accumulated in double, ``t_{k+1} = t_k + H``, see
``fmpy_loop.ecos_grid``); against fmpy's ``t_k = k H`` the points differ by an ulp and
the embedded solver's step sequence with them, so there ``atol = 1e-9`` (observed about
1e-13; the embedded solver's tolerance is 1e-8 relative).

ecos prints ``Function "fmi3GetVersion" is not provided by this FMU.`` when it loads an
FMI 3.0 FMU: fmi4c's placeholder for the function is called before the binary's
functions are loaded (the FMU does export ``fmi3GetVersion``); harmless.
"""

from __future__ import annotations

import numpy as np
import pytest

from optional_tools import import_ecospy

ecospy = import_ecospy()

from fmpy_loop import PLANTS, ecos_grid, fmpy_outputs, multiplied_grid  # noqa: E402

STEP = 1e-3
N_STEPS = 2000  # 2 s


def run_ecos(fmu_path, plant, u,
             start_values=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plant alone in ecos, the inputs ``u[k]`` of ``plant`` (a ``fmpy_loop.Plant``)
    set before step ``k``.

    Returns the outputs after initialization, the outputs after each step
    ``(len(u), len(plant.outputs))`` and the times ecos reported after each step.
    """
    ecospy.EcosLib.set_log_level("warn")
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("plant", str(fmu_path))
    init_args = {}
    if start_values:
        structure.add_parameter_set("start", {f"plant::{k}": v for k, v in start_values.items()})
        init_args["parameter_set"] = "start"
    sim = ecospy.EcosSimulation(structure=structure, step_size=STEP)
    try:
        sim.init(**init_args)
        names = [f"plant::{n}" for n in plant.outputs]
        initial = np.array([sim.get_real(n) for n in names])
        rows = np.empty((len(u), len(plant.outputs)))
        times = np.empty(len(u))
        for k, uk in enumerate(u):
            for name, value in zip(plant.inputs, uk, strict=True):
                sim.set_real(f"plant::{name}", float(value))
            times[k] = sim.step()
            rows[k] = [sim.get_real(n) for n in names]
        sim.terminate()
    finally:
        sim.free()
        structure.free()
    return initial, rows, times


#: initial outputs with the default parameters: TwoMassContact the paper's initial
#: condition (x1_0 = 0.00762, x2_0 = 0.2219, at rest); ConstrainedArm q2_0 = 0.1 m at
#: rest on the branch q1 = +sqrt(1 - 0.01) m
INITIAL = {"TwoMassContact": [0.00762, 0.2219, 0.0, 0.0],
           "ConstrainedArm": [np.sqrt(1.0 - 0.1 ** 2), 0.1, 0.0, 0.0]}


def _fmpy(fmu, plant, t, h, u, start_values=None):
    return fmpy_outputs(fmu, t, h, u, start_values, plant.inputs, plant.outputs)


@pytest.mark.parametrize("model", sorted(PLANTS))
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_per_step_input_bit_for_bit(request, model, fmi_version):
    plant = PLANTS[model]
    fmu = request.getfixturevalue(plant.fixture)[fmi_version]
    t, h = ecos_grid(N_STEPS, STEP)
    u = plant.u(t)
    initial, got, times = run_ecos(fmu, plant, u)
    np.testing.assert_array_equal(times, t + h)  # ecos's clock is the accumulated one
    want = _fmpy(fmu, plant, t, h, u)
    # the contact force acts (TwoMassContact), lambda varies (ConstrainedArm)
    assert np.ptp(want[:, plant.outputs.index(plant.moving)]) > plant.min_range
    np.testing.assert_array_equal(got, want)
    t_mul, h_mul = multiplied_grid(N_STEPS, STEP)
    np.testing.assert_allclose(got, _fmpy(fmu, plant, t_mul, h_mul, u), rtol=0, atol=1e-9)
    np.testing.assert_allclose(initial[:4], INITIAL[model], rtol=0, atol=1e-15)


@pytest.mark.parametrize("model", sorted(PLANTS))
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_start_values_of_parameter_and_input(request, model, fmi_version):
    """Start values set through an ecos parameter set (TwoMassContact: the Integer
    contact model 3, a Real parameter and a constant disturbance input;
    ConstrainedArm: m2, r and the initial position q2_0)."""
    plant = PLANTS[model]
    fmu = request.getfixturevalue(plant.fixture)[fmi_version]
    t, h = ecos_grid(N_STEPS, STEP)
    u = plant.u(t)
    _, got, _ = run_ecos(fmu, plant, u, plant.start_values)
    want = _fmpy(fmu, plant, t, h, u, plant.start_values)
    assert np.abs(want - _fmpy(fmu, plant, t, h, u)).max() > 1e-3
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("model", sorted(PLANTS))
def test_fmi2_and_fmi3_agree(request, model):
    """The FMI 2.0 and FMI 3.0 binaries share the C core: same outputs in ecos."""
    plant = PLANTS[model]
    fmus = request.getfixturevalue(plant.fixture)
    t, _ = ecos_grid(N_STEPS, STEP)
    u = plant.u(t)
    np.testing.assert_array_equal(run_ecos(fmus[2], plant, u)[1],
                                  run_ecos(fmus[3], plant, u)[1])


@pytest.mark.parametrize("model", sorted(PLANTS))
def test_fmi1_build_runs_bit_for_bit_as_the_fmi2_build(request, model):
    """ecos imports FMI 1.0 Co-Simulation (fmi4c): the toolchain's FMI 1.0 build of each
    plant, with a parameter set, gives bit for bit the FMI 2.0 build's initial and
    stepped outputs."""
    from fmus.build import locate

    plant = PLANTS[model]
    fmu2 = request.getfixturevalue(plant.fixture)[2]
    t, _ = ecos_grid(500, STEP)
    u = plant.u(t)
    initial, got, _ = run_ecos(locate(model, 1), plant, u, plant.start_values)
    initial2, want, _ = run_ecos(fmu2, plant, u, plant.start_values)
    # the contact force acts (TwoMassContact), lambda varies (ConstrainedArm)
    assert np.ptp(want[:, plant.outputs.index(plant.moving)]) > plant.min_range
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(initial, initial2)
