"""The cost of writing a controller the short way (``@cosim.sampled_controller``).

The PD of docs/master.md, u = -kp (x2 - r) - kd v2, on the TwoMassContact plant FMU
(H = 1 ms, the PD sampled every step, 5 s), written three ways and run side by side in
one process, alternating, best of ``--repeat``:

- ``short``: ``@cosim.sampled_controller`` (a law of t, y, p);
- ``class``: the same as a hand-written ``cosim.SampledController`` subclass
  (``_outputs`` on the numpy input vector);
- and a controller-free run (the plant driven by a constant source) for the floor.

Prints microseconds per step and the ratios short / class and the controller's own
share.  Results are identical for the two PDs (checked)."""

from __future__ import annotations

import argparse
import time

import numpy as np

import cosim
from fmus.build import locate

PARAMS = {"kp": 40.0, "kd": 8.0, "r": 0.3}


@cosim.sampled_controller(inputs=["x2", "v2"], outputs=["u"], parameters=PARAMS)
def ShortPD(t, y, p):
    return -p.kp * (y.x2 - p.r) - p.kd * y.v2


class ClassPD(cosim.SampledController):
    PARAMETERS = {k: cosim.Parameter(v) for k, v in PARAMS.items()}

    def _configure(self):
        self.input_names, self.output_names = ("x2", "v2"), ("u",)
        self.input_start = {}
        self.direct_feedthrough = {"u": frozenset(self.input_names)}
        p = self.params
        self._k = (p["kp"], p["kd"], p["r"])

    def _reset(self, start_time):
        pass

    def _outputs(self, inputs):
        kp, kd, r = self._k
        return np.array([-kp * (inputs[0] - r) - kd * inputs[1]])

    def _advance(self, inputs, time, step_size):
        pass


def build(controller: type | None, fmu, stop: float):
    from cosim.components.sources import Constant
    from cosim.fmi.fmu_component import FMUComponent

    plant = FMUComponent("plant", fmu)
    opts = cosim.MasterOptions(start=0.0, stop=stop, step=1e-3)
    if controller is None:
        return cosim.Master([plant, Constant("src", value=1.0)],
                            [cosim.Connection("src", "y", "plant", "u")], opts)
    ctrl = controller("pd", sample_period=1e-3)
    conns = [cosim.Connection("plant", "x2", "pd", "x2"),
             cosim.Connection("plant", "v2", "pd", "v2"),
             cosim.Connection("pd", "u", "plant", "u")]
    return cosim.Master([plant, ctrl], conns, opts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    fmu = locate("TwoMassContact", 2)
    n = round(args.stop / 1e-3)
    best = {"short": np.inf, "class": np.inf, "none": np.inf}
    results = {}
    for _ in range(args.repeat):
        for name, cls in (("short", ShortPD), ("class", ClassPD), ("none", None)):
            master = build(cls, fmu, args.stop)
            t0 = time.perf_counter()
            results[name] = master.run()
            best[name] = min(best[name], time.perf_counter() - t0)
    assert np.array_equal(results["short"]["pd.u"], results["class"]["pd.u"])
    us = {k: 1e6 * v / n for k, v in best.items()}
    print(f"{n} steps, best of {args.repeat}: " + ", ".join(
        f"{k} {v:.2f} us/step" for k, v in us.items()))
    own_short, own_class = us["short"] - us["none"], us["class"] - us["none"]
    print(f"short / class: {us['short'] / us['class']:.2f} (whole run); the controller's "
          f"own cost: short {own_short:.2f} us/step, class {own_class:.2f} us/step "
          f"(ratio {own_short / own_class:.2f})")


if __name__ == "__main__":
    main()
