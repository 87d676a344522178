"""Fast DDS shared-memory files that a killed process left half made, and the one way
the twin starts a ROS context (:func:`ros_context`), which removes them first.

Fast DDS (2.14, Jazzy's) opens its shared-memory ports and segments with boost.interprocess
``open_or_create``: the creator makes ``/dev/shm/fastrtps_port<N>`` (or a segment
``fastrtps_<16 hex>``) empty and sizes it a moment later; an opener that finds it
empty spin-waits for the size with no time limit.  A process killed between the two
(a SIGKILL, a parent's death signal, a test's clean-up ``kill -9`` while it starts)
leaves the file empty for good, and every later participant that gets that port on
that domain waits in ``rmw_create_node`` for ever: ``mgs run`` hung at start-up with
nothing printed (seen in CI: one empty ``fastrtps_port16413``, domain 36's second
participant, hung every run on domain 36 after it; eProsima/Fast-DDS#1144 gives
``rm /dev/shm/*`` as the workaround, which would break the live runs beside).

:func:`sweep_stale_segments` removes exactly those: files named as Fast DDS names its
ports and segments (not the ``_el``/``_sl`` lock files, which are empty by design, nor
the ``sem.*`` mutexes), empty, and older than :data:`STALE_AFTER_S` (a live creator
sizes its file within microseconds).  A segment that was sized but whose header was
never initialised (a kill a little later) would hang the same way and is not
detected; it was not seen.
"""
from __future__ import annotations

import os
import re
import time
from pathlib import Path
from typing import List, Optional, Sequence

#: where Fast DDS keeps its shared memory on Linux
SHM_DIR = Path("/dev/shm")
#: a port (``fastrtps_port7411``) or a segment (``fastrtps_3a620ba6b7777f11``); Fast DDS 3
#: names them ``fastdds_``
SEGMENT_NAME = re.compile(r"^fast(rtps|dds)_(port\d+|[0-9a-f]{16})$")
#: an empty port or segment file at least this old [s] was left by a dead creator
STALE_AFTER_S = 2.0


def sweep_stale_segments(directory: Path = SHM_DIR, older_than_s: float = STALE_AFTER_S,
                         now: Optional[float] = None) -> List[str]:
    """Remove the empty Fast DDS port and segment files older than ``older_than_s`` [s] in
    ``directory``; return their names.  Files it cannot read or remove are left (another
    user's, a race with another sweep): never an error."""
    now = time.time() if now is None else now
    removed: List[str] = []
    try:
        entries = os.scandir(directory)
    except OSError:
        return removed
    with entries:
        for entry in entries:
            if not SEGMENT_NAME.match(entry.name):
                continue
            try:
                st = entry.stat(follow_symlinks=False)
                if st.st_size != 0 or now - st.st_mtime < older_than_s:
                    continue
                os.unlink(entry.path)
            except OSError:
                continue
            removed.append(entry.name)
    return removed


def ros_context(*, domain_id: Optional[int] = None, args: Optional[Sequence[str]] = None, **init_kwargs):
    """A new initialised ``rclpy.Context`` (``rclpy.init(context=..., domain_id=..., args=...)``),
    after :func:`sweep_stale_segments`.  ``args=None`` is rclpy's: rcl reads ``sys.argv``."""
    import rclpy
    sweep_stale_segments()
    ctx = rclpy.Context()
    kwargs = dict(init_kwargs)
    if domain_id is not None:
        kwargs["domain_id"] = domain_id
    rclpy.init(args=None if args is None else list(args), context=ctx, **kwargs)
    return ctx
