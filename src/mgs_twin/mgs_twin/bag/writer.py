"""Streaming writer of rosbag2-compatible MCAP bags (no rclpy needed).

The writer takes messages already serialized as CDR (e.g. from a
``raw=True`` subscription) and stores the bytes exactly as given.  A bag is a
folder ``<bag>/`` holding ``<bag>_0.mcap``, ``<bag>_1.mcap``, ... and, after
a clean :meth:`BagWriter.close`, ``metadata.yaml`` (see :mod:`.metadata`).

MCAP layout, as rosbag2 Jazzy's mcap storage plugin writes it
(``rosbag2_storage_mcap/src/mcap_storage.cpp``): header profile ``ros2``;
one schema per type (encoding ``ros2msg``, name ``pkg/msg/Type``, data from
:func:`.schemas.full_text`); one channel per topic (message encoding ``cdr``,
metadata ``offered_qos_profiles`` = YAML text and ``topic_type_hash``); a
metadata record ``rosbag2`` with ``serialized_metadata`` written at close.
Every split file carries all schemas, channels and user metadata records, so
each file can be read alone.

Nothing lost: messages are buffered in the current MCAP chunk (put there
``batch_messages`` at a time, and always before a flush).  Every
``flush_interval_s`` of wall time (or every ``flush_every_messages``
messages) the chunk is ended, written and ``fsync``-ed, so a writer killed by
SIGKILL loses at most the messages since the last flush; :func:`.recover`
makes the rest readable.  The flush timer is the only wall-clock read here: it
is I/O policy, never a stamp (stamps are the caller's simulated times).
"""
from __future__ import annotations

import operator
import os
import struct
import time
from itertools import chain
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Mapping, Sequence

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

from .errors import BagWriteError, TopicError
from .lock import BagLock
from .info import ROSBAG2_METADATA_NAME, BagInfo, info
from .metadata import (
    FileEntry,
    QosProfileSpec,
    TopicEntry,
    build_metadata,
    dump_info,
    qos_to_yaml,
    write_metadata_yaml,
)
from .schemas import MessageSchema, load_schema

LIBRARY = "mgs_twin.bag (rosbag2 jazzy compatible)"

#: A Message record's head: opcode, record length, channel id, sequence, log
#: time, publish time (MCAP spec, "Message"; little endian).
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_OPCODE = 0x05
#: The fast path below mirrors ``mcap.writer.Writer.add_message`` and
#: ``mcap._chunk_builder.ChunkBuilder.add_message`` of this version exactly.
_FAST_PATH_MCAP_VERSION = "1.6.0"


def _add_message(writer: Writer, channel_id: int, log_time: int, data: bytes, publish_time: int,
                 sequence: int) -> None:
    """``writer.add_message`` without its per-message objects and seven small writes.

    The mcap library costs ~12 us a message, a third of the recorder's share of
    a twin run (bench/record.py); this writes the same bytes, the same chunk
    message index and the same statistics in one struct call and two buffer
    writes.  Used only for the mcap version it mirrors, with chunking on
    (tests/test_bag_* read every bag back with three independent readers).
    """
    cb = getattr(writer, "_Writer__chunk_builder", None)
    if cb is None or _mcap_version() != _FAST_PATH_MCAP_VERSION:
        writer.add_message(channel_id, log_time, data, publish_time, sequence)
        return
    st = writer._Writer__statistics
    if st.message_count == 0:
        st.message_start_time = log_time
    elif log_time < st.message_start_time:
        st.message_start_time = log_time
    if log_time > st.message_end_time:
        st.message_end_time = log_time
    st.channel_message_counts[channel_id] += 1
    st.message_count += 1
    if cb.num_messages == 0:
        cb.message_start_time = log_time
    elif log_time < cb.message_start_time:
        cb.message_start_time = log_time
    if log_time > cb.message_end_time:
        cb.message_end_time = log_time
    index = cb.message_indices.get(channel_id)
    if index is None:
        index = cb.message_indices[channel_id] = _MessageIndex(channel_id=channel_id, records=[])
    buf = cb.record_writer._buffer
    index.records.append((log_time, buf.tell()))
    cb.num_messages += 1
    buf.write(_MESSAGE_HEAD.pack(_MESSAGE_OPCODE, 22 + len(data), channel_id, sequence, log_time,
                                 publish_time))
    buf.write(data)
    if buf.tell() > writer._Writer__chunk_size:
        writer._Writer__finalize_chunk()


def _fast_path_ok(writer: Writer) -> bool:
    """True when :func:`_add_message` / :func:`_add_messages` may write into ``writer``:
    chunking on and the mcap version they mirror."""
    return (getattr(writer, "_Writer__chunk_builder", None) is not None
            and _mcap_version() == _FAST_PATH_MCAP_VERSION)


class _MessageIndex(MessageIndex):
    """mcap's MessageIndex record, written in one ``struct`` call: the same bytes as
    ``MessageIndex.write`` (opcode, record length, channel id, records length, then
    timestamp and offset per message, MCAP spec "Message Index"), which writes two
    small ``write8`` calls a message when a chunk ends."""

    def write(self, stream) -> None:
        recs = self.records
        n = len(recs)
        stream.write(struct.pack(f"<BQHI{2 * n}Q", Opcode.MESSAGE_INDEX, 6 + 16 * n, self.channel_id, 16 * n,
                                 *chain.from_iterable(recs)))


def _add_staged(writer: Writer, staged: Sequence[tuple]) -> None:
    """:func:`_add_message` for many messages in one call: the same bytes, chunk
    message indices and statistics as calling it for each ``(topic, data, log_time,
    publish_time)`` of ``staged`` in order, with ``topic.channel_id`` and the MCAP
    sequence ``topic.sequence`` (incremented here), a chunk ended after the message
    that takes it past the chunk size as there.  Per chunk, the records are joined
    into one buffer write and the times' bounds and the channels' counts taken once.

    Only where :func:`_fast_path_ok` (tests/test_bag_fast_path.py compares the bytes
    with mcap's own ``add_message``)."""
    st = writer._Writer__statistics
    chunk_size = writer._Writer__chunk_size
    counts = st.channel_message_counts
    pack = _MESSAGE_HEAD.pack
    i, n = 0, len(staged)
    while i < n:
        cb = writer._Writer__chunk_builder
        buf = cb.record_writer._buffer
        indices = cb.message_indices
        off = buf.tell()
        parts: list = []
        times: list = []
        seg: dict = {}          # channel id -> its index records (first appearance order)
        before: dict = {}       # channel id -> records it had before this call
        full = False
        for j in range(i, n):
            t, data, log_time, publish_time = staged[j]
            ch = t.channel_id
            recs = seg.get(ch)
            if recs is None:
                index = indices.get(ch)
                if index is None:
                    index = indices[ch] = _MessageIndex(channel_id=ch, records=[])
                recs = seg[ch] = index.records
                before[ch] = len(recs)
            recs.append((log_time, off))
            seq = t.sequence
            t.sequence = seq + 1
            size = len(data)
            parts.append(pack(_MESSAGE_OPCODE, 22 + size, ch, seq & 0xFFFFFFFF, log_time, publish_time))
            parts.append(data)
            times.append(log_time)
            off += 31 + size
            if off > chunk_size:
                full = True
                break
        i += len(times)
        buf.write(b"".join(parts))
        lo, hi = min(times), max(times)
        if st.message_count == 0 or lo < st.message_start_time:
            st.message_start_time = lo
        if hi > st.message_end_time:
            st.message_end_time = hi
        st.message_count += len(times)
        if cb.num_messages == 0 or lo < cb.message_start_time:
            cb.message_start_time = lo
        if hi > cb.message_end_time:
            cb.message_end_time = hi
        cb.num_messages += len(times)
        for ch, recs in seg.items():
            counts[ch] += len(recs) - before[ch]
        if full:
            writer._Writer__finalize_chunk()


def _mcap_version() -> str:
    global _MCAP_VERSION
    if _MCAP_VERSION is None:
        import mcap
        _MCAP_VERSION = getattr(mcap, "__version__", "")
    return _MCAP_VERSION


_MCAP_VERSION = None

_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4}
#: Bytes of an MCAP Message record besides its data: opcode 1 + length 8 +
#: channel 2 + sequence 4 + log time 8 + publish time 8 (MCAP spec, "Message").
MESSAGE_RECORD_OVERHEAD = 31


@dataclass(frozen=True)
class WriterOptions:
    """Options of :class:`BagWriter`."""

    compression: str = field(default="none", metadata={
        "unit": "-", "source": "MCAP spec: chunk compression none | zstd | lz4"})
    flush_interval_s: float = field(default=0.5, metadata={
        "unit": "s (wall time)", "source": "assumed: bounds the loss on SIGKILL to 0.5 s"})
    flush_every_messages: int | None = field(default=None, metadata={
        "unit": "messages", "source": "assumed: optional count bound on the loss"})
    split_size_bytes: int | None = field(default=None, metadata={
        "unit": "B", "source": "rosbag2 --max-bag-size"})
    split_duration_ns: int | None = field(default=None, metadata={
        "unit": "ns (log time)", "source": "rosbag2 --max-bag-duration"})
    chunk_size_bytes: int = field(default=1 << 20, metadata={
        "unit": "B", "source": "mcap Writer default chunk size (1 MiB)"})
    compression_mode: str = field(default="none", metadata={
        "unit": "-", "source": "rosbag2 --compression-mode none | file | message"})
    compression_format: str = field(default="", metadata={
        "unit": "-", "source": "rosbag2 --compression-format (zstd, its one compressor)"})
    batch_messages: int = field(default=64, metadata={
        "unit": "messages", "source": "measured: bench/step_path.py (docs/design.md, issue 18 item 3)"})

    def __post_init__(self) -> None:
        if self.compression not in _COMPRESSION:
            raise ValueError(f"compression={self.compression!r} is not allowed; "
                             f"allowed: {', '.join(_COMPRESSION)}")
        if not 0.0 < self.flush_interval_s <= 3600.0:
            raise ValueError(f"flush_interval_s={self.flush_interval_s!r} is out of range; "
                             "allowed: (0, 3600] s")
        if self.flush_every_messages is not None and not 1 <= self.flush_every_messages <= 2**31:
            raise ValueError(f"flush_every_messages={self.flush_every_messages!r} is out of "
                             "range; allowed: None or integer in [1, 2**31]")
        if self.split_size_bytes is not None and not 4096 <= self.split_size_bytes <= 2**50:
            raise ValueError(f"split_size_bytes={self.split_size_bytes!r} is out of range; "
                             "allowed: None or integer in [4096, 2**50] B")
        if self.split_duration_ns is not None and not 1 <= self.split_duration_ns <= 2**62:
            raise ValueError(f"split_duration_ns={self.split_duration_ns!r} is out of range; "
                             "allowed: None or integer in [1, 2**62] ns")
        if self.compression_mode not in ("none", "file", "message"):
            raise ValueError(f"compression_mode={self.compression_mode!r} is not allowed; "
                             "allowed: none, file, message")
        if (self.compression_mode == "none") != (self.compression_format == ""):
            raise ValueError(f"compression_mode={self.compression_mode!r} with compression_format="
                             f"{self.compression_format!r}: a mode needs the format zstd, none needs none")
        if self.compression_format not in ("", "zstd"):
            raise ValueError(f"compression_format={self.compression_format!r} is not allowed; allowed: zstd")
        if not 1024 <= self.chunk_size_bytes <= 1 << 30:
            raise ValueError(f"chunk_size_bytes={self.chunk_size_bytes!r} is out of range; "
                             "allowed: integer in [1024, 2**30] B")
        if type(self.batch_messages) is not int or not 1 <= self.batch_messages <= 1 << 16:
            raise ValueError(f"batch_messages={self.batch_messages!r} is out of range; "
                             "allowed: integer in [1, 65536] messages")


@dataclass
class _Topic:
    name: str
    schema: MessageSchema
    qos_yaml: str
    count: int = 0          # messages written, all files [messages]
    channel_id: int = 0     # channel id in the current file
    sequence: int = 0       # per-topic counter stored as the MCAP sequence


def _fsync_dir(path: Path) -> None:
    """Make a new directory entry durable (POSIX: fsync the folder)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class BagWriter:
    """Write a rosbag2-compatible MCAP bag folder.

    Parameters
    ----------
    bag_dir : str or Path
        The bag folder; created, and must not exist or be empty.  Files are
        named ``<folder name>_<i>.mcap``.
    compression : {"none", "zstd", "lz4"}
        MCAP chunk compression.
    flush_interval_s : float
        Wall-time bound between flushes [s].
    flush_every_messages : int or None
        Also flush after this many messages.
    split_size_bytes : int or None
        Start a new file before the message that would take the file's
        bytes so far plus the open chunk (uncompressed) past this size [B].
        The summary, footer and ``rosbag2`` metadata record written when the
        file is closed come on top (a fixed few kB per file, growing with the
        number of topics).
    split_duration_ns : int or None
        Start a new file when a message's log time is this far past the
        current file's first log time [ns].
    chunk_size_bytes : int
        End a chunk when its uncompressed size exceeds this [B].
    compression_mode, compression_format : str
        rosbag2's compression (``ros2 bag record --compression-mode file|message
        --compression-format zstd``): ``message`` stores each message's bytes zstd-
        compressed (level 1, rosbag2_compression_zstd's default), ``file`` compresses
        each file once it is closed into ``<file>.mcap.zstd`` (the open file stays
        plain, so a killed writer leaves it recoverable); ``metadata.yaml`` says
        which (``compression_mode: FILE | MESSAGE``), as rosbag2 writes it.
    batch_messages : int
        Messages :meth:`write` accepts before it puts them into the MCAP chunk, all in
        one call (:func:`_add_messages`); they are put there before anything else the
        writer does (a flush, which the same :meth:`write` still triggers when due, a
        metadata record, :meth:`close`), so the file's bytes are those of writing each
        at once.  1 = each at once.  With a split size or duration, or without the
        fast path, every message goes in at once whatever this says.

    Notes
    -----
    Not thread-safe: call it from one thread (e.g. the recorder's executor).
    A failed write (full disk, I/O error) raises :class:`BagWriteError` at
    once; messages are buffered until the next flush, so a disk that fills up
    is noticed at that flush at the latest, and every later call raises too.

    Raises
    ------
    ValueError
        An option out of range (names the option).
    BagWriteError
        The folder exists and is not empty, or cannot be created or written.

    Examples
    --------
    >>> w = BagWriter("bags/run1")                                # doctest: +SKIP
    >>> w.add_topic("/clock", "rosgraph_msgs/msg/Clock")          # doctest: +SKIP
    >>> w.write("/clock", cdr_bytes, log_time_ns=1_000_000)       # doctest: +SKIP
    >>> info = w.close()                                          # doctest: +SKIP
    """

    def __init__(self, bag_dir: str | Path, *, compression: str = "none",
                 flush_interval_s: float = 0.5, flush_every_messages: int | None = None,
                 split_size_bytes: int | None = None, split_duration_ns: int | None = None,
                 chunk_size_bytes: int = 1 << 20, compression_mode: str = "none",
                 compression_format: str = "", batch_messages: int = 64) -> None:
        self.options = WriterOptions(compression, flush_interval_s, flush_every_messages,
                                     split_size_bytes, split_duration_ns, chunk_size_bytes,
                                     compression_mode, compression_format, batch_messages)
        self._zstd = None
        if compression_mode == "message":
            import zstandard
            self._zstd = zstandard.ZstdCompressor(level=1)
        self.path = Path(bag_dir)
        self._name = self.path.name
        if self.path.exists():
            if not self.path.is_dir():
                raise BagWriteError(self.path, "exists and is not a folder")
            if any(self.path.iterdir()):
                raise BagWriteError(self.path, "bag folder exists and is not empty")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagWriteError(self.path, f"cannot create bag folder: {exc}") from None
        # held until close (or a failure): recover refuses a bag that is being written
        self._lock = BagLock(self.path, "writing")
        self._topics: dict[str, _Topic] = {}
        self._user_metadata: list[tuple[str, dict[str, str]]] = []
        self._files: list[FileEntry] = []
        self._stream: IO[bytes] | None = None
        self._mcap: Writer | None = None
        self._schema_ids: dict[str, int] = {}
        self._failed: str | None = None
        self._closed = False
        self._pending_bytes = 0       # message bytes in the open chunk [B]
        self._flush_every = self.options.flush_every_messages
        self._flush_interval = self.options.flush_interval_s
        self._last_flush = time.monotonic()
        self._written = 0             # messages accepted, all topics (staged ones included)
        self._durable = 0             # messages written as of the last fsync
        # accepted messages not yet in the chunk: (topic, data, log time, publish time)
        self._staged: list = []
        self._batch = 1 if (split_size_bytes is not None or split_duration_ns is not None) \
            else self.options.batch_messages
        try:
            self._open_file()
        except BaseException:
            self._lock.release()
            raise
        if not _fast_path_ok(self._mcap):
            self._batch = 1

    # ------------------------------------------------------------------ API
    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far [messages] (a copy)."""
        return {name: t.count for name, t in self._topics.items()}

    @property
    def flushed_message_count(self) -> int:
        """Messages (all topics) on disk as of the last flush [messages].

        A writer killed after this point leaves at least this many messages
        for :func:`.recover` to restore.
        """
        return self._durable

    @property
    def accepted_message_count(self) -> int:
        """Messages (all topics) :meth:`write` has accepted [messages]; those past
        :attr:`flushed_message_count` are lost if the process dies now."""
        return self._written

    @property
    def failed(self) -> str | None:
        """Why the writer failed (the OS error), or None."""
        return self._failed

    @property
    def files(self) -> list[Path]:
        """The ``.mcap`` files written so far (absolute paths)."""
        return [self.path / f.path for f in self._files]

    def add_topic(self, name: str, type_name: str,
                  qos: QosProfileSpec | Sequence[QosProfileSpec] | None = None) -> None:
        """Declare a topic before writing to it.

        Parameters
        ----------
        name : str
            Topic name, e.g. ``/mgs/gearbox/state``.
        type_name : str
            ``pkg/msg/Type``; its definition must be installed.
        qos : QosProfileSpec, sequence of them, or None
            The offered profiles (one per publisher); None = rclpy's default.

        Raises
        ------
        UnknownTypeError
            No installed ``.msg`` for the type or a dependency.
        TopicError
            The topic was already added with another type.
        """
        self._check_usable()
        if not isinstance(name, str) or not name:
            raise TopicError(self.path, f"topic name {name!r} must be a non-empty string")
        schema = load_schema(type_name)
        if name in self._topics:
            if self._topics[name].schema.type_name != schema.type_name:
                raise TopicError(self.path, f"topic {name} already added with type "
                                 f"{self._topics[name].schema.type_name}, not {schema.type_name}")
            return
        if qos is None:
            profiles: Sequence[QosProfileSpec] = (QosProfileSpec(),)
        elif isinstance(qos, QosProfileSpec):
            profiles = (qos,)
        else:
            profiles = tuple(qos)
        topic = _Topic(name, schema, qos_to_yaml(profiles))
        self._topics[name] = topic
        self._guard(self._register, topic)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized message.

        Parameters
        ----------
        topic : str
            A topic declared with :meth:`add_topic`.
        data : bytes
            The CDR bytes, stored exactly as given.
        log_time_ns : int
            Simulated receive stamp [ns] (the MCAP log time; never wall time).
        publish_time_ns : int or None
            Source stamp [ns]; defaults to ``log_time_ns``.
        """
        t = self._topics.get(topic)
        if t is None:
            raise TopicError(self.path, f"topic {topic!r} was not added (call add_topic first)")
        if self._failed is not None or self._closed:
            self._check_usable()
        if type(data) is not bytes:
            if not isinstance(data, (bytearray, memoryview)):
                raise TypeError(f"data for {topic} must be bytes (serialized CDR), "
                                f"not {type(data).__name__}")
            data = bytes(data)            # staged: a copy, the caller may reuse its buffer
        log_time = log_time_ns if type(log_time_ns) is int else operator.index(log_time_ns)
        pub_time = (log_time if publish_time_ns is None else publish_time_ns
                    if type(publish_time_ns) is int else operator.index(publish_time_ns))
        if not (0 <= log_time < 2**64 and 0 <= pub_time < 2**64):
            raise ValueError(f"log_time_ns={log_time}, publish_time_ns={pub_time} out of range; "
                             "allowed: integers in [0, 2**64) ns")
        if self._zstd is not None:
            data = self._zstd.compress(data)
        staged = self._staged
        staged.append((t, data, log_time, pub_time))
        t.count += 1
        self._written += 1
        limit = self._flush_every
        due = (limit is not None and self._written - self._durable >= limit) or (
            time.monotonic() - self._last_flush >= self._flush_interval)
        if due or len(staged) >= self._batch:
            self._commit()
            if due:
                self.flush()

    def _commit(self) -> None:
        """Put the staged messages into the MCAP chunk (``write``'s second half)."""
        staged = self._staged
        if not staged:
            return
        self._staged = []
        if self._batch == 1:
            for t, data, log_time, pub_time in staged:
                self._commit_one(t, data, log_time, pub_time)
            return
        lo = min(x[2] for x in staged)
        hi = max(x[2] for x in staged)
        self._guard(_add_staged, self._mcap, staged)
        current = self._files[-1]
        if current.message_count == 0:
            current.start_ns, current.end_ns = lo, hi
        else:
            current.start_ns = min(current.start_ns, lo)
            current.end_ns = max(current.end_ns, hi)
        current.message_count += len(staged)
        self._pending_bytes += sum(len(x[1]) for x in staged) + MESSAGE_RECORD_OVERHEAD * len(staged)

    def _commit_one(self, t: _Topic, data: bytes, log_time: int, pub_time: int) -> None:
        current = self._files[-1]
        if current.message_count and self._should_split(current, log_time, len(data)):
            self._guard(self._roll)
            current = self._files[-1]
        self._guard(_add_message, self._mcap, t.channel_id, log_time, data, pub_time,
                    t.sequence & 0xFFFFFFFF)
        t.sequence += 1
        if current.message_count == 0:
            current.start_ns = current.end_ns = log_time
        else:
            current.start_ns = min(current.start_ns, log_time)
            current.end_ns = max(current.end_ns, log_time)
        current.message_count += 1
        self._pending_bytes += len(data) + MESSAGE_RECORD_OVERHEAD

    def write_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Store a named MCAP metadata record (``str -> str``) in every file.

        The project stores ``name="mgs_twin"`` with ``scenario`` and
        ``parameters`` (YAML text) and ``software_version``.  The name
        ``rosbag2`` is reserved (written at close).
        """
        self._check_usable()
        if not isinstance(name, str) or not name or name == ROSBAG2_METADATA_NAME:
            raise ValueError(f"name={name!r} is not allowed; allowed: a non-empty string "
                             f"other than {ROSBAG2_METADATA_NAME!r}")
        record = dict(data)
        for key, value in record.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise ValueError(f"data[{key!r}]={value!r} is not allowed; allowed: str -> str")
        self._user_metadata.append((name, record))
        self._commit()                  # the messages accepted before it go first
        self._guard(self._mcap.add_metadata, name, record)
        self.flush()

    def flush(self) -> None:
        """End the open chunk, write it and ``fsync`` the file."""
        self._check_usable()
        self._commit()
        self._guard(self._flush_now)

    def flush_if_due(self) -> bool:
        """Flush when messages wait and ``flush_interval_s`` has passed since the last
        flush; True if it flushed.

        :meth:`write` checks the interval only when a message comes; a caller whose
        messages may stop (a stalled run) calls this from a timer in the writing
        thread, so what was accepted is on disk within ``flush_interval_s`` plus
        the timer period whatever the traffic (``RecorderNode`` does).
        """
        if self._closed or self._failed is not None or self._written == self._durable:
            return False
        if time.monotonic() - self._last_flush < self.options.flush_interval_s:
            return False
        self.flush()
        return True

    def close(self) -> BagInfo:
        """Finish the last file (summary, footer), write ``metadata.yaml``.

        Returns
        -------
        BagInfo
            :func:`.info` of the closed bag.  Closing twice is harmless.
        """
        if not self._closed:
            self._check_usable()
            self._commit()
            self._guard(self._finish_file)
            self._closed = True
            try:
                write_metadata_yaml(self.path, self._metadata())
            finally:
                self._lock.release()
        return info(self.path)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        if not self._closed and self._failed is None:
            self.close()

    # ------------------------------------------------------------ internals
    def _check_usable(self) -> None:
        if self._failed is not None:
            raise BagWriteError(self._current_path(), f"writer failed earlier: {self._failed}")
        if self._closed:
            raise BagWriteError(self.path, "writer is closed")

    def _current_path(self) -> Path:
        return self.path / self._files[-1].path if self._files else self.path

    def _guard(self, fn, *args):
        """Run an I/O step; an OSError marks the writer failed and raises BagWriteError."""
        try:
            return fn(*args)
        except OSError as exc:
            self._failed = str(exc)
            self._abandon()
            raise BagWriteError(self._current_path(), f"write failed: {exc}") from None

    def _abandon(self) -> None:
        """Release the file and the lock after a failure (what reached the disk stays
        recoverable, by ``mgs bag recover`` at once)."""
        if self._stream is not None and not self._stream.closed:
            try:
                self._stream.close()
            except OSError:
                pass
        self._lock.release()

    def _open_file(self) -> None:
        rel = f"{self._name}_{len(self._files)}.mcap"
        path = self.path / rel
        try:
            self._stream = open(path, "xb")
        except OSError as exc:
            self._failed = str(exc)
            self._lock.release()
            raise BagWriteError(path, f"cannot create file: {exc}") from None
        self._files.append(FileEntry(rel))
        self._guard(_fsync_dir, self.path)
        self._schema_ids = {}
        self._pending_bytes = 0

        def start() -> None:
            self._mcap = Writer(self._stream, chunk_size=self.options.chunk_size_bytes,
                                compression=_COMPRESSION[self.options.compression])
            self._mcap.start(profile="ros2", library=LIBRARY)
            for topic in self._topics.values():
                self._register(topic)
            for name, record in self._user_metadata:
                self._mcap.add_metadata(name, record)
            self._flush_now()

        self._guard(start)

    def _register(self, topic: _Topic) -> None:
        type_name = topic.schema.type_name
        if type_name not in self._schema_ids:
            self._schema_ids[type_name] = self._mcap.register_schema(
                type_name, "ros2msg", topic.schema.text.encode("utf-8"))
        topic.channel_id = self._mcap.register_channel(
            topic.name, "cdr", self._schema_ids[type_name],
            {"offered_qos_profiles": topic.qos_yaml, "topic_type_hash": topic.schema.type_hash})

    def _flush_now(self) -> None:
        self._mcap.flush()
        os.fsync(self._stream.fileno())
        self._pending_bytes = 0
        self._last_flush = time.monotonic()
        self._durable = self._written

    def _should_split(self, current: FileEntry, log_time: int, size: int) -> bool:
        opts = self.options
        if opts.split_duration_ns is not None and log_time - current.start_ns >= opts.split_duration_ns:
            return True
        if opts.split_size_bytes is not None:
            # The open chunk's uncompressed size: the mcap Writer's chunk builder
            # (private in mcap 1.6, pinned) or, failing that, our own estimate.
            builder = getattr(self._mcap, "_Writer__chunk_builder", None)
            pending = builder.count if builder is not None else self._pending_bytes
            written = self._stream.tell() + pending + size + MESSAGE_RECORD_OVERHEAD
            return written > opts.split_size_bytes
        return False

    def _finish_file(self) -> None:
        self._mcap.add_metadata(ROSBAG2_METADATA_NAME, {
            "serialized_metadata": dump_info(self._metadata()),
            "ROS_DISTRO": "jazzy",
        })
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        if self.options.compression_mode == "file":
            self._compress_file(self._files[-1])

    def _compress_file(self, entry: FileEntry) -> None:
        """rosbag2's file compression: ``<file>`` -> ``<file>.zstd`` (written, fsync-ed,
        then the plain file removed), the entry renamed."""
        import zstandard

        src = self.path / entry.path
        dst = src.with_name(src.name + ".zstd")
        with open(src, "rb") as fin, open(dst, "xb") as fout:
            zstandard.ZstdCompressor(level=1).copy_stream(fin, fout)
            fout.flush()
            os.fsync(fout.fileno())
        src.unlink()
        _fsync_dir(self.path)
        entry.path = dst.name

    def _roll(self) -> None:
        self._finish_file()
        self._open_file()

    def _metadata(self) -> dict:
        topics = [TopicEntry(t.name, t.schema.type_name, t.qos_yaml, t.schema.type_hash, t.count)
                  for t in self._topics.values()]
        return build_metadata(topics, self._files, compression_mode=self.options.compression_mode,
                              compression_format=self.options.compression_format)

