"""Read rosbag2 MCAP bags: files of a bag, messages in log-time order, decoding.

Messages come back as :class:`BagMessage` ``(topic, type, data, log_time_ns,
publish_time_ns)`` with the CDR bytes as stored.  :func:`deserialize` turns
them into rclpy message objects for installed types, or, for types that are
not installed, into objects built from the schema stored in the bag
(mcap-ros2-support's dynamic decoder).
"""
from __future__ import annotations

import heapq
import importlib
import logging
import re
import struct
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, NamedTuple

from mcap.exceptions import McapError
from mcap.reader import make_reader

from .errors import CorruptBagError, NotABagError, UnknownTypeError
from .metadata import METADATA_FILENAME, read_metadata_yaml
from .schemas import split_interface_name

try:
    from zstandard import ZstdError
except ImportError:  # pragma: no cover - zstandard is pinned in the requirements
    class ZstdError(Exception):
        """Placeholder type when zstandard is absent (never raised)."""

#: Exceptions the mcap library (and its zstd / lz4 decompressors: ZstdError,
#: RuntimeError) raise on truncated or corrupt input; CRC mismatches are ValueErrors.
MCAP_READ_ERRORS = (McapError, struct.error, EOFError, ValueError, KeyError, OSError,
                    UnicodeDecodeError, ZstdError, RuntimeError)

_log = logging.getLogger(__name__)
_SPLIT_INDEX_RE = re.compile(r"_(\d+)\.mcap$")


class BagMessage(NamedTuple):
    """One stored message.

    Attributes: ``topic``; ``type`` (``pkg/msg/Type``); ``data`` (CDR bytes);
    ``log_time_ns`` (simulated receive stamp [ns]); ``publish_time_ns``
    (source stamp [ns]).
    """

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


def _split_key(path: Path) -> tuple[int, str]:
    match = _SPLIT_INDEX_RE.search(path.name)
    return (int(match.group(1)) if match else -1, path.name)


def bag_files(bag_dir: str | Path, *, strict: bool = True) -> list[Path]:
    """The ``.mcap`` files of a bag folder, in split order.

    Uses ``relative_file_paths`` of ``metadata.yaml`` when it exists and all
    listed files exist; otherwise every ``*.mcap`` in the folder, ordered by
    the ``_<i>`` suffix.  With ``strict=False`` an unreadable ``metadata.yaml``
    counts as absent (recover, which regenerates it).

    Raises
    ------
    NotABagError
        The path does not exist, is not a folder, or holds no ``.mcap`` file.
    CorruptBagError
        ``metadata.yaml`` exists but cannot be parsed (``strict`` only).
    """
    path = Path(bag_dir)
    if not path.exists():
        raise NotABagError(path, "does not exist")
    if not path.is_dir():
        raise NotABagError(path, "is not a bag folder (a bag is a folder with metadata.yaml "
                           "and .mcap files)")
    if (path / METADATA_FILENAME).exists():
        try:
            info = read_metadata_yaml(path)
        except CorruptBagError:
            if strict:
                raise
            info = {}
        listed = info.get("relative_file_paths")
        listed = [path / p for p in listed if isinstance(p, str)] if isinstance(listed, list) else []
        if listed and all(p.is_file() and p.suffix == ".mcap" for p in listed):
            return listed
    found = sorted((p for p in path.glob("*.mcap") if p.is_file()), key=_split_key)
    if not found:
        raise NotABagError(path, "holds no .mcap file")
    return found


def read_summary(path: Path, reader: Any) -> Any:
    """The MCAP summary of an open indexed reader, or CorruptBagError naming ``path``.

    A file without summary or footer (a killed writer) is reported as such,
    with the advice to run :func:`.recover`.
    """
    try:
        summary = reader.get_summary()
    except MCAP_READ_ERRORS as exc:
        summary, why = None, f"no readable summary or footer ({type(exc).__name__}: {exc})"
    else:
        why = "no summary" if summary is None or summary.statistics is None else None
    if why is None:
        return summary
    from .lock import lock_holder

    holder = lock_holder(path.parent)
    if holder is not None:
        raise CorruptBagError(path, f"{why}: the bag is being written ({holder} holds its "
                              "lock); the summary comes when the writer closes")
    raise CorruptBagError(path, f"{why} (a truncated file, a killed writer?); run "
                          f"`mgs bag recover {path.parent}` first")


def _file_messages(path: Path, topics: Iterable[str] | None,
                   start_ns: int | None = None) -> Iterator[BagMessage]:
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)   # a corrupt chunk fails its CRC
            read_summary(path, reader)                    # refuses a killed file
            since = {} if start_ns is None else {"starting_at": int(start_ns)}   # inclusive
            for schema, channel, message in reader.iter_messages(
                    topics=None if topics is None else list(topics), log_time_order=True, **since):
                yield BagMessage(channel.topic, schema.name if schema else "", message.data,
                                 message.log_time, message.publish_time)
    except CorruptBagError:
        raise
    except MCAP_READ_ERRORS as exc:
        raise CorruptBagError(path, f"cannot read: {type(exc).__name__}: {exc}") from None


def read_messages(bag_dir: str | Path, topics: Iterable[str] | None = None,
                  start_ns: int | None = None) -> Iterator[BagMessage]:
    """Messages of a bag in log-time order across its split files (MCAP, or sqlite3: :mod:`.db3`).

    Parameters
    ----------
    bag_dir : str or Path
        The bag folder.
    topics : iterable of str or None
        Only these topics (None = all).
    start_ns : int or None
        Only messages logged at or after this time [ns] (the index finds the
        first chunk: a seek does not read what lies before).

    Yields
    ------
    BagMessage
        Ties in log time keep file order, then the order within a file.

    Raises
    ------
    NotABagError, CorruptBagError
    """
    wanted = None if topics is None else tuple(topics)
    from .db3 import is_sqlite3_bag, sqlite3_messages
    if is_sqlite3_bag(bag_dir):       # an older rosbag2's .db3 bag (read with rosbags)
        yield from sqlite3_messages(bag_dir, wanted, start_ns)
        return
    streams = [_file_messages(p, wanted, start_ns) for p in bag_files(bag_dir)]
    merged = heapq.merge(*streams, key=lambda m: m.log_time_ns)
    from .db3 import message_compression
    if message_compression(bag_dir) is None:
        yield from merged
        return
    import zstandard            # rosbag2 --compression-mode message: each message's bytes
    unzip = zstandard.ZstdDecompressor()
    for m in merged:
        try:
            data = unzip.decompress(m.data)
        except ZstdError as exc:
            raise CorruptBagError(Path(bag_dir), f"{m.topic}: a message does not decompress "
                                  f"(compression_mode MESSAGE): {exc}") from None
        yield m._replace(data=data)


_dynamic_cache: dict[tuple[str, str], Any] = {}


def message_class(type_name: str) -> type:
    """The rclpy (rosidl-generated) class of an installed type ``pkg/msg/Type``.

    Raises
    ------
    UnknownTypeError
        The package's Python module is not installed or lacks the type.
    """
    pkg, ns, type_ = split_interface_name(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        if hasattr(module, type_):
            return getattr(module, type_)
        for part, attr in (("_Request", "Request"), ("_Response", "Response"), ("_Event", "Event")):
            if ns == "srv" and type_.endswith(part):   # rosidl: X.Request, X.Response, X.Event
                return getattr(getattr(module, type_[:-len(part)]), attr)
        return getattr(module, type_)
    except (ImportError, AttributeError) as exc:
        raise UnknownTypeError(type_name, f"no installed Python class: {exc}") from None


def deserialize(type_name: str, data: bytes, schema_text: str | None = None) -> Any:
    """Decode CDR bytes of ``type_name``.

    Uses the installed rclpy class when there is one
    (``rclpy.serialization.deserialize_message``).  Otherwise, if
    ``schema_text`` (the ``ros2msg`` schema stored in the bag, see
    ``BagInfo.topics[...].schema_text``) is given, decodes with
    mcap-ros2-support's dynamic decoder; its objects have the same field names.

    Raises
    ------
    UnknownTypeError
        Neither an installed class nor a usable schema.
    CorruptBagError
        The bytes do not decode as the type.
    """
    try:
        cls = message_class(type_name)
    except UnknownTypeError:
        if schema_text is None:
            raise
        return _deserialize_dynamic(type_name, data, schema_text)
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(data, cls)
    except Exception as exc:  # noqa: BLE001 - rclpy raises a bare RuntimeError-like error
        raise CorruptBagError(type_name, f"message does not decode: {exc}") from None


_SERVICE_PART_RE = re.compile(r"\b([A-Za-z][A-Za-z0-9]*)_(Request|Response|Event)\b")


def _camel_service_names(type_name: str, schema_text: str) -> tuple[str, str]:
    pkg, ns, type_ = split_interface_name(type_name)
    if ns != "srv" and not _SERVICE_PART_RE.search(schema_text):
        return type_name, schema_text
    camel = _SERVICE_PART_RE.sub(r"\1\2", type_)
    return f"{pkg}/msg/{camel}", _SERVICE_PART_RE.sub(r"\1\2", schema_text)


def schema_decoder(type_name: str, schema_text: str) -> Callable[[bytes], Any]:
    """A CDR decoder for ``type_name`` from its ``ros2msg`` schema text, through
    mcap-ros2-support's public API (``mcap_ros2.decoder.DecoderFactory.decoder_for``
    with an MCAP ``Schema`` record), as an MCAP reader would build it.

    Raises
    ------
    Exception
        Whatever the schema parser raises for a text it cannot parse, or
        ``McapROS2DecodeError`` when the text does not define ``type_name``.
    """
    from mcap.records import Schema
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=type_name, encoding=SchemaEncoding.ROS2, data=schema_text.encode())
    return DecoderFactory().decoder_for(MessageEncoding.CDR, schema)


def _deserialize_dynamic(type_name: str, data: bytes | None, schema_text: str) -> Any:
    key = (type_name, schema_text)
    decoder = _dynamic_cache.get(key)
    if decoder is None:
        # mcap-ros2-support's parser accepts only CamelCase names: a service's
        # X_Request / X_Response / X_Event become XRequest ... for it (same fields)
        type_name, schema_text = _camel_service_names(type_name, schema_text)
        from mcap_ros2.decoder import McapROS2DecodeError
        try:
            decoder = schema_decoder(type_name, schema_text)
        except McapROS2DecodeError:
            raise UnknownTypeError(type_name, "stored schema does not define the type") from None
        except Exception as exc:  # noqa: BLE001 - parser raises various errors
            raise UnknownTypeError(type_name, f"stored schema does not parse: {exc}") from None
        _dynamic_cache[key] = decoder
    if data is None:
        return None
    try:
        return decoder(data)
    except Exception as exc:  # noqa: BLE001 - CDR reader raises IndexError/struct.error
        raise CorruptBagError(type_name, f"message does not decode: {exc}") from None


def decoder(type_name: str, schema_text: str | None = None) -> Callable[[bytes], Any]:
    """A function ``bytes -> object`` for ``type_name`` (as :func:`deserialize` decodes).

    Raises
    ------
    UnknownTypeError
        Neither an installed class nor a stored schema that parses.
    """
    try:
        cls = message_class(type_name)
    except UnknownTypeError:
        if schema_text is None:
            raise
        _deserialize_dynamic(type_name, None, schema_text)      # builds (or refuses) it
        return lambda data: _deserialize_dynamic(type_name, data, schema_text)
    from rclpy.serialization import deserialize_message

    def decode(data: bytes) -> Any:
        try:
            return deserialize_message(data, cls)
        except Exception as exc:  # noqa: BLE001 - rclpy raises a bare RuntimeError-like error
            raise CorruptBagError(type_name, f"message does not decode: {exc}") from None

    return decode


def decode_messages(bag_dir: str | Path, topics: Iterable[str] | None = None,
                    skipped: dict[str, str] | None = None) -> Iterator[tuple[BagMessage, Any]]:
    """Like :func:`read_messages`, each message paired with its decoded object.

    Installed types decode with rclpy, others from the bag's stored schemas.  A
    topic that cannot be decoded at all (no installed class and a stored schema
    that does not parse) is skipped: its name and the reason go into
    ``skipped`` (when given) and a logged warning, and the other topics are read.
    """
    from .info import info

    schemas = {t.name: t.schema_text for t in info(bag_dir).topics.values()}
    bad = {} if skipped is None else skipped
    decoders: dict[str, Callable[[bytes], Any]] = {}
    for msg in read_messages(bag_dir, topics):
        if msg.topic in bad:
            continue
        decode = decoders.get(msg.topic)
        if decode is None:
            try:
                decode = decoders[msg.topic] = decoder(msg.type, schemas.get(msg.topic))
            except UnknownTypeError as exc:
                bad[msg.topic] = f"{msg.type}: {exc.problem}"
                _log.warning("%s: skipping topic %s: %s", bag_dir, msg.topic, bad[msg.topic])
                continue
        yield msg, decode(msg.data)
