"""FMI co-simulation bundle for sampled-data robustness studies.

Main entry points::

    import cosim
    scenario = cosim.load_scenario("scenarios/two_mass_open_loop.toml",
                                   {"simulation.stop": 2.0})
    result = scenario.run("out/")        # RunResult: .data, .metadata, .status

Writing a controller (see :mod:`cosim.controller`)::

    @cosim.sampled_controller(inputs=["e"], outputs=["u"], parameters={"k": 2.0})
    def P(t, y, p):
        return p.k * y.e

``cosim.sampled_controller``, ``cosim.Controller``, ``cosim.SampledController`` and
``cosim.Parameter`` are imported on first use (they load ``controllers``).
"""

__version__ = "0.1.0"

from .master import Connection, Master, MasterOptions  # noqa: E402
from .results import RunResult  # noqa: E402
from .scenario import Scenario, load_scenario  # noqa: E402

__all__ = ["__version__", "load_scenario", "Scenario", "RunResult", "Master", "MasterOptions",
           "Connection", "sampled_controller", "Controller", "SampledController", "Parameter"]

_LAZY = {"sampled_controller", "Controller", "SampledController", "Parameter"}


def __getattr__(name: str):
    """The controller-writing API, imported on first use (keeps ``import cosim`` light)."""
    if name in _LAZY:
        from . import controller

        return getattr(controller, name)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")
