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
import re
import struct
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple

from mcap.exceptions import McapError
from mcap.reader import make_reader

from .errors import CorruptBagError, NotABagError, UnknownTypeError
from .metadata import METADATA_FILENAME, read_metadata_yaml
from .schemas import split_type_name

try:
    from zstandard import ZstdError
except ImportError:  # pragma: no cover - zstandard is pinned in the requirements
    class ZstdError(Exception):
        """Placeholder type when zstandard is absent (never raised)."""

#: Exceptions the mcap library (and its zstd / lz4 decompressors: ZstdError,
#: RuntimeError) raise on truncated or corrupt input; CRC mismatches are ValueErrors.
MCAP_READ_ERRORS = (McapError, struct.error, EOFError, ValueError, KeyError, OSError,
                    UnicodeDecodeError, ZstdError, RuntimeError)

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


def bag_files(bag_dir: str | Path) -> list[Path]:
    """The ``.mcap`` files of a bag folder, in split order.

    Uses ``relative_file_paths`` of ``metadata.yaml`` when it exists and all
    listed files exist; otherwise every ``*.mcap`` in the folder, ordered by
    the ``_<i>`` suffix.

    Raises
    ------
    NotABagError
        The path does not exist, is not a folder, or holds no ``.mcap`` file.
    CorruptBagError
        ``metadata.yaml`` exists but cannot be parsed.
    """
    path = Path(bag_dir)
    if not path.exists():
        raise NotABagError(path, "does not exist")
    if not path.is_dir():
        raise NotABagError(path, "is not a bag folder (a bag is a folder with metadata.yaml "
                           "and .mcap files)")
    if (path / METADATA_FILENAME).exists():
        info = read_metadata_yaml(path)
        listed = [path / p for p in info.get("relative_file_paths") or []]
        if listed and all(p.is_file() for p in listed):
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
        raise CorruptBagError(path, "no readable summary or footer (truncated file, writer "
                              f"killed?); run `mgs bag recover BAG` first ({type(exc).__name__}: {exc})"
                              ) from None
    if summary is None or summary.statistics is None:
        raise CorruptBagError(path, "no summary (writer killed?); run `mgs bag recover BAG` first")
    return summary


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
    """Messages of a bag in log-time order across its split files.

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
    streams = [_file_messages(p, wanted, start_ns) for p in bag_files(bag_dir)]
    yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)


_dynamic_cache: dict[tuple[str, str], Any] = {}


def message_class(type_name: str) -> type:
    """The rclpy (rosidl-generated) class of an installed type ``pkg/msg/Type``.

    Raises
    ------
    UnknownTypeError
        The package's Python module is not installed or lacks the type.
    """
    pkg, type_ = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), type_)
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


def _deserialize_dynamic(type_name: str, data: bytes, schema_text: str) -> Any:
    from mcap_ros2._dynamic import generate_dynamic

    key = (type_name, schema_text)
    decoder = _dynamic_cache.get(key)
    if decoder is None:
        try:
            decoders = generate_dynamic(type_name, schema_text)
        except Exception as exc:  # noqa: BLE001 - parser raises various errors
            raise UnknownTypeError(type_name, f"stored schema does not parse: {exc}") from None
        if type_name not in decoders:
            raise UnknownTypeError(type_name, "stored schema does not define the type")
        decoder = _dynamic_cache[key] = decoders[type_name]
    try:
        return decoder(data)
    except Exception as exc:  # noqa: BLE001 - CDR reader raises IndexError/struct.error
        raise CorruptBagError(type_name, f"message does not decode: {exc}") from None


def decode_messages(bag_dir: str | Path, topics: Iterable[str] | None = None
                    ) -> Iterator[tuple[BagMessage, Any]]:
    """Like :func:`read_messages`, each message paired with its decoded object.

    Installed types decode with rclpy, others from the bag's stored schemas.
    """
    from .info import info

    schemas = {t.name: t.schema_text for t in info(bag_dir).topics.values()}
    for msg in read_messages(bag_dir, topics):
        yield msg, deserialize(msg.type, msg.data, schemas.get(msg.topic))
