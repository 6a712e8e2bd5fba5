"""The one exception tree of safetykit.

The command line catches :class:`SafetykitError` once and turns it into a single ``error:``
line and an exit code: 2 for the user's input (:class:`SpecError`, :class:`OptionError`,
:class:`UsageError`), 3 for failures that are not the user's fault (:class:`ReportError`,
:class:`WorkerError`, anything else).
"""

from __future__ import annotations


class SafetykitError(Exception):
    """Base class of every error safetykit raises on purpose."""

    exit_code = 3


class SpecError(SafetykitError):
    """A robot spec that cannot be read or does not validate.

    Parameters
    ----------
    message
        What is wrong, in the user's terms.
    file
        The spec file (or built-in robot name) the error is in.
    key
        The key path inside the spec, e.g. ``sensors[3].error.sigma``.
    line
        The 1-based line of the YAML file where the key stands, where known.
    """

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        key: str | None = None,
        line: int | None = None,
    ) -> None:
        self.message = message
        self.file = file
        self.key = key
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = self.file or "<spec>"
        if self.line is not None:
            where += f":{self.line}"
        if self.key:
            where += f": {self.key}"
        return f"{where}: {self.message}"


class OptionError(SafetykitError):
    """A library call with an option outside what it accepts (sample size, episodes, workers,
    scheduler address): the caller's input, so exit code 2 at the command line."""

    exit_code = 2


class BudgetError(OptionError):
    """The estimated work of a run (robot-steps, memory, wall time) is above the accepted limit."""


class UsageError(SafetykitError):
    """A command line that cannot be carried out as given (bad option, unwritable folder).

    Raised by the command line only; library code raises :class:`OptionError`.
    """

    exit_code = 2


class DomainError(SafetykitError):
    """A computation asked for outside the domain where it is defined."""

    exit_code = 2


class ReportError(SafetykitError):
    """The report could not be rendered (a template or renderer failure, not the user's)."""

    exit_code = 3


class WorkerError(SafetykitError):
    """A work unit's worker process died more often than the executor reruns it."""

    exit_code = 3
