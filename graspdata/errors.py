"""Errors a user can cause, reported as one line naming the file (and line), never as a traceback."""

from __future__ import annotations

from pathlib import Path

EXIT_INVALID = 1
EXIT_FATAL = 2


class GraspDataError(Exception):
    """A problem with user input; `str()` is the one-line message shown to the user."""

    exit_code = EXIT_FATAL

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        super().__init__(self.location() + message)

    def location(self) -> str:
        """'file:line: ' prefix, or '' when the error has no file."""
        if self.path is None:
            return ""
        return f"{self.path}:{self.line}: " if self.line is not None else f"{self.path}: "


class SampleError(GraspDataError):
    """A bad sample or rectangle: skipped and logged, fatal only under --strict."""


class FormatError(GraspDataError):
    """A file that is not a readable unified grasp file (wrong format or unknown version)."""
