"""Typed exceptions of the co-simulation bundle.

Every exception carries the context a user needs to act on it (file, key, value,
component, variable, time, status).  User mistakes derive from :class:`UserError`:
the command line prints their message on one line and exits with code 2, without a
traceback.  :class:`CosimError`, :class:`UserError`, :class:`ConfigError`,
:class:`FMULoadError` and :class:`BuildError` are those of :mod:`fmus.errors`.

The failure of a run carries what the run computed before it in declared fields:
:attr:`CosimError.result` (the partial result, :class:`PartialResult`: a
``cosim.results.run_result.RunResult``, ``None`` unless a run attached it) and
:attr:`CosimError.results` (``Scenario.run_all``: the runs completed before it);
``cosim.runtime.watchdog.RunInterrupted.result`` for an interrupted run.
"""

from __future__ import annotations

# the base classes and the FMU toolchain's exceptions, defined where the toolchain (which
# does not import cosim) raises them; the same classes
from fmus.errors import (
    BuildError,
    ConfigError,
    CosimError,
    FMULoadError,
    PartialResult,
    UserError,
)

from .time_format import format_time

__all__ = [
    "CosimError",
    "PartialResult",
    "MissingDependency",
    "UserError",
    "ConfigError",
    "ConnectionError_",
    "ConversionError",
    "AlgebraicLoopError",
    "LoopNotConverged",
    "ComponentRaised",
    "raise_site",
    "StepFailed",
    "ComponentCrashed",
    "CallTimedOut",
    "WallClockFailure",
    "InitializationRejected",
    "FMUTerminated",
    "SignalConversionError",
    "SignalNotFinite",
    "FMULoadError",
    "UntrustedCode",
    "BuildError",
    "RollbackNotSupported",
    "SSPError",
]


class ConnectionError_(ConfigError):
    """A connection between components that cannot be made (unknown port, input connected twice)."""


class ConversionError(ConnectionError_):
    """A connection whose declared types do not convert exactly (a Float64 output into
    a Float32 input) and that does not ask for rounding (``convert = "round"``)."""


class AlgebraicLoopError(UserError):
    """Direct-feedthrough components form a loop and the loop solver is not enabled.

    Parameters
    ----------
    members : list of str
        One cycle of the loop as ``component.port`` names, closed
        (``a.y, b.u, b.y, a.u, a.y``).
    connections : list of str, optional
        The connections inside the loop (``a.y -> b.u``): breaking one of them with
        ``break_loop = true`` breaks the cycle through it.
    """

    def __init__(self, members: list[str], connections: list[str] | None = None) -> None:
        self.members = list(members)
        self.connections = list(connections or [])
        named = (f"; its connections: {', '.join(repr(c) for c in self.connections)}"
                 if self.connections else "")
        super().__init__(
            "algebraic loop through direct feedthrough: " + " -> ".join(self.members) + named
            + "; either enable simulation.loop_solver to solve it, or break it at one of "
            "these connections with break_loop = true (a one-step lag: that connection "
            "delivers its source's output computed from the source's previous inputs)"
        )


class LoopNotConverged(CosimError):
    """The loop solver did not converge at a communication point."""

    def __init__(self, time: float, residual: float, members: list[str], iterations: int) -> None:
        self.time = time
        self.residual = residual
        self.members = list(members)
        self.iterations = iterations
        super().__init__(
            f"algebraic loop did not converge at t = {format_time(time)} after {iterations} iterations: "
            f"residual {residual:.3g}; loop members: {', '.join(self.members)}"
        )


class StepFailed(CosimError):
    """A component call failed (FMU status Discard/Error/Fatal, or an exception)."""

    def __init__(self, component: str, time: float, status: str, call: str = "doStep",
                 log: str = "") -> None:
        self.component = component
        self.time = time
        self.status = status
        self.call = call
        self.log = log
        msg = f"{component}: {call} returned {status} at t = {format_time(time)}"
        if log:
            msg += f"; FMU log: {log}"
        super().__init__(msg)


class ComponentRaised(StepFailed):
    """A component call raised a Python exception (a Python component's bug or check,
    not an FMU status): ``ctrl: evaluate raised ZeroDivisionError at t = 0.1 (mypd.py:12:
    return 1 / x): float division by zero``.  :attr:`status` is the exception's type
    name, :attr:`log` its message, :attr:`location` the user's line that raised
    (:func:`raise_site`; ``""`` when the exception came from cosim's own code or a
    library only)."""

    def __init__(self, component: str, time: float, exc: BaseException, call: str) -> None:
        super().__init__(component, time, type(exc).__name__, call=call, log=str(exc))
        self.location = raise_site(exc)
        where = f" ({self.location})" if self.location else ""
        detail = f": {exc}" if str(exc) else ""
        self.args = (f"{component}: {call} raised {type(exc).__name__} at "
                     f"t = {format_time(time)}{where}{detail}",)


def raise_site(exc: BaseException) -> str:
    """``file.py:LINE: source`` of the innermost frame of ``exc``'s traceback that is the
    user's code: not in the ``cosim`` package, the standard library or an installed
    package, and read from a file; ``""`` when there is none.

    Parameters
    ----------
    exc : BaseException
        A caught exception (with its ``__traceback__``).

    Returns
    -------
    str
        E.g. ``"mypd.py:12: return 1 / x"``.
    """
    import os
    import sysconfig
    import traceback

    excluded = {os.path.dirname(os.path.abspath(__file__))}
    excluded |= {os.path.abspath(sysconfig.get_paths()[k]) for k in ("stdlib", "purelib",
                                                                     "platlib")}
    for frame in reversed(traceback.extract_tb(exc.__traceback__)):
        path = os.path.abspath(frame.filename)
        if frame.filename.startswith("<") or not os.path.isfile(path):
            continue
        if any(path.startswith(root + os.sep) for root in excluded):
            continue
        source = f": {frame.line.strip()}" if frame.line else ""
        return f"{os.path.basename(path)}:{frame.lineno}{source}"
    return ""


class WallClockFailure(CosimError):
    """A failure that depends on the machine's speed and load, not on the configuration
    alone (a wall-clock limit was reached).

    A sweep does not store a point that ended with one (``cosim.study``): a rerun, on a
    quieter machine or with a larger limit, computes it again.
    """


class CallTimedOut(StepFailed, WallClockFailure):
    """A call of a process-isolated component did not return within its limit
    (:mod:`cosim.fmi.isolation`); the component's process was killed.

    ``plant: doStep did not return within 30 s at t = 0.5; the isolated FMU process was
    killed (isolation_timeout)``.  :attr:`status` is ``"did not return"``,
    :attr:`seconds` the limit.
    """

    def __init__(self, component: str, time: float, call: str, seconds: float,
                 what: str = "FMU") -> None:
        super().__init__(component, time, "did not return", call=call,
                         log=f"no answer within {seconds:g} s; the process was killed")
        self.seconds = seconds
        shown = "doStep" if call == "step" and what == "FMU" else call
        self.args = (f"{component}: {shown} did not return within {seconds:g} s at "
                     f"t = {format_time(time)}; the isolated {what} process was killed "
                     f"(isolation_timeout)",)


class ComponentCrashed(StepFailed):
    """An FMU call ended the process running it (a signal, ``abort()``, ``exit()``):
    ``plant: fmi2DoStep crashed (SIGSEGV) at t = 0.5``.

    Built by the supervisor of the run (:mod:`cosim.runtime.supervisor`) from the breadcrumb
    the dead process left; :attr:`status` is ``"crashed"``, :attr:`how` says how the
    process ended (``"SIGSEGV"``, ``"exit code 3"``, ``"exit code 0 before the run
    ended"``).
    """

    def __init__(self, component: str, time: float, call: str, how: str) -> None:
        super().__init__(component, time, "crashed", call=call)
        self.how = how
        self.args = (f"{component}: {call} crashed ({how}) at t = {format_time(time)}",)

    def __reduce__(self):
        return (type(self), (self.component, self.time, self.call, self.how))


class FMUTerminated(StepFailed):
    """The FMU asked to end the simulation (FMI 2.0 ``fmi2DoStep`` returned Discard with
    the status ``fmi2Terminated`` true; FMI 3.0 ``terminateSimulation``; Model Exchange
    ``terminateSimulation`` in the event iteration) at ``time``, the time it chose
    (``fmi2LastSuccessfulTime`` / ``lastSuccessfulTime``).  Its outputs describe that
    time.  Not a failure of the FMU: a normal end of the run where the master supports it.
    """

    def __init__(self, component: str, time: float, call: str, log: str = "") -> None:
        super().__init__(component, time, "terminateSimulation", call=call, log=log)
        Exception.__init__(self, f"{component}: the FMU terminated the simulation at "
                                 f"t = {format_time(time)} ({call})")


class SignalConversionError(StepFailed):
    """A signal value that an FMU variable of a non-Real type cannot hold exactly
    (a non-integral or out-of-range value into an Integer/Int32/Enumeration input, not 0
    or 1 into a Boolean, an Int64 output beyond 2**53 in magnitude, which a float64
    signal cannot carry exactly)."""

    def __init__(self, component: str, variable: str, time: float, value: float,
                 expected: str, connection: str = "", hint: str = "") -> None:
        self.variable = variable
        self.value = value
        self.expected = expected
        self.connection = connection
        super().__init__(component, time, "a value it cannot hold exactly",
                         call=f"{variable} = {value!r}", log=f"expected {expected}")
        through = f" through {connection}" if connection else ""
        through += f"; {hint}" if hint else ""
        Exception.__init__(self, f"{component}.{variable} = {value!r} at t = {format_time(time)}: "
                                 f"expected {expected}{through}")


class InitializationRejected(StepFailed, UserError):
    """An FMU refused the parameters or start values it was given while being set up.

    Raised when setting a value, or entering or leaving initialization mode, returns
    Error or Fatal: the FMU's own checks (e.g. ``m1 = -1 kg: expected m1 > 0``, in its
    log, which the message carries) rejected the configuration.  It is a user mistake
    (``cosim run`` exits with code 2) and a :class:`StepFailed` (a sweep records the
    point as failed with this reason).
    """


class SignalNotFinite(CosimError):
    """A NaN or infinite value appeared in an exchanged signal."""

    def __init__(self, component: str, variable: str, time: float, value: float) -> None:
        self.component = component
        self.variable = variable
        self.time = time
        self.value = value
        super().__init__(f"{component}.{variable} = {value} at t = {format_time(time)} (not finite)")


class UntrustedCode(UserError):
    """A scenario or sweep file that loads Python code from files and is not trusted
    (never trusted with ``cosim trust``, or changed since: see :mod:`cosim.code.trust`).

    Parameters
    ----------
    message : str
        The refusal: every code-loading entry as parsed and the command that trusts it.
    files : list, optional
        The :class:`cosim.code.entries.ScannedFile` of each file refused.
    """

    def __init__(self, message: str, files: list | None = None) -> None:
        self.files = list(files or [])
        super().__init__(message)


class RollbackNotSupported(CosimError, NotImplementedError):
    """The component cannot save and restore its state."""


class MissingDependency(CosimError, ImportError):
    """An optional package a method needs is not installed (``to_pandas`` without
    pandas); the message names the method, the package, the project's extra that
    installs it (of the same name) and how to install it."""

    def __init__(self, what: str, package: str) -> None:
        super().__init__(f"{what} needs {package}, which is not installed: "
                         f"pip install {package} (or the '{package}' extra: "
                         f"pip install 'cosim-sampled[{package}]')")
        self.package = package


class SSPError(ConfigError):
    """A problem with an SSP file (``.ssp``, ``.ssd``, ``.ssv``, ``.ssm``): not valid
    against the SSP 1.0 schema, an element or attribute the importer does not support,
    a name that resolves to nothing.  One line naming the file, the line and the
    element: ``system.ssd:12: ssd:SignalDictionaryReference 'bus': signal dictionaries
    are not supported``.

    Parameters
    ----------
    message : str
        What is wrong, or not supported.
    file : str, optional
        The SSP file (for a file inside an ``.ssp`` archive: ``system.ssp!resources/x.ssv``).
    line : int, optional
        The line of the element.
    element : str, optional
        The element, as :func:`cosim.ssp.xml.describe` names it.
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 element: str | None = None) -> None:
        where = f"{file}:{line}" if file and line else file
        super().__init__(message, file=where, key=element)
        self.line = line
        self.element = element
