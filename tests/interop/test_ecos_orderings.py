"""``ordering = "jacobi"`` against ecos (ecospy) on a ring of four FMUs with two
feedthrough FMUs in the loop (the ring of ``test_libcosim_orderings.py``).

ecos steps every model, then transfers every connection: the dynamics are libcosim's
and the master's Jacobi, so the states (``a.x``, ``c.x``) are bit for bit the same.  An
output with direct feedthrough read from ecos after ``step()`` is computed from the
input ecos has just transferred (the input of the next step), where the master records
``y(t_n^-)`` (libcosim's value, from the input of the step before): ecos's ``b.y(t_n)``
is the FMU's ``g * b.u + c`` for the master's recorded ``b.u(t_n)``, to an ulp.

On the ring of three states (no output feeds through) ecos's outputs are the master's
under either ordering, bit for bit.

Time: ecos accumulates ``t_{k+1} = t_k + H`` in double; with ``H = 2**-7`` s that is
exact, the master's ``k * H`` too.
"""

from __future__ import annotations

import numpy as np

from optional_tools import import_ecospy

ecospy = import_ecospy()

from test_libcosim_orderings import (  # noqa: E402
    FEEDTHROUGH_RING,
    FMUS,
    N_STEPS,
    STATE_RING,
    fmu_paths,  # noqa: F401 - the fixture
    ring_links,
    run_master,
)

STEP = 2.0 ** -7


def run_ecos(ring, paths) -> dict[str, np.ndarray]:
    """The ring in ecos; each output after initialization and after every step."""
    ecospy.EcosLib.set_log_level("warn")
    structure = ecospy.EcosSimulationStructure()
    for name in ring:
        structure.add_model(name, str(paths[FMUS[name][0]]))
    structure.add_parameter_set("p", {f"{name}::{key}": value for name in ring
                                      for key, value in FMUS[name][1].items()})
    for src, dst in ring_links(ring):
        structure.make_real_connection(f"{src}::{FMUS[src][2]}", f"{dst}::u")
    sim = ecospy.EcosSimulation(structure=structure, step_size=STEP)
    names = [f"{name}::{FMUS[name][2]}" for name in ring]
    try:
        sim.init(parameter_set="p")
        rows = [[sim.get_real(n) for n in names]]
        for _ in range(N_STEPS):
            sim.step()
            rows.append([sim.get_real(n) for n in names])
        sim.terminate()
    finally:
        sim.free()
        structure.free()
    table = np.array(rows)
    return {f"{name}.{FMUS[name][2]}": table[:, k] for k, name in enumerate(ring)}


def test_jacobi_has_the_dynamics_of_ecos(fmu_paths):  # noqa: F811 - the fixture
    ecos = run_ecos(FEEDTHROUGH_RING, fmu_paths)
    jacobi = run_master(FEEDTHROUGH_RING, fmu_paths, "jacobi")
    for state in ("a.x", "c.x"):
        np.testing.assert_array_equal(jacobi[state], ecos[state], err_msg=state)
    assert np.ptp(ecos["c.x"]) > 0.1
    for name in ("b", "d"):                        # y = g u + c with the transferred u
        g, c = FMUS[name][1]["g"], FMUS[name][1]["c"]
        np.testing.assert_allclose(ecos[f"{name}.y"], g * jacobi[f"{name}.u"] + c,
                                   rtol=0, atol=4e-16)
    gauss_seidel = run_master(FEEDTHROUGH_RING, fmu_paths, "gauss-seidel")
    assert np.abs(gauss_seidel["c.x"] - ecos["c.x"]).max() > 1e-2


def test_both_orderings_are_ecos_where_no_output_feeds_through(fmu_paths):  # noqa: F811
    """The ring of three states (no output depends on an input directly): ecos's outputs
    after every step are the master's under either ordering, bit for bit."""
    ecos = run_ecos(STATE_RING, fmu_paths)
    assert min(np.ptp(ecos[f"{name}.x"]) for name in STATE_RING) > 0.1
    for ordering in ("gauss-seidel", "jacobi"):
        master = run_master(STATE_RING, fmu_paths, ordering)
        for name in STATE_RING:
            np.testing.assert_array_equal(master[f"{name}.x"], ecos[f"{name}.x"],
                                          err_msg=f"{ordering}: {name}.x")
