"""
The package's own exceptions.

Every error a user can cause with a configuration, a parameter or an input file is one of
these, and carries the name of the field at fault so that a command-line front end can print
one line (``field: what is wrong``) instead of a traceback.
"""


class OmpError(Exception):
    """Base class of every error raised on purpose by omp_backstepping."""


class ConfigError(OmpError, ValueError):
    """
    A configuration value is missing, unknown, of the wrong type or out of range.

    ``field`` is the dotted path of the offending entry (``platform.m``, ``controller.K1``);
    ``str(err)`` is ``"<field>: <message>"``.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f'{field}: {message}')


class BadMessage(OmpError, ValueError):
    """A message that must be dropped: malformed, non-finite or out of range (the reason)."""


class PlanRefused(OmpError, ValueError):
    """A path handed over at runtime that the master cannot follow; ``reason`` says why."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)
