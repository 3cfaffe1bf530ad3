"""Fixtures of the analysis tests: the LTI test plant built once (fmus.build's cache),
with the master's compiled loop loaded in this process before any sweep forks its pool."""

from __future__ import annotations

import pytest

import cosim
from fmus.build import build_cached
from lti_scenario import MODEL, Loop, _toml, loop_scenario

#: dx = (0.5 x + u) dt + dw, u_k = -1.5 x_k: the loop the sweeps of these tests run
_LOOP = Loop(A=((0.5,),), B=((1.0,),), K=(1.5,), W=(1.0,), Q=((1.0,),), R=((0.2,),))


def load_compiled_loop(fmu, folder) -> None:
    """Run the LTI loop for three samples without and with a timing model (a constant
    delay), in this process: numba compiles the master's loop for both kinds of plan
    (or loads them from its cache) here, once, and the sweeps' pool workers, forked
    from this process, inherit them (two workers would otherwise each load, or on a
    fresh clone each compile, them: about 20 s of CPU a compilation)."""
    for name, timing in (("untimed", {}),
                         ("timed", {"delay": {"distribution": "constant", "value": 0.05}})):
        path = folder / f"{name}.toml"
        path.write_text(_toml(loop_scenario(fmu, _LOOP, h=0.1, step=0.1, stop=0.3,
                                            timing=timing)))
        assert cosim.load_scenario(path).run().status == "ok"


@pytest.fixture(scope="session")
def lti_fmu(tmp_path_factory):
    """tests/analysis/models/StateSpace2 as an FMI 2.0 Co-Simulation FMU (and the
    compiled loop loaded: :func:`load_compiled_loop`)."""
    fmu = build_cached(MODEL, 2)
    load_compiled_loop(fmu, tmp_path_factory.mktemp("compiled_loop"))
    return fmu
