"""Errors that the user can fix: bad input, named precisely."""

from __future__ import annotations


class InputError(ValueError):
    """Invalid user input.

    The message always names the field, the value given and what is allowed; the command line
    turns it into a one-line message and exit code 2, never a traceback.

    Parameters
    ----------
    field : str
        The name of the offending field (``"ra"``, ``"--resolution"``, ``"option ppe_solver"``...).
    value : object
        The value that was given.
    allowed : str
        A description of what is allowed.
    """

    def __init__(self, field: str, value: object, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"invalid {field}: {value!r}; allowed: {allowed}")


class RunFailure(Exception):
    """A run that cannot finish as designed; :attr:`status` is the status its row gets.

    Raised inside a solver and turned into a failed Solution where the solver catches it
    (``Solution.failed(..., status=exc.status, reason=str(exc))``); never seen by a user as a
    traceback.
    """

    status = "error"


class BudgetExpired(RunFailure):
    """The run's time budget (``Progress.deadline``) ran out: status ``timeout``."""

    status = "timeout"


class NewtonFailure(RunFailure, RuntimeError):
    """A Newton solve or a continuation that did not converge; the message says why:
    status ``diverged``."""

    status = "diverged"
