"""rosbag2-compatible MCAP bags (ROS 2 Jazzy) without rclpy for writing.

Public API
----------
BagWriter(bag_dir, *, compression="none", flush_interval_s=0.5, ...)
    ``add_topic(name, type_name, qos=None)``, ``write(topic, data,
    log_time_ns, publish_time_ns=None)``, ``write_metadata(name, data)``,
    ``flush()``, ``close() -> BagInfo``, ``counts``.
info(bag_dir) -> BagInfo ; check_metadata(BagInfo) -> list[str] ; format_info(BagInfo) -> str
format_metadata_check(BagInfo) -> str   (what ``mgs bag info`` prints about metadata.yaml)
read_messages(bag_dir, topics=None) -> Iterator[BagMessage]
decode_messages(bag_dir, topics=None) -> Iterator[(BagMessage, object)]
deserialize(type_name, data, schema_text=None) -> object
recover(bag_dir, *, keep_original=True) -> RecoveryReport ; format_recovery(report) -> str
BagLock(bag_dir, purpose) ; lock_holder(bag_dir) -> str | None   (the writer's lock)
Scanner(path): record-level scan of a damaged .mcap (salvage.py)
load_schema(type_name) -> MessageSchema ; QosProfileSpec
Errors: BagError > NotABagError, CorruptBagError, BagWriteError, BagInUseError,
UnknownTypeError, TopicError.
"""
from .errors import (
    BagError,
    BagInUseError,
    BagWriteError,
    CorruptBagError,
    NotABagError,
    TopicError,
    UnknownTypeError,
)
from .info import (
    MGS_METADATA_NAME,
    ROSBAG2_METADATA_NAME,
    BagInfo,
    FileInfo,
    TopicInfo,
    check_metadata,
    format_info,
    format_metadata_check,
    info,
)
from .metadata import QosProfileSpec, read_metadata_yaml
from .reader import BagMessage, bag_files, decode_messages, deserialize, message_class, read_messages
from .lock import BagLock, lock_holder
from .recover import (FileRecovery, RecoveryReport, format_recovery, has_summary,
                      messages_on_disk, recover)
from .salvage import Scanner
from .schemas import MessageSchema, load_schema
from .writer import BagWriter, WriterOptions

__all__ = [
    "BagError", "BagInUseError", "BagLock", "FileRecovery", "Scanner", "format_recovery",
    "lock_holder", "messages_on_disk", "BagInfo", "BagMessage", "BagWriteError", "BagWriter", "CorruptBagError",
    "FileInfo", "MGS_METADATA_NAME", "MessageSchema", "NotABagError", "QosProfileSpec",
    "ROSBAG2_METADATA_NAME", "RecoveryReport", "TopicError", "TopicInfo", "UnknownTypeError",
    "WriterOptions", "bag_files", "check_metadata", "decode_messages", "deserialize",
    "format_info", "format_metadata_check", "has_summary", "info", "load_schema", "message_class", "read_messages",
    "read_metadata_yaml", "recover",
]
