"""Model Exchange FMUs as components, integrated by CVode or :func:`scipy.integrate.solve_ivp`.

FMI 1.0, 2.0 and 3.0 Model Exchange FMUs, with events.  Each communication step integrates
the continuous states over ``[t, t + h]`` with the inputs held (zero-order hold), with
the chosen method and tolerances: ``"CVode"`` (the default where fmpy's SUNDIALS loads,
:mod:`cosim.fmi.cvode`: variable-order BDF with Newton iteration, for stiff models; its
history is kept from one communication step to the next and restarted at events and
where a continuous input changes) or a :func:`scipy.integrate.solve_ivp` method
(``"BDF"``, ``"Radau"``, ``"LSODA"`` implicit; ``"RK45"``, ``"DOP853"``, ``"RK23"``
explicit; started afresh at every step).  The Jacobian of the implicit methods is the
FMU's directional derivatives when it provides them (``providesDirectionalDerivative``,
FMI 3 ``providesDirectionalDerivatives``), else the integrator's finite differences.
The absolute tolerance of each state is ``atol`` times its nominal value.  On the way
the step handles

* **state events**: the event indicators are the integrator's root functions (a sign
  change, zero counting as negative, as in FMI); with scipy, the root it locates (to
  about 4 machine epsilons of time) is moved to the first time at which the indicator
  has changed sign on the dense output, so that the FMU sees the crossing at its event;
  CVode returns its root on the far side of the sign change (a root at which no
  indicator has changed side in FMI's sense, a zero reached from below, is passed);
* **time events**: the integration stops at the ``nextEventTime`` the FMU announced (an
  event exactly at the end of a step is handled in that step, as the Co-Simulation
  interface of the project's FMUs does);
* **step events**: ``completedIntegratorStep`` asking for event mode at the end of a step;
* **discrete inputs** (Integer, Boolean, Enumeration, discrete Real): set in event mode
  (an event at the communication point whenever one of them changes); continuous inputs
  are set in continuous-time mode.

At each event: ``enterEventMode``, the event iteration (``newDiscreteStates`` /
``updateDiscreteStates`` until no further update is needed, at most 100 times), the
continuous states read back, ``enterContinuousTimeMode``.  An FMU that asks to terminate
raises :class:`~cosim.errors.FMUTerminated` at the event's time.  Everything else
(parameters, start values, typed ports, feedthrough, logging, rollback) is as for
:class:`~cosim.fmi.fmu_component.FMUComponent`.

FMI 1.0 (``fmpy.fmi1.FMU1Model``) has no Event Mode and no Continuous-Time Mode:
``fmiInitialize`` ends with the first event update, an event is ``fmiEventUpdate``
until ``iterationConverged`` (at most 100 times), a discrete input is set before it;
``fmiCompletedIntegratorStep`` asks for an event update only (no termination flag).
Rollback is refused (FMI 1.0 has no FMU state).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Mapping
from typing import Any, cast

import numpy as np
from scipy.integrate import solve_ivp

from cosim.errors import ConfigError, FMUTerminated, InitializationRejected, StepFailed
from cosim.fmi import cvode
from cosim.validation import Checker, Choice, Number

from .fmu_component import FMUComponent
from .fmu_signals import array_shape

__all__ = ["MEComponent", "IntegratorOptions", "METHODS", "default_method"]

#: the integrators: CVode, then solve_ivp's methods
METHODS = ("CVode", "BDF", "Radau", "LSODA", "RK45", "DOP853", "RK23")
_IMPLICIT = ("CVode", "BDF", "Radau", "LSODA")


def default_method() -> str:
    """``"CVode"`` where fmpy's SUNDIALS libraries load, else ``"BDF"`` (scipy)."""
    return "CVode" if cvode.available() else "BDF"


class IntegratorOptions(dict):
    """``{"method": default_method(), "rtol": 1e-8, "atol": 1e-10, "max_step": inf}``
    with checks."""

    def __init__(self, name: str, options: Mapping[str, Any] | None = None) -> None:
        key = f"components.{name}.integrator"
        given = Checker().fields(options or {}, _INTEGRATOR_FIELDS, key)
        if given.get("method") == "CVode" and not cvode.available():
            raise ConfigError("CVode needs fmpy's SUNDIALS libraries, which do not load "
                              "on this machine; choose a scipy method (\"BDF\", \"Radau\", "
                              "\"LSODA\", ...)", key=f"{key}.method", value="CVode")
        super().__init__({"method": default_method(), "rtol": 1e-8, "atol": 1e-10,
                          "max_step": np.inf, **given})


_INTEGRATOR_FIELDS = {"method": Choice(METHODS), "rtol": Number(positive=True),
                      "atol": Number(positive=True),
                      "max_step": Number(positive=True, allow_inf=True)}


class _EventFunction:
    """A solve_ivp event function: event indicator ``i`` times ``sign`` (zero counting as
    on the other side); terminal (the integration stops at its root)."""

    terminal = True

    def __init__(self, indicators: Callable[[float, np.ndarray], np.ndarray], i: int,
                 sign: float) -> None:
        self.indicators, self.i, self.sign = indicators, i, sign

    def __call__(self, t: float, x: np.ndarray) -> float:
        z = self.indicators(t, x)[self.i] * self.sign
        return z if z != 0 else -self.sign * 5e-324


#: What :meth:`MEComponent.get_state` returns: the FMUComponent state, the continuous
#: states, the next time event, the discrete inputs set.
_MESnapshot = tuple[Any, "np.ndarray", float, "np.ndarray"]


class MEComponent(FMUComponent):
    """A Model Exchange FMU integrated by CVode or scipy between communication points.

    Parameters
    ----------
    name, path, fmi_version, parameters, start, sample_period, logging_on, feedthrough
        As for :class:`~cosim.fmi.fmu_component.FMUComponent`.
    integrator : mapping, optional
        ``method`` (``"CVode"``, or a :func:`scipy.integrate.solve_ivp` method; default
        :func:`default_method`), ``rtol`` (1e-8), ``atol`` (1e-10, times each state's
        nominal value), ``max_step`` (inf).

    Raises
    ------
    FMULoadError
        As for FMUComponent, or no Model Exchange interface.
    ConfigError
        A bad integrator option.
    """

    def __init__(self, name: str, path, *, integrator: Mapping[str, Any] | None = None,
                 **kwargs: Any) -> None:
        kwargs.setdefault("input_extrapolation", "hold")
        if kwargs["input_extrapolation"] != "hold":
            raise ConfigError("Model Exchange FMUs take held inputs only",
                              key=f"components.{name}.input_extrapolation",
                              value=kwargs["input_extrapolation"])
        super().__init__(name, path, **kwargs)
        self.event_mode_used = self.early_return_allowed = False  # a Co-Simulation matter
        md = self.info.md
        self._nz = max(md.numberOfEventIndicators or 0,
                       len(getattr(md, "eventIndicators", None) or []))
        self.integrator = IntegratorOptions(name, integrator)
        # FMI 3: nx counts the elements of array states (a derivative of shape (3,) is 3)
        self._nx = (md.numberOfContinuousStates if self.info.fmi_version == 1
                    else sum(math.prod(array_shape(d.variable) or ()) for d in md.derivatives))
        variables, ports = self.info.variables, self.info.ports
        self._discrete_in = tuple(n for n in self.input_names
                                  if variables[ports[n][0]].variability != "continuous")
        self._continuous_in = tuple(n for n in self.input_names
                                    if n not in self._discrete_in)
        me = md.modelExchange
        self.directional_derivatives = bool(
            me is not None and (getattr(me, "providesDirectionalDerivative", False)
                                or getattr(me, "providesDirectionalDerivatives", False)))
        self._cvode: cvode.CVodeIntegrator | None = None

    def _check_interface(self) -> None:
        from cosim.errors import FMULoadError

        if self.info.md.modelExchange is None:
            raise FMULoadError(f"{self.info.path}: {self.info.md.modelName} has no Model "
                               f"Exchange interface")

    def _capabilities(self):
        return self.info.md.modelExchange

    @property
    def _terminate_call(self) -> str:
        return "fmiTerminate" if self.info.fmi_version == 1 else super()._terminate_call

    @property
    def handles_variable_steps(self) -> bool:
        """Always: the wrapper's integrator takes any step (the Co-Simulation flag does
        not apply)."""
        return True

    def describe(self) -> dict:
        d = super().describe()
        d.update({"interface": "model-exchange", "integrator": dict(self.integrator),
                  "jacobian": self.jacobian_source})
        return d

    @property
    def jacobian_source(self) -> str:
        """Where the integrator's Jacobian comes from: ``"directional derivatives"``
        (the FMU's), ``"finite differences"`` (the integrator's), or ``"none"`` (an
        explicit method)."""
        if self.integrator["method"] not in _IMPLICIT:
            return "none"
        return "directional derivatives" if self.directional_derivatives \
            else "finite differences"

    # -------------------------------------------------------------- lifecycle
    def setup(self, start_time: float) -> None:
        from cosim.process import breadcrumbs

        self._crumbs = breadcrumbs.crumbs()  # its guarded calls leave breadcrumbs
        self._check_instantiable()
        info = self.info
        md = info.md
        self._failed = None
        self._recent.clear()
        self._t_prev = self._u_prev = None
        self._initialized1: tuple | None = None  # FMI 1.0: fmiInitialize's event info
        logging_on = self.logging_on or self._log.isEnabledFor(10)
        unzip = info.unzip_dir()
        ident = md.modelExchange.modelIdentifier
        if info.fmi_version == 1:
            from fmpy.fmi1 import FMU1Model

            self._fmu = self._load_binary(FMU1Model, md, unzip, ident)
            self._instantiate1("fmiInstantiateModel", start_time, logging_on)
            self._guard("fmiSetTime", start_time, lambda: self._fmu.setTime(start_time))
            self._initialized1 = self._guard(  # the first event update's result
                "fmiInitialize", start_time, lambda: self._fmu.initialize(
                    toleranceControlled=False, relativeTolerance=self.integrator["rtol"]),
                error=InitializationRejected)
        elif info.fmi_version == 2:
            from fmpy.fmi2 import FMU2Model

            self._fmu = self._load_binary(FMU2Model, md, unzip, ident)
            self._instantiate2(start_time, logging_on)
        else:
            from fmpy.fmi3 import FMU3Model

            self._fmu = self._load_binary(FMU3Model, md, unzip, ident)
            self._instantiate3("fmi3InstantiateModelExchange", start_time, logging_on)
        nx, nz = self._nx, self._nz
        self._cx = (ctypes.c_double * max(nx, 1))()
        self._cdx = (ctypes.c_double * max(nx, 1))()
        self._cz = (ctypes.c_double * max(nz, 1))()
        self._xv = np.ctypeslib.as_array(self._cx)[:nx]
        self._dxv = np.ctypeslib.as_array(self._cdx)[:nx]
        self._zv = np.ctypeslib.as_array(self._cz)[:nz]
        self._x = np.zeros(nx)
        self._t = start_time
        self._next_time_event = np.inf
        self._free_cvode()
        self._restart = True   # CVode starts afresh at the next integration
        self._event_iteration(start_time)
        self._atol = self.integrator["atol"] * self._nominals(start_time)
        md_derivatives = md.derivatives
        self._vr_der = [d.variable.valueReference for d in md_derivatives]
        self._vr_states = [d.variable.derivative.valueReference for d in md_derivatives]
        self._enter_continuous_time_mode(start_time)
        self._prepare_fast_calls(with_step=False)
        from .fmu_signals import TypedPorts

        variables, dll = self.info.variables, self._fmu.dll
        self._ports_cont = TypedPorts(self.name, self._continuous_in, info.ports, variables,
                                      info.fmi_version, dll, fmu=self._fmu)
        self._ports_disc = TypedPorts(self.name, self._discrete_in, info.ports, variables,
                                      info.fmi_version, dll, fmu=self._fmu)
        self._idx_cont = np.array([self.input_names.index(n) for n in self._continuous_in],
                                  dtype=np.intp)
        self._idx_disc = np.array([self.input_names.index(n) for n in self._discrete_in],
                                  dtype=np.intp)
        self._disc_set = np.array([self.input_start[n] for n in self._discrete_in])
        self._cont_set = np.array([self.input_start[n] for n in self._continuous_in])

    def _nominals(self, t: float) -> np.ndarray:
        """The states' nominal values (``getNominalsOfContinuousStates``; 1 for one
        that is not positive and finite)."""
        nx = self._nx
        if not nx:
            return np.ones(0)
        c = (ctypes.c_double * nx)()
        if self.info.fmi_version == 1:  # fmiGetNominalContinuousStates
            self._guard("GetNominalContinuousStates", t,
                        lambda: self._fmu.getNominalContinuousStates(c, nx))
        else:
            self._guard("GetNominalsOfContinuousStates", t,
                        lambda: self._fmu.getNominalsOfContinuousStates(c, nx))
        nominal = np.array(c[:], dtype=float)
        return np.where(np.isfinite(nominal) & (nominal > 0), nominal, 1.0)

    def _read_states(self, t: float) -> None:
        if self._nx:
            self._guard("GetContinuousStates", t,
                        lambda: self._fmu.getContinuousStates(self._cx, self._nx))
            self._x = self._xv.copy()

    def _enter_event_mode(self, t: float) -> None:
        if self.info.fmi_version != 1:  # FMI 1.0 has no Event Mode
            self._guard("EnterEventMode", t, self._fmu.enterEventMode)

    def _enter_continuous_time_mode(self, t: float) -> None:
        if self.info.fmi_version != 1:
            self._guard("EnterContinuousTimeMode", t, self._fmu.enterContinuousTimeMode)

    def _update(self) -> tuple:
        """One event update: (update needed, terminate, _, _, next event time defined,
        next event time).  FMI 1.0: the first one is what ``fmiInitialize`` (in setup)
        gave, then ``fmiEventUpdate``."""
        fmu = self._fmu
        if self.info.fmi_version == 1:
            info, self._initialized1 = self._initialized1, None
            if info is None:
                info = fmu.eventUpdate()
            converged, _, _, terminate, upcoming, next_time = info
            return not converged, terminate, None, None, upcoming, next_time
        if self.info.fmi_version == 2:
            return fmu.newDiscreteStates()
        return fmu.updateDiscreteStates()

    def _event_iteration(self, t: float) -> None:
        """The event iteration at ``t`` (in event mode), then the states read back and
        the next time event noted."""
        for _ in range(100):
            needed, terminate, _, _, next_defined, next_time = self._guard(
                "event iteration", t, self._update)
            if terminate:
                self._read_states(t)
                self._t = t
                raise FMUTerminated(self.name, t, call="event iteration",
                                    log=self.recent_log())
            if not needed:
                break
        else:
            raise StepFailed(self.name, t, "discrete states never settled",
                             call="event iteration",
                             log="newDiscreteStatesNeeded after 100 updates; "
                                 + self.recent_log())
        self._next_time_event = float(next_time) if next_defined else np.inf
        self._read_states(t)

    def _model_event(self, t: float, x: np.ndarray) -> None:
        """Handle an event at ``t`` with the states ``x`` (continuous-time mode on entry
        and on return)."""
        self._guard("SetContinuousStates", t, lambda: self._set_x(t, x))
        self._enter_event_mode(t)
        self._restart = True
        self._event_iteration(t)
        self._enter_continuous_time_mode(t)

    # -------------------------------------------------------------- hot path
    def set_inputs(self, values: np.ndarray) -> None:
        """Set the inputs: the continuous ones directly, the discrete ones (if changed)
        at an event at the current time."""
        t = self._t
        if len(self._idx_cont):
            u_cont = values[self._idx_cont]
            s, call = self._ports_cont.set(self._instance, u_cont, t)
            if s > 1:
                raise self._fail(call, s, t)
            if not np.array_equal(u_cont, self._cont_set):  # the right-hand side jumps
                self._cont_set = np.array(u_cont, dtype=float)
                self._restart = True
        if len(self._idx_disc):
            u = np.asarray(values[self._idx_disc], dtype=float)
            if not np.array_equal(u, self._disc_set):
                self._enter_event_mode(t)
                s, call = self._ports_disc.set(self._instance, u, t)
                if s > 1:
                    raise self._fail(call, s, t)
                self._disc_set = u.copy()
                self._restart = True
                self._event_iteration(t)
                self._enter_continuous_time_mode(t)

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
            if self.info.fmi_version != 3:
                self._fmu.getDerivatives(self._cdx, self._nx)
            else:
                self._fmu.getContinuousStateDerivatives(self._cdx, self._nx)
        except FMICallException as exc:
            if exc.status != 2:   # not Discard
                raise
            return np.full(self._nx, np.nan)
        return self._dxv.copy()

    def _jacobian(self, t: float, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``d der(x) / d x`` at ``(t, x)`` from the FMU's directional derivatives, one
        column per state (seed ``e_j``)."""
        nx = self._nx
        J = np.empty((nx, nx)) if out is None else out
        self._set_x(t, x)
        fmu, unknowns, knowns = self._fmu, self._vr_der, self._vr_states
        seed = [0.0] * nx
        for j in range(nx):
            seed[j] = 1.0
            J[:, j] = fmu.getDirectionalDerivative(unknowns, knowns, seed)
            seed[j] = 0.0
        return J

    def _indicators(self, t: float, x: np.ndarray) -> np.ndarray:
        self._set_x(t, x)
        self._fmu.getEventIndicators(self._cz, self._nz)
        return self._zv.copy()

    def _event_functions(self, z0: np.ndarray) -> list:
        """solve_ivp event functions, one per indicator, signed so that the side of
        ``z0`` (zero counting as negative) is positive: a root is a change of side."""
        sign = np.where(z0 > 0, 1.0, -1.0)
        return [_EventFunction(self._indicators, i, float(sign[i])) for i in range(self._nz)]

    def _crossed(self, z0: np.ndarray, z: np.ndarray) -> bool:
        return bool(np.any((z0 > 0) != (z > 0)))

    def _far_side(self, sol, t0: float, t_root: float, t_stop: float,
                  z0: np.ndarray) -> tuple[float, np.ndarray]:
        """The first time at or after ``t_root`` (on the dense output) at which an
        indicator has changed side, and the states there."""
        t = t_root
        dt = 4 * np.finfo(float).eps * max(1.0, abs(t))
        for _ in range(64):
            x = sol.sol(t)
            if self._crossed(z0, self._indicators(t, x)) or t >= t_stop:
                return t, x
            t = min(t + dt, t_stop)
            dt *= 2
        return t, sol.sol(t)

    def _integrate(self, t0: float, t_stop: float, x0: np.ndarray):
        """Integrate from ``t0`` to ``t_stop`` or to the first state event; returns
        ``(t, x, event)``."""
        opts = self.integrator
        events = None
        if self._nz:
            z0 = self._indicators(t0, x0)
            events = self._event_functions(z0)

        jac = {"jac": self._jacobian} if self.jacobian_source == "directional derivatives" \
            else {}

        def integrate():
            return solve_ivp(self._rhs, (t0, t_stop), x0, method=opts["method"],
                             rtol=opts["rtol"], atol=self._atol, max_step=opts["max_step"],
                             events=events, dense_output=bool(events), **jac)

        sol = self._guard("integration (getDerivatives)", t0, integrate)
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            raise StepFailed(self.name, t0, "integration failed",
                             call=f"solve_ivp ({opts['method']})",
                             log=f"{sol.message}; {self.recent_log()}".strip("; "))
        if sol.status == 1:  # a state event
            t_root = float(sol.t[-1])
            t, x = self._far_side(sol, t0, t_root, t_stop, z0)
            return t, np.asarray(x, dtype=float), True
        return t_stop, sol.y[:, -1].copy(), False

    # ------------------------------------------------------------------ CVode
    def _cvode_rhs(self, t: float, x, dx) -> int:
        """CVode's right-hand side: the FMU's derivatives at ``(t, x)`` into ``dx``
        (pointers); a point the FMU cannot evaluate is CVode's recoverable error."""
        from fmpy.fmi1 import FMICallException

        nx, fmu = self._nx, self._fmu
        if not math.isfinite(sum(x[:nx])):   # (the FMU refuses non-finite states)
            return cvode.RECOVERABLE
        fmu.setTime(t)
        fmu.setContinuousStates(x, nx)
        try:
            if self.info.fmi_version != 3:   # FMI 1.0 and 2.0: getDerivatives
                fmu.getDerivatives(dx, nx)
            else:
                fmu.getContinuousStateDerivatives(dx, nx)
        except FMICallException as exc:
            if exc.status != 2:   # not Discard
                raise
            return cvode.RECOVERABLE
        return 0

    def _cvode_roots(self, t: float, x, z) -> None:
        fmu = self._fmu
        fmu.setTime(t)
        fmu.setContinuousStates(x, self._nx)
        fmu.getEventIndicators(z, self._nz)

    def _integrate_cvode(self, t0: float, t_stop: float, x0: np.ndarray):
        """Integrate with CVode from ``t0`` to ``t_stop`` or to the first state event;
        returns ``(t, x, event)``.  CVode goes on from where it stopped unless an event,
        an input change or a rollback asks for a restart."""
        cv = self._cvode
        if cv is None:
            jac = self._jacobian if self.directional_derivatives else None
            opts = self.integrator
            cv = self._cvode = cvode.CVodeIntegrator(
                self._nx, self._nz, self._cvode_rhs, self._cvode_roots if self._nz else None,
                jac, t0, x0, opts["rtol"], self._atol, max_step=opts["max_step"])
        elif self._restart:
            cv.reinit(t0, x0)
        self._restart = False
        z0 = self._indicators(t0, x0) if self._nz else None
        for _ in range(100000):
            try:
                t, x, root = self._guard("integration (getDerivatives)", t0,
                                         lambda: cv.advance(t_stop))
            except StepFailed as exc:
                if "CVode failed" not in (exc.log or ""):
                    raise
                self._restart = True
                raise StepFailed(self.name, t0, "integration failed", call="CVode",
                                 log=exc.log) from None
            if not root:
                return t_stop, x, False
            if z0 is not None and self._crossed(z0, self._indicators(t, x)):
                return t, x, True
            # a root without a change of side in FMI's sense (zero reached from below)
            if t >= t_stop:
                return t_stop, x, False
        raise StepFailed(self.name, t0, "events never stop", call="CVode root finding",
                         log="100000 roots without a change of side in one step; "
                             + self.recent_log())

    def _free_cvode(self) -> None:
        if self._cvode is not None:
            self._cvode.free()
            self._cvode = None

    def terminate(self) -> None:
        self._free_cvode()
        super().terminate()

    def step(self, time: float, step_size: float) -> None:
        t_end = time + step_size
        integrate = self._integrate_cvode if self.integrator["method"] == "CVode" \
            else self._integrate
        t, x = time, self._x
        for _ in range(100000):
            timed = self._next_time_event <= t_end
            target = self._next_time_event if timed else t_end
            event = False
            if target > t and self._nx:
                t, x, event = integrate(t, target, x)
            elif target > t:
                t = target
            if event or (timed and t >= target):
                self._x = x
                self._model_event(t, x)
                x = self._x
                if t < t_end:
                    continue
            if t >= t_end:
                break
        else:
            raise StepFailed(self.name, t, "events never stop", call="event handling",
                             log="100000 events in one communication step; "
                                 + self.recent_log())
        self._x = x
        self._guard("SetContinuousStates", t_end, lambda: self._set_x(t_end, self._x))
        if self.info.fmi_version == 1:  # asks for an event update only
            enter_event = self._guard("CompletedIntegratorStep", t_end,
                                      self._fmu.completedIntegratorStep)
            terminate = False
        else:
            enter_event, terminate = self._guard("CompletedIntegratorStep", t_end,
                                                 self._fmu.completedIntegratorStep)
        self._t = t_end
        if terminate:
            raise FMUTerminated(self.name, t_end, call="completedIntegratorStep",
                                log=self.recent_log())
        if enter_event:
            self._model_event(t_end, self._x)

    def get_state(self) -> object:
        # CVode restarts after a snapshot as after its restore: a rollback then repeats
        # the steps that followed the snapshot bit for bit
        self._restart = True
        return (super().get_state(), self._x.copy(), self._next_time_event,
                self._disc_set.copy())

    def free_state(self, state: object) -> None:
        super().free_state(cast(_MESnapshot, state)[0])

    def set_state(self, state: object) -> None:
        fmu_state, x, next_event, disc = cast(_MESnapshot, state)  # what get_state returns
        super().set_state(fmu_state)
        self._x = x.copy()
        self._next_time_event = next_event
        self._disc_set = disc.copy()
        self._restart = True
        self._set_x(self._t, self._x)
