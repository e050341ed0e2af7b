"""The error hierarchy of smartshapes.

Everything a user can get wrong (a bad file, a bad argument, an edit that would break an
object's coherency) raises a :class:`SmartShapesError` subclass whose message names the file or
field, says what is wrong and, where possible, how to fix it. The CLI turns any of them into one
line on stderr and exit code 2; the editor shows them in its status area.

The input contract (issue 17): a message names the file, the position (line and column, or a
JSON path such as ``$.elements[3].x``) and what was expected -- never the file's contents (no
"got 'admin,hunter2'"). JSON documents go through :mod:`smartshapes.core.validate`, which bounds
their size, depth and number of items and checks every number is finite and in range; readers
remove every string of the document from their own messages (:func:`~smartshapes.core.validate.redact`).

CLI exit codes: 0 ok; 1 a check found problems; 2 a SmartShapesError, a bad option, or an
environment error (disk full, permission denied); 3 an internal error (a bug: one line with
"please report", ``-vv`` for the traceback); 130 interrupted; 141 the output pipe was closed.

Hierarchy::

    SmartShapesError
    ├── BadInput            an argument or parameter value is invalid
    ├── BadFile             a file cannot be read as what it claims to be
    │   ├── MissingFile     the path does not exist
    │   └── UnsupportedFormat   the extension / format is not one we read
    ├── IncoherentObject    an object violates a coherency constraint it must keep
    └── EditorError         the editor could not perform a user action
"""

from __future__ import annotations

import os
from typing import Any

__all__ = [
    "SmartShapesError",
    "BadInput",
    "BadFile",
    "MissingFile",
    "UnsupportedFormat",
    "IncoherentObject",
    "EditorError",
]


class SmartShapesError(Exception):
    """Base class of every error smartshapes raises on purpose.

    ``exit_code`` is what the CLI exits with when this error reaches it.
    """

    exit_code: int = 2


class BadInput(SmartShapesError, ValueError):
    """An argument or parameter has an invalid value (shape, range, type)."""


class BadFile(SmartShapesError):
    """A file exists but cannot be used: corrupt, empty, truncated, wrong content.

    Parameters
    ----------
    path : str or os.PathLike
        The offending file; it starts the message.
    problem : str
        What is wrong, e.g. ``"line 7 has 75 values, expected 76 (ncols)"``.
    fix : str, optional
        How to fix it, appended as ``" (fix: ...)"``.
    """

    def __init__(self, path: str | os.PathLike[str], problem: str, fix: str | None = None):
        self.path = os.fspath(path)
        self.problem = problem
        self.fix = fix
        msg = f"{self.path}: {problem}"
        if fix:
            msg += f" ({fix})"
        super().__init__(msg)

    def __reduce__(self) -> tuple[Any, ...]:  # picklable across process pools
        return (type(self), (self.path, self.problem, self.fix))


class MissingFile(BadFile, FileNotFoundError):
    """The path does not exist (or is not the kind of path expected: file vs folder)."""


class UnsupportedFormat(BadFile):
    """The file's extension or content is not a format this loader reads."""


class IncoherentObject(SmartShapesError):
    """An object violates coherency constraints it must keep.

    ``violations`` holds the :class:`smartshapes.core.coherency.Violation` records found.
    """

    def __init__(self, message: str, violations: list[Any] | None = None):
        super().__init__(message)
        self.violations = list(violations or [])


class EditorError(SmartShapesError):
    """A user action in the editor could not be performed (reported, never raised to viser)."""
