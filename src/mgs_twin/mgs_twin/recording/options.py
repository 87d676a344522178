"""``mgs run``'s recording options, in ``ros2 bag record``'s names and defaults (Jazzy).

=============================  ==================================================
``-o/--output DIR``            the bag folder (also ``--bag``)
``-s/--storage mcap``          the storage (MCAP only: rosbag2's default since Iron;
                               sqlite3 bags are read, not written)
``--topics T ...``             record only these topics
``-e/--regex RE``              also the topics *containing* a match of RE
``-x/--exclude-regex RE``      not the topics containing a match of RE (rosbag2
                               Jazzy spells it ``--exclude-regex`` only)
``--exclude-topics T ...``     not these topics (also ``--exclude``)
``-b/--max-bag-size B``        split before a file passes B bytes (0: no split)
``-d/--max-bag-duration S``    split when a file spans S seconds of log time (0: no
                               split); every file is listed in metadata.yaml
``--compression-mode M``       ``none`` (default), ``file`` or ``message``
``--compression-format F``     ``zstd`` (rosbag2's one registered compressor);
                               needs a mode, as rosbag2 says
=============================  ==================================================

A name, pattern or value that does not fit is refused naming the option, before
any node starts.  The topic choices are what the twin publishes
(:func:`mgs_twin.api.recordable_topics`).
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

#: rosbag2's compression modes and (zstd is its only registered compressor) formats.
COMPRESSION_MODES = ("none", "file", "message")
COMPRESSION_FORMATS = ("zstd",)


def add_record_options(p: argparse.ArgumentParser) -> None:
    """The options of the table above on ``mgs run``'s parser (``--topics``,
    ``--exclude-topics`` and ``--bag`` are there already)."""
    p.add_argument("-s", "--storage", choices=("mcap",), default="mcap",
                   help="storage of the bag (ros2 bag record -s; default mcap, the only one written)")
    p.add_argument("-e", "--regex", metavar="RE",
                   help="also record the topics containing a match of RE (ros2 bag record -e; default: none)")
    p.add_argument("-x", "--exclude-regex", metavar="RE",
                   help="do not record the topics containing a match of RE (default: none)")
    p.add_argument("-b", "--max-bag-size", type=int, default=0, metavar="B",
                   help="split the bag before a file passes B bytes (default 0: no split)")
    p.add_argument("-d", "--max-bag-duration", type=float, default=0, metavar="S",
                   help="split the bag when a file spans S s of log time (default 0: no split)")
    p.add_argument("--compression-mode", choices=COMPRESSION_MODES, default="none",
                   help="rosbag2 compression: each closed file (file) or each message (message); "
                   "default none")
    p.add_argument("--compression-format", choices=COMPRESSION_FORMATS, default="",
                   help="rosbag2 compression format (zstd); needs --compression-mode")


@dataclass(frozen=True)
class RecordOptions:
    """What ``mgs run`` passes on: the topic choice for :func:`mgs_twin.api.run_twin`
    (``topics``, ``exclude_topics``), the MCAP chunk compression, and the writer's
    options (``recorder_options``: split size [B], split duration [ns], rosbag2
    compression mode and format)."""

    topics: Optional[List[str]] = None
    exclude_topics: Optional[List[str]] = None
    chunk_compression: str = "none"
    recorder_options: Dict[str, Any] = field(default_factory=dict)


def record_options(a: argparse.Namespace) -> RecordOptions:
    """Check and gather the recording options of a parsed ``mgs run`` command line.

    Raises
    ------
    ValueError
        A bad size, duration, compression combination, regular expression or
        topic name; a selection that leaves nothing to record (each named).
    """
    from mgs_twin.api import recordable_topics, select_recorded_topics
    from mgs_twin.bag.filters import select_topics

    size = getattr(a, "max_bag_size", 0) or 0
    duration = getattr(a, "max_bag_duration", 0) or 0
    mode = getattr(a, "compression_mode", "none") or "none"
    fmt = getattr(a, "compression_format", "") or ""
    regex, exclude_regex = getattr(a, "regex", None), getattr(a, "exclude_regex", None)
    if size < 0:
        raise ValueError(f"-b/--max-bag-size must be >= 0 bytes (0: no split), got {size}")
    if 0 < size < 4096:
        raise ValueError(f"-b/--max-bag-size {size} is too small: a file's summary alone takes "
                         f"a few kB; give >= 4096 bytes (or 0: no split)")
    if not math.isfinite(duration) or duration < 0:
        raise ValueError(f"-d/--max-bag-duration must be >= 0 s (0: no split), got {duration}")
    if fmt and mode == "none":
        raise ValueError("--compression-format without a --compression-mode: rosbag2 refuses it too "
                         "(Cannot specify compression format without a compression mode)")
    if mode != "none" and not fmt:
        raise ValueError(f"--compression-mode {mode} needs --compression-format zstd")
    no_bag = getattr(a, "no_bag", False)
    rec: Dict[str, Any] = {}
    if size:
        rec["split_size_bytes"] = int(size)
    if duration:
        rec["split_duration_ns"] = int(round(duration * 1e9))
    if mode != "none":
        rec["compression_mode"] = mode
        rec["compression_format"] = fmt
    topics, exclude = getattr(a, "topics", None), getattr(a, "exclude", None)
    if regex or exclude_regex:
        if no_bag:
            raise ValueError("-e/--regex and -x/--exclude-regex choose what is recorded: not with --no-bag")
        select_recorded_topics(topics, exclude)           # names every unknown topic
        chosen = select_topics(recordable_topics(), topics=topics, regex=regex,
                               exclude_regex=exclude_regex, exclude_topics=exclude, mode="search")
        if not chosen:
            raise ValueError(f"the topic selection (--topics, -e {regex!r}, -x {exclude_regex!r}, "
                             f"--exclude-topics) leaves nothing to record; the twin publishes "
                             f"{', '.join(recordable_topics())}")
        topics, exclude = chosen, None
    if rec and no_bag:
        raise ValueError("-b, -d and --compression-mode shape the bag: not with --no-bag")
    return RecordOptions(topics=topics, exclude_topics=exclude,
                         chunk_compression=getattr(a, "compression", "none") or "none",
                         recorder_options=rec)
