"""sqlite3 bags (``.db3``, rosbag2's storage before MCAP became the default in Iron).

Read with the ``rosbags`` library (PyPI, pinned): ``rosbags.rosbag2.Reader`` reads
the folder's ``metadata.yaml`` and the ``.db3`` files (and undoes rosbag2's
``--compression-mode file|message`` with zstd).  What :func:`sqlite3_info`
reports about the files is counted in the files themselves (one SQL query per
``.db3``: count, first and last timestamp per topic, read-only), not taken from
``metadata.yaml``, so ``mgs bag info`` can say where the two disagree, as for
MCAP bags.

The twin's own metadata (scenario, parameters, software version), which an MCAP
bag holds as the MCAP metadata record ``mgs_twin``, a sqlite3 bag holds in
``metadata.yaml``'s ``custom_data`` (rosbag2 >= Iron) under keys ``mgs_twin.<key>``
(:func:`custom_data_of`); :func:`sqlite3_info` gives it back as
``BagInfo.metadata["mgs_twin"]``, so ``mgs diagnose`` and ``mgs rerun`` find it.

The stored times are rosbag2's receive times (the log time); a sqlite3 bag does
not store the publish time, so :class:`~mgs_twin.bag.reader.BagMessage` carries
the log time as both.
"""
from __future__ import annotations

import sqlite3 as _sqlite
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

from .errors import CorruptBagError, NotABagError
from .metadata import METADATA_FILENAME, cached_bagfile_information as _metadata

STORAGE_ID = "sqlite3"
#: Prefix of the custom_data keys that carry a named metadata record (module docstring).
CUSTOM_PREFIX_SEP = "."


def is_sqlite3_bag(bag_dir: str | Path) -> bool:
    """True for a folder read with rosbags: its ``metadata.yaml`` names the ``sqlite3``
    storage or rosbag2's file compression (``compression_mode: FILE``, files
    ``*.mcap.zstd`` / ``*.db3.zstd``), or (no metadata.yaml) it holds ``.db3`` files
    and no ``.mcap``."""
    root = Path(bag_dir)
    if not root.is_dir():
        return False
    meta = _metadata(root)
    if meta is not None:
        return (meta.get("storage_identifier") == STORAGE_ID
                or str(meta.get("compression_mode") or "").lower() == "file")
    return any(root.glob("*.db3")) and not any(root.glob("*.mcap"))


def message_compression(bag_dir: str | Path) -> str | None:
    """``"zstd"`` when ``metadata.yaml`` says each message is compressed
    (``compression_mode: MESSAGE``, rosbag2's ``--compression-mode message``), else None."""
    meta = _metadata(Path(bag_dir))
    if meta is not None and str(meta.get("compression_mode") or "").lower() == "message":
        return str(meta.get("compression_format") or "zstd")
    return None


def custom_data_of(records: Mapping[str, Mapping[str, str]]) -> dict[str, str]:
    """``{"mgs_twin": {"scenario": ...}}`` -> ``{"mgs_twin.scenario": ...}`` (custom_data)."""
    return {f"{name}{CUSTOM_PREFIX_SEP}{k}": str(v) for name, rec in records.items() for k, v in rec.items()}


def records_of(custom: Mapping[str, Any] | None) -> dict[str, dict[str, str]]:
    """The inverse of :func:`custom_data_of` (keys without a prefix are left out)."""
    out: dict[str, dict[str, str]] = {}
    for key, value in (custom or {}).items():
        name, sep, inner = str(key).partition(CUSTOM_PREFIX_SEP)
        if sep and name and inner:
            out.setdefault(name, {})[inner] = "" if value is None else str(value)
    return out


def _open(root: Path):
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    if not (root / METADATA_FILENAME).is_file():
        raise NotABagError(root, "holds .db3 files but no metadata.yaml (a sqlite3 bag needs it: "
                           "the topics and their types are only there)")
    if not any(root.glob("*.db3*")) and not any(root.glob("*.zstd")):
        raise NotABagError(root, "holds no .db3 file")
    reader = Reader(root)
    try:
        reader.open()
    except (ReaderError, OSError, KeyError, ValueError) as exc:
        raise CorruptBagError(root / METADATA_FILENAME, f"sqlite3 bag unreadable: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - apsw raises its own error types
        raise CorruptBagError(root, f"sqlite3 bag unreadable: {type(exc).__name__}: {exc}") from None
    return reader


def _count(db: Path) -> dict[str, tuple[int, int, int]]:
    """topic -> (messages, first, last timestamp [ns]) counted in one .db3 file."""
    try:
        con = _sqlite.connect(f"file:{db}?mode=ro", uri=True)
        try:
            rows = con.execute(
                "SELECT topics.name, COUNT(messages.id), MIN(messages.timestamp), MAX(messages.timestamp) "
                "FROM topics LEFT JOIN messages ON messages.topic_id = topics.id "
                "GROUP BY topics.id").fetchall()
        finally:
            con.close()
    except _sqlite.Error as exc:
        raise CorruptBagError(db, f"not a readable rosbag2 sqlite3 file: {exc}") from None
    return {name: (n, lo or 0, hi or 0) for name, n, lo, hi in rows}


def sqlite3_info(bag_dir: str | Path):
    """:class:`~mgs_twin.bag.info.BagInfo` of a sqlite3 bag (counts and times from the files).

    Raises
    ------
    NotABagError, CorruptBagError
        Not a sqlite3 bag, or its metadata or a file cannot be read (named).
    """
    from .info import BagInfo, FileInfo, TopicInfo
    from .metadata import qos_from_yaml
    from .schemas import load_schema
    from .errors import UnknownTypeError

    root = Path(bag_dir)
    reader = _open(root)
    try:
        meta = _metadata(root) or {}
        conns = {c.topic: c for c in reader.connections}
        paths = [root / Path(p).name for p in meta.get("relative_file_paths") or []]
        compressed = bool(reader.compression_mode)
        files, totals = [], {t: [0, None, None] for t in conns}
        for path in paths:
            if compressed:        # the counts of a compressed file: what metadata.yaml says
                entry = next((f for f in meta.get("files") or [] if Path(f.get("path", "")).name == path.name), {})
                start = (entry.get("starting_time") or {}).get("nanoseconds_since_epoch", 0)
                n = int(entry.get("message_count", 0))
                files.append(FileInfo(path.name, n, start, start + (entry.get("duration") or {}).get(
                    "nanoseconds", 0), f"file:{reader.compression_format or 'zstd'}", 0,
                    path.stat().st_size))
                continue
            counted = _count(path)
            n = sum(c[0] for c in counted.values())
            filled = [c for c in counted.values() if c[0]]
            files.append(FileInfo(path.name, n, min((c[1] for c in filled), default=0),
                                  max((c[2] for c in filled), default=0), "none", 0, path.stat().st_size))
            for name, (k, lo, hi) in counted.items():
                tot = totals.setdefault(name, [0, None, None])
                tot[0] += k
        topics = {}
        for name, c in conns.items():
            qos_list = (meta_topic(meta, name) or {}).get("offered_qos_profiles", "")
            if isinstance(qos_list, list):
                import yaml as _yaml
                qos_text = _yaml.safe_dump(qos_list, sort_keys=False) if qos_list else ""
            else:
                qos_text = str(qos_list or "")
            try:
                qos = tuple(qos_from_yaml(qos_text)) if qos_text else ()
            except Exception:  # noqa: BLE001 - an odd QoS text does not hide the messages
                qos = ()
            try:
                schema_text = load_schema(c.msgtype).text
            except UnknownTypeError:
                schema_text = ""
            count = totals[name][0] if not compressed else c.msgcount
            topics[name] = TopicInfo(name, c.msgtype, count, c.digest or "", qos, schema_text, qos_text)
        filled = [f for f in files if f.message_count]
        start = min((f.start_ns for f in filled), default=0)
        end = max((f.end_ns for f in filled), default=0)
        records = records_of(meta.get("custom_data"))
        return BagInfo(root, tuple(files), topics, sum(f.message_count for f in files), start, end,
                       end - start, records)
    finally:
        reader.close()


def meta_topic(meta: Mapping[str, Any], name: str) -> dict | None:
    for t in meta.get("topics_with_message_count") or []:
        tm = t.get("topic_metadata") if isinstance(t, dict) else None
        if isinstance(tm, dict) and tm.get("name") == name:
            return tm
    return None


def sqlite3_messages(bag_dir: str | Path, topics: Iterable[str] | None = None,
                     start_ns: int | None = None) -> Iterator:
    """Messages of a sqlite3 bag in log-time order, as
    :class:`~mgs_twin.bag.reader.BagMessage` (publish time = log time)."""
    from .reader import BagMessage

    root = Path(bag_dir)
    reader = _open(root)
    try:
        wanted = None if topics is None else set(topics)
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        try:
            for conn, t_ns, data in reader.messages(connections=conns, start=start_ns):
                yield BagMessage(conn.topic, conn.msgtype, bytes(data), t_ns, t_ns)
        except _sqlite.Error as exc:
            raise CorruptBagError(root, f"sqlite3 bag unreadable: {exc}") from None
    finally:
        reader.close()
