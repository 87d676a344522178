"""Record-level scan of a damaged MCAP file: every complete record, every problem named.

The MCAP data section is a sequence of records ``opcode u8, length u64,
content`` (MCAP specification, "Records"; little endian).  A chunk record
(opcode 0x06) holds ``message_start_time u64, message_end_time u64,
uncompressed_size u64, uncompressed_crc u32, compression string, records
(u64 length + bytes)``, the records being schema, channel and message records
compressed as one block (none, zstd or lz4).  :class:`Scanner` walks this
structure byte by byte and yields what can be trusted:

* a complete record outside chunks (schema, channel, message, metadata,
  attachment) that parses;
* every record of a complete chunk whose CRC matches (``uncompressed_crc`` 0
  means "no CRC", as the spec allows);
* every *complete* record at the start of a chunk that is cut short by the
  end of the file (a killed writer, a full disk): the part of the chunk that
  is there is decompressed as far as it goes (uncompressed chunks: all of it;
  zstd and lz4 frames: up to the last complete block of the compressed
  stream) and its records are read until the first incomplete one, as the
  mcap CLI's ``recover`` reads each record the lexer can still produce;
* of a chunk whose CRC fails (flipped bytes), nothing but the schema and
  channel records that parse at its start, so the messages of later chunks
  keep their channel; the chunk's messages are skipped and counted (which of
  them carries the damage cannot be told).

After a record that does not parse (a garbled length, opcode or string), the
scanner re-synchronises on the next offset that holds a complete chunk whose
CRC matches (a random match passing CRC-32 is ~2**-32 unlikely) and goes on
from there.  Everything skipped is listed in :attr:`Scanner.problems` with its
offset.  The scanner never raises on content: only :class:`~.errors.CorruptBagError`
for a file that does not even start like MCAP.
"""
from __future__ import annotations

import mmap
import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional, Union

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema

from .errors import CorruptBagError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_ATTACHMENT, OP_METADATA, OP_DATA_END = 0x09, 0x0C, 0x0F
#: Opcodes the spec defines (0x01-0x0F); anything else at a record start means
#: lost framing (the spec lets readers skip unknown opcodes >= 0x80 only).
_KNOWN = frozenset(range(0x01, 0x10))
_RECORD_HEAD = struct.Struct("<BQ")
_CHUNK_FIXED = struct.Struct("<QQQI")        # start, end, uncompressed size, crc
_COMPRESSIONS = ("", "zstd", "lz4")
#: Largest uncompressed chunk the scanner accepts [B] (the writers here use 1 MiB).
MAX_CHUNK_BYTES = 1 << 31

Record = Union[Schema, Channel, Message, Metadata, Attachment]


class _Bad(Exception):
    """Malformed record content (a length past the end, bad UTF-8, ...)."""


class _Cursor:
    """Little-endian reads over ``buf[pos:end]``; :class:`_Bad` past ``end``."""

    __slots__ = ("buf", "pos", "end")

    def __init__(self, buf, pos: int, end: int) -> None:
        self.buf, self.pos, self.end = buf, pos, end

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > self.end:
            raise _Bad(f"field of {n} B runs past the record's end")
        out = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        return out

    def unpack(self, st: struct.Struct) -> tuple:
        return st.unpack(self.take(st.size))

    def u16(self) -> int:
        return self.unpack(_U16)[0]

    def u32(self) -> int:
        return self.unpack(_U32)[0]

    def u64(self) -> int:
        return self.unpack(_U64)[0]

    def string(self) -> str:
        try:
            return self.take(self.u32()).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _Bad(f"string is not UTF-8: {exc}") from None

    def map(self) -> dict[str, str]:
        size = self.u32()
        inner = _Cursor(self.buf, self.pos, self.pos + size)
        if inner.end > self.end:
            raise _Bad("map runs past the record's end")
        out = {}
        while inner.pos < inner.end:
            key = inner.string()
            out[key] = inner.string()
        self.pos = inner.end
        return out


_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")


def _parse(op: int, buf, start: int, end: int) -> Optional[Record]:
    """The record of opcode ``op`` with content ``buf[start:end]``; None for a kind not copied."""
    c = _Cursor(buf, start, end)
    if op == OP_MESSAGE:
        if end - start < 22:
            raise _Bad("message record shorter than its 22 B head")
        channel_id, sequence, log_time, publish_time = struct.unpack_from("<HIQQ", buf, start)
        return Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                       publish_time=publish_time, data=bytes(buf[start + 22:end]))
    if op == OP_SCHEMA:
        sid = c.u16()
        name, encoding = c.string(), c.string()
        data = c.take(c.u32())
        if sid == 0:
            raise _Bad("schema id 0 is reserved")
        return Schema(id=sid, name=name, encoding=encoding, data=data)
    if op == OP_CHANNEL:
        cid, sid = c.u16(), c.u16()
        topic, encoding = c.string(), c.string()
        return Channel(id=cid, schema_id=sid, topic=topic, message_encoding=encoding,
                       metadata=c.map())
    if op == OP_METADATA:
        name = c.string()
        return Metadata(name=name, metadata=c.map())
    if op == OP_ATTACHMENT:
        log_time, create_time = c.u64(), c.u64()
        name, media_type = c.string(), c.string()
        data = c.take(c.u64())
        crc = c.u32()
        if crc and zlib.crc32(c.buf[start:c.pos - 4]) != crc:
            raise _Bad("attachment CRC mismatch")
        return Attachment(log_time=log_time, create_time=create_time, name=name,
                          media_type=media_type, data=data)
    return None


_TOPIC_RE = re.compile(r"^/?[A-Za-z_~{][A-Za-z0-9_/{}~]*$")
_TYPE_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*){1,2}$")


def _plausible(rec: Record) -> None:
    """A schema or channel read from a chunk whose CRC failed: :class:`_Bad` unless its
    names are valid ROS names and its QoS text parses (a flip elsewhere in the chunk
    leaves it whole; one inside it is caught here, mostly)."""
    if isinstance(rec, Schema):
        if not _TYPE_RE.match(rec.name):
            raise _Bad(f"schema name {rec.name[:40]!r} is not a type name")
        try:
            rec.data.decode("utf-8")
        except UnicodeDecodeError:
            raise _Bad("schema text is not UTF-8") from None
    elif isinstance(rec, Channel):
        if not _TOPIC_RE.match(rec.topic) or rec.message_encoding != "cdr":
            raise _Bad(f"channel {rec.topic[:40]!r} / {rec.message_encoding[:10]!r} is garbled")
        from .metadata import qos_from_yaml

        try:
            qos_from_yaml(rec.metadata.get("offered_qos_profiles", ""))
        except Exception as exc:  # noqa: BLE001 - yaml and value errors alike
            raise _Bad(f"channel {rec.topic}: QoS text garbled ({type(exc).__name__})") from None


@dataclass
class ScanStats:
    """What a scan found.

    Attributes: ``messages`` (yielded [messages]); ``messages_from_cut_chunk``
    (of those, read from a chunk cut by the end of the file); ``chunks`` (whole
    chunks read); ``chunks_skipped`` (CRC or decompression failures);
    ``messages_skipped`` (messages of skipped chunks, when countable, and
    messages on a channel never seen); ``bytes_skipped`` (bytes passed over
    while re-synchronising [B]); ``complete`` (the data section ended in a
    DataEnd or Footer record); ``good_end`` (offset past the last record read
    whole [B]); ``compression`` (of the first chunk: "", "zstd", "lz4");
    ``chunk_bytes`` (largest uncompressed chunk [B]); ``problems`` (offset,
    words).
    """

    messages: int = 0
    messages_from_cut_chunk: int = 0
    chunks: int = 0
    chunks_skipped: int = 0
    messages_skipped: int = 0
    bytes_skipped: int = 0
    complete: bool = False
    good_end: int = 0
    compression: Optional[str] = None
    chunk_bytes: int = 0
    problems: list[tuple[int, str]] = field(default_factory=list)


def _decompress(compression: str, data: bytes, size: int, partial: bool) -> bytes:
    """Chunk records, decompressed; with ``partial``, as much as a cut stream yields."""
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        if partial:
            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    import lz4.frame

    if partial:
        return lz4.frame.LZ4FrameDecompressor().decompress(data)
    return lz4.frame.decompress(data)


class Scanner:
    """Scan one MCAP file (module docstring); iterate :meth:`records`, then read :attr:`stats`.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.

    Raises
    ------
    CorruptBagError
        (from :meth:`records`) the file does not start with the MCAP magic and
        a header record: nothing in it can be trusted as MCAP.
    """

    def __init__(self, path: str | Path, definitions: tuple[dict, dict] | None = None) -> None:
        self.path = Path(path)
        self.stats = ScanStats()
        self.header: Optional[Header] = None
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, Schema] = {}
        #: (schemas, channels) by id from a summary whose CRC holds: yielded first, so
        #: the messages of a chunk after a damaged first chunk keep their channel
        self._known = definitions

    def problem(self, offset: int, what: str) -> None:
        self.stats.problems.append((offset, what))

    # ------------------------------------------------------------------ scan
    def records(self) -> Iterator[Record]:
        """Schemas, channels, messages, metadata and attachments in file order."""
        with open(self.path, "rb") as f:
            size = f.seek(0, 2)
            if size < len(MAGIC) + 9:
                raise CorruptBagError(self.path, f"not an MCAP file ({size} B: no magic and header)")
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
                if self._known is not None:
                    for rec in (*self._known[0].values(), *self._known[1].values()):
                        yield from self._emit(rec, 0, cut=False)
                yield from self._walk(buf, size)

    def _walk(self, buf, size: int) -> Iterator[Record]:
        st = self.stats
        pos = len(MAGIC)
        op, length = _RECORD_HEAD.unpack_from(buf, pos)
        try:
            if op != OP_HEADER or pos + 9 + length > size:
                raise _Bad("the first record is not a header")
            c = _Cursor(buf, pos + 9, pos + 9 + length)
            self.header = Header(profile=c.string(), library=c.string())
            pos += 9 + length
        except _Bad as exc:
            self.header = None
            why = f"not an MCAP start ({'no MCAP magic, ' if buf[:8] != MAGIC else ''}{exc})"
        else:
            why = None
            if buf[:8] != MAGIC:
                self.problem(0, "no MCAP magic (the header record after it is intact)")
        if why is not None:
            # a damaged start: an MCAP file only if an intact chunk follows
            found = self._find_chunk(buf, size, 0)
            if found < 0:
                raise CorruptBagError(self.path, f"not an MCAP file ({why}, and no intact "
                                      "chunk in it)")
            st.bytes_skipped += found
            self.problem(0, f"{why}: reading from the chunk at {found}")
            pos = found
        st.good_end = pos
        while True:
            if pos + 9 > size:
                if pos < size:
                    self.problem(pos, f"file ends inside a record head ({size - pos} B dropped)")
                return
            op, length = _RECORD_HEAD.unpack_from(buf, pos)
            end = pos + 9 + length
            if op not in _KNOWN:
                pos = self._resync(buf, size, pos, f"opcode 0x{op:02x} is not an MCAP record")
                continue
            if end > size:
                # the end of a killed writer's file, or a garbled length: read what is
                # there, then look for an intact chunk further on (garbled framing)
                if op == OP_CHUNK:
                    yield from self._cut_chunk(buf, pos, size)
                else:
                    self.problem(pos, f"record 0x{op:02x} is cut by the end of the file "
                                 f"({size - pos} of {9 + length} B)")
                found = self._find_chunk(buf, size, pos + 1)
                if found < 0:
                    return
                st.bytes_skipped += found - pos
                self.problem(pos, f"an intact chunk follows at {found}: reading again there "
                             f"({found - pos} B skipped)")
                pos = found
                continue
            if op == OP_DATA_END and length == 4 or op == OP_FOOTER and length == 20:
                st.complete = True
                st.good_end = end
                return
            if op in (OP_DATA_END, OP_FOOTER):
                pos = self._resync(buf, size, pos, f"record 0x{op:02x} has length {length}")
                continue
            if op == OP_CHUNK:
                ok = yield from self._chunk(buf, pos, end)
                if ok is None:     # framing lost inside the chunk head
                    pos = self._resync(buf, size, pos, "chunk head does not parse")
                    continue
            elif op == OP_HEADER:
                pos = self._resync(buf, size, pos, "a second header record")
                continue
            else:
                try:
                    rec = _parse(op, buf, pos + 9, end)
                except _Bad as exc:
                    pos = self._resync(buf, size, pos, f"record 0x{op:02x} does not parse ({exc})")
                    continue
                if rec is not None:
                    yield from self._emit(rec, pos, cut=False)
            pos = end
            st.good_end = pos

    def _emit(self, rec: Record, offset: int, cut: bool) -> Iterator[Record]:
        st = self.stats
        if isinstance(rec, Schema):
            if rec.id not in self.schemas:
                self.schemas[rec.id] = rec
                yield rec
        elif isinstance(rec, Channel):
            if rec.id not in self.channels:
                self.channels[rec.id] = rec
                yield rec
        elif isinstance(rec, Message):
            if rec.channel_id not in self.channels:
                st.messages_skipped += 1
                if st.messages_skipped == 1 or st.messages_skipped % 1000 == 0:
                    self.problem(offset, f"message on channel {rec.channel_id}, whose channel "
                                 f"record is lost ({st.messages_skipped} so far)")
                return
            st.messages += 1
            st.messages_from_cut_chunk += cut
            yield rec
        else:
            yield rec

    def _chunk_head(self, buf, pos: int, end: int):
        """(start, end, size, crc, compression, records_offset, records_length) or _Bad."""
        c = _Cursor(buf, pos + 9, end)
        t0, t1, usize, crc = c.unpack(_CHUNK_FIXED)
        compression = c.string()
        if compression not in _COMPRESSIONS:
            raise _Bad(f"unknown chunk compression {compression[:20]!r}")
        if usize > MAX_CHUNK_BYTES:
            raise _Bad(f"uncompressed size {usize} B is implausible")
        rlen = c.u64()
        return t0, t1, usize, crc, compression, c.pos, rlen

    def _inner(self, data: bytes, offset: int, cut: bool, only_definitions: bool
               ) -> Iterator[Record]:
        """Records of a chunk's decompressed bytes, up to the first incomplete one."""
        pos, n = 0, len(data)
        while pos + 9 <= n:
            op, length = _RECORD_HEAD.unpack_from(data, pos)
            end = pos + 9 + length
            if end > n:
                return
            if only_definitions and op not in (OP_SCHEMA, OP_CHANNEL):
                return
            try:
                rec = _parse(op, data, pos + 9, end)
                if only_definitions:
                    _plausible(rec)
            except _Bad as exc:
                self.problem(offset, f"record at {pos} inside the chunk does not parse ({exc})")
                return
            if rec is not None:
                yield from self._emit(rec, offset, cut)
            pos = end

    def _chunk(self, buf, pos: int, end: int):
        """A complete chunk record: its records if its CRC holds.  Returns True (read or
        skipped by CRC) or None (the head does not parse: framing lost)."""
        st = self.stats
        try:
            t0, t1, usize, crc, compression, roff, rlen = self._chunk_head(buf, pos, end)
        except _Bad:
            return None
        if roff + rlen != end:
            return None
        raw = bytes(buf[roff:end])
        try:
            data = _decompress(compression, raw, usize, partial=False)
        except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own error types
            data, why = None, f"does not decompress ({type(exc).__name__}: {exc})"
        else:
            why = None
            if len(data) != usize:
                why = f"decompresses to {len(data)} B, not the {usize} B its head states"
            elif crc and zlib.crc32(data) != crc:
                why = "CRC mismatch"
        if why is None:
            if st.compression is None:
                st.compression = compression
            st.chunk_bytes = max(st.chunk_bytes, usize)
            st.chunks += 1
            yield from self._inner(data, pos, cut=False, only_definitions=False)
            return True
        st.chunks_skipped += 1
        lost = self._count_messages(data) if data is not None else None
        if lost:
            st.messages_skipped += lost
        self.problem(pos, f"chunk ({end - pos} B, log time {t0}..{t1} ns) {why}: skipped"
                     + (f" with its {lost} messages" if lost is not None else ""))
        if data is not None:       # its schema and channel records, for the chunks after it
            yield from self._inner(data, pos, cut=False, only_definitions=True)
        return True

    @staticmethod
    def _count_messages(data: bytes) -> int:
        pos, n, count = 0, len(data), 0
        while pos + 9 <= n:
            op, length = _RECORD_HEAD.unpack_from(data, pos)
            if pos + 9 + length > n:
                break
            count += op == OP_MESSAGE
            pos += 9 + length
        return count

    def _cut_chunk(self, buf, pos: int, size: int) -> Iterator[Record]:
        """A chunk cut by the end of the file: its complete leading records."""
        st = self.stats
        try:
            _, _, usize, _, compression, roff, rlen = self._chunk_head(buf, pos, size)
        except _Bad as exc:
            self.problem(pos, f"chunk cut by the end of the file, head unreadable ({exc})")
            return
        if roff + rlen <= size:      # all its records are there: only its length is wrong
            self.problem(pos, "chunk's record length runs past the end of the file, its "
                         "records do not")
            yield from self._chunk(buf, pos, roff + rlen)
            return
        avail = bytes(buf[roff:min(size, roff + rlen)])
        try:
            data = _decompress(compression, avail, usize, partial=True)
        except Exception as exc:  # noqa: BLE001
            self.problem(pos, f"chunk cut by the end of the file does not decompress "
                         f"({type(exc).__name__}: {exc})")
            return
        if st.compression is None:
            st.compression = compression
        st.chunk_bytes = max(st.chunk_bytes, usize)
        before = st.messages
        yield from self._inner(data[:usize], pos, cut=True, only_definitions=False)
        self.problem(pos, f"chunk cut by the end of the file ({size - pos} of "
                     f"{9 + (roff - pos - 9) + rlen} B): {st.messages - before} complete "
                     "messages read from it")

    def _resync(self, buf, size: int, pos: int, why: str) -> int:
        """The offset of the next complete chunk whose CRC matches after ``pos`` (or the
        end of the file); records the skip."""
        st = self.stats
        start = pos
        probe = self._find_chunk(buf, size, pos + 1)
        new = probe if probe >= 0 else size
        st.bytes_skipped += new - start
        self.problem(start, f"{why}: {new - start} B skipped"
                     + (f", reading again at the chunk at {new}" if new < size else
                        " to the end of the file (no intact chunk after it)"))
        return new

    def _find_chunk(self, buf, size: int, pos: int) -> int:
        """Offset of the first complete, CRC-checked chunk at or after ``pos``; -1 if none."""
        while True:
            pos = buf.find(b"\x06", pos, max(pos, size - 9))
            if pos < 0 or self._valid_chunk_at(buf, pos, size):
                return pos
            pos += 1

    def _valid_chunk_at(self, buf, pos: int, size: int) -> bool:
        _, length = _RECORD_HEAD.unpack_from(buf, pos)
        end = pos + 9 + length
        if end > size or length < _CHUNK_FIXED.size + 16:
            return False
        try:
            _, _, usize, crc, compression, roff, rlen = self._chunk_head(buf, pos, end)
        except _Bad:
            return False
        if roff + rlen != end or crc == 0:
            return False
        try:
            data = _decompress(compression, bytes(buf[roff:end]), usize, partial=False)
        except Exception:  # noqa: BLE001
            return False
        return len(data) == usize and zlib.crc32(data) == crc


__all__ = ["MAGIC", "Record", "ScanStats", "Scanner"]
