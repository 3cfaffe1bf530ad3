"""The AllTypes test model (tests/conformance/models/AllTypes) in a loop of sources, and
its outputs as its equations give them: the same checks for its FMI 1.0, 2.0 and 3.0
builds, in Co-Simulation and Model Exchange."""

from __future__ import annotations

import numpy as np

from cosim.components.component import Component
from cosim.components.sources import Ramp, Step
from cosim.master import Connection, Master, MasterOptions
from cosim.results.run_result import RunResult


def run_all_types(fmu: Component) -> RunResult:
    """Run the component ``fmu`` (named ``f``, built with ``k_int = 3, invert = true``)
    over 1 s, H = 0.1 s, its inputs driven by sources: ``u_real = t``, ``u_int`` a
    step from -4 to 7 at 0.45 s, ``u_bool`` one from 0 to 1 at 0.25 s; assert its
    outputs exactly: ``y_real = 2 u_real``, ``y_int = k_int u_int``, ``y_bool = not
    u_bool`` (inverted), ``y_count = u_int + u_bool``.

    Returns
    -------
    RunResult
        The run (for the callers' checks of what differs between versions).
    """
    comps = [Ramp("r", slope=1.0), Step("n", time=0.45, initial=-4.0, final=7.0),
             Step("b", time=0.25, initial=0.0, final=1.0), fmu]
    conns = [Connection("r", "y", "f", "u_real"), Connection("n", "y", "f", "u_int"),
             Connection("b", "y", "f", "u_bool")]
    r = Master(comps, conns, MasterOptions(stop=1.0, step=0.1)).run()
    t = r["time"]
    u_int = np.where(t >= 0.45, 7.0, -4.0)
    u_bool = (t >= 0.25).astype(float)
    np.testing.assert_array_equal(r["f.y_real"], 2.0 * t)
    np.testing.assert_array_equal(r["f.y_int"], 3 * u_int)
    np.testing.assert_array_equal(r["f.y_bool"], 1.0 - u_bool)
    np.testing.assert_array_equal(r["f.y_count"], u_int + u_bool)
    return r
