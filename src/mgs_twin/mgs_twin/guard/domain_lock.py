"""One run per ROS domain on a machine (issue 14, item 8).

Two runs on one domain see each other's topics: the second run's recorder wrote
the first run's ``/clock``, ``/diagnostics`` and indicators into its bag (a
healthy bag held a cracked run's gear-mesh ERROR), and two ``--processes`` runs
failed with "input 'command' stamped 0 ns is older than the participant's time".
So every run (``mgs run``, ``mgs live``) holds its domain for its whole length:
an exclusive ``flock(2)`` on ``<tmp>/mgs_twin-domains-<uid>/domain-<N>.lock``, a
file that also names the holder.  The kernel releases the lock when the holder's
process ends, however it ends (SIGKILL included), so a dead run never keeps a
domain; the small file itself stays for the next run to reuse.  A second run is
refused before any node starts with :class:`DomainInUseError`:
"ROS domain 7 is in use by run 'default' (pid 1234, ...)".

(:func:`mgs_twin.lockstep.domain.private_domain` hands test processes distinct domains by
loopback ports; this lock is what makes two runs *inside* one domain impossible.)
"""
from __future__ import annotations

import datetime as _dt
import fcntl
import os
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


class DomainInUseError(RuntimeError):
    """Another run holds the ROS domain (the message names it)."""


def lock_dir() -> Path:
    """The folder of the domain lock files (per user, in the system's temp folder)."""
    return Path(tempfile.gettempdir()) / f"mgs_twin-domains-{os.getuid()}"


def describe_run(what: str, **details) -> str:
    """A run's identity for the lock file: ``what`` and ``key value`` details, the pid,
    the start time (UTC)."""
    parts = [f"pid {os.getpid()}", *(f"{k} {v}" for k, v in details.items() if v is not None),
             f"started {_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M:%S} UTC"]
    return f"{what} ({', '.join(parts)})"


def holder(domain: int) -> str:
    """Who holds ``domain`` now ("" when nobody does)."""
    path = lock_dir() / f"domain-{domain}.lock"
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return ""
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _read_holder(fd)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return ""
    finally:
        os.close(fd)


def _read_holder(fd: int) -> str:
    """The holder's text (a new lock file is empty for the instant between its lock and
    its write: read again for up to 0.2 s)."""
    deadline = time.monotonic() + 0.2
    while True:
        text = os.pread(fd, 4096, 0).decode(errors="replace").strip()
        if text or time.monotonic() > deadline:
            return text or "another run"
        time.sleep(0.01)


@contextmanager
def domain_lock(domain: int, run: str) -> Iterator[Path]:
    """Hold ROS ``domain`` for the block as ``run`` (see :func:`describe_run`).

    Raises
    ------
    DomainInUseError
        Another run holds it: "ROS domain N is in use by run X".
    """
    d = lock_dir()
    d.mkdir(mode=0o700, exist_ok=True)
    path = d / f"domain-{domain}.lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = _read_holder(fd)
            raise DomainInUseError(
                f"ROS domain {domain} is in use by {other}: two runs on one domain would record "
                f"each other's messages; wait for it to end, or choose another --domain") from None
        data = run.encode()
        os.pwrite(fd, data, 0)          # then cut: the file never reads empty while held
        os.ftruncate(fd, len(data))
        yield path
    finally:
        os.close(fd)            # releases the lock
