"""The options of the timing models, checked into frozen dataclasses.

A component's ``timing`` table (``[components.NAME.timing]``) becomes a
:class:`TimingOptions`, a ``[processors.NAME]`` table a :class:`ProcessorOptions`, a
``[networks.NAME]`` table a :class:`NetworkOptions`; :class:`TimingConfig` holds them all
and checks that the names refer to each other.  The parsers take a
:class:`cosim.validation.Checker` so that a mistake is one line naming the file, the
key and the value (the reference of every key: ``docs/master.md``, "Timing models").
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cosim.errors import ConfigError
from cosim.validation import Checker, Choice, Integer, Number, Text

from .distributions import Distribution, parse_distribution
from .schedule import POLICIES

__all__ = ["LossModel", "TimingOptions", "ProcessorOptions", "NetworkOptions", "TimingConfig",
           "LOSS_MODELS", "ROUNDING", "TIMING_KEYS", "parse_timing", "parse_loss",
           "parse_processor", "parse_network"]

#: Loss models and their keys (required, optional).
LOSS_MODELS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "bernoulli": (("p",), ("on_loss",)),
    "gilbert-elliott": (("p_gb",), ("p_bg", "mean_burst", "loss_good", "loss_bad",
                                     "on_loss")),
}
#: What a lost value is replaced with.
ON_LOSS = ("hold", "zero")
#: How an actuation instant between communication points is rounded when the step
#: cannot be split there.
ROUNDING = ("next", "nearest")
#: The keys of a component's ``timing`` table.
TIMING_KEYS = ("seed", "delay", "jitter", "drift_ppm", "sensor_loss", "actuator_loss",
               "actuation_rounding", "cpu", "priority", "execution_time", "deadline",
               "sensor_network", "actuator_network", "frame_bytes")


@dataclass(frozen=True)
class LossModel:
    """A dropout process (:mod:`cosim.timing.dropouts`) and what replaces a lost value.

    Attributes
    ----------
    model : {"bernoulli", "gilbert-elliott"}
    p : float
        Bernoulli: the loss probability.
    p_gb, p_bg : float
        Gilbert-Elliott: transition probabilities good -> bad and bad -> good.
    loss_good, loss_bad : float
        Gilbert-Elliott: loss probability in each state.
    on_loss : {"hold", "zero"}
        A lost value is replaced by the last value received (``"hold"``) or by zeros.
    """

    model: str
    p: float = 0.0
    p_gb: float = 0.0
    p_bg: float = 1.0
    loss_good: float = 0.0
    loss_bad: float = 1.0
    on_loss: str = "hold"

    @property
    def loss_rate(self) -> float:
        """The stationary fraction of values lost."""
        if self.model == "bernoulli":
            return self.p
        pb = self.p_gb / (self.p_gb + self.p_bg)
        return pb * self.loss_bad + (1.0 - pb) * self.loss_good


@dataclass(frozen=True)
class TimingOptions:
    """The timing models of one sampled component (its ``timing`` table).

    Attributes
    ----------
    seed : int
        Seeds every draw of the component (one independent stream per model).
    delay : Distribution or None
        Input-output delay per sample, seconds (sampling instant -> actuation instant).
    jitter : Distribution or None
        Offset of each sampling instant from its nominal time, seconds (sample 0 is at
        the start time).
    drift_ppm : float
        The component's clock rate error (:mod:`cosim.timing.drift`).
    sensor_loss, actuator_loss : LossModel or None
        Dropouts of the measurement (sensor -> controller) and of the output
        (controller -> actuator).
    actuation_rounding : {"next", "nearest"}
        Where an actuation instant between communication points acts when the
        receivers' steps cannot be split there.
    cpu : str or None
        The processor the component's task runs on (its delay is then the job's
        response time).
    priority : float or None
        Fixed-priority scheduling: the smaller, the earlier.
    execution_time : Distribution or None
        The task's execution time per job (with ``cpu``).
    deadline : float or None
        EDF: the relative deadline (default: the sample period).
    sensor_network, actuator_network : str or None
        The networks the measurement and the output travel on.
    frame_bytes : float
        The size of the component's frames on its networks.
    """

    seed: int = 0
    delay: Distribution | None = None
    jitter: Distribution | None = None
    drift_ppm: float = 0.0
    sensor_loss: LossModel | None = None
    actuator_loss: LossModel | None = None
    actuation_rounding: str = "next"
    cpu: str | None = None
    priority: float | None = None
    execution_time: Distribution | None = None
    deadline: float | None = None
    sensor_network: str | None = None
    actuator_network: str | None = None
    frame_bytes: float = 0.0


@dataclass(frozen=True)
class ProcessorOptions:
    """A processor shared by tasks (``[processors.NAME]``): its scheduling policy."""

    policy: str = "fixed-priority"


@dataclass(frozen=True)
class NetworkOptions:
    """A network (``[networks.NAME]``): latency per frame, bandwidth, losses, seed."""

    latency: Distribution | None = None
    bandwidth: float = math.inf
    loss: LossModel | None = None
    seed: int = 0


@dataclass(frozen=True)
class TimingConfig:
    """Every timing model of a master: per component, and the shared resources.

    Raises
    ------
    ConfigError
        A component names a processor or a network that is not declared, a task on a
        fixed-priority processor has no priority, or a delay is given with a processor
        (the processor's schedule gives the delay).
    """

    components: Mapping[str, TimingOptions] = field(default_factory=dict)
    processors: Mapping[str, ProcessorOptions] = field(default_factory=dict)
    networks: Mapping[str, NetworkOptions] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, t in self.components.items():
            key = f"components.{name}.timing"
            if t.cpu is not None:
                if t.cpu not in self.processors:
                    raise ConfigError(f"no processor {t.cpu!r} is declared (processors: "
                                      f"{', '.join(self.processors) or 'none'})",
                                      key=f"{key}.cpu", value=t.cpu)
                if t.delay is not None:
                    raise ConfigError("give either a delay or a cpu (the processor's "
                                      "schedule gives the delay)", key=f"{key}.delay",
                                      value="distribution")
                if t.execution_time is None:
                    raise ConfigError("a task on a processor needs an execution_time",
                                      key=f"{key}.execution_time")
                if self.processors[t.cpu].policy == "fixed-priority" and t.priority is None:
                    raise ConfigError(f"a task on the fixed-priority processor {t.cpu!r} "
                                      f"needs a priority", key=f"{key}.priority")
            else:
                for k in ("priority", "execution_time", "deadline"):
                    if getattr(t, k) is not None:
                        raise ConfigError(f"{k} needs a cpu", key=f"{key}.{k}",
                                          value=getattr(t, k)
                                          if not isinstance(getattr(t, k), Distribution)
                                          else "distribution")
            for k in ("sensor_network", "actuator_network"):
                net = getattr(t, k)
                if net is not None and net not in self.networks:
                    raise ConfigError(f"no network {net!r} is declared (networks: "
                                      f"{', '.join(self.networks) or 'none'})",
                                      key=f"{key}.{k}", value=net)


def parse_loss(c: Checker, value: Any, key: str, *, on_loss: bool = True) -> LossModel:
    """Check a loss table (``{model = "bernoulli", p = 0.1, on_loss = "hold"}``).

    Parameters
    ----------
    c : Checker
        The file's checker.
    value : object
        The table.
    key : str
        Its dotted key.
    on_loss : bool, optional
        Whether the table may say ``on_loss`` (a network's loss table may not: what
        replaces a value lost on a network is the component's choice).

    Returns
    -------
    LossModel

    Raises
    ------
    ConfigError
        An unknown model or key, a probability outside [0, 1], ``mean_burst < 1``, both
        ``p_bg`` and ``mean_burst`` or neither, a chain that never leaves the bad state.
    """
    t, model = c.tagged_table(value, key, "model", LOSS_MODELS,
                              excluded=() if on_loss else ("on_loss",))
    prob = {k: c.probability(t[k], f"{key}.{k}") for k in
            ("p", "p_gb", "p_bg", "loss_good", "loss_bad") if k in t}
    on_loss = c.choice(t.get("on_loss", "hold"), f"{key}.on_loss", ON_LOSS)
    if model == "bernoulli":
        return LossModel("bernoulli", p=prob["p"], on_loss=on_loss)
    if ("p_bg" in t) == ("mean_burst" in t):
        raise c.error("give one of p_bg (bad -> good per value) or mean_burst (= 1/p_bg)",
                      key, sorted(t))
    if "mean_burst" in t:
        burst = c.number(t["mean_burst"], f"{key}.mean_burst", minimum=1.0)
        prob["p_bg"] = 1.0 / burst
    if prob["p_bg"] == 0.0 and prob["p_gb"] > 0.0:
        raise c.error("p_bg = 0: the channel would stay in the bad state for ever",
                      f"{key}.p_bg", 0.0)
    return LossModel("gilbert-elliott", p_gb=prob["p_gb"], p_bg=prob["p_bg"],
                     loss_good=prob.get("loss_good", 0.0), loss_bad=prob.get("loss_bad", 1.0),
                     on_loss=on_loss)


def parse_timing(c: Checker, value: Any, key: str,
                 base_dir: pathlib.Path | None) -> TimingOptions:
    """Check a component's ``timing`` table.

    Parameters
    ----------
    c : Checker
        The file's checker.
    value : object
        The table.
    key : str
        Its dotted key (``components.ctrl.timing``).
    base_dir : pathlib.Path or None
        The folder empirical files are resolved against.

    Returns
    -------
    TimingOptions
    """
    t = c.table(value, key)
    c.keys(t, TIMING_KEYS, key)
    k = (lambda name: f"{key}.{name}")
    def dist(name: str) -> Distribution | None:
        return None if name not in t else parse_distribution(
            c, t[name], k(name), base_dir, minimum=None if name == "jitter" else 0.0)

    def loss(name: str) -> LossModel | None:
        return None if name not in t else parse_loss(c, t[name], k(name))

    def text(name: str) -> str | None:
        return None if name not in t else Text(nonempty=True).check(c, t[name], k(name))

    return TimingOptions(
        seed=Integer(minimum=0).check(c, t.get("seed", 0), k("seed")),
        drift_ppm=c.number(t.get("drift_ppm", 0.0), k("drift_ppm")),
        actuation_rounding=Choice(ROUNDING).check(c, t.get("actuation_rounding", "next"),
                                                  k("actuation_rounding")),
        priority=None if "priority" not in t else c.number(t["priority"], k("priority")),
        deadline=Number(positive=True, optional=True).check(c, t.get("deadline"),
                                                            k("deadline")),
        frame_bytes=c.number(t.get("frame_bytes", 0.0), k("frame_bytes"), minimum=0.0),
        delay=dist("delay"), jitter=dist("jitter"), execution_time=dist("execution_time"),
        sensor_loss=loss("sensor_loss"), actuator_loss=loss("actuator_loss"), cpu=text("cpu"),
        sensor_network=text("sensor_network"), actuator_network=text("actuator_network"))


def parse_processor(c: Checker, value: Any, key: str) -> ProcessorOptions:
    """Check a ``[processors.NAME]`` table (``policy``)."""
    t = c.fields(c.table(value, key), {"policy": Choice(POLICIES)}, key)
    return ProcessorOptions(**t)


def parse_network(c: Checker, value: Any, key: str,
                  base_dir: pathlib.Path | None) -> NetworkOptions:
    """Check a ``[networks.NAME]`` table (``latency``, ``bandwidth``, ``loss``, ``seed``)."""
    t = c.table(value, key)
    c.keys(t, ("latency", "bandwidth", "loss", "seed"), key)
    return NetworkOptions(
        latency=None if "latency" not in t else
        parse_distribution(c, t["latency"], f"{key}.latency", base_dir),
        bandwidth=c.number(t.get("bandwidth", math.inf), f"{key}.bandwidth", positive=True,
                           allow_inf=True),
        loss=None if "loss" not in t else parse_loss(c, t["loss"], f"{key}.loss", on_loss=False),
        seed=Integer(minimum=0).check(c, t.get("seed", 0), f"{key}.seed"))


def parse_config(c: Checker, components: Mapping[str, Any], processors: Any, networks: Any,
                 base_dir: pathlib.Path | None) -> TimingConfig:
    """The :class:`TimingConfig` of a scenario: components' ``timing`` tables (by name)
    and the ``[processors]`` and ``[networks]`` tables; a cross-reference mistake is
    located in the file."""
    procs = {name: parse_processor(c, t, f"processors.{name}")
             for name, t in c.table(processors, "processors").items()}
    nets = {name: parse_network(c, t, f"networks.{name}", base_dir)
            for name, t in c.table(networks, "networks").items()}
    comps = {name: parse_timing(c, t, f"components.{name}.timing", base_dir)
             for name, t in components.items()}
    try:
        return TimingConfig(comps, procs, nets)
    except ConfigError as exc:
        raise c.located(exc) from None
