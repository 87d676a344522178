"""Summary of a bag (``ros2 bag info`` equivalent), read from the MCAP summaries.

Counts, times, topics and types come from each file's MCAP summary (the
statistics, schema and channel records written at close), not from
``metadata.yaml``, so ``info`` also checks what ``metadata.yaml`` claims
(see :func:`check_metadata`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader

from .errors import CorruptBagError
from .metadata import METADATA_FILENAME, QosProfileSpec, qos_from_yaml, read_metadata_yaml
from .reader import MCAP_READ_ERRORS, bag_files, read_summary

#: Name of the metadata record holding rosbag2's serialized metadata.
ROSBAG2_METADATA_NAME = "rosbag2"
#: Name of the project's own metadata record (scenario, parameters, software_version).
MGS_METADATA_NAME = "mgs_twin"


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: ``name``, ``type`` (``pkg/msg/Type``), ``message_count``
    [messages], ``type_hash`` (``RIHS01_...``), ``qos`` (offered profiles),
    ``schema_text`` (stored ``ros2msg`` definition) and ``qos_yaml`` (the
    channel's ``offered_qos_profiles`` text exactly as stored: what a rewrite
    copies, so every QoS field round-trips to the byte)."""

    name: str
    type: str
    message_count: int
    type_hash: str
    qos: tuple[QosProfileSpec, ...]
    schema_text: str
    qos_yaml: str = ""


@dataclass(frozen=True)
class FileInfo:
    """One ``.mcap`` file: ``path`` (relative), ``message_count`` [messages],
    ``start_ns``/``end_ns`` (first/last log time [ns]), ``compression``
    (chunk compression: "none", "zstd", "lz4", or "+"-joined if mixed),
    ``chunk_count`` and ``size_bytes`` [B]."""

    path: str
    message_count: int
    start_ns: int
    end_ns: int
    compression: str
    chunk_count: int
    size_bytes: int


@dataclass(frozen=True)
class BagInfo:
    """What a bag holds.

    Attributes
    ----------
    path : Path
        The bag folder.
    files : tuple of FileInfo
        In split order.
    topics : dict of str to TopicInfo
        By topic name.
    message_count : int
        All messages [messages].
    start_ns, end_ns, duration_ns : int
        First and last log time and their difference [ns] (0 when empty).
    metadata : dict of str to dict of str to str
        MCAP metadata records other than ``rosbag2`` (first occurrence of
        each name), e.g. ``metadata["mgs_twin"]["scenario"]``.
    """

    path: Path
    files: tuple[FileInfo, ...]
    topics: dict[str, TopicInfo]
    message_count: int
    start_ns: int
    end_ns: int
    duration_ns: int
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def counts(self) -> dict[str, int]:
        """Messages per topic [messages]."""
        return {name: t.message_count for name, t in self.topics.items()}

    @property
    def mgs_twin(self) -> dict[str, str] | None:
        """The project's metadata record (scenario, parameters, software_version)."""
        return self.metadata.get(MGS_METADATA_NAME)


def _file_info(path: Path, rel: str) -> tuple[FileInfo, list[TopicInfo], dict[str, dict[str, str]]]:
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = read_summary(path, reader)
            metadata = {}
            for record in reader.iter_metadata():
                if record.name != ROSBAG2_METADATA_NAME and record.name not in metadata:
                    metadata[record.name] = dict(record.metadata)
    except CorruptBagError:
        raise
    except MCAP_READ_ERRORS as exc:
        raise CorruptBagError(path, f"cannot read: {type(exc).__name__}: {exc}") from None
    stats = summary.statistics
    if stats is None:
        raise CorruptBagError(path, "summary has no statistics record")
    counts = stats.channel_message_counts
    topics = []
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        qos_text = channel.metadata.get("offered_qos_profiles", "")
        try:
            qos = tuple(qos_from_yaml(qos_text))
        except (yaml.YAMLError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise CorruptBagError(path, f"topic {channel.topic}: offered_qos_profiles "
                                  f"unreadable ({type(exc).__name__}: {exc})") from None
        topics.append(TopicInfo(
            name=channel.topic,
            type=schema.name if schema else "",
            message_count=counts.get(cid, 0),
            type_hash=channel.metadata.get("topic_type_hash", ""),
            qos=qos,
            schema_text=schema.data.decode("utf-8", "replace") if schema else "",
            qos_yaml=qos_text,
        ))
    kinds = sorted({c.compression or "none" for c in summary.chunk_indexes}) or ["none"]
    finfo = FileInfo(
        path=rel,
        message_count=stats.message_count,
        start_ns=stats.message_start_time if stats.message_count else 0,
        end_ns=stats.message_end_time if stats.message_count else 0,
        compression="+".join(kinds),
        chunk_count=stats.chunk_count,
        size_bytes=path.stat().st_size,
    )
    return finfo, topics, metadata


def info(bag_dir: str | Path, *, strict: bool = True) -> BagInfo:
    """Summarize a bag folder from its MCAP summaries (a sqlite3 bag: :mod:`.db3`).

    ``strict=False`` lists the files without ``metadata.yaml`` when that cannot
    be read (see :func:`.reader.bag_files`).

    Raises
    ------
    NotABagError
        Not a bag folder.
    CorruptBagError
        A file is truncated (no summary: use ``mgs bag recover``) or unreadable.
    """
    root = Path(bag_dir)
    from .db3 import is_sqlite3_bag, sqlite3_info
    if is_sqlite3_bag(root):          # an older rosbag2's .db3 bag (read with rosbags)
        return sqlite3_info(root)
    files: list[FileInfo] = []
    topics: dict[str, TopicInfo] = {}
    metadata: dict[str, dict[str, str]] = {}
    for path in bag_files(root, strict=strict):
        finfo, ftopics, fmeta = _file_info(path, path.name)
        files.append(finfo)
        for t in ftopics:
            old = topics.get(t.name)
            if old is None:
                topics[t.name] = t
            elif old.type != t.type:
                raise CorruptBagError(path, f"topic {t.name} has type {t.type} here but "
                                      f"{old.type} in an earlier file")
            else:
                topics[t.name] = TopicInfo(old.name, old.type, old.message_count + t.message_count,
                                           old.type_hash, old.qos, old.schema_text, old.qos_yaml)
        for name, record in fmeta.items():
            metadata.setdefault(name, record)
    filled = [f for f in files if f.message_count]
    start = min((f.start_ns for f in filled), default=0)
    end = max((f.end_ns for f in filled), default=0)
    return BagInfo(root, tuple(files), topics, sum(f.message_count for f in files),
                   start, end, end - start, metadata)


def check_metadata(bag: BagInfo) -> list[str]:
    """Differences between ``metadata.yaml`` and the files' summaries (empty = consistent).

    Compares total and per-topic counts, types, file list, start and duration.
    """
    path = bag.path / METADATA_FILENAME
    if not path.exists():
        return [f"{METADATA_FILENAME} is missing"]
    meta = read_metadata_yaml(bag.path)
    problems = []

    def same(what: str, claimed: Any, actual: Any) -> None:
        if claimed != actual:
            problems.append(f"{what}: metadata.yaml says {claimed!r}, files hold {actual!r}")

    def sub(key: str, inner: str) -> Any:
        value = meta.get(key)
        return value.get(inner) if isinstance(value, dict) else value

    same("message_count", meta.get("message_count"), bag.message_count)
    same("starting_time", sub("starting_time", "nanoseconds_since_epoch"), bag.start_ns)
    same("duration", sub("duration", "nanoseconds"), bag.duration_ns)
    same("relative_file_paths", meta.get("relative_file_paths"), [f.path for f in bag.files])
    try:
        claimed = {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
                   for t in meta.get("topics_with_message_count") or []}
    except (KeyError, TypeError) as exc:
        raise CorruptBagError(path, f"topics_with_message_count unreadable ({type(exc).__name__}: "
                              f"{exc})") from None
    actual = {t.name: (t.type, t.message_count) for t in bag.topics.values()}
    same("topics (type, count)", claimed, actual)
    return problems


def format_metadata_check(bag: BagInfo) -> str:
    """``mgs bag info``'s verdict on ``metadata.yaml`` against the files
    (:func:`check_metadata`): one line when they agree, else one line per difference
    and what to do about it."""
    try:
        problems = check_metadata(bag)
    except CorruptBagError as exc:
        problems = [str(exc)]
    if not problems:
        return f"{METADATA_FILENAME}:     agrees with the files"
    lines = [f"{METADATA_FILENAME}:     DISAGREES with the files ({len(problems)}); the counts above "
             f"are the files'; `mgs bag recover {bag.path}` rewrites it"]
    lines += [f"  {p}" for p in problems]
    return "\n".join(lines)


def _rosbag2_compression(bag: BagInfo) -> str:
    """`` (rosbag2: MESSAGE zstd)`` when metadata.yaml names rosbag2's compression, else ""."""
    from .metadata import cached_bagfile_information
    meta = cached_bagfile_information(bag.path) or {}
    mode = str(meta.get("compression_mode") or "")
    if not mode or mode.lower() == "none":
        return ""
    return f" (rosbag2 compression: {mode} {meta.get('compression_format') or '?'})"


def format_info(bag: BagInfo) -> str:
    """Human-readable summary, in the spirit of ``ros2 bag info``."""
    lines = [
        f"Files:             {', '.join(f.path for f in bag.files)}",
        f"Bag size:          {sum(f.size_bytes for f in bag.files)} B",
        f"Storage id:        {'sqlite3' if any(f.path.endswith('.db3') for f in bag.files) else 'mcap'}",
        f"Compression:       {', '.join(sorted({f.compression for f in bag.files}))}{_rosbag2_compression(bag)}",
        f"Duration:          {bag.duration_ns / 1e9:.9f} s",
        f"Start:             {bag.start_ns} ns",
        f"End:               {bag.end_ns} ns",
        f"Messages:          {bag.message_count}",
        "Topic information:",
    ]
    for t in sorted(bag.topics.values(), key=lambda t: t.name):
        lines.append(f"  Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | "
                     "Serialization Format: cdr")
    for name in sorted(bag.metadata):
        lines.append(f"Metadata '{name}': {', '.join(sorted(bag.metadata[name]))}")
    return "\n".join(lines)
