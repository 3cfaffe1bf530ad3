"""A scenario checked once into its plan, from its file and its FMUs' model descriptions.

:func:`check_scenario` is what loading a scenario does after the schema
(:func:`cosim.scenario.schema.validate`): it checks everything that needs the
components' declarations (ports, connections, port types and conversions, start
values, periods, delays, jitter, timing models, loops, recorded and plotted signals,
matched parameters) and returns the :class:`~cosim.master.plan.Plan` a run is made on.

Nothing is built to check: the Python components are constructed (their ports may
depend on their parameters), the FMUs are read from their model descriptions only
(:func:`cosim.scenario.build.declared_components`): a model of ``fmus/`` from the
source FMU the toolchain writes without compiling (``fmus.build.locate_description``),
an FMU that ships C sources from its own model description.  The C compiler runs
when a run builds its components (:meth:`cosim.Scenario.run`), not before.

The contract (``docs/architecture.md``, "Scenarios"): a :class:`~cosim.Scenario` is
checked into its plan once, when it is made (:func:`~cosim.load_scenario`,
``with_overrides``, ``with_variant``); every run builds fresh components and one
:class:`~cosim.master.Master` on that plan, which it does not make again.
"""

from __future__ import annotations

from cosim.master.columns import make_recorder, recorded_signals
from cosim.master.plan import Plan, announce_timing, make_plan

from ..errors import ConfigError
from .build import declared_components, master_arguments
from .schema import ScenarioSpec

__all__ = ["check_scenario"]


def check_scenario(spec: ScenarioSpec, file: str | None = None, *,
                   announce: bool = True) -> Plan:
    """Check a validated scenario against its components' declarations; its plan.

    Parameters
    ----------
    spec : ScenarioSpec
        The scenario, as :func:`~cosim.scenario.schema.validate` returned it.
    file : str, optional
        The scenario file (named in the errors raised here).
    announce : bool
        Log the timing models' load-time lines
        (:func:`cosim.master.plan.announce_timing`).

    Returns
    -------
    Plan
        The plan every run of the scenario is made on.

    Raises
    ------
    ConfigError
        Any mistake, naming the key and the value (the same messages as a
        :class:`~cosim.master.Master` made of the built components).
    AlgebraicLoopError
        A loop through direct feedthrough and the loop solver disabled.
    """
    components = declared_components(spec)
    args = master_arguments(spec)
    options = args["options"]
    plan = make_plan(components, args["connections"], options, args["computation_delay"],
                     args["jitter"], args["input_start"], args["timing"])
    make_recorder(components, plan, options, n_points=1)  # checks recording.signals
    recorded = set(recorded_signals(components, plan, options))
    for k, plot in enumerate(spec.plots):
        for panel in plot.panels:
            for sig in panel:
                if sig not in recorded:
                    raise ConfigError("signal to plot is not recorded (see recording.signals)",
                                      file=file, key=f"plots[{k}]", value=sig)
    if announce:
        announce_timing(plan)
    return plan
