"""Point functions for the sweep-engine tests (importable by pool and dask workers).

``integrator_loop``: the sampled loop x' = u, u_k = -k (x_k - r) held over each
period h (exact discretisation: e_{j+1} = (1 - k h) e_j), recorded at the sample
instants t_j = j h.  Unstable for h > 2/k: the run is reported diverged when
|x| > bound.  A negative gain raises ConfigError (an invalid parameter).  With ``die_once_flag``
(a file) the worker running ``h == die_at`` kills itself once (removing the file;
every time with ``die_always``).
"""

import os
import time

import numpy as np

from cosim.errors import ConfigError
from cosim.study import point_runner
from cosim.study.points import RunOutcome


@point_runner
def integrator_loop(ov):
    h = float(ov["ctrl.sample_period"])
    k = float(ov.get("ctrl.gain", 2.0))
    stop = float(ov.get("sim.stop", 10.0))
    r, x0 = 1.0, 0.0
    bound = float(ov.get("bound", 100.0))
    if ov.get("counter"):
        fd = os.open(ov["counter"], os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        os.write(fd, f"{os.getpid()} {h!r} {k!r}\n".encode())
        os.close(fd)
    die = ov.get("die_once_flag")
    if die and h == ov.get("die_at") and os.path.exists(die):
        if not ov.get("die_always"):
            os.remove(die)
        os.kill(os.getpid(), 9)  # a worker killed mid-run
    if ov.get("sleep"):
        time.sleep(float(ov["sleep"]))
    if k <= 0:
        raise ConfigError("expected a positive gain", key="ctrl.gain", value=k)
    n = int(round(stop / h))
    j = np.arange(n + 1)
    t = j * h
    e = (x0 - r) * (1.0 - k * h) ** j
    x = r + e
    data = np.zeros(n + 1, dtype=[("time", float), ("plant.x", float), ("ctrl.u", float),
                                  ("ref.r", float), ("ctrl.period", float)])
    data["time"], data["plant.x"], data["ctrl.u"] = t, x, -k * e
    data["ref.r"], data["ctrl.period"] = r, h
    over = np.flatnonzero(np.abs(x) > bound)
    if over.size:
        i = int(over[0])
        return RunOutcome(data[: i + 1], "diverged", f"|plant.x| > {bound} at t = {t[i]:.6g}",
                          {"diverged_time": float(t[i])})
    return data
