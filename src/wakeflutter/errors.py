"""Exception types of wakeflutter.

Every error the package raises on purpose derives from :class:`WakeflutterError`, so
callers (and the CLI) can tell "your input is wrong" from a bug. The CLI maps
:class:`UsageError` to exit status 2 and every other :class:`WakeflutterError` to 1.
"""

from __future__ import annotations


class WakeflutterError(Exception):
    """Base class of every error raised on purpose by wakeflutter."""

    exit_code = 1


class UsageError(WakeflutterError):
    """The request itself is malformed: a case file or option the user typed is wrong."""

    exit_code = 2


class CaseError(UsageError):
    """A case file (TOML or mapping) is invalid: syntax, unknown key, wrong type or value."""


class DataError(WakeflutterError):
    """An input data file (field, coefficient table) is missing, unreadable or inconsistent."""


class FieldError(DataError):
    """A flow field cannot be read or does not make sense as a wake."""


class FieldOptionError(UsageError, FieldError):
    """A reader option given for a field format it does not apply to: a usage error (exit
    2), still a :class:`FieldError` for the callers that catch those."""


class CoefficientError(DataError):
    """A coefficient table is unreadable, or a query falls outside its range."""


class ComputationError(WakeflutterError):
    """A computation could not be completed (no equilibrium, singular system, ...)."""


class ParameterError(ValueError):
    """A core model was given a parameter it cannot use.

    Raised by :mod:`wakeflutter.core`, which knows nothing of case files; the model layer
    (:mod:`wakeflutter.model`) translates it into a :class:`CaseError` naming the table.
    Not a :class:`WakeflutterError`: called directly, the core raises a plain
    ``ValueError`` subclass.
    """
