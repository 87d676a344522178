"""rosbag2 Jazzy ``metadata.yaml`` (version 9) and QoS profiles in rosbag2 text form.

Layout (rosbag2 Jazzy ``rosbag2_storage/src/rosbag2_storage/yaml.hpp``; the
``rosbags`` library's ``dump_qos_v9`` writes the same)::

    rosbag2_bagfile_information:
      version: 9
      storage_identifier: mcap
      duration: {nanoseconds: int}
      starting_time: {nanoseconds_since_epoch: int}
      message_count: int
      topics_with_message_count:
        - topic_metadata: {name, type, serialization_format: cdr,
                           offered_qos_profiles: [ {history: keep_last, ...} ],
                           type_description_hash: RIHS01_...}
          message_count: int
      compression_format: ""
      compression_mode: ""
      relative_file_paths: [<bag>_0.mcap, ...]
      files: [ {path, starting_time, duration, message_count} ]
      custom_data: ~
      ros_distro: jazzy

In version 9 ``offered_qos_profiles`` is a YAML list with text enum names; in
the MCAP channel metadata the same list is stored as YAML *text*.

Compression choice: the writer compresses MCAP chunks (storage-level, like
rosbag2's mcap storage presets ``zstd_fast``/``zstd_small``), and rosbag2
records storage-level compression in the MCAP chunks only, leaving
``compression_format`` and ``compression_mode`` empty in ``metadata.yaml``
(those two describe rosbag2's own file/message compression).  This module does
the same; ``info()`` reports the chunk compression read from the files.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import yaml

from .errors import BagWriteError, CorruptBagError

METADATA_FILENAME = "metadata.yaml"
#: rosbag2 metadata version written (Jazzy).
ROSBAG2_VERSION = 9
ROS_DISTRO = "jazzy"

#: rmw's "infinite" duration as rosbag2 writes it: RMW_DURATION_INFINITE
#: = {sec: INT64_MAX // 1e9, nsec: INT64_MAX % 1e9} [s, ns].
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807
INFINITE_NS = INFINITE_SEC * 1_000_000_000 + INFINITE_NSEC
#: The "infinite" duration as rosbag2 before Iron (metadata v4-v8) wrote it:
#: {sec: INT32_MAX, nsec: UINT32_MAX} (rmw_time_t of RMW_QOS_DURATION_INFINITE
#: then).  Read as infinite, not as 2147483651.294967295 s.
LEGACY_INFINITE = (2147483647, 4294967295)

_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_topic", "unknown", "best_available")


def _choice(name: str, value: str, allowed: Sequence[str]) -> None:
    if value not in allowed:
        raise ValueError(f"{name}={value!r} is not allowed; allowed: {', '.join(allowed)}")


def _ns_to_dict(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


@dataclass(frozen=True)
class QosProfileSpec:
    """One offered QoS profile in rosbag2 text form (rmw_qos_profile_t).

    Defaults are rclpy's default publisher profile (reliable, keep_last depth
    10, volatile, automatic liveliness, infinite durations).
    """

    history: str = field(default="keep_last", metadata={
        "unit": "-", "source": "rmw_qos_history_policy_e; rclpy default profile"})
    depth: int = field(default=10, metadata={
        "unit": "messages", "source": "rclpy default profile (qos_profile_default)"})
    reliability: str = field(default="reliable", metadata={
        "unit": "-", "source": "rmw_qos_reliability_policy_e; rclpy default profile"})
    durability: str = field(default="volatile", metadata={
        "unit": "-", "source": "rmw_qos_durability_policy_e; rclpy default profile"})
    deadline_ns: int = field(default=INFINITE_NS, metadata={
        "unit": "ns", "source": "RMW_DURATION_INFINITE"})
    lifespan_ns: int = field(default=INFINITE_NS, metadata={
        "unit": "ns", "source": "RMW_DURATION_INFINITE"})
    liveliness: str = field(default="automatic", metadata={
        "unit": "-", "source": "rmw_qos_liveliness_policy_e; rclpy default profile"})
    liveliness_lease_duration_ns: int = field(default=INFINITE_NS, metadata={
        "unit": "ns", "source": "RMW_DURATION_INFINITE"})
    avoid_ros_namespace_conventions: bool = field(default=False, metadata={
        "unit": "-", "source": "rclpy default profile"})

    def __post_init__(self) -> None:
        _choice("history", self.history, _HISTORY)
        _choice("reliability", self.reliability, _RELIABILITY)
        _choice("durability", self.durability, _DURABILITY)
        _choice("liveliness", self.liveliness, _LIVELINESS)
        if not isinstance(self.depth, int) or not 0 <= self.depth < 2**31:
            raise ValueError(f"depth={self.depth!r} is out of range; allowed: integer in [0, 2**31)")
        for name in ("deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 0 <= value <= INFINITE_NS:
                raise ValueError(
                    f"{name}={value!r} is out of range; allowed: integer in [0, {INFINITE_NS}] ns")
        if not isinstance(self.avoid_ros_namespace_conventions, bool):
            raise ValueError(
                f"avoid_ros_namespace_conventions={self.avoid_ros_namespace_conventions!r} "
                "is not allowed; allowed: True, False")

    def to_dict(self) -> dict[str, Any]:
        """The rosbag2 v9 mapping (text enum names, durations as sec/nsec)."""
        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _ns_to_dict(self.deadline_ns),
            "lifespan": _ns_to_dict(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _ns_to_dict(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_rclpy(cls, profile: Any) -> "QosProfileSpec":
        """From an ``rclpy.qos.QoSProfile`` (e.g. ``TopicEndpointInfo.qos_profile``).

        Duck-typed (reads ``history.name``, ``depth``, ``deadline.nanoseconds``,
        ...), so this module does not import rclpy.  Durations are kept as the
        middleware reports them, capped at RMW_DURATION_INFINITE.
        """
        def ns(duration: Any) -> int:
            return min(int(duration.nanoseconds), INFINITE_NS)

        return cls(
            history=profile.history.name.lower(),
            depth=int(profile.depth),
            reliability=profile.reliability.name.lower(),
            durability=profile.durability.name.lower(),
            deadline_ns=ns(profile.deadline),
            lifespan_ns=ns(profile.lifespan),
            liveliness=profile.liveliness.name.lower(),
            liveliness_lease_duration_ns=ns(profile.liveliness_lease_duration),
            avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
        )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "QosProfileSpec":
        """Inverse of :meth:`to_dict` (also accepts rosbag2 v8 integer enums and the
        legacy infinite duration :data:`LEGACY_INFINITE`).

        A profile read from an older bag is equal in meaning, not in text, to
        what :meth:`to_dict` writes back: rewriting a bag (``recover``) copies
        the stored text (``TopicInfo.qos_yaml``), never this round trip.
        """
        def enum(key: str, names: Sequence[str]) -> str:
            value = d[key]
            if isinstance(value, int):  # rosbag2 <= v8 stores the rmw enum value
                return names[value] if 0 <= value < len(names) else "unknown"
            return str(value).lower()

        def dur(key: str) -> int:
            sec, nsec = int(d[key]["sec"]), int(d[key]["nsec"])
            if (sec, nsec) == LEGACY_INFINITE or (sec, nsec) == (INFINITE_SEC, INFINITE_NSEC):
                return INFINITE_NS
            return sec * 1_000_000_000 + nsec

        return cls(
            history=enum("history", _HISTORY),
            depth=int(d["depth"]),
            reliability=enum("reliability", _RELIABILITY),
            durability=enum("durability", _DURABILITY),
            deadline_ns=min(dur("deadline"), INFINITE_NS),
            lifespan_ns=min(dur("lifespan"), INFINITE_NS),
            liveliness=enum("liveliness", _LIVELINESS),
            liveliness_lease_duration_ns=min(dur("liveliness_lease_duration"), INFINITE_NS),
            avoid_ros_namespace_conventions=bool(d["avoid_ros_namespace_conventions"]),
        )


def qos_to_yaml(profiles: Iterable[QosProfileSpec]) -> str:
    """QoS profiles as the YAML text rosbag2 stores in MCAP channel metadata."""
    dicts = [p.to_dict() for p in profiles]
    if not dicts:
        return ""
    return yaml.safe_dump(dicts, default_flow_style=False, sort_keys=False).strip()


def qos_from_yaml(text: str | list | None) -> list[QosProfileSpec]:
    """Parse QoS profiles from YAML text (channel metadata) or a v9 list."""
    if not text:
        return []
    items = yaml.safe_load(text) if isinstance(text, str) else text
    return [QosProfileSpec.from_dict(item) for item in items or []]


@dataclass
class TopicEntry:
    """A topic as listed in ``metadata.yaml``.

    Attributes: ``name``; ``type`` (``pkg/msg/Type``); ``qos_yaml`` (YAML text);
    ``type_hash`` (``RIHS01_...``); ``message_count`` [messages].
    """

    name: str
    type: str
    qos_yaml: str
    type_hash: str
    message_count: int = 0


@dataclass
class FileEntry:
    """One ``.mcap`` file of a bag.

    Attributes: ``path`` (relative to the bag folder); ``start_ns`` and
    ``end_ns`` (first and last log time [ns]); ``message_count`` [messages].
    """

    path: str
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0


def _qos_list(text: str) -> Any:
    """The v9 list form of channel QoS text ([] when empty or not YAML)."""
    if not text:
        return []
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return []


def build_metadata(topics: Sequence[TopicEntry], files: Sequence[FileEntry], *,
                   compression_mode: str = "none", compression_format: str = "") -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (module docstring).

    ``compression_mode`` none | file | message and ``compression_format`` (zstd):
    rosbag2's compression, stored as rosbag2 does (``FILE``, ``MESSAGE``; "" for none).

    The bag's starting time is the earliest file start among files with
    messages; duration = latest end - start [ns] (0 for an empty bag).
    """
    filled = [f for f in files if f.message_count > 0]
    start = min((f.start_ns for f in filled), default=0)
    end = max((f.end_ns for f in filled), default=0)
    return {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": _qos_list(t.qos_yaml),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": compression_format if compression_mode != "none" else "",
        "compression_mode": compression_mode.upper() if compression_mode != "none" else "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                "duration": {"nanoseconds": max(0, f.end_ns - f.start_ns)},
                "message_count": f.message_count,
            }
            for f in files
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }


def dump_info(info: Mapping[str, Any]) -> str:
    """YAML text of a ``rosbag2_bagfile_information`` mapping (no top key).

    This is what rosbag2 stores as ``serialized_metadata`` in the MCAP metadata
    record named ``rosbag2`` (rosbag2_storage_mcap ``update_metadata``).
    """
    return yaml.safe_dump(dict(info), default_flow_style=False, sort_keys=False)


def write_metadata_yaml(bag_dir: str | Path, info: Mapping[str, Any]) -> Path:
    """Write ``<bag_dir>/metadata.yaml`` atomically (temp file, fsync, rename)."""
    path = Path(bag_dir) / METADATA_FILENAME
    tmp = path.with_name(METADATA_FILENAME + ".tmp")
    text = yaml.safe_dump({"rosbag2_bagfile_information": dict(info)},
                          default_flow_style=False, sort_keys=False)
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise BagWriteError(path, f"cannot write metadata: {exc}") from None
    return path


def read_metadata_yaml(bag_dir: str | Path) -> dict[str, Any]:
    """Parse ``<bag_dir>/metadata.yaml`` and return the ``rosbag2_bagfile_information`` mapping.

    Raises
    ------
    CorruptBagError
        If the file is unreadable, not YAML, or lacks the top key or a
        version / storage identifier this reader understands.
    """
    path = Path(bag_dir) / METADATA_FILENAME
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise CorruptBagError(path, f"cannot read metadata: {exc} (`mgs bag recover "
                              f"{path.parent}` regenerates it)") from None
    except RecursionError:
        raise CorruptBagError(path, "cannot read metadata: nested too deeply") from None
    if not isinstance(doc, dict) or "rosbag2_bagfile_information" not in doc:
        raise CorruptBagError(path, "no 'rosbag2_bagfile_information' key "
                              f"(`mgs bag recover {path.parent}` regenerates it)")
    info = doc["rosbag2_bagfile_information"]
    if not isinstance(info, dict):
        raise CorruptBagError(path, "'rosbag2_bagfile_information' is not a mapping")
    if info.get("storage_identifier") not in ("mcap", "sqlite3"):     # sqlite3: bag/db3.py
        raise CorruptBagError(
            path, f"storage_identifier={info.get('storage_identifier')!r}; only 'mcap' and 'sqlite3' "
                  f"are supported")
    return info


_META_CACHE: dict[tuple, Any] = {}


def cached_bagfile_information(root: Path) -> dict[str, Any] | None:
    """``rosbag2_bagfile_information`` of ``root/metadata.yaml`` (None: absent or unreadable),
    for deciding how to read a bag (sqlite3, rosbag2 compression: :mod:`.db3`); the
    checked reading is :func:`read_metadata_yaml`.  The mapping is shared: do not change it.

    Parsed once per version of the file (its path, size and mtime): a player re-reads
    the bag at every seek and loop, and a YAML parse there would stall the playback
    (measured: a 0.19 s late message under load).
    """
    path = Path(root) / METADATA_FILENAME
    try:
        st = path.stat()
    except OSError:
        return None
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key in _META_CACHE:
        return _META_CACHE[key]
    try:
        doc = yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (OSError, yaml.YAMLError, UnicodeDecodeError, RecursionError):
        return None                       # the MCAP path reports what is wrong with it
    meta = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    meta = meta if isinstance(meta, dict) else None
    if len(_META_CACHE) > 64:
        _META_CACHE.clear()
    _META_CACHE[key] = meta
    return meta
