"""A point function with a random outcome (study replicates tests): ``plant.y = h +
sigma g`` held over [0, 1], ``g`` the first standard normal draw of
``default_rng(seed)``."""

import numpy as np

from cosim.study import point_runner


@point_runner
def noisy_level(ov):
    h = float(ov["ctrl.sample_period"])
    g = np.random.default_rng(int(ov["seed"])).standard_normal()
    data = np.zeros(2, dtype=[("time", float), ("plant.y", float)])
    data["time"] = [0.0, 1.0]
    data["plant.y"] = h + float(ov.get("sigma", 0.1)) * g
    return data
