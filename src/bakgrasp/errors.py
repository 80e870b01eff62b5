"""Errors a stage reports to its user: what is wrong with an input, naming the file (or key) and the fix.

Library code raises these; a stage's entry prints the message on one line and exits with status 2, so a bad
input never ends in a traceback from deep inside numpy or torch.
"""

from __future__ import annotations


def field_error(exc) -> str:
    """A pydantic ``ValidationError``'s first problem as ``key.path: message`` (and how many more)."""
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "(top level)"
    more = exc.error_count() - 1
    return f"{where}: {err['msg']}" + (f" (and {more} more)" if more else "")


class InputError(RuntimeError):
    """An input a stage cannot use: missing, unreadable, made with other settings, or not finite."""


class ConfigError(InputError, ValueError):
    """A configuration that does not match :mod:`bakgrasp.schema`, or a setting a stage cannot use."""


class MissingInput(InputError, FileNotFoundError):
    """An input file or folder that is not there (the message names the stage that makes it)."""


class StaleInput(InputError, ValueError):
    """An input made with settings other than the ones asked for now (the message names the mismatch)."""


class BadData(InputError, ValueError):
    """Values that are not finite or out of their range where they are written or read."""


class NoAcceptedGrasp(InputError):
    """A grasp session found no grasp the robot's check accepts within its budget (``session.unaccepted``)."""


class StageFailed(InputError):
    """A stage whose work units failed beyond the configured fraction (the report lists each failure)."""
