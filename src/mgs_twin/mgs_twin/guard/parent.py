"""Participants that never outlive their coordinator (issue 14, item 7).

A participant process of ``mgs run --processes`` (:mod:`mgs_twin.lockstep.participant_main`)
leaves, cleanly and within seconds, whichever way its coordinator goes:

* the coordinator's process dies (any signal, SIGKILL included): the kernel
  sends the participant SIGTERM (``prctl(PR_SET_PDEATHSIG)``, Linux), and its
  stdin — a pipe the coordinator holds open for the whole run — reads EOF
  (either alone suffices; together they also cover a parent that died before
  the ``prctl``: the parent pid is checked after it);
* the coordinator's process is stopped (SIGSTOP) or hangs: after the first
  grant it re-grants at least every ``HEARTBEAT_S`` (0.5 s, ``CoordinatorNode``);
  a participant that hears nothing for :data:`COORDINATOR_SILENCE_S` leaves.

SIGTERM and SIGINT end the participant the same clean way (the main loop
leaves, the ROS context is shut down, nothing is left in ``/dev/shm``), with
exit code 128 + the signal number and no traceback.  The twin's specification
comes over the same stdin pipe, so no temporary file exists to be left behind.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from typing import Optional

#: Wall seconds without a grant after the start that make a participant leave: longer
#: than the coordinator's own 3 s stall timeout (it names a stalled participant first)
#: and 10 of its 0.5 s heartbeats.
COORDINATOR_SILENCE_S = 5.0
#: Exit code of a participant whose coordinator is gone.
EXIT_COORDINATOR_GONE = 3
#: Environment variable with the coordinator's pid (set by ``runtime.run_multiprocess``).
PARENT_ENV = "MGS_COORDINATOR_PID"

_PR_SET_PDEATHSIG = 1


def set_parent_death_signal(sig: int = signal.SIGTERM) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies
    (``prctl(2)`` PR_SET_PDEATHSIG).  Returns False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def parent_gone(expected_ppid: Optional[int]) -> bool:
    """True when the process that started us is no longer our parent (it died before
    :func:`set_parent_death_signal` took effect; we were re-parented)."""
    return expected_ppid is not None and os.getppid() != expected_ppid


def expected_parent() -> Optional[int]:
    """The coordinator's pid from :data:`PARENT_ENV`, if set."""
    try:
        return int(os.environ[PARENT_ENV])
    except (KeyError, ValueError):
        return None


class Leave:
    """Why this participant is to leave the run, and its exit code (set from a signal
    handler or the pipe's thread; read by the main loop, which ends the run cleanly:
    nothing is raised inside an executor's callback)."""

    why: str = ""
    code: int = 0

    @classmethod
    def request(cls, why: str, code: int) -> None:
        if not cls.why:
            cls.why, cls.code = why, code


def exit_on_signals() -> None:
    """SIGTERM and SIGINT ask the participant to leave with exit code 128 + signum."""
    def on_signal(signum, _frame):
        Leave.request(f"{signal.Signals(signum).name}: leaving the run", 128 + signum)

    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, on_signal)


def watch_pipe(fd: int, why: str = "the coordinator's process is gone (its pipe closed): leaving") -> threading.Thread:
    """A daemon thread that reads the file descriptor ``fd`` to EOF, then asks the
    participant to leave (:data:`EXIT_COORDINATOR_GONE`).  (``os.read`` on the
    descriptor, not a Python file object: a daemon thread blocked inside a buffered
    reader aborts the interpreter's shutdown.)"""
    def run():
        try:
            while os.read(fd, 4096):
                pass
        except OSError:
            pass
        Leave.request(why, EXIT_COORDINATOR_GONE)

    t = threading.Thread(target=run, name="coordinator-pipe", daemon=True)
    t.start()
    return t
