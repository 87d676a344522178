"""Message definitions (``ros2msg`` schema text) and type hashes of installed types.

A ROS 2 interface package installs ``<prefix>/share/<pkg>/msg/<Type>.msg``
(the definition) and ``<Type>.json`` (its type description, whose
``type_hashes`` list holds the ``RIHS01_...`` hash, REP 2011).  The prefix is
found with ``ament_index_python`` (``AMENT_PREFIX_PATH``), falling back to
``sys.prefix`` (the venv, where the PyPI wheels install).

The full schema text follows rosbag2 Jazzy
(``rosbag2_cpp/message_definitions/local_message_definition_source.cpp``,
``get_full_text``; format in ``rosbag2/docs/message_definition_encoding.md``):
the root type's ``.msg`` text verbatim, then for each dependency, depth first,
each level's dependencies in sorted order and each type only once::

    "\\n" + "=" * 80 + "\\n" + "MSG: pkg/Type\\n" + <pkg/msg/Type.msg text>

Dependencies are the non-primitive field types of the ``.msg``; a type named
without a package is in the same package (``Header`` outside std_msgs means
``std_msgs/Header``, as rosidl resolves it).
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from .errors import UnknownTypeError

#: Line that separates the definitions in ``ros2msg`` schema text (rosbag2).
DELIMITER = "=" * 80

#: Field types that are not messages (rosidl primitive types; ``time`` and
#: ``duration`` are ROS 1 only and not accepted).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
    "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring",
})

_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE_NAME_RE = re.compile(rf"^({_NAME})/(?:(msg|srv|action)/)?({_NAME})$")
#: The message types rosidl generates for a service ``pkg/srv/X``: the request,
#: the response and (Iron and later) the service event ``X_Event`` that service
#: introspection publishes on ``<service>/_service_event`` (rosbag2 records them).
_SERVICE_PARTS = ("_Request", "_Response", "_Event")
_ARRAY_SUFFIX_RE = re.compile(r"\[[^\]]*\]$")
_STRING_BOUND_RE = re.compile(r"^(w?string)<=\d+$")


@dataclass(frozen=True)
class MessageSchema:
    """The definition of one message type as stored in a bag.

    Attributes
    ----------
    type_name : str
        ``pkg/msg/Type``.
    text : str
        ``ros2msg`` schema text: the ``.msg`` plus all dependencies.
    type_hash : str
        ``RIHS01_<64 hex>`` from the type's ``.json`` ("" if the package has none).
    """

    type_name: str
    text: str
    type_hash: str


def split_type_name(type_name: str) -> tuple[str, str]:
    """Split ``pkg/msg/Type`` (or ``pkg/Type``, ``pkg/srv/Type``) into ``(pkg, Type)``.

    Raises
    ------
    UnknownTypeError
        If the name has none of these forms.
    """
    return split_interface_name(type_name)[::2]


def split_interface_name(type_name: str) -> tuple[str, str, str]:
    """Split ``pkg/msg/Type``, ``pkg/srv/X_Event``, ``pkg/Type`` into ``(pkg, ns, Type)``
    (``ns`` is "msg" when the name has none).

    Raises
    ------
    UnknownTypeError
        If the name has none of these forms.
    """
    match = _TYPE_NAME_RE.match(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise UnknownTypeError(str(type_name), "type name must look like 'pkg/msg/Type' "
                               "(or 'pkg/srv/Type_Event' for a service event)")
    return match.group(1), match.group(2) or "msg", match.group(3)


def share_directories(package: str) -> list[Path]:
    """Candidate ``share/<package>`` folders, in search order.

    ``ament_index_python.get_package_share_directory`` first (uses
    ``AMENT_PREFIX_PATH``), then every ``AMENT_PREFIX_PATH`` entry, then
    ``sys.prefix``.
    """
    found: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory

        found.append(Path(get_package_share_directory(package)))
    except Exception:  # noqa: BLE001 - unset AMENT_PREFIX_PATH or unknown package
        pass
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        candidate = Path(prefix) / "share" / package
        if candidate not in found:
            found.append(candidate)
    return found


def _definition_file(package: str, type_: str, suffix: str, ns: str = "msg") -> Path | None:
    for share in share_directories(package):
        path = share / ns / f"{type_}{suffix}"
        if path.is_file():
            return path
    return None


def _service_part(type_: str) -> tuple[str, str] | None:
    """``("X", "_Event")`` for ``X_Event`` (likewise ``_Request``, ``_Response``)."""
    for part in _SERVICE_PARTS:
        if type_.endswith(part) and len(type_) > len(part):
            return type_[:-len(part)], part
    return None


def _service_text(package: str, type_: str) -> str | None:
    """The ``.msg``-form text of a service's request, response or event type, from the
    installed ``srv/<X>.srv`` (None when there is none).  The event is rosidl's
    ``service_msgs/ServiceEventInfo info``, ``X_Request[<=1] request``,
    ``X_Response[<=1] response`` (rosidl_adapter, service introspection, REP 2012)."""
    split = _service_part(type_)
    if split is None:
        return None
    base, part = split
    path = _definition_file(package, base, ".srv", "srv")
    if path is None:
        return None
    text = path.read_text(encoding="utf-8")
    request, sep, response = text.partition("\n---")
    if not sep and text.startswith("---"):
        request, response = "", text[3:]
    if part == "_Request":
        return request.rstrip("\n") + ("\n" if request.strip() else "")
    if part == "_Response":
        return response.lstrip("\n")
    return (f"service_msgs/ServiceEventInfo info\n{base}_Request[<=1] request\n"
            f"{base}_Response[<=1] response\n")


def parse_dependencies(msg_text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, as sorted unique ``pkg/Type``.

    Handles comments (``#``), constants (``int32 X=1``), default values,
    arrays (``T[]``, ``T[N]``, ``T[<=N]``) and bounded strings (``string<=N``).

    Parameters
    ----------
    msg_text : str
        The ``.msg`` file's text.
    package : str
        The package the ``.msg`` belongs to (resolves types named without one).
    """
    deps: set[str] = set()
    for raw in msg_text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        field_type = _ARRAY_SUFFIX_RE.sub("", field_type)
        if field_type in PRIMITIVE_TYPES or _STRING_BOUND_RE.match(field_type):
            continue
        if "/" in field_type:
            pkg, type_ = split_type_name(field_type)
        elif field_type == "Header" and package != "std_msgs":
            pkg, type_ = "std_msgs", "Header"
        else:
            pkg, type_ = package, field_type
        deps.add(f"{pkg}/{type_}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def _msg_text(package: str, type_: str) -> str:
    path = _definition_file(package, type_, ".msg")
    if path is None:
        text = _service_text(package, type_)
        if text is not None:
            return text
        searched = ", ".join(str(d / "msg") for d in share_directories(package))
        raise UnknownTypeError(
            f"{package}/msg/{type_}", f"no {type_}.msg found (searched {searched})"
        )
    return path.read_text(encoding="utf-8")


def _type_hash(package: str, type_: str, ns: str = "msg") -> str:
    path = _definition_file(package, type_, ".json", ns)
    if path is None and ns == "srv" and _service_part(type_) is not None:
        path = _definition_file(package, _service_part(type_)[0], ".json", "srv")
    if path is None:
        return ""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UnknownTypeError(path, f"type description unreadable: {exc}") from None
    wanted = f"{package}/{ns}/{type_}"
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


def full_text(type_name: str, max_depth: int = 50) -> str:
    """The ``ros2msg`` schema text of ``type_name`` (module docstring).

    Raises
    ------
    UnknownTypeError
        If the type or one of its dependencies has no installed ``.msg``, or
        the dependencies nest deeper than ``max_depth`` (a cycle).
    """
    root_pkg, root_ns, root_type = split_interface_name(type_name)
    if root_ns == "srv" and _service_part(root_type) is None:
        raise UnknownTypeError(type_name, "a service is not a message type; its request, "
                               "response and event are (pkg/srv/X_Request, _Response, _Event)")
    seen: set[str] = set()

    def append(pkg: str, type_: str, depth: int) -> str:
        if depth <= 0:
            raise UnknownTypeError(type_name, f"dependencies nest deeper than {max_depth}")
        text = _msg_text(pkg, type_)
        out = [text]
        for dep in parse_dependencies(text, pkg):
            if dep in seen:
                continue
            seen.add(dep)
            dep_pkg, dep_type = dep.split("/")
            out.append(f"\n{DELIMITER}\nMSG: {dep}\n")
            out.append(append(dep_pkg, dep_type, depth - 1))
        return "".join(out)

    return append(root_pkg, root_type, max_depth)


@functools.lru_cache(maxsize=None)
def load_schema(type_name: str) -> MessageSchema:
    """Schema text and type hash of an installed message type ``pkg/msg/Type``, or of a
    service's ``pkg/srv/X_Request``, ``_Response`` or ``_Event`` (from ``X.srv``)."""
    pkg, ns, type_ = split_interface_name(type_name)
    canonical = f"{pkg}/{'srv' if ns == 'srv' else 'msg'}/{type_}"
    return MessageSchema(canonical, full_text(canonical), _type_hash(pkg, type_, ns))
