"""FMI co-simulation bundle for sampled-data robustness studies.

Main entry points::

    import cosim
    scenario = cosim.load_scenario("scenarios/two_mass_open_loop.toml",
                                   {"simulation.stop": 2.0})
    result = scenario.run("out/")        # RunResult: .data, .metadata, .status

Writing a controller (see :mod:`cosim.components.controller`)::

    @cosim.sampled_controller(inputs=["e"], outputs=["u"], parameters={"k": 2.0})
    def P(t, y, p):
        return p.k * y.e

Every public name is imported on first use (``cosim.sampled_controller`` and the
other controller-writing names load :mod:`cosim.components.controller`; ``cosim`` never
imports the ``controllers`` package).
"""

__version__ = "0.1.0"

# first: the command's start-up signals
from cosim.process import startup as _startup  # noqa: E402 - after __version__

_startup.install()

__all__ = ["__version__", "load_scenario", "Scenario", "RunResult", "Master", "MasterOptions",
           "Connection", "sampled_controller", "Controller", "SampledController", "Parameter"]

#: Public names, imported on first use from their modules: ``import cosim`` itself
#: imports nothing heavy, so that the command line installs its signal handlers before
#: numpy and the master load (a Ctrl-C during start-up ends quietly).
_LAZY = {"Connection": "master", "Master": "master", "MasterOptions": "master",
         "RunResult": "results.run_result", "Scenario": "scenario",
         "load_scenario": "scenario", "sampled_controller": "components.controller",
         "Controller": "components.controller", "SampledController": "components.controller",
         "Parameter": "components.controller"}
#: Sub-packages that ``import cosim`` used to import: still reachable as attributes.
_SUBMODULES = {"master", "results", "scenario"}


def __getattr__(name: str):
    """The public API, imported on first use (keeps ``import cosim`` light)."""
    import importlib

    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'cosim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | _SUBMODULES)
