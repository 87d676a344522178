"""Recover a damaged bag: every complete message back, nothing healthy touched.

A killed writer leaves each ``.mcap`` without its summary and footer, a
full disk leaves a chunk half written, a bad sector or a copy gone wrong
flips bytes.  :func:`recover`:

1. takes the bag's lock (:mod:`.lock`) and refuses a bag that is being
   written (:class:`~.errors.BagInUseError` names the writer's process);
2. checks each file: it is healthy when the record-level scan of its data
   section (:mod:`.salvage`) finds no problem, the section ends in a DataEnd
   record, the summary's CRC (MCAP spec, "Footer") holds and the summary's
   message count equals what the scan read.  Healthy files are not rewritten;
3. rewrites every other file from its scan: each complete record, including
   those at the start of a chunk cut by the end of the file, at record
   granularity; chunks whose CRC fails skipped and reported; the input's
   chunk compression kept (zstd stays zstd); the original kept beside as
   ``<file>.broken`` unless ``keep_original=False``;
4. leaves ``metadata.yaml`` alone when it is consistent with the files (no
   rewrite: its ``version`` and ``ros_distro`` stay what they were); updates
   it in place (counts, times, files; every other field, the QoS profiles
   included, as it was) when it disagrees; writes a new one (version 9) when
   it is missing or is not a rosbag2 ``metadata.yaml``.  A replaced
   ``metadata.yaml`` is kept as ``metadata.yaml.broken``.

On a healthy bag nothing at all is written ("nothing to repair").
"""
from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from .errors import BagWriteError, CorruptBagError
from .info import ROSBAG2_METADATA_NAME, BagInfo, check_metadata, info
from .lock import BagLock
from .metadata import (
    METADATA_FILENAME,
    FileEntry,
    TopicEntry,
    build_metadata,
    dump_info,
    read_metadata_yaml,
    write_metadata_yaml,
)
from .reader import MCAP_READ_ERRORS, bag_files
from .salvage import MAGIC, Scanner, ScanStats

_COMPRESSION = {"": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4}
_FOOTER = struct.Struct("<BQQQI")       # opcode, length, summary start, offset start, crc


@dataclass(frozen=True)
class FileRecovery:
    """What :func:`recover` did to one file.

    Attributes: ``path`` (relative to the bag); ``rewritten``; ``messages``
    (in the file afterwards [messages]); ``messages_from_cut_chunk`` (of those,
    read from a chunk cut by the end of the file); ``messages_skipped`` (in
    chunks whose CRC failed, or on lost channels); ``chunks_skipped``;
    ``bytes_dropped`` (past the last record read, plus skipped while
    re-synchronising [B]); ``problems`` (each with its byte offset);
    ``backup`` (the kept original, relative path, or None).
    """

    path: str
    rewritten: bool
    messages: int
    messages_from_cut_chunk: int
    messages_skipped: int
    chunks_skipped: int
    bytes_dropped: int
    problems: tuple[str, ...]
    backup: Optional[str]


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` did.

    Attributes: ``info`` (the bag afterwards); ``repaired`` (relative paths of
    the files rewritten); ``messages_recovered`` (messages in the rewritten
    files [messages]); ``bytes_dropped`` (per rewritten file [B]); ``files``
    (a :class:`FileRecovery` per file); ``metadata`` (what happened to
    ``metadata.yaml``, in words; "unchanged" when nothing); ``backups``
    (relative paths of the originals kept).
    """

    info: BagInfo
    repaired: tuple[str, ...]
    messages_recovered: int
    bytes_dropped: dict[str, int]
    files: tuple[FileRecovery, ...] = ()
    metadata: str = "unchanged"
    backups: tuple[str, ...] = ()

    @property
    def changed(self) -> bool:
        """True when anything was written."""
        return bool(self.repaired) or self.metadata != "unchanged"


def has_summary(path: str | Path) -> bool:
    """True when an indexed reader can open the file (summary and footer present)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        return summary is not None and summary.statistics is not None
    except MCAP_READ_ERRORS:
        return False


def _summary_intact(path: Path):
    """The summary when footer, trailing magic and summary CRC hold; else None."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            size = f.seek(0, 2)
            if size < 8 + _FOOTER.size + 8:
                return None
            f.seek(size - 8 - _FOOTER.size)
            tail = f.read(_FOOTER.size + 8)
            if tail[-8:] != MAGIC:
                return None
            op, length, start, _, crc = _FOOTER.unpack(tail[:_FOOTER.size])
            if op != 0x02 or length != 20 or not 8 < start <= size - 8 - _FOOTER.size:
                return None
            if crc:
                f.seek(start)
                body = f.read(size - 8 - 4 - start)       # summary .. offset start field
                if zlib.crc32(body) != crc:
                    return None
            f.seek(0)
            summary = make_reader(f).get_summary()
        if summary is None or summary.statistics is None:
            return None
        return summary
    except MCAP_READ_ERRORS:
        return None


def _scan_only(path: Path, definitions) -> Scanner:
    scanner = Scanner(path, definitions)
    for _ in scanner.records():
        pass
    return scanner


def _write_salvaged(src: Path, dst: Path, first: ScanStats, definitions) -> Scanner:
    """Rewrite ``src`` from a second scan into the indexed MCAP ``dst``; the scanner."""
    scanner = Scanner(src, definitions)
    compression = _COMPRESSION.get(first.compression or "", CompressionType.NONE)
    chunk_size = max(first.chunk_bytes, 1 << 20) if first.chunk_bytes else 1 << 20
    schema_ids: dict[int, int] = {}
    schema_names: dict[int, str] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, TopicEntry] = {}
    entry = FileEntry(src.name)
    with open(dst, "xb") as out:
        writer = None
        for rec in scanner.records():
            if writer is None:
                header = scanner.header
                writer = Writer(out, chunk_size=chunk_size, compression=compression)
                writer.start(profile=header.profile if header else "ros2",
                             library=header.library if header else "mgs_twin.bag recover")
            if isinstance(rec, Schema):
                schema_names[rec.id] = rec.name
                schema_ids[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                topics[rec.id] = TopicEntry(rec.topic, schema_names.get(rec.schema_id, ""),
                                            rec.metadata.get("offered_qos_profiles", ""),
                                            rec.metadata.get("topic_type_hash", ""))
                channel_ids[rec.id] = writer.register_channel(
                    rec.topic, rec.message_encoding, schema_ids.get(rec.schema_id, 0),
                    dict(rec.metadata))
            elif isinstance(rec, Message):
                writer.add_message(channel_ids[rec.channel_id], rec.log_time, rec.data,
                                   rec.publish_time, rec.sequence)
                topics[rec.channel_id].message_count += 1
                if entry.message_count == 0:
                    entry.start_ns = entry.end_ns = rec.log_time
                entry.start_ns = min(entry.start_ns, rec.log_time)
                entry.end_ns = max(entry.end_ns, rec.log_time)
                entry.message_count += 1
            elif isinstance(rec, Metadata):
                if rec.name != ROSBAG2_METADATA_NAME:
                    writer.add_metadata(rec.name, dict(rec.metadata))
            elif isinstance(rec, Attachment):
                writer.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type,
                                      rec.data)
        if writer is None:            # only a header: an empty but valid file
            writer = Writer(out, compression=compression)
            writer.start(profile="ros2", library="mgs_twin.bag recover")
        writer.add_metadata(ROSBAG2_METADATA_NAME, {
            "serialized_metadata": dump_info(build_metadata(list(topics.values()), [entry])),
            "ROS_DISTRO": "jazzy"})
        writer.finish()
        out.flush()
        os.fsync(out.fileno())
    return scanner


def _backup_name(path: Path) -> Path:
    """``<path>.broken``, or ``.broken.1``, ``.broken.2`` ... if taken (never overwrite one)."""
    candidate = path.with_name(path.name + ".broken")
    n = 0
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.name}.broken.{n}")
    return candidate


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _recover_file(root: Path, path: Path, keep_original: bool) -> FileRecovery:
    summary = _summary_intact(path)
    definitions = (dict(summary.schemas), dict(summary.channels)) if summary is not None else None
    summary_count = summary.statistics.message_count if summary is not None else None
    first = _scan_only(path, definitions)
    st = first.stats
    if not st.problems and st.complete and summary_count == st.messages:
        return FileRecovery(path.name, False, st.messages, 0, 0, 0, 0, (), None)
    tmp = path.with_name(path.name + ".recovering")
    backup = None
    size = path.stat().st_size
    try:
        tmp.unlink(missing_ok=True)
        second = _write_salvaged(path, tmp, st, definitions)
        if keep_original:
            backup = _backup_name(path)
            os.link(path, backup)          # the original stays whole until the new file is in
        os.replace(tmp, path)
        _fsync_dir(root)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagWriteError(path, f"cannot write the recovered file: {exc} (the original "
                            "is unchanged)") from None
    s = second.stats
    problems = [f"at byte {off}: {what}" for off, what in s.problems]
    if not s.complete:
        problems.append("no summary or footer (a killed writer?): a new summary written")
    elif summary_count != s.messages and not s.problems:
        problems.append("summary damaged or inconsistent with the data: rebuilt")
    dropped = s.bytes_skipped + (0 if s.complete else max(0, size - s.good_end))
    return FileRecovery(path.name, True, s.messages, s.messages_from_cut_chunk, s.messages_skipped,
                        s.chunks_skipped, dropped, tuple(problems),
                        backup.name if backup else None)


def _fresh_metadata(bag: BagInfo) -> dict[str, Any]:
    topics = [TopicEntry(t.name, t.type, t.qos_yaml, t.type_hash, t.message_count)
              for t in bag.topics.values()]
    files = [FileEntry(f.path, f.start_ns, f.end_ns, f.message_count) for f in bag.files]
    return build_metadata(topics, files)


def _updated_metadata(meta: dict[str, Any], bag: BagInfo) -> dict[str, Any]:
    """``meta`` with counts, times, files and topics brought in line with ``bag``; every
    other field (version, ros_distro, QoS profiles, custom data, ...) as it was."""
    out = dict(meta)
    fresh = _fresh_metadata(bag)
    for key in ("message_count", "duration", "starting_time", "relative_file_paths"):
        out[key] = fresh[key]
    if "files" in meta or int(meta.get("version") or 0) >= 5:
        out["files"] = fresh["files"]
    old_topics = {}
    for item in meta.get("topics_with_message_count") or []:
        try:
            old_topics[item["topic_metadata"]["name"]] = item
        except (KeyError, TypeError):
            continue
    topics = []
    for fresh_item in fresh["topics_with_message_count"]:
        name = fresh_item["topic_metadata"]["name"]
        item = old_topics.get(name)
        if item is None or item["topic_metadata"].get("type") != fresh_item["topic_metadata"]["type"]:
            item = fresh_item
            if int(meta.get("version") or 9) < 9:       # v4-v8: the QoS list is YAML text
                item["topic_metadata"]["offered_qos_profiles"] = bag.topics[name].qos_yaml
        else:
            item = dict(item)
            item["message_count"] = fresh_item["message_count"]
        topics.append(item)
    out["topics_with_message_count"] = topics
    return out


def _metadata_step(root: Path, bag: BagInfo) -> tuple[str, Optional[str]]:
    """Bring ``metadata.yaml`` in line with the files (module docstring, 4); (what, backup)."""
    path = root / METADATA_FILENAME
    if not path.exists():
        write_metadata_yaml(root, _fresh_metadata(bag))
        return "written (it was missing)", None
    try:
        meta = read_metadata_yaml(root)
        problems = check_metadata(bag)
    except CorruptBagError as exc:
        backup = _backup_name(path)
        os.replace(path, backup)
        write_metadata_yaml(root, _fresh_metadata(bag))
        return f"regenerated ({exc.problem}; the old one kept as {backup.name})", backup.name
    if not problems:
        return "unchanged", None
    backup = _backup_name(path)
    os.link(path, backup)
    write_metadata_yaml(root, _updated_metadata(meta, bag))
    return (f"updated ({'; '.join(problems)}; the old one kept as {backup.name})", backup.name)


def _unpack_file_compressed(root: Path, keep_original: bool) -> list[str]:
    """A killed writer of rosbag2's file compression (``--compression-mode file``) leaves
    its closed files as ``<file>.mcap.zstd`` (complete: compressed only once closed),
    the open one as a plain ``.mcap`` and no metadata.yaml.  Each ``.mcap.zstd`` is
    decompressed beside itself (``<file>.mcap``), so the bag is recovered as a plain
    one holding every file; the ``.zstd`` is kept with ``keep_original``.  A bag whose
    metadata.yaml is readable is left as it is (nothing killed it).  The names
    unpacked."""
    import zstandard

    from .metadata import cached_bagfile_information

    packed = sorted(root.glob("*.mcap.zstd"))
    if not packed or cached_bagfile_information(root) is not None:
        return []
    done = []
    for src in packed:
        dst = src.with_name(src.name[:-len(".zstd")])
        if dst.exists():
            continue
        tmp = dst.with_name(dst.name + ".unpacking")
        try:
            with open(src, "rb") as fin, open(tmp, "wb") as fout:
                zstandard.ZstdDecompressor().copy_stream(fin, fout)
                fout.flush()
                os.fsync(fout.fileno())
            os.replace(tmp, dst)
        except (OSError, zstandard.ZstdError) as exc:
            tmp.unlink(missing_ok=True)
            raise CorruptBagError(src, f"does not decompress (rosbag2 file compression): {exc}") from None
        if not keep_original:
            src.unlink()
        done.append(dst.name)
    return done


def recover(bag_dir: str | Path, *, keep_original: bool = True) -> RecoveryReport:
    """Make a damaged bag readable again, salvaging every complete message (module docstring).

    Parameters
    ----------
    bag_dir : str or Path
        The bag folder.
    keep_original : bool
        Keep each rewritten file as ``<file>.broken`` (default); False deletes
        the originals once their recovered files are in place.

    Returns
    -------
    RecoveryReport

    Raises
    ------
    NotABagError
        Not a bag folder.
    BagInUseError
        The bag is being written (its writer holds the lock).
    CorruptBagError
        A file holds nothing that can be read as MCAP.
    BagWriteError
        The folder cannot be written (the originals are unchanged).
    """
    root = Path(bag_dir)
    if not root.is_dir():
        bag_files(root)                          # raises NotABagError, naming why
    with BagLock(root, "recovering"):
        _unpack_file_compressed(root, keep_original)
        files = bag_files(root, strict=False)
        results = [_recover_file(root, path, keep_original) for path in files]
        try:
            bag = info(root, strict=False)
        except CorruptBagError as exc:           # pragma: no cover - the files were just rewritten
            raise CorruptBagError(exc.path, f"still unreadable after recovery: {exc.problem}"
                                  ) from None
        what, meta_backup = _metadata_step(root, bag)
        if not keep_original:
            for r in results:
                if r.backup:
                    (root / r.backup).unlink(missing_ok=True)
            results = [FileRecovery(**{**r.__dict__, "backup": None}) for r in results]
        bag = info(root)
    repaired = tuple(r.path for r in results if r.rewritten)
    backups = tuple(b for b in [*(r.backup for r in results), meta_backup] if b)
    return RecoveryReport(bag, repaired, sum(r.messages for r in results if r.rewritten),
                          {r.path: r.bytes_dropped for r in results if r.rewritten},
                          tuple(results), what, backups)


def messages_on_disk(bag_dir: str | Path) -> int:
    """Messages :func:`recover` would give back from the bag as it is on disk now
    [messages]: the summaries' counts of intact files, a record-level scan of the
    others.  Reads only (no lock): what a run that failed mid-write reports."""
    total = 0
    for path in bag_files(bag_dir, strict=False):
        summary = _summary_intact(path)
        if summary is not None:
            total += summary.statistics.message_count
            continue
        try:
            total += _scan_only(path, None).stats.messages
        except CorruptBagError:
            pass
    return total


def format_recovery(rep: RecoveryReport) -> str:
    """The report in words, one line per file and one for ``metadata.yaml``."""
    if not rep.changed:
        return (f"nothing to repair: {rep.info.message_count} messages in "
                f"{len(rep.files)} healthy file(s) of {rep.info.path}; nothing written")
    lines = [f"recovered {rep.info.path}: {rep.info.message_count} messages readable"]
    for r in rep.files:
        if not r.rewritten:
            lines.append(f"  {r.path}: healthy, {r.messages} messages, left as it was")
            continue
        extra = []
        if r.messages_from_cut_chunk:
            extra.append(f"{r.messages_from_cut_chunk} of them from a chunk cut short")
        if r.chunks_skipped:
            extra.append(f"{r.chunks_skipped} damaged chunk(s) skipped")
        if r.messages_skipped:
            extra.append(f"{r.messages_skipped} messages lost with them")
        lines.append(f"  {r.path}: rewritten, {r.messages} messages salvaged"
                     + (f" ({', '.join(extra)})" if extra else "")
                     + (f"; original kept as {r.backup}" if r.backup else ""))
        for p in r.problems[:8]:
            lines.append(f"    {p}")
        if len(r.problems) > 8:
            lines.append(f"    ... and {len(r.problems) - 8} more problems")
    lines.append(f"  {METADATA_FILENAME}: {rep.metadata}")
    return "\n".join(lines)


__all__ = ["FileRecovery", "RecoveryReport", "format_recovery", "has_summary", "messages_on_disk",
           "recover"]
