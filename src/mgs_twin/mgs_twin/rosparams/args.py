"""``--ros-args`` on the ``mgs`` command line, parsed as rcl parses them (no ROS imported).

Accepted, after ``--ros-args`` and up to ``--`` or the end:

* ``-p [NODE:]NAME:=VALUE`` / ``--param`` (VALUE read as YAML, as rcl does);
* ``--params-file FILE``;
* ``-r [NODE:]FROM:=TO`` / ``--remap``; ``-r __ns:=/NS`` sets the twin's namespace;
* ``--log-level LEVEL``, ``--enclave E`` are passed through to rclpy.

Anything else after ``--ros-args`` is refused, naming it.  NODE is a
participant (``controller``, ``motor``, ``gearbox``), with or without the
twin's namespace (``/mgs/controller``); a ``-p`` without NODE applies to
every participant that has the parameter (as ``/**`` in a file).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional, Sequence, Tuple

import yaml


class RosArgsError(ValueError):
    """A ``--ros-args`` argument the twin cannot apply (names it)."""


@dataclass
class RosArgs:
    params: List[Tuple[Optional[str], str, Any]] = field(default_factory=list)   # (node or None, name, value)
    params_files: List[Path] = field(default_factory=list)
    remaps: List[Tuple[Optional[str], str, str]] = field(default_factory=list)
    namespace: Optional[str] = None
    passthrough: List[str] = field(default_factory=list)    # --log-level ..., --enclave ...

    @property
    def empty(self) -> bool:
        return not (self.params or self.params_files or self.remaps or self.namespace or self.passthrough)

    def rcl_args(self) -> List[str]:
        """Arguments for ``rclpy.init(args=...)``: the remaps and pass-through options
        (parameters are applied to the models instead)."""
        out: List[str] = []
        for node, a, b in self.remaps:
            out += ["-r", f"{node + ':' if node else ''}{a}:={b}"]
        out += self.passthrough
        return ["mgs", "--ros-args", *out] if out else []


def _split_assign(text: str, what: str) -> Tuple[Optional[str], str, str]:
    if ":=" not in text:
        raise RosArgsError(f"--ros-args {what} {text!r}: expected [NODE:]NAME:=VALUE")
    left, value = text.split(":=", 1)
    node = None
    if ":" in left:
        node, left = left.split(":", 1)
    if not left:
        raise RosArgsError(f"--ros-args {what} {text!r}: empty name")
    return node, left, value


def split_ros_args(argv: Sequence[str]) -> Tuple[List[str], RosArgs]:
    """``argv`` without its ``--ros-args ... [--]`` parts, and those parsed."""
    rest: List[str] = []
    ros = RosArgs()
    i = 0
    argv = list(argv)
    while i < len(argv):
        if argv[i] != "--ros-args":
            rest.append(argv[i])
            i += 1
            continue
        i += 1
        while i < len(argv) and argv[i] != "--":
            a = argv[i]
            if a in ("-p", "--param", "-r", "--remap", "--params-file", "--log-level", "--enclave"):
                if i + 1 >= len(argv) or argv[i + 1] in ("--", "--ros-args"):
                    raise RosArgsError(f"--ros-args {a}: a value is missing")
                v = argv[i + 1]
                i += 2
                if a in ("-p", "--param"):
                    node, name, value = _split_assign(v, a)
                    try:
                        parsed = yaml.safe_load(value)
                    except yaml.YAMLError as exc:
                        raise RosArgsError(f"--ros-args {a} {v!r}: the value is not YAML: {exc}") from None
                    ros.params.append((node, name, parsed))
                elif a in ("-r", "--remap"):
                    node, src, dst = _split_assign(v, a)
                    if src == "__ns":
                        if not dst.startswith("/"):
                            raise RosArgsError(f"--ros-args {a} {v!r}: a namespace is absolute (/name)")
                        ros.namespace = dst
                    elif src == "__node":
                        raise RosArgsError(f"--ros-args {a} {v!r}: the twin's nodes keep their names "
                                           f"(controller, motor, gearbox, ...); remap topics or __ns")
                    else:
                        ros.remaps.append((node, src, dst))
                elif a == "--params-file":
                    p = Path(v)
                    if not p.is_file():
                        raise RosArgsError(f"--ros-args --params-file {v}: no such file")
                    ros.params_files.append(p)
                else:
                    ros.passthrough += [a, v]
                continue
            raise RosArgsError(f"--ros-args: {a!r} is not an argument the twin takes "
                               f"(-p, --param, -r, --remap, --params-file, --log-level, --enclave)")
        if i < len(argv) and argv[i] == "--":
            i += 1
    return rest, ros
