"""Model Exchange FMUs as components, integrated with :func:`scipy.integrate.solve_ivp`.

Supported: FMI 2.0 and 3.0 Model Exchange FMUs **without events** (no event
indicators, no time events, no step events); each communication step integrates the
continuous states over ``[t, t + h]`` with the inputs held (zero-order hold), with the
chosen scipy method and tolerances.  An FMU with event indicators is refused when the
component is built, one that announces a time event or asks for event mode during
the run stops it with a clear message.  Everything else (parameters, start values,
ports, feedthrough, logging, rollback) is as for :class:`~cosim.fmu_component.FMUComponent`.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from .errors import ConfigError, StepFailed
from .fmu_component import FMUComponent

__all__ = ["MEComponent", "IntegratorOptions"]

_METHODS = ("RK45", "DOP853", "Radau", "BDF", "LSODA", "RK23")


class IntegratorOptions(dict):
    """``{"method": "RK45", "rtol": 1e-8, "atol": 1e-10, "max_step": inf}`` with checks."""

    def __init__(self, name: str, options: Mapping[str, Any] | None = None) -> None:
        key = f"components.{name}.integrator"
        merged = {"method": "RK45", "rtol": 1e-8, "atol": 1e-10, "max_step": np.inf,
                  **(options or {})}
        unknown = set(merged) - {"method", "rtol", "atol", "max_step"}
        if unknown:
            raise ConfigError(f"unknown integrator option {sorted(unknown)[0]!r}; expected "
                              f"method, rtol, atol, max_step", key=key, value=dict(options))
        if merged["method"] not in _METHODS:
            raise ConfigError(f"method must be one of {', '.join(_METHODS)}",
                              key=f"{key}.method", value=merged["method"])
        for k in ("rtol", "atol", "max_step"):
            v = merged[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ConfigError("expected a number > 0", key=f"{key}.{k}", value=v)
        super().__init__(merged)


class MEComponent(FMUComponent):
    """A Model Exchange FMU integrated by scipy between communication points.

    Parameters
    ----------
    name, path, fmi_version, parameters, start, sample_period, logging_on, feedthrough
        As for :class:`~cosim.fmu_component.FMUComponent`.
    integrator : mapping, optional
        ``method`` (a :func:`scipy.integrate.solve_ivp` method, default ``"RK45"``),
        ``rtol`` (1e-8), ``atol`` (1e-10), ``max_step`` (inf).

    Raises
    ------
    FMULoadError
        As for FMUComponent, or no Model Exchange interface.
    ConfigError
        The FMU has event indicators (not supported), or a bad integrator option.
    """

    def __init__(self, name: str, path, *, integrator: Mapping[str, Any] | None = None,
                 **kwargs: Any) -> None:
        kwargs.setdefault("input_extrapolation", "hold")
        if kwargs["input_extrapolation"] != "hold":
            raise ConfigError("Model Exchange FMUs take held inputs only",
                              key=f"components.{name}.input_extrapolation",
                              value=kwargs["input_extrapolation"])
        super().__init__(name, path, **kwargs)
        md = self.info.md
        n_z = max(md.numberOfEventIndicators, len(getattr(md, "eventIndicators", None) or []))
        if n_z:
            raise ConfigError(f"the FMU {self.info.path.name} has {n_z} event indicator(s); "
                              f"the Model Exchange wrapper supports models without events "
                              f"(use its Co-Simulation interface)",
                              key=f"components.{name}.interface", value="model-exchange")
        self.integrator = IntegratorOptions(name, integrator)
        self._nx = len(md.derivatives)

    def _check_interface(self) -> None:
        from .errors import FMULoadError

        if self.info.md.modelExchange is None:
            raise FMULoadError(f"{self.info.path}: {self.info.md.modelName} has no Model "
                               f"Exchange interface")

    def _capabilities(self):
        return self.info.md.modelExchange

    def describe(self) -> dict:
        d = super().describe()
        d.update({"interface": "model-exchange", "integrator": dict(self.integrator)})
        return d

    # -------------------------------------------------------------- lifecycle
    def setup(self, start_time: float) -> None:
        info = self.info
        md = info.md
        self._failed = None
        self._recent.clear()
        self._t_prev = self._u_prev = None
        logging_on = self.logging_on or self._log.isEnabledFor(10)
        unzip = info.unzip_dir()
        ident = md.modelExchange.modelIdentifier
        if info.fmi_version == 2:
            from fmpy.fmi2 import FMU2Model

            self._fmu = FMU2Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident,
                                  instanceName=self.name)
            self._instantiate2(start_time, logging_on)
        else:
            from fmpy.fmi3 import FMU3Model

            self._fmu = FMU3Model(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident,
                                  instanceName=self.name)
            self._instantiate3("fmi3InstantiateModelExchange", start_time, logging_on)
        self._event_iteration(start_time)
        self._guard("EnterContinuousTimeMode", start_time, self._fmu.enterContinuousTimeMode)
        self._prepare_fast_calls(with_step=False)
        nx = self._nx
        self._cx = (ctypes.c_double * max(nx, 1))()
        self._cdx = (ctypes.c_double * max(nx, 1))()
        self._xv = np.ctypeslib.as_array(self._cx)[:nx]
        self._dxv = np.ctypeslib.as_array(self._cdx)[:nx]
        if nx:
            self._guard("GetContinuousStates", start_time,
                        lambda: self._fmu.getContinuousStates(self._cx, nx))
        self._x = self._xv.copy()
        self._t = start_time

    def _event_iteration(self, t: float) -> None:
        fmu = self._fmu
        update = fmu.newDiscreteStates if self.info.fmi_version == 2 \
            else fmu.updateDiscreteStates
        for _ in range(100):
            needed, terminate, _, _, next_defined, next_time = self._guard(
                "event iteration", t, update)
            if terminate:
                raise StepFailed(self.name, t, "terminateSimulation", call="event iteration",
                                 log=self.recent_log())
            if not needed:
                break
        else:
            raise StepFailed(self.name, t, "discrete states never settled",
                             call="event iteration",
                             log="newDiscreteStatesNeeded after 100 updates; "
                                 + self.recent_log())
        if next_defined:
            raise ConfigError(f"the FMU announces a time event at t = {next_time!r}; the "
                              f"Model Exchange wrapper supports models without events (use "
                              f"its Co-Simulation interface)",
                              key=f"components.{self.name}.interface", value="model-exchange")

    # -------------------------------------------------------------- hot path
    def _set_x(self, t: float, x: np.ndarray) -> None:
        fmu = self._fmu
        fmu.setTime(t)
        if self._nx:
            self._xv[:] = x
            fmu.setContinuousStates(self._cx, self._nx)

    def _rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        from fmpy.fmi1 import FMICallException

        # a trial point the FMU cannot evaluate (non-finite states, which it refuses, or
        # Discard from GetDerivatives: FMI 2.0, 2.1.3 "perform a smaller step size"):
        # NaN derivatives make the integrator reject the step and shrink it
        if not np.all(np.isfinite(x)):
            return np.full(self._nx, np.nan)
        self._set_x(t, x)
        try:
            if self.info.fmi_version == 2:
                self._fmu.getDerivatives(self._cdx, self._nx)
            else:
                self._fmu.getContinuousStateDerivatives(self._cdx, self._nx)
        except FMICallException as exc:
            if exc.status != 2:   # not Discard
                raise
            return np.full(self._nx, np.nan)
        return self._dxv.copy()

    def step(self, time: float, step_size: float) -> None:
        t_end = time + step_size
        if self._nx:
            opts = self.integrator

            def integrate():
                return solve_ivp(self._rhs, (time, t_end), self._x, method=opts["method"],
                                 rtol=opts["rtol"], atol=opts["atol"],
                                 max_step=opts["max_step"])

            sol = self._guard("integration (getDerivatives)", time, integrate)
            if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
                raise StepFailed(self.name, time, "integration failed",
                                 call=f"solve_ivp ({opts['method']})",
                                 log=f"{sol.message}; {self.recent_log()}".strip("; "))
            self._x = sol.y[:, -1].copy()
        self._guard("SetContinuousStates", t_end, lambda: self._set_x(t_end, self._x))
        enter_event, terminate = self._guard("CompletedIntegratorStep", t_end,
                                             self._fmu.completedIntegratorStep)
        if terminate or enter_event:
            raise StepFailed(self.name, t_end,
                             "terminateSimulation" if terminate else "event mode requested",
                             call="completedIntegratorStep",
                             log="the Model Exchange wrapper supports models without events; "
                                 + self.recent_log())
        self._t = t_end

    def get_state(self) -> object:
        return (super().get_state(), self._x.copy())

    def free_state(self, state: object) -> None:
        super().free_state(state[0])  # type: ignore[index]

    def set_state(self, state: object) -> None:
        fmu_state, x = state  # type: ignore[misc]
        super().set_state(fmu_state)
        self._x = x.copy()
        self._set_x(self._t, self._x)
