"""Timing models of sampled components: when each sample is taken, whether its
measurement arrives, when its output acts and whether it arrives.

The models (``docs/master.md``, "Timing models") are the options of a component's
``timing`` table and of the scenario's ``[processors]`` and ``[networks]`` tables:

* :mod:`cosim.timing.distributions`: random delays (constant, uniform, discrete pmf,
  truncated normal, an empirical list of measured latencies from a file);
* :mod:`cosim.timing.dropouts`: sample losses (Bernoulli, Gilbert-Elliott);
* :mod:`cosim.timing.drift`: a controller clock running fast or slow (ppm);
* :mod:`cosim.timing.schedule`: tasks on a shared processor (fixed-priority
  preemptive, EDF), each job's release, start and finish;
* :mod:`cosim.timing.network`: links with a latency distribution, a bandwidth and
  losses, shared FIFO by the frames sent on them;
* :mod:`cosim.timing.options`: the options, checked (:mod:`cosim.validation`);
* :mod:`cosim.timing.samples`: all of it turned into one
  :class:`~cosim.timing.samples.SampleSchedule` per component, drawn once from the
  seeds when the master is made; the master consumes only these arrays.
"""

from .options import LossModel, NetworkOptions, ProcessorOptions, TimingConfig, TimingOptions
from .samples import SampleSchedule, make_schedules

__all__ = ["TimingOptions", "LossModel", "ProcessorOptions", "NetworkOptions", "TimingConfig",
           "SampleSchedule", "make_schedules"]
