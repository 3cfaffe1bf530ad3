"""The exceptions of the FMU toolchain, and the base of the bundle's exceptions.

``fmus`` does not import ``cosim``: the classes the toolchain raises are defined here
and :mod:`cosim.errors` re-exports them (``cosim.errors.ConfigError is
fmus.errors.ConfigError``), so ``except cosim.errors.BuildError`` and the command
line's handling of :class:`UserError` (one line, exit code 2) cover the toolchain too.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Protocol

__all__ = ["CosimError", "UserError", "ConfigError", "FMULoadError", "BuildError",
           "PartialResult"]


class PartialResult(Protocol):
    """The type of :attr:`CosimError.result`: a ``cosim.results.run_result.RunResult``.

    Declared here by the members every result has, because this module (the base of
    the bundle's exceptions, raised by the FMU toolchain too) imports no ``cosim``;
    ``cosim.results.run_result.partial_result(exc)`` gives it as a ``RunResult``.
    """

    @property
    def status(self) -> str:
        """``"failed"``, ``"diverged"``, ``"interrupted"``, ``"timeout"``, ..."""

    @property
    def message(self) -> str:
        """What happened."""

    @property
    def failure_time(self) -> float | None:
        """Time of the failure."""

    @property
    def rows(self) -> int:
        """Rows computed before the failure."""


class CosimError(Exception):
    """Base class of every error raised by the bundle (``cosim``, ``fmus``, ``controllers``).

    Attributes
    ----------
    result : PartialResult or None
        On the failure of a run (``cosim.master``, ``cosim.scenario``): the partial
        result (a ``cosim.results.run_result.RunResult``), every row computed before
        the failure.  ``None`` otherwise.
    results : mapping of str to PartialResult
        On the failure of ``Scenario.run_all``: the runs completed before it, by run
        name (``"base"``, then the variants); empty otherwise.
    """

    #: the partial result of a failed run (None: not a run's failure)
    result: PartialResult | None = None
    #: the runs of a ``Scenario.run_all`` completed before its failure (empty otherwise)
    results: Mapping[str, PartialResult] = MappingProxyType({})


class UserError(CosimError):
    """A mistake in user input (scenario file, command line, parameter value).

    The command line reports it as a one-line message and exits with code 2.
    """


class ConfigError(UserError, ValueError):
    """An invalid scenario or sweep setting.

    Parameters
    ----------
    message : str
        What was expected.
    file : str, optional
        The file the setting came from.
    key : str, optional
        The dotted key of the setting (``components.plant.period``).
    value : object, optional
        The offending value.
    """

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None,
                 value: object = ..., ) -> None:
        self.file = file
        self.key = key
        self.value = value
        self.reason = message
        parts = []
        if file:
            parts.append(str(file))
        if key:
            parts.append(key)
        where = ": ".join(parts)
        text = message
        if value is not ...:
            text = f"{message} (got {value!r})"
        super().__init__(f"{where}: {text}" if where else text)


class FMULoadError(UserError):
    """An FMU file that cannot be used (corrupt archive, no binary for this platform, ...)."""


class BuildError(CosimError):
    """Building an FMU from source failed (missing compiler, compiler error)."""
