"""Python components of the timing tests: a first-order plant with an exact
discretisation, a proportional controller that notes the instants it samples at."""

from __future__ import annotations

import math

import numpy as np

from cosim.components.component import Component


class FirstOrderPlant(Component):
    """``dx/dt = -a x + b u``, ``y = x``, stepped exactly for a held ``u``:
    ``x(t + h) = e^{-a h} x + (b/a)(1 - e^{-a h}) u``.

    ``variable_steps = False`` makes it decline variable communication steps (as an
    FMU without canHandleVariableCommunicationStepSize); it still takes them, and notes
    every step in :attr:`steps`.
    """

    input_names = ("u",)
    output_names = ("x",)
    input_start = {"u": 0.0}
    direct_feedthrough: dict = {}

    def __init__(self, name: str, *, a: float = 1.0, b: float = 1.0, x0: float = 1.0,
                 variable_steps: bool = True, sample_period: float | None = None) -> None:
        self.name, self.a, self.b, self.x0 = name, a, b, x0
        self._variable_steps = variable_steps
        self.sample_period = sample_period
        self.steps: list[tuple[float, float, float]] = []

    @property
    def handles_variable_steps(self) -> bool:
        return self._variable_steps

    def setup(self, start_time: float) -> None:
        self.x, self.u = self.x0, 0.0

    def set_inputs(self, values: np.ndarray) -> None:
        self.u = float(values[0])

    def evaluate(self) -> np.ndarray:
        return np.array([self.x])

    def step(self, time: float, step_size: float) -> None:
        self.steps.append((time, step_size, self.u))
        e = math.exp(-self.a * step_size)
        self.x = e * self.x + self.b / self.a * (1.0 - e) * self.u

    def get_state(self) -> object:
        return (self.x, self.u, len(self.steps))

    def set_state(self, state: object) -> None:
        self.x, self.u, n = state  # type: ignore[misc]
        del self.steps[n:]


class Proportional(Component):
    """``u = -k x`` (no state); notes the times it is stepped from in :attr:`instants`."""

    input_names = ("x",)
    output_names = ("u",)
    input_start = {"x": 0.0}
    direct_feedthrough = {"u": frozenset({"x"})}

    def __init__(self, name: str, *, k: float = 2.0, sample_period: float | None = None) -> None:
        self.name, self.k, self.sample_period = name, k, sample_period
        self.instants: list[float] = []
        self.received: list[float] = []

    def setup(self, start_time: float) -> None:
        self.x = 0.0

    def set_inputs(self, values: np.ndarray) -> None:
        self.x = float(values[0])

    def evaluate(self) -> np.ndarray:
        return np.array([-self.k * self.x])

    def step(self, time: float, step_size: float) -> None:
        self.instants.append(time)
        self.received.append(self.x)

    def get_state(self) -> object:
        return (self.x, len(self.instants))

    def set_state(self, state: object) -> None:
        self.x, n = state  # type: ignore[misc]
        del self.instants[n:], self.received[n:]


def analytic_delayed_loop(T: float, d: float, n: int, a: float = 1.0, b: float = 1.0,
                          x0: float = 1.0, *, k: float) -> np.ndarray:
    """``x(t_k)`` of ``dx/dt = -a x + b u`` with ``u = -k x(t_k)`` acting over
    ``[t_k + d, t_{k+1} + d)`` (``0 <= d < T``; ``u = 0`` before ``d``), exactly: the
    reference of the loop of :class:`FirstOrderPlant` (or the LinearODE FMU) and a
    proportional controller of gain ``k`` sampling every ``T`` with a delay ``d``."""

    def free(x, u, h):
        e = math.exp(-a * h)
        return e * x + b / a * (1 - e) * u

    x, u_old, out = x0, 0.0, [x0]
    for _ in range(n):
        u_new = -k * x
        x = free(free(x, u_old, d), u_new, T - d)
        u_old = u_new
        out.append(x)
    return np.array(out)


HERE = __import__("pathlib").Path(__file__).parent


def toml_value(v: object) -> str:
    """A Python value as a TOML value (inline tables and arrays)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def scenario_text(timing: dict, *, period: float = 0.01, stop: float = 1.0,
                  step: float = 0.001, extra: str = "") -> str:
    """A scenario file: the Python plant and controller of this module, the controller
    with the ``timing`` table given (``extra``: more tables, e.g. processors)."""
    module = HERE / "timing_components.py"
    lines = [f"[simulation]\nstop = {stop!r}\nstep = {step!r}",
             f'[components.plant]\nclass = "{module}:FirstOrderPlant"',
             f'[components.ctrl]\nclass = "{module}:Proportional"\n'
             f"sample_period = {period!r}\n"
             + "".join(f"timing.{k} = {toml_value(v)}\n" for k, v in timing.items()),
             extra]
    return 'connections = ["plant.x -> ctrl.x", "ctrl.u -> plant.u"]\n' + "\n".join(lines)
