"""Shared fixtures of the bag library's tests."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from typing import Callable, Sequence

import pytest


def _kill_after_flush(child: str, args: Sequence[str], min_flushed: int, timeout_s: float) -> int:
    """Run ``python -c child *args`` (a writer that prints its ``flushed_message_count``
    whenever it grows, until killed), SIGKILL it once it reports >= ``min_flushed`` or
    ``timeout_s`` [s] have passed; the last count it reported.  Any line already in the
    pipe is a flush that happened before the kill."""
    proc = subprocess.Popen([sys.executable, "-c", child, *map(str, args)], stdout=subprocess.PIPE,
                            text=True, env=dict(os.environ))
    last, deadline = 0, time.monotonic() + timeout_s
    try:
        for line in proc.stdout:
            last = int(line)
            if last >= min_flushed or time.monotonic() > deadline:
                break
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    return last


@pytest.fixture
def kill_after_flush() -> Callable[[str, Sequence[str], int, float], int]:
    """``kill_after_flush(child, args, min_flushed, timeout_s) -> last flushed count``: a
    writer child process killed with SIGKILL mid-run (:func:`_kill_after_flush`)."""
    return _kill_after_flush
