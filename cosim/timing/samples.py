"""The timing models turned into one schedule per sampled component, once per run.

For every sample ``k`` of a component with a ``timing`` table, :func:`make_schedules`
decides, from the seeds, before the run:

1. the sampling instant: the nominal instant of the component's clock
   (:mod:`cosim.timing.drift`) plus the jitter offset (sample 0 at the start time),
   rounded to the nearest communication point (the measurement is read at a point of the
   grid: ``sample_point``, ``sample_time``);
2. whether the measurement arrives (``sample_lost``: the sensor loss model, or its frame
   lost on the sensor network) and when (``ready``: the sampling instant, plus the
   sensor network's transit when the frame arrives);
3. when the output is computed (``output_time``): ``ready`` plus the delay drawn from the
   component's distribution, or, on a processor, the finish of its job released at
   ``ready`` (:mod:`cosim.timing.schedule`; ``start``, ``finish``);
4. when the output acts (``actuation_time``: ``output_time`` plus the actuator network's
   transit) and whether it arrives (``actuation_lost``: the actuator loss model, or the
   frame lost);
5. where the master applies it: an instant on the grid at that point; an instant
   between points ``t_n < a < t_{n+1}`` inside the step from ``t_n`` when every
   receiver of the outputs can take variable steps (``split``), else at the point the
   component's ``actuation_rounding`` gives (``"next"``: the first point at or after
   ``a``; ``"nearest"``).  An output never acts in the exchange of its own sample (the
   component computes after it): an instant that falls there acts at the start of the
   step from it (split) or at the next point (rounded);
6. which outputs are applied: the actuator keeps the newest sample; an output that
   arrives after a newer one is discarded; a lost output is skipped (``on_loss =
   "hold"``) or applies zeros at its instant (``"zero"``).

The master (:mod:`cosim.master.loop`) consumes only these arrays.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cosim.errors import ConfigError

from .distributions import Distribution
from .drift import nominal_instants
from .dropouts import bernoulli_losses, gilbert_elliott_losses
from .network import transmit
from .options import LossModel, TimingConfig, TimingOptions
from .schedule import schedule_jobs

__all__ = ["SampleSchedule", "make_schedules", "STREAMS", "TIMING_COLUMNS"]

log = logging.getLogger(__name__)

#: The random stream of each model: ``numpy.random.default_rng([seed, stream])``.
STREAMS = {"jitter": 0, "delay": 1, "sensor_loss": 2, "actuator_loss": 3,
           "execution_time": 4, "sensor_network": 5, "actuator_network": 6}
#: The columns of :meth:`SampleSchedule.table` (and of ``timing.csv``).
TIMING_COLUMNS = ("component", "sample", "nominal_time", "sample_time", "sample_lost",
                  "start", "finish", "actuation_time", "delay", "actuation_lost", "applied",
                  "applied_time")


@dataclass
class SampleSchedule:
    """One component's samples (arrays of one entry per sample ``k``) and the
    actuation events the master applies, in time order.

    Attributes
    ----------
    name : str
        The component.
    nominal_time : numpy.ndarray
        The instant the sample was due (clock drift and jitter), before rounding.
    sample_point, sample_time : numpy.ndarray
        The communication point the measurement is read at, and its time.
    sample_lost : numpy.ndarray
        bool: the measurement does not arrive.
    start, finish : numpy.ndarray
        The job's start and finish on its processor (NaN without one).
    actuation_time : numpy.ndarray
        When the output acts (exact).
    actuation_lost : numpy.ndarray
        bool: the output does not arrive.
    applied : numpy.ndarray
        bool: the output (or, lost with ``on_loss = "zero"``, zeros) is applied.
    applied_time : numpy.ndarray
        When an applied output acts in the run (its instant, or the point it is rounded
        to); NaN when not applied.
    sensor_zero, actuator_zero : bool
        A lost measurement / output is replaced by zeros (else held).
    events : numpy.ndarray
        The applied samples in the order they act.
    event_point : numpy.ndarray
        The point of each event: applied at the start of that point (``event_split``
        False), or inside the step from it (True) at ``event_time``.
    event_split, event_zero : numpy.ndarray
        bool per event: inside a step; zeros instead of the output.
    event_time : numpy.ndarray
        The time each event acts.
    rounded : int
        Number of instants between points that were rounded to a point.
    """

    name: str
    nominal_time: np.ndarray
    sample_point: np.ndarray
    sample_time: np.ndarray
    sample_lost: np.ndarray
    start: np.ndarray
    finish: np.ndarray
    actuation_time: np.ndarray
    actuation_lost: np.ndarray
    applied: np.ndarray
    applied_time: np.ndarray
    sensor_zero: bool
    actuator_zero: bool
    events: np.ndarray
    event_point: np.ndarray
    event_split: np.ndarray
    event_zero: np.ndarray
    event_time: np.ndarray
    rounded: int = 0

    @property
    def n_samples(self) -> int:
        """The number of samples in the run."""
        return len(self.sample_point)

    @property
    def delay(self) -> np.ndarray:
        """The input-output delays ``actuation_time - sample_time``."""
        return self.actuation_time - self.sample_time

    def table(self) -> dict[str, np.ndarray]:
        """The per-sample arrays by :data:`TIMING_COLUMNS` name (``timing.csv``)."""
        n = self.n_samples
        return {"component": np.full(n, self.name, dtype=object),
                "sample": np.arange(n), "nominal_time": self.nominal_time,
                "sample_time": self.sample_time, "sample_lost": self.sample_lost,
                "start": self.start, "finish": self.finish,
                "actuation_time": self.actuation_time, "delay": self.delay,
                "actuation_lost": self.actuation_lost, "applied": self.applied,
                "applied_time": self.applied_time}


def _rng(seed: int, model: str) -> np.random.Generator:
    return np.random.default_rng([seed, STREAMS[model]])


def _losses(model: LossModel | None, rng: np.random.Generator, n: int) -> np.ndarray:
    if model is None:
        return np.zeros(n, dtype=bool)
    if model.model == "bernoulli":
        return bernoulli_losses(rng, n, model.p)
    return gilbert_elliott_losses(rng, n, model.p_gb, model.p_bg, model.loss_good,
                                  model.loss_bad)


def _draw(d: Distribution | None, rng: np.random.Generator, n: int) -> np.ndarray:
    return np.zeros(n) if d is None else d.sample(rng, n)


def _sample_points(name: str, t: TimingOptions, period: float, t0: float, H: float,
                   N: int) -> tuple[np.ndarray, np.ndarray]:
    """The nominal instants and the points of the samples within the run."""
    rate = 1.0 + t.drift_ppm * 1e-6
    if not rate > 0:
        raise ConfigError("expected a drift above -1e6 ppm (a clock that runs)",
                          key=f"components.{name}.timing.drift_ppm", value=t.drift_ppm)
    margin = 2 + (0 if t.jitter is None else
                  int(math.ceil(max(abs(t.jitter.low), abs(t.jitter.high)) / period)))
    k_est = int(math.floor(N * H * rate / period)) + 1 + margin
    nominal = nominal_instants(t0, period, k_est, t.drift_ppm)
    offset = _draw(t.jitter, _rng(t.seed, "jitter"), k_est)
    offset[0] = 0.0
    nominal = nominal + offset
    points = np.floor((nominal - t0) / H + 0.5).astype(np.int64)
    keep = points <= N
    if not keep.all():
        first_out = int(np.argmin(keep))
        keep[first_out:] = False
    nominal, points = nominal[keep], points[keep]
    if len(points) > 1 and not (np.diff(points) > 0).all():
        k = int(np.argmin(np.diff(points) > 0))
        raise ConfigError(f"samples {k} and {k + 1} of {name!r} fall on the same communication "
                          f"point (t = {t0 + points[k] * H:.9g}): the jitter or the drift moves "
                          f"them closer than one step ({H!r}); use a finer step or less jitter",
                          key=f"components.{name}.timing.jitter", value="distribution")
    return nominal, points


def _network_transit(config: TimingConfig, names: Sequence[str], direction: str,
                     sent: Mapping[str, np.ndarray]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per component using a network in ``direction`` (``"sensor_network"`` or
    ``"actuator_network"``): arrival times and losses of its frames."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for net_name, net in config.networks.items():
        users = [n for n in names if getattr(config.components[n], direction) == net_name]
        if not users:
            continue
        total = sum(len(sent[n]) for n in users)
        rng = np.random.default_rng([net.seed, STREAMS[direction]])
        latency = _draw(net.latency, rng, total)
        lost = _losses(net.loss, rng, total)
        result = transmit([sent[n] for n in users],
                          [config.components[n].frame_bytes for n in users],
                          net.bandwidth, latency, lost)
        for n, tr in zip(users, result, strict=True):
            out[n] = (tr.arrival, tr.lost)
    return out


def make_schedules(config: TimingConfig, names: Sequence[str], periods: Mapping[str, float],
                   t0: float, H: float, N: int,
                   splittable: Mapping[str, bool]) -> dict[str, SampleSchedule]:
    """Draw every timed component's :class:`SampleSchedule` (see the module docstring).

    Parameters
    ----------
    config : TimingConfig
        The timing models.
    names : sequence of str
        The timed components, in declaration order (the order frames and jobs of the
        same instant are served in).
    periods : mapping of str to float
        Their sample periods.
    t0, H : float
        The start time and the communication step.
    N : int
        The last point of the run.
    splittable : mapping of str to bool
        Per component: every receiver of its outputs can take a step split at an
        instant between communication points.

    Returns
    -------
    dict of str to SampleSchedule

    Raises
    ------
    ConfigError
        Two samples of a component fall on the same point.
    """
    models = {n: config.components[n] for n in names}
    nominal, points, times, lost_in, ready = {}, {}, {}, {}, {}
    for n, t in models.items():
        nominal[n], points[n] = _sample_points(n, t, periods[n], t0, H, N)
        times[n] = t0 + points[n] * H
        lost_in[n] = _losses(t.sensor_loss, _rng(t.seed, "sensor_loss"), len(points[n]))
    sensor = _network_transit(config, names, "sensor_network", times)
    for n in models:
        ready[n] = times[n].copy()
        if n in sensor:   # a lost frame: the job runs at the sampling instant, on held values
            arrival, lost = sensor[n]
            lost_in[n] = lost_in[n] | lost
            ready[n] = np.where(lost, times[n], arrival)
    start = {n: np.full(len(points[n]), np.nan) for n in models}
    finish = {n: np.full(len(points[n]), np.nan) for n in models}
    output = {}
    for cpu_name, cpu in config.processors.items():
        tasks = [n for n in names if models[n].cpu == cpu_name]
        if not tasks:
            continue
        jobs = schedule_jobs([ready[n] for n in tasks],
                             [_draw(models[n].execution_time, _rng(models[n].seed,
                                                                    "execution_time"),
                                    len(ready[n])) for n in tasks], cpu.policy,
                             priorities=[models[n].priority or 0.0 for n in tasks],
                             deadlines=[models[n].deadline or periods[n] for n in tasks])
        for n, j in zip(tasks, jobs, strict=True):
            start[n], finish[n], output[n] = j.start, j.finish, j.finish
    for n, t in models.items():
        if n not in output:
            output[n] = ready[n] + _draw(t.delay, _rng(t.seed, "delay"), len(ready[n]))
    actuation = dict(output)
    lost_out = {n: _losses(t.actuator_loss, _rng(t.seed, "actuator_loss"), len(points[n]))
                for n, t in models.items()}
    for n, (arrival, lost) in _network_transit(config, names, "actuator_network",
                                               output).items():
        actuation[n] = arrival
        lost_out[n] = lost_out[n] | lost
    return {n: _events(n, models[n], t0, H, nominal[n], points[n], times[n], lost_in[n],
                       start[n], finish[n], actuation[n], lost_out[n], splittable[n])
            for n in names}


def _events(name: str, t: TimingOptions, t0: float, H: float, nominal: np.ndarray,
            points: np.ndarray, times: np.ndarray, lost_in: np.ndarray, start: np.ndarray,
            finish: np.ndarray, actuation: np.ndarray, lost_out: np.ndarray,
            splittable: bool) -> SampleSchedule:
    """Where each output acts, and which are applied (steps 5 and 6)."""
    x = (actuation - t0) / H
    nearest = np.floor(x + 0.5)
    on_grid = np.abs(nearest - x) <= 1e-9 * np.maximum(np.abs(x), 1.0)
    if splittable:
        point = np.where(on_grid, nearest, np.floor(x)).astype(np.int64)
        split = ~on_grid
        own = point <= points           # acts in its own sample's exchange: split at t_k
        split = split | own
        point = np.where(own, points, point)
        rounded = 0
    else:
        up = np.where(on_grid, nearest, np.ceil(x))
        point = (up if t.actuation_rounding == "next" else nearest).astype(np.int64)
        point = np.maximum(point, points + 1)
        split = np.zeros(len(points), dtype=bool)
        rounded = int((~on_grid).sum())
    effective = np.where(split, actuation, t0 + point * H)
    zero_on_loss = t.actuator_loss is not None and t.actuator_loss.on_loss == "zero"
    candidate = ~lost_out | zero_on_loss
    k_all = np.arange(len(points))
    cand = k_all[candidate]
    order = cand[np.lexsort((cand, effective[cand]))]     # by time, then by sample
    newest_before = np.concatenate(([-1], np.maximum.accumulate(order)[:-1])) \
        if len(order) else order
    accepted = order[order > newest_before]
    applied = np.zeros(len(points), dtype=bool)
    applied[accepted] = True
    applied_time = np.where(applied, effective, np.nan)
    return SampleSchedule(
        name=name, nominal_time=nominal, sample_point=points, sample_time=times,
        sample_lost=lost_in, start=start, finish=finish, actuation_time=actuation,
        actuation_lost=lost_out, applied=applied, applied_time=applied_time,
        sensor_zero=t.sensor_loss is not None and t.sensor_loss.on_loss == "zero",
        actuator_zero=zero_on_loss, events=accepted, event_point=point[accepted],
        event_split=split[accepted], event_zero=lost_out[accepted],
        event_time=effective[accepted], rounded=rounded)
