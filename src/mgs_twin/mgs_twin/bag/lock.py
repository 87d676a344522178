"""The lock a bag's writer holds: nobody rewrites a bag that is being written.

:class:`~.writer.BagWriter` takes an exclusive ``flock`` (POSIX advisory
lock, released by the kernel when the holding process ends, even by SIGKILL)
on ``<bag>/.mgs_bag.lock`` for as long as it is open, and writes its process
id and host into the file.  Every command that rewrites a bag
(:func:`.recover`) takes the same lock without waiting and refuses with
:class:`~.errors.BagInUseError` naming the holder; readers use
:func:`lock_holder` to say "being written by process N" instead of
"truncated" for a file without a summary.

The file is removed when the lock is released normally; a killed writer
leaves it behind, unlocked, and the next rewriting command removes it.  To
make removal safe, a locker checks after ``flock`` that the file it locked
is still the one at the path (same inode), and retries otherwise.
"""
from __future__ import annotations

import fcntl
import os
import socket
from pathlib import Path
from typing import Optional

from .errors import BagInUseError, BagWriteError

LOCK_NAME = ".mgs_bag.lock"


class BagLock:
    """An exclusive, non-blocking lock on a bag folder (module docstring).

    Parameters
    ----------
    bag_dir : str or Path
        The bag folder (must exist).
    purpose : str
        What the holder does, stored in the lock file ("writing", "recovering").

    Raises
    ------
    BagInUseError
        Another process (or another open writer of this process) holds it.
    BagWriteError
        The lock file cannot be created (read-only folder).
    """

    def __init__(self, bag_dir: str | Path, purpose: str) -> None:
        self.path = Path(bag_dir) / LOCK_NAME
        self._fd: Optional[int] = None
        for _ in range(10):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise BagWriteError(self.path, f"cannot create the bag's lock file: {exc}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_holder(fd)
                os.close(fd)
                raise BagInUseError(Path(bag_dir), f"is in use: {holder or 'another process'} "
                                    "holds its lock (the bag is being written); wait until "
                                    "that process ends") from None
            except OSError as exc:
                os.close(fd)
                raise BagWriteError(self.path, f"cannot lock: {exc}") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                break
            os.close(fd)             # locked a file another holder removed: again
        else:  # pragma: no cover - needs ten lost races in a row
            raise BagInUseError(Path(bag_dir), "its lock file keeps being replaced")
        text = f"pid {os.getpid()} on {socket.gethostname()} ({purpose})\n".encode()
        try:
            os.ftruncate(self._fd, 0)
            os.pwrite(self._fd, text, 0)
        except OSError:
            pass                     # the lock holds without the note

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Remove the lock file and release the lock (harmless twice)."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass
        fd, self._fd = self._fd, None
        os.close(fd)                 # closing releases the flock

    def __enter__(self) -> "BagLock":
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _read_holder(fd: int) -> str:
    try:
        return os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
    except OSError:
        return ""


def lock_holder(bag_dir: str | Path) -> Optional[str]:
    """Who holds the bag's lock ("pid N on HOST (writing)"), or None when nobody does."""
    path = Path(bag_dir) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _read_holder(fd) or "another process"
        except OSError:
            return None
        return None
    finally:
        os.close(fd)         # also releases the shared lock taken just now


__all__ = ["BagLock", "LOCK_NAME", "lock_holder"]
