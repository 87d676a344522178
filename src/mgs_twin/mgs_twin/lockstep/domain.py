"""Private ROS domains for parallel runs on one machine.

Processes on different ROS_DOMAIN_IDs never see each other
(notes/ros-wheels.md); a domain is held by binding a loopback TCP port derived
from it, so concurrent test processes (pytest -n 2, two CI jobs) never pick
the same one.  The same idea as ros-jazzy-domain-coordinator, without its
dependency.  Each call of a process tries the ids in another order (seeded by the pid
and the call's number): before, every call of one process (every test of a pytest
worker) got the same first free id, so whatever one run left on its domain (a process
that outlived it, a half-made shared-memory port: mgs_twin.guard.shm) met every later
run of that process.
"""
from __future__ import annotations

import os
import itertools
import random
import socket
from contextlib import contextmanager
from typing import Iterator

FIRST, LAST = 1, 100          # Fast DDS port mapping is valid for ids 0..101 on Linux
_LOCK_PORT_BASE = 42_100
_calls = itertools.count()


@contextmanager
def private_domain() -> Iterator[int]:
    """Hold a free ROS domain id for the duration of the block."""
    ids = list(range(FIRST, LAST + 1))
    random.Random(os.getpid() * 1_000_003 + next(_calls)).shuffle(ids)
    for domain in ids:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            s.bind(("127.0.0.1", _LOCK_PORT_BASE + domain))
        except OSError:
            s.close()
            continue
        try:
            yield domain
        finally:
            s.close()
        return
    raise RuntimeError(f"no free ROS domain id in {FIRST}..{LAST}: all are held by other runs")
