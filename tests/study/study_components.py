"""Tiny Python components for scenario sweeps in the study tests (no FMU: fast).

``Integrator``: x' = u, stepped exactly for a held input (x += u h).
``PGain``: sampled proportional controller u = -gain (x - ref), direct feedthrough.
Closed loop with sample period h = communication step, no delay:
e_{k+1} = (1 - gain h) e_k, e = x - ref.
"""

import os
import time

import numpy as np

from cosim.components.component import Component
from cosim.errors import ConfigError


class Integrator(Component):
    input_names = ("u",)
    output_names = ("x",)
    input_start = {"u": 0.0}
    direct_feedthrough = {}

    def __init__(self, name, *, sample_period=None, x0=0.0, counter="", sleep=0.0):
        self.name = name
        self.sample_period = sample_period
        self.x0 = float(x0)
        self.counter = counter
        self.sleep = float(sleep)

    def setup(self, start_time):
        self.x = self.x0
        self.u = 0.0
        self._stepped = False
        if self.counter:  # one line per run, to count computations
            fd = os.open(self.counter, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
            os.write(fd, f"{os.getpid()}\n".encode())
            os.close(fd)
        if self.sleep:
            time.sleep(self.sleep)

    def set_inputs(self, values):
        self.u = float(values[0])

    def evaluate(self):
        return np.array([self.x])

    def step(self, t, step_size):
        if not self._stepped:  # env STUDY_SLOW_STEP="h:seconds": a slow run at that step
            self._stepped = True
            spec = os.environ.get("STUDY_SLOW_STEP")
            if spec and abs(step_size - float(spec.split(":")[0])) < 1e-12:
                time.sleep(float(spec.split(":")[1]))
        self.x = self.x + self.u * step_size


class PGain(Component):
    input_names = ("x",)
    output_names = ("u",)
    input_start = {"x": 0.0}
    direct_feedthrough = {"u": frozenset({"x"})}

    def __init__(self, name, *, sample_period=None, gain=1.0, ref=1.0):
        self.name = name
        self.sample_period = sample_period
        if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not gain > 0:
            raise ConfigError("gain must be a positive number", key=f"{name}.gain", value=gain)
        self.gain = float(gain)
        self.ref = float(ref)

    def setup(self, start_time):
        self.xin = 0.0

    def set_inputs(self, values):
        self.xin = float(values[0])

    def evaluate(self):
        return np.array([-self.gain * (self.xin - self.ref)])

    def step(self, time, step_size):
        pass
