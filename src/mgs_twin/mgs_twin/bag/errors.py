"""Errors raised by the bag package.

Every error names the file (or folder) concerned and the problem, so a
message such as ``BagWriteError: bags/run/run_0.mcap: [Errno 28] No space left
on device`` can be acted on without a traceback.
"""
from __future__ import annotations

from pathlib import Path


class BagError(Exception):
    """Base class of all bag errors.

    Parameters
    ----------
    path : str or Path
        The bag folder or file the problem concerns.
    problem : str
        What went wrong, in words.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class NotABagError(BagError):
    """The path is not a bag folder (missing, not a folder, or holds no ``.mcap``)."""


class CorruptBagError(BagError):
    """A file of the bag cannot be read (truncated, no summary, bad CRC, bad YAML)."""


class BagWriteError(BagError):
    """The writer could not write (read-only folder, full disk, closed writer)."""


class UnknownTypeError(BagError):
    """A message type has no installed definition (``.msg``) or Python class."""


class TopicError(BagError):
    """A topic was written before it was added, or added twice with another type."""


class BagInUseError(BagError):
    """The bag is being written: another process holds its lock (see :mod:`.lock`)."""
