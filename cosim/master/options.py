"""Settings of the master: connections, simulation options, decimation factors.

Everything here is a frozen description checked on construction; nothing runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cosim.master.effects import EffectConfig
from cosim.master.loops import LoopSolverOptions
from cosim.results.recording import RecordOptions

from ..errors import ConfigError
from ..validation import Boolean, Checker, Choice, Instance, Number, check_fields, whole_multiple

__all__ = ["Connection", "MasterOptions", "decimation_factor", "ORDERINGS", "FAILURE_MODES",
           "CONVERSIONS"]

ORDERINGS = ("gauss-seidel", "jacobi")
#: ``error``: a failure raises (partial result attached as ``exc.result``);
#: ``diverged``: the run returns with status ``diverged`` at the failure time.
FAILURE_MODES = ("error", "diverged")
#: ``exact``: a value reaches an input of another type only if it converts exactly
#: (declared types for Float32 inputs, every value for integer and Boolean inputs);
#: ``round``: to the nearest value of the input's type (see :mod:`cosim.master.conversions`).
CONVERSIONS = ("exact", "round")


@dataclass(frozen=True)
class Connection:
    """``src.src_port -> dst.dst_port`` with optional effects.

    Attributes
    ----------
    src, src_port, dst, dst_port : str
        Source component and output, destination component and input.
    effects : EffectConfig
        Sampled-data effects (delay, noise, quantization, saturation).
    key : str
        Where the connection was written (for error messages).
    break_loop : bool
        Break algebraic loops at this connection: at ``t_n`` it delivers ``y(t_n^-)``,
        the source's output with the source's inputs still as held over the previous
        step (see :mod:`cosim.master`); it is not a same-instant dependency.
    convert : {"exact", "round"}
        How a value reaches an input of another type: ``"exact"`` (default) only when
        the conversion is exact (a Float64 output into a Float32 input is refused when
        the master is made; a non-integral or out-of-range value into an integer or
        Boolean input stops the run at that time), ``"round"`` to the nearest value of
        the input's type (ties to even; out of range is still an error).
    """

    src: str
    src_port: str
    dst: str
    dst_port: str
    effects: EffectConfig = field(default_factory=EffectConfig)
    key: str = "connections"
    break_loop: bool = False
    convert: str = "exact"

    def __post_init__(self) -> None:
        check_fields(self, {"effects": Instance(EffectConfig), "break_loop": Boolean(),
                            "convert": Choice(CONVERSIONS)}, self.key)

    def __str__(self) -> str:
        return f"{self.src}.{self.src_port} -> {self.dst}.{self.dst_port}"


@dataclass(frozen=True)
class MasterOptions:
    """Simulation settings of the master.

    Attributes
    ----------
    start, stop, step : float
        Start time, stop time, communication step ``H``; ``stop - start`` must be a
        whole number of steps (to a relative 1e-9), else ``ConfigError`` naming the
        two stop times that are.
    ordering : {"gauss-seidel", "jacobi"}
        Exchange scheme (see the module docstring).
    loop_solver : LoopSolverOptions
        Algebraic loop solver.
    on_failure : {"error", "diverged"}
        What a failed step, a non-finite signal or a non-converged loop does.
    divergence_limit : float
        Any output with ``|value| > divergence_limit`` marks the run diverged.
    recording : RecordOptions
        What to record.
    compiled : bool or None
        The compiled loop (:mod:`cosim.master.compiled`): ``None`` (default) where it
        applies and pays, ``True`` wherever it applies, ``False`` never (the Python
        loop).
    """

    start: float = 0.0
    stop: float = 1.0
    step: float = 1e-3
    ordering: str = "gauss-seidel"
    loop_solver: LoopSolverOptions = field(default_factory=LoopSolverOptions)
    on_failure: str = "error"
    divergence_limit: float = math.inf
    recording: RecordOptions = field(default_factory=RecordOptions)
    compiled: bool | None = None

    def __post_init__(self) -> None:
        check_fields(self, FIELDS, "simulation")
        _check_time_grid(self.start, self.stop, self.step)

    @property
    def n_steps(self) -> int:
        """Number of communication steps ``N = (stop - start) / H`` (points ``0..N``), a
        whole number (to a relative 1e-9, checked on construction)."""
        return int(round((self.stop - self.start) / self.step))


#: The fields of :class:`MasterOptions`: also the keys of a scenario's ``[simulation]``.
FIELDS = {
    "start": Number(), "stop": Number(), "step": Number(positive=True),
    "ordering": Choice(ORDERINGS), "loop_solver": Instance(LoopSolverOptions),
    "on_failure": Choice(FAILURE_MODES),
    "divergence_limit": Number(positive=True, allow_inf=True),
    "recording": Instance(RecordOptions), "compiled": Boolean(optional=True),
}


def _check_time_grid(start: float, stop: float, step: float) -> None:
    """``stop - start`` must be a whole number (>= 1) of steps: otherwise the run
    would end before ``stop``; the message names both stop times that would do."""
    span = stop - start
    if not span > 0:
        raise ConfigError(f"stop must be greater than start ({start!r})",
                          key="simulation.stop", value=stop)
    n = span / step
    k = whole_multiple(span, step)
    if k is None and n >= 1:
        lo, hi = start + math.floor(n) * step, start + math.ceil(n) * step
        raise ConfigError(f"stop - start = {span:.12g} s is not a whole number of steps of "
                          f"{step:.12g} s ({n:.6g} steps); the run would end at {lo:.12g}: "
                          f"use stop = {lo:.12g} or {hi:.12g}", key="simulation.stop",
                          value=stop)
    if not k:
        raise ConfigError(f"stop - start must be at least one communication step "
                          f"(step = {step!r}, start = {start!r})",
                          key="simulation.stop", value=stop)


def decimation_factor(component: str, period: float, step: float) -> int:
    """Return ``m = period/step`` if it is a whole number >= 1, else raise ConfigError.

    Parameters
    ----------
    component : str
        Component name (for the error's key ``components.<name>.sample_period``).
    period : float
        The component's sample period [s].
    step : float
        The master's communication step [s].

    Returns
    -------
    int
        The decimation factor ``m`` (the component runs every ``m``-th point).

    Raises
    ------
    ConfigError
        ``period`` is not a positive number or not a whole multiple of ``step``
        (relative 1e-9).
    """
    key = f"components.{component}.sample_period"
    period = Checker().number(period, key, positive=True)
    m = whole_multiple(period, step)
    if not m:
        raise ConfigError(f"the sample period of component {component!r} ({period!r}) is not "
                          f"a whole multiple of the communication step ({step!r})",
                          key=key, value=period)
    return m
