"""The master's orderings against libcosim's fixed-step algorithm (libcosimpy) on rings
of FMUs with a feedback loop.

libcosim steps every FMU over ``[t_n, t_n+1]`` with the inputs transferred after the
step before: the others' outputs read after their ``doStep`` to ``t_n`` (an output with
direct feedthrough reflects the inputs of that earlier step).  At ``t0`` it propagates
the start values in as many rounds as there are FMUs.  ``ordering = "jacobi"`` is that
rule; Gauss-Seidel equals it where no output depends on an input directly.

The rings (test FMUs of ``tests/master/models``; ``a``, ``c``, ``e``: LinearODE
``dx/dt = -a x + b u``, output ``x``, no feedthrough; ``b``, ``d``: Feedthrough
``y = g u + c``):

- ``FEEDTHROUGH_RING`` ``a -> b -> d -> c -> a``: four FMUs, two feedthrough FMUs in
  series inside the loop;
- ``STATE_RING`` ``a -> c -> e -> a``: three FMUs, every output a state.

The communication step ``H = 2**-7 s`` (7812500 ns) is exact in both tools' arithmetic
(libcosim: ``k * 7812500 / 1e9``; the master: ``k * H``), so the FMUs see the same
``(t, h)`` at every step and the comparison is bit for bit (``assert_array_equal``).

What each tool records at ``t_k``: both the outputs after the step to ``t_k``; an input,
libcosim the value the FMU held over the step that ended at ``t_k``, the master the value
delivered at ``t_k`` for the next step (one row later in libcosim).
"""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np
import pytest

pytest.importorskip("libcosimpy.CosimExecution")
from libcosimpy._internal import get_last_error_message  # noqa: E402
from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from cosim.fmi.fmu_component import FMUComponent  # noqa: E402
from cosim.master import Connection, Master, MasterOptions  # noqa: E402
from cosim.results.recording import RecordOptions  # noqa: E402
from fmus.build import build_cached  # noqa: E402

MODELS = pathlib.Path(__file__).parents[1] / "master" / "models"
STEP_NS = 7_812_500      # H = 2**-7 s, exact as a double and in integer nanoseconds
N_STEPS = 256            # 2 s

#: name -> (model, parameters, output)
FMUS = {
    "a": ("LinearODE", {"a": 1.0, "b": 1.0, "x0": 1.0}, "x"),
    "b": ("Feedthrough", {"g": 2.0, "c": 0.5}, "y"),
    "d": ("Feedthrough", {"g": -0.7, "c": 0.1}, "y"),
    "c": ("LinearODE", {"a": 2.0, "b": -3.0, "x0": 0.2}, "x"),
    "e": ("LinearODE", {"a": 0.5, "b": 4.0, "x0": -0.3}, "x"),
}
FEEDTHROUGH_RING = ("a", "b", "d", "c")
STATE_RING = ("a", "c", "e")


def ring_links(ring):
    return [(src, ring[(k + 1) % len(ring)]) for k, src in enumerate(ring)]


@pytest.fixture(scope="module")
def fmu_paths():
    return {m: build_cached(MODELS / m, 2) for m in ("LinearODE", "Feedthrough")}


def run_libcosim(ring, paths) -> dict[str, np.ndarray]:
    """The ring in libcosim's fixed-step algorithm; every output and input from a
    time-series observer at the steps 0..N."""
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(STEP_NS)
    index, refs = {}, {}
    for name in ring:
        model, parameters, _ = FMUS[name]
        i = execution.add_local_slave(CosimLocalSlave(fmu_path=str(paths[model]),
                                                      instance_name=name))
        assert i >= 0, get_last_error_message()
        index[name] = i
        refs[name] = {v.name.decode(): v.reference for v in execution.slave_variables(i)}
        for key, value in parameters.items():
            assert execution.real_initial_value(i, refs[name][key], value)
    for src, dst in ring_links(ring):
        assert execution.connect_real_variables(index[src], refs[src][FMUS[src][2]],
                                                index[dst], refs[dst]["u"]) == 0, \
            get_last_error_message()
    observer = CosimObserver.create_time_series()
    assert execution.add_observer(observer)
    signals = [(name, port) for name in ring for port in (FMUS[name][2], "u")]
    for name, port in signals:
        observer.start_time_series(index[name], refs[name][port], CosimVariableType.REAL)
    assert execution.step(N_STEPS), get_last_error_message()
    assert execution.status().current_time == N_STEPS * STEP_NS

    def series(name, port):
        # (libcosimpy drops a sample per step number 0 it sees: the last of the first
        # read, so the last step is read on its own)
        _, steps, values = observer.time_series_real_samples(index[name], refs[name][port],
                                                             0, N_STEPS + 1)
        _, last_step, last = observer.time_series_real_samples(index[name], refs[name][port],
                                                               N_STEPS, 2)
        assert list(steps) + list(last_step) == list(range(N_STEPS + 1))
        return np.array(list(values) + list(last))

    return {f"{name}.{port}": series(name, port) for name, port in signals}


def run_master(ring, paths, ordering, compiled=False):
    components = [FMUComponent(name, paths[FMUS[name][0]], parameters=FMUS[name][1])
                  for name in ring]
    connections = [Connection(src, FMUS[src][2], dst, "u") for src, dst in ring_links(ring)]
    signals = tuple(f"{name}.{port}" for name in ring for port in (FMUS[name][2], "u"))
    options = MasterOptions(stop=N_STEPS * STEP_NS * 1e-9, step=STEP_NS * 1e-9,
                            ordering=ordering, recording=RecordOptions(signals=signals),
                            compiled=compiled)   # (default the interpreted engine: no numba)
    result = Master(components, connections, options).run()
    assert result.ok
    np.testing.assert_array_equal(result["time"], np.arange(N_STEPS + 1) * 2.0 ** -7)
    return result


def assert_same_as_libcosim(result, lib, ring):
    for name in ring:
        output = f"{name}.{FMUS[name][2]}"
        np.testing.assert_array_equal(result[output], lib[output], err_msg=output)
        # libcosim's input at t_k: the one held over [t_k-1, t_k], delivered at t_k-1
        np.testing.assert_array_equal(result[f"{name}.u"][:-1], lib[f"{name}.u"][1:],
                                      err_msg=f"{name}.u")


def test_jacobi_is_libcosims_fixed_step_algorithm_on_a_feedthrough_loop(fmu_paths):
    lib = run_libcosim(FEEDTHROUGH_RING, fmu_paths)
    jacobi = run_master(FEEDTHROUGH_RING, fmu_paths, "jacobi")
    assert_same_as_libcosim(jacobi, lib, FEEDTHROUGH_RING)
    if importlib.util.find_spec("numba"):       # and the compiled loop
        assert_same_as_libcosim(run_master(FEEDTHROUGH_RING, fmu_paths, "jacobi", True),
                                lib, FEEDTHROUGH_RING)
    # the ring moves: every state travels by more than 0.1 over the 2 s
    assert min(np.ptp(lib["a.x"]), np.ptp(lib["c.x"])) > 0.1
    # at t0 the start rounds propagated a.x0 = 1 through b and d: b.y = 2*1 + 0.5, and
    # d.y = -0.7*2.5 + 0.1 (not d's output for its start input 0, 0.1)
    assert jacobi["b.y"][0] == 2.5 and jacobi["d.y"][0] == -0.7 * 2.5 + 0.1
    # Gauss-Seidel gives b and d the outputs of the same instant: other dynamics
    gauss_seidel = run_master(FEEDTHROUGH_RING, fmu_paths, "gauss-seidel")
    assert np.abs(gauss_seidel["c.x"] - lib["c.x"]).max() > 1e-2


def test_both_orderings_are_libcosim_where_no_output_feeds_through(fmu_paths):
    lib = run_libcosim(STATE_RING, fmu_paths)
    assert min(np.ptp(lib[f"{name}.x"]) for name in STATE_RING) > 0.1
    for ordering in ("gauss-seidel", "jacobi"):
        assert_same_as_libcosim(run_master(STATE_RING, fmu_paths, ordering), lib, STATE_RING)
