"""The exceptions of the FMU toolchain, and the base of the bundle's exceptions.

``fmus`` does not import ``cosim``: the classes the toolchain raises are defined here
and :mod:`cosim.errors` re-exports them (``cosim.errors.ConfigError is
fmus.errors.ConfigError``), so ``except cosim.errors.BuildError`` and the command
line's handling of :class:`UserError` (one line, exit code 2) cover the toolchain too.
"""

from __future__ import annotations

from typing import Any

__all__ = ["CosimError", "UserError", "ConfigError", "FMULoadError", "BuildError"]


class CosimError(Exception):
    """Base class of every error raised by the bundle (``cosim``, ``fmus``, ``controllers``).

    Attributes
    ----------
    result : cosim.results.RunResult
        Set on the failure of a run (``cosim.master``, ``cosim.scenario``): the partial
        result.  Not set otherwise.
    results : dict of str to cosim.results.RunResult
        Set by ``Scenario.run_all`` on its failure: the runs completed before it.
    """

    # declared, not set: only the failures of a run carry them
    result: Any
    results: dict[str, Any]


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
