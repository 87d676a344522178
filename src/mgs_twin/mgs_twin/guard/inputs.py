"""Reading a user's input files without tracebacks, hangs or silent misreadings.

* :func:`read_text_file`: a folder, a missing or unreadable file, a binary or
  non-UTF-8 file, or one too large for a configuration is refused with an error
  naming the file (not ``IsADirectoryError`` / ``UnicodeDecodeError``).
* :func:`load_yaml`: ``yaml.safe_load`` with two changes.  Numbers such as
  ``1e9`` or ``5E-3`` are floats, as in YAML 1.2 (PyYAML implements YAML 1.1,
  whose float needs a dot: ``1e9`` was the *string* '1e9').  And at most
  :data:`MAX_ALIASES` aliases: an "alias bomb" (``a: &a [1,1]``, ``b: &b [*a,*a]``,
  ... nine levels deep is 10^9 elements) is cheap to load but never finishes
  printing, iterating or dumping.
* :func:`short_repr`: a repr bounded in length and depth (``reprlib``), for every
  value quoted in an error message (building the message of a bomb hung before).
* :func:`domain_id`: a ROS domain id checked against the range ROS 2 allows.
"""
from __future__ import annotations

import os
import re
import reprlib
from pathlib import Path
from typing import Any, Optional, Type

import yaml

#: Aliases (``*name``) one input file may use.
MAX_ALIASES = 100
#: Largest configuration file read [bytes] (the shipped ones are < 2 kB).
MAX_FILE_BYTES = 1_000_000
#: ROS 2 domain ids: 0..232 (the DDS port mapping, 7400 + 250 id + offsets, ends at
#: 65535); on Linux 0..101 keep the ports below the kernel's ephemeral range
#: (ROS 2 documentation, "The ROS_DOMAIN_ID").
DOMAIN_MAX, DOMAIN_LINUX_SAFE_MAX = 232, 101

_repr = reprlib.Repr()
_repr.maxlevel, _repr.maxlist, _repr.maxtuple, _repr.maxdict = 3, 6, 6, 6
_repr.maxstring, _repr.maxother, _repr.maxlong = 60, 60, 40


def short_repr(value: Any, limit: int = 120) -> str:
    """``repr(value)`` bounded to ``limit`` characters and three levels of nesting
    (constant time for any YAML value, shared or self-referencing ones included)."""
    try:
        text = _repr.repr(value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is named by its type
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def looks_like_number(value: Any) -> bool:
    """A string YAML 1.1 left as text that is a number to a reader (``'1e9'``, ``'1_000'``)."""
    if not isinstance(value, str) or len(value) > 40:
        return False
    try:
        float(value.replace("_", ""))
    except ValueError:
        return False
    return True


def number_hint(value: Any) -> str:
    """The extra sentence for an error about ``value``: how to write a number YAML reads."""
    if looks_like_number(value):
        return (f" (the text {value!r}: write numbers without quotes, e.g. 1.0e+9 for 1e9)")
    return ""


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats (``1e9``) and a bound on aliases."""

    def compose_document(self):
        self._mgs_aliases = 0
        return super().compose_document()

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._mgs_aliases = getattr(self, "_mgs_aliases", 0) + 1
            if self._mgs_aliases > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise yaml.composer.ComposerError(
                    None, None, f"more than {MAX_ALIASES} aliases (*name): refused (an alias bomb "
                    f"expands to more data than any configuration needs)", mark)
        return super().compose_node(parent, index)


# YAML 1.2's float (core schema): an exponent without a dot is a float too.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$|^[-+]?\.[0-9_]+[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def load_yaml(text: str, source: str, error: Type[Exception]) -> Any:
    """Parse YAML ``text`` (the file ``source``) as :func:`yaml.safe_load` would,
    with YAML 1.2 floats and at most :data:`MAX_ALIASES` aliases.

    Raises
    ------
    error
        ``"<source>: not valid YAML: ..."`` (syntax, too many aliases, nesting too deep).
    """
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as exc:
        raise error(f"{source}: not valid YAML: {_bounded(exc)}") from None
    except RecursionError:
        raise error(f"{source}: not valid YAML: nested too deeply") from None


def _bounded(exc: Exception, limit: int = 600) -> str:
    text = str(exc)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def read_text_file(path: Path, what: str, error: Type[Exception], shown: Optional[str] = None) -> str:
    """The text of the UTF-8 file ``path`` (a ``what``, e.g. "scenario"), or ``error``
    naming it: missing, a folder, unreadable, larger than :data:`MAX_FILE_BYTES`,
    binary (NUL bytes) or not UTF-8."""
    name = shown or str(path)
    p = Path(path)
    if p.is_dir():
        raise error(f"{what} {name} is a folder, not a YAML file")
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise error(f"{what} {name} is {size} bytes: not a {what} file (at most {MAX_FILE_BYTES})")
        data = p.read_bytes()
    except OSError as exc:
        raise error(f"{what} {name}: cannot read: {exc.strerror or exc}") from None
    if b"\x00" in data:
        raise error(f"{what} {name} is a binary file, not YAML text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {name} is not UTF-8 text (byte {exc.start}: {data[exc.start:exc.start + 1]!r})") from None


def domain_id(text: Any, what: str = "--domain") -> int:
    """A ROS domain id from ``text`` (an option or ``ROS_DOMAIN_ID``); ``ValueError`` naming
    ``what`` when it is not an integer in 0..:data:`DOMAIN_MAX`."""
    try:
        value = int(str(text).strip())
    except ValueError:
        raise ValueError(f"{what} must be a ROS domain id, an integer 0-{DOMAIN_MAX} "
                         f"(0-{DOMAIN_LINUX_SAFE_MAX} on Linux), got {short_repr(text)}") from None
    if not 0 <= value <= DOMAIN_MAX:
        raise ValueError(f"{what} must be a ROS domain id 0-{DOMAIN_MAX} (0-{DOMAIN_LINUX_SAFE_MAX} on "
                         f"Linux: higher ids put DDS's ports into the ephemeral range), got {value}")
    return value


def effective_domain(domain: Optional[int]) -> int:
    """The domain a run joins: ``domain``, else ``$ROS_DOMAIN_ID``, else 0 (checked)."""
    if domain is not None:
        return domain_id(domain)
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return domain_id(env, "ROS_DOMAIN_ID") if env else 0
