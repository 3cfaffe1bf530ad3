"""Signal sources: Python components without inputs.

Every source has one output per signal (default name ``y``) and no direct
feedthrough.  A source is a function of time only: the master tells it the exact
communication time ``t_n = t0 + n*H`` through :meth:`Source.set_time` before it is
evaluated, so source values on the grid are exact (no accumulated time).

Being functions of time alone, sources also give their values on the whole
communication grid at once (:meth:`Source.outputs_on_grid`, vectorised with numpy
where that is bit-identical to the evaluation at each time): the master tabulates
them when a run starts and copies a row per point instead of evaluating them.

Constructors follow the Python component convention
``Cls(name, *, sample_period=None, **parameters)``.  Every source accepts
``unit = "N"`` and ``quantity = "disturbance force"``: the outputs' labels in figures.

>>> s = Step("s", time=0.5, initial=-1.0, final=3.0)
>>> s.setup(0.0)
>>> s.set_time(0.25); s.evaluate()
array([-1.])
>>> s.set_time(0.5); s.evaluate()
array([3.])
"""

from __future__ import annotations

import csv
import math
import pathlib
from collections.abc import Mapping, Sequence

import numpy as np

from cosim.errors import ConfigError
from cosim.expressions.expression import compile_expression, evaluate_on_grid

from .component import Component

__all__ = [
    "Source", "Constant", "Step", "Ramp", "Sine", "Table", "Expression", "WhiteNoise",
    "SOURCE_TYPES",
]


def _real(name: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} must be a number", key=f"{name}.{key}", value=value)
    return float(value)


class Source(Component):
    """Base class of time-only sources.

    Subclasses implement :meth:`value` (a float vector at time ``t``).
    """

    direct_feedthrough: dict = {}
    input_names: tuple[str, ...] = ()
    input_start: dict = {}
    _signal_info: Mapping[str, object] | None = None   # set: replaces the derived one

    def __init__(self, name: str, *, sample_period: float | None = None,
                 output: str = "y", unit: str = "", quantity: str = "") -> None:
        self.name = name
        for key, text in (("unit", unit), ("quantity", quantity)):
            if not isinstance(text, str):
                raise ConfigError(f"{key} must be a string", key=f"{name}.{key}", value=text)
        #: unit and quantity of every output (figures' axis labels), see cosim.components.signals
        self.unit, self.quantity = unit, quantity
        self.sample_period = sample_period
        if not isinstance(output, str) or not output.isidentifier():
            raise ConfigError("output must be a port name (an identifier)",
                              key=f"{name}.output", value=output)
        self.output_names = (output,)
        self._t = 0.0

    @property
    def signal_info(self) -> Mapping[str, object]:
        """Each output's quantity, symbol (the port name) and unit (options ``unit``,
        ``quantity``); a mapping assigned to it replaces them, as on any
        :class:`~cosim.components.component.Component`."""
        if self._signal_info is not None:
            return self._signal_info
        return {n: {"quantity": self.quantity, "symbol": n, "unit": self.unit}
                for n in self.output_names}

    @signal_info.setter
    def signal_info(self, info: Mapping[str, object]) -> None:
        self._signal_info = info

    def value(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        """Return the output vector at time ``t``."""
        raise NotImplementedError

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        """The outputs at each of ``times``, bit-identical to ``set_time(t); evaluate()``.

        The master calls it once per run with the communication times; it then copies
        row ``n`` at each due point instead of calling ``set_time`` / ``evaluate`` /
        ``step`` (a source depends on time alone).  The default evaluates
        :meth:`value` at each time; subclasses vectorise it where that gives the same
        bits.

        Parameters
        ----------
        times : numpy.ndarray
            The times ``t_n`` (float64).

        Returns
        -------
        numpy.ndarray or None
            Shape ``(len(times), len(output_names))``; ``None`` when the source raises
            at some time (it is then evaluated point by point, failing where it fails).
        """
        try:
            rows = [self.value(t) for t in np.asarray(times, dtype=float).tolist()]
        except Exception:  # noqa: BLE001 - evaluated point by point instead
            return None
        return np.array(rows, dtype=float).reshape(len(rows), len(self.output_names))

    def setup(self, start_time: float) -> None:
        self._t = float(start_time)

    def set_time(self, time: float) -> None:
        """Set the exact current communication time (called by the master)."""
        self._t = time

    def set_inputs(self, values: np.ndarray) -> None:
        pass

    def evaluate(self) -> np.ndarray:
        return self.value(self._t)

    def step(self, time: float, step_size: float) -> None:
        self._t = time + step_size

    def get_state(self) -> object:
        return self._t

    def set_state(self, state: object) -> None:
        self._t = float(state)  # type: ignore[arg-type]


class Constant(Source):
    """``y = value``."""

    def __init__(self, name: str, *, sample_period: float | None = None, value: float = 0.0,
                 output: str = "y", unit: str = "", quantity: str = "") -> None:
        super().__init__(name, sample_period=sample_period, output=output, unit=unit,
                         quantity=quantity)
        self._y = np.array([_real(name, "value", value)])

    def value(self, t: float) -> np.ndarray:
        return self._y.copy()

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        return np.full((len(times), 1), self._y[0])


class Step(Source):
    """``y = initial`` for ``t < time``, ``y = final`` for ``t >= time``."""

    def __init__(self, name: str, *, sample_period: float | None = None, time: float = 0.0,
                 initial: float = 0.0, final: float = 1.0, output: str = "y", unit: str = "",
                 quantity: str = "") -> None:
        super().__init__(name, sample_period=sample_period, output=output, unit=unit,
                         quantity=quantity)
        self.time = _real(name, "time", time)
        self.initial = _real(name, "initial", initial)
        self.final = _real(name, "final", final)

    def value(self, t: float) -> np.ndarray:
        return np.array([self.final if t >= self.time else self.initial])

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        t = np.asarray(times, dtype=float)
        return np.where(t >= self.time, self.final, self.initial).reshape(-1, 1)


class Ramp(Source):
    """``y = offset + slope*(t - start_time)`` clipped to ``[start_time, stop_time]``."""

    def __init__(self, name: str, *, sample_period: float | None = None, slope: float = 1.0,
                 start_time: float = 0.0, stop_time: float = math.inf, offset: float = 0.0,
                 output: str = "y", unit: str = "", quantity: str = "") -> None:
        super().__init__(name, sample_period=sample_period, output=output, unit=unit,
                         quantity=quantity)
        self.slope = _real(name, "slope", slope)
        self.start_time = _real(name, "start_time", start_time)
        self.stop_time = _real(name, "stop_time", stop_time)
        self.offset = _real(name, "offset", offset)
        if self.stop_time < self.start_time:
            raise ConfigError("stop_time must not be before start_time",
                              key=f"{name}.stop_time", value=stop_time)

    def value(self, t: float) -> np.ndarray:
        tau = min(max(t, self.start_time), self.stop_time) - self.start_time
        return np.array([self.offset + self.slope * tau])


class Sine(Source):
    """``y = offset + amplitude*sin(2*pi*frequency*t + phase)`` (frequency in Hz)."""

    def __init__(self, name: str, *, sample_period: float | None = None, amplitude: float = 1.0,
                 frequency: float = 1.0, phase: float = 0.0, offset: float = 0.0,
                 output: str = "y", unit: str = "", quantity: str = "") -> None:
        super().__init__(name, sample_period=sample_period, output=output, unit=unit,
                         quantity=quantity)
        self.amplitude = _real(name, "amplitude", amplitude)
        self.frequency = _real(name, "frequency", frequency)
        self.phase = _real(name, "phase", phase)
        self.offset = _real(name, "offset", offset)

    def value(self, t: float) -> np.ndarray:
        return np.array([self.offset + self.amplitude
                         * math.sin(2.0 * math.pi * self.frequency * t + self.phase)])

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        # the same operations in the same order as value(); math.sin per element
        # (numpy's sin may differ from the C library's in the last bit)
        arg = 2.0 * math.pi * self.frequency * np.asarray(times, dtype=float) + self.phase
        s = np.array(list(map(math.sin, arg.tolist())), dtype=float)
        return (self.offset + self.amplitude * s).reshape(-1, 1)


class Expression(Source):
    """``y = f(t)`` for a safe arithmetic expression (see :mod:`cosim.expressions.expression`)."""

    def __init__(self, name: str, *, sample_period: float | None = None, expression: str = "0",
                 output: str = "y", unit: str = "", quantity: str = "") -> None:
        super().__init__(name, sample_period=sample_period, output=output, unit=unit,
                         quantity=quantity)
        self.expression = expression
        self._f = compile_expression(expression, key=f"{name}.expression")

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_f")
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._f = compile_expression(self.expression, key=f"{self.name}.expression")

    def value(self, t: float) -> np.ndarray:
        return np.array([self._f(t)])

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        y = evaluate_on_grid(self.expression, np.asarray(times, dtype=float))
        return None if y is None else y.reshape(-1, 1)


class Table(Source):
    """Piecewise signals from a table: a CSV file or inline ``time``/``values``.

    Parameters
    ----------
    name : str
        Component name.
    file : str, optional
        CSV file with a header row; the first column is time, each further column
        one output named by its header.
    time, values : sequence of float, optional
        Inline table (one output named ``output``); used when ``file`` is not given.
    interpolation : {"hold", "linear"}
        ``hold``: the last table value at or before ``t`` (zero-order hold);
        ``linear``: linear interpolation.  A repeated time stamp is a step change
        (the later row applies from that time on).  Outside the table the first or
        last row is held.
    """

    path_parameters = ("file",)

    def __init__(self, name: str, *, sample_period: float | None = None,
                 file: str | None = None, time: Sequence[float] | None = None,
                 values: Sequence[float] | None = None, interpolation: str = "linear",
                 output: str = "y", unit: str = "", quantity: str = "") -> None:
        super().__init__(name, sample_period=sample_period, output=output, unit=unit,
                         quantity=quantity)
        if interpolation not in ("hold", "linear"):
            raise ConfigError('interpolation must be "hold" or "linear"',
                              key=f"{name}.interpolation", value=interpolation)
        self.interpolation = interpolation
        self.file: str | None
        if file is not None:
            self.file = str(file)
            names, t, y = self._read_csv(pathlib.Path(file))
            self.output_names = names
        else:
            self.file = None
            if time is None or values is None:
                raise ConfigError("a table needs 'file' or both 'time' and 'values'", key=name)
            t = np.asarray(time, dtype=float)
            y = np.asarray(values, dtype=float).reshape(len(t), -1) if len(t) else np.empty((0, 1))
            if y.shape[1] != 1:
                raise ConfigError("inline values must be one number per time",
                                  key=f"{name}.values", value=values)
        if len(t) == 0:
            raise ConfigError("the table is empty", key=f"{name}.file" if file else f"{name}.time",
                              value=file if file else time)
        if np.any(np.diff(t) < 0) or not np.all(np.isfinite(t)):
            raise ConfigError("table times must be finite and non-decreasing",
                              key=f"{name}.file" if file else f"{name}.time",
                              value=file if file else list(t))
        self._t_tab = t
        self._y_tab = y

    def _read_csv(self, path: pathlib.Path) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        key = f"{self.name}.file"
        try:
            with open(path, newline="") as fh:
                rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
        except OSError as exc:
            raise ConfigError(f"cannot read table: {exc.strerror}", key=key,
                              value=str(path)) from None
        if len(rows) < 2 or len(rows[0]) < 2:
            raise ConfigError("expected a header row (time, signal names) and data rows",
                              key=key, value=str(path))
        names = tuple(h.strip().strip('"') for h in rows[0][1:])
        try:
            data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float)
        except ValueError as exc:
            raise ConfigError(f"non-numeric table entry ({exc})", key=key,
                              value=str(path)) from None
        if data.shape[1] != len(names) + 1:
            raise ConfigError("rows must have as many columns as the header", key=key,
                              value=str(path))
        return names, data[:, 0], data[:, 1:]

    def value(self, t: float) -> np.ndarray:
        tt = self._t_tab
        i = int(np.searchsorted(tt, t, side="right"))
        if i == 0:
            return self._y_tab[0].copy()
        if i == len(tt) or self.interpolation == "hold":
            return self._y_tab[i - 1].copy()
        t0, t1 = tt[i - 1], tt[i]
        y0, y1 = self._y_tab[i - 1], self._y_tab[i]
        return y0 + (y1 - y0) * ((t - t0) / (t1 - t0))


#: Source type names used in scenario files (``source = "sine"``).
class WhiteNoise(Source):
    """Gaussian samples held over intervals of ``hold`` seconds: an approximation of
    white noise of ``intensity`` ``W`` (``E w(t) w(s) = W delta(t - s)``).

    ``y(t) = mean + sqrt(W / hold) g_j`` for ``t0 + j hold <= t < t0 + (j+1) hold``, the
    ``g_j`` independent standard normal draws of ``numpy.random.default_rng(seed)`` in
    order (a function of ``j``: a rollback or a rerun gives the same values).  Its
    integral over each interval has the variance ``W hold`` of white noise's; driving
    ``dx = a x dt + dw`` it gives the per-interval variance
    ``W (e^{a hold} - 1)^2 / (a^2 hold)`` instead of ``W (e^{2 a hold} - 1) / (2a)``: a
    relative difference of ``(a hold)^2 / 12`` to leading order.  Choose ``hold`` equal
    to the communication step (or a multiple of it).
    """

    def __init__(self, name: str, *, sample_period: float | None = None,
                 intensity: float = 1.0, hold: float = 1e-3, seed: int = 0,
                 mean: float = 0.0, output: str = "y", unit: str = "",
                 quantity: str = "") -> None:
        super().__init__(name, sample_period=sample_period, output=output, unit=unit,
                         quantity=quantity)
        intensity = _real(name, "intensity", intensity)
        hold = _real(name, "hold", hold)
        if not (math.isfinite(intensity) and intensity >= 0):
            raise ConfigError("intensity must be a finite number >= 0", key=f"{name}.intensity",
                              value=intensity)
        if not (math.isfinite(hold) and hold > 0):
            raise ConfigError("hold must be a finite number > 0 [s]", key=f"{name}.hold",
                              value=hold)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError("seed must be an integer >= 0", key=f"{name}.seed", value=seed)
        self._scale = math.sqrt(intensity / hold)
        self._hold, self._seed, self._mean = hold, seed, _real(name, "mean", mean)
        self._t0 = 0.0
        self._rng = np.random.default_rng(seed)
        self._draws = np.zeros(0)

    def setup(self, start_time: float) -> None:
        super().setup(start_time)
        self._t0 = float(start_time)

    def _samples(self, index: np.ndarray) -> np.ndarray:
        top = int(index.max(initial=-1)) + 1
        if top > self._draws.size:   # the stream in order, extended in blocks
            more = max(top - self._draws.size, 1024)
            self._draws = np.concatenate([self._draws, self._rng.standard_normal(more)])
        return self._draws[index]

    def _index(self, times: np.ndarray) -> np.ndarray:
        # to within 1e-9 of a step: grid times t0 + n*hold land on their own interval
        return np.maximum(np.floor((times - self._t0) / self._hold + 1e-9), 0).astype(np.int64)

    def value(self, t: float) -> np.ndarray:
        j = self._index(np.array([t], dtype=float))
        return self._mean + self._scale * self._samples(j)

    def outputs_on_grid(self, times: np.ndarray) -> np.ndarray | None:
        times = np.asarray(times, dtype=float)
        return (self._mean + self._scale * self._samples(self._index(times))).reshape(-1, 1)


SOURCE_TYPES: dict[str, type[Source]] = {
    "constant": Constant, "step": Step, "ramp": Ramp, "sine": Sine,
    "table": Table, "expression": Expression, "white_noise": WhiteNoise,
}
