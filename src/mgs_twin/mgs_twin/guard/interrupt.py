"""Ctrl-C and SIGTERM end a run through its protocol, not through an exception.

A KeyboardInterrupt raised by Python's default SIGINT handler lands wherever
the main thread is: mostly inside an executor's callback, which the
EventsExecutor logs as FATAL with the stack before it re-raises.  While
:func:`handling` is active, SIGINT and SIGTERM only record their name; the
loops that drive a run (``runtime.Twin.run``, ``live.run_live``) see it within
one spin (0.1 s), stop the coordinator (every participant gets its stop grant)
and return, and the recorder closes the bag as after any run.  A second signal
raises KeyboardInterrupt at once (a run that does not stop).
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator, Optional

_state = {"signal": None, "active": False, "raising": False}


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C's KeyboardInterrupt (the ``mgs`` verbs
    other than ``run`` and ``live``, and the work after a run: :func:`raising`)."""


def requested() -> Optional[str]:
    """The name of the signal that asked the run to stop ("SIGINT", "SIGTERM"), or None."""
    return _state["signal"]


def _on_signal(signum, _frame):
    if _state["signal"] is not None:           # the second one: do not wait for the run
        raise KeyboardInterrupt
    _state["signal"] = signal.Signals(signum).name
    if _state["raising"]:
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt


@contextmanager
def raising() -> Iterator[None]:
    """Inside :func:`handling`, a block that SIGINT and SIGTERM interrupt at once
    (KeyboardInterrupt, :class:`Terminated`; :func:`requested` names the signal): work after
    the run, its bag closed, that has no protocol to stop through (``mgs run``'s check of
    its verdict, seconds of batch twin)."""
    before = _state["raising"]
    _state["raising"] = True
    try:
        yield
    finally:
        _state["raising"] = before


@contextmanager
def handling() -> Iterator[None]:
    """SIGINT and SIGTERM set :func:`requested` for the block (main thread only;
    elsewhere a no-op).  The previous handlers come back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    _state["signal"], _state["active"] = None, True
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        _state["active"] = False
