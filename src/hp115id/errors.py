"""Errors a user can cause.

Every error that bad input can provoke is a subclass of :class:`HP115Error`. Its message names
the file, line, column or parameter at fault, so the CLI can print it as one line and exit with
code 2 instead of showing a traceback.
"""

from __future__ import annotations


class HP115Error(Exception):
    """Base class of every error a user can cause (bad file, bad parameter, bad record)."""


class InputFileError(HP115Error):
    """A file is missing, unreadable or malformed; the message names the file (and line/key)."""


class ParameterError(HP115Error, ValueError):
    """A parameter is outside its valid range or of the wrong form; the message names it."""


class OutputFileError(HP115Error):
    """An output cannot be written where it was asked to (a folder, a missing or read-only
    parent, a full disk, a protected place); the message names the path."""


class ComputationError(HP115Error):
    """A computation failed on valid input (Newton's method on a trim or an orbit did not
    converge, a branch could not be followed); the message says what to change. The CLI
    exits with code 1 for it, not 2."""


class ModelError(HP115Error):
    """The aircraft model cannot be evaluated as asked (e.g. alpha outside its range)."""
