"""Exceptions raised by openptv.

Every error from the Rust core arrives as one of these, carrying the core's message (which
names the file, the line and what was expected for file errors). They subclass the builtin
exceptions that optv raises in the same situations, so ``except IOError`` / ``except
ValueError`` code written for optv keeps working.
"""

from __future__ import annotations

__all__ = [
    "OpenPTVError",
    "FileError",
    "MissingFileError",
    "ParseError",
    "ImageError",
    "InvalidInputError",
    "ComputationError",
    "CalibrationError",
    "LoadWarning",
]


class OpenPTVError(Exception):
    """Base class of all openptv errors."""


class FileError(OpenPTVError, OSError):
    """A file could not be opened, read or written."""


class MissingFileError(FileError, FileNotFoundError):
    """A file does not exist."""


class ParseError(OpenPTVError, OSError, ValueError):
    """A text file holds something other than what its format requires.

    Both an ``OSError`` (optv raises ``IOError`` for unreadable parameter files) and a
    ``ValueError``.
    """


class ImageError(OpenPTVError, OSError, ValueError):
    """An image could not be decoded or does not fit the experiment."""


class InvalidInputError(OpenPTVError, ValueError):
    """A value is outside what an algorithm accepts."""


class ComputationError(OpenPTVError, RuntimeError):
    """A computation failed (e.g. an iteration did not converge)."""


class CalibrationError(ComputationError, ValueError):
    """A camera orientation failed (optv raises ``ValueError`` with the same message
    start: "Orientation iteration failed, need better setup.")."""


class LoadWarning(UserWarning):
    """A file liboptv goes on without is missing (a camera's ``.addpar``: no distortion);
    the warning names it. Loading goes on as in optv, which prints a line instead."""
