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
from typing import Any, Dict, List, Optional, Sequence, Tuple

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


def node_parameters(ros: RosArgs, node: str, known: Dict[str, type], namespace: str = "") -> Dict[str, Any]:
    """The parameters ``--ros-args`` sets for the one node ``node`` of a command (``mgs replay``'s
    player): ``--params-file`` entries for ``/**``, ``node`` or its fully qualified name, then
    ``-p [node:]NAME:=VALUE`` in order; ``known`` maps each parameter it has to its type.

    Raises
    ------
    RosArgsError
        An unknown name or a value of the wrong type, naming it, its source and the node's
        parameters.
    """
    fq = f"{namespace.rstrip('/')}/{node}" if namespace else f"/{node}"
    names = {node, fq, fq.lstrip("/"), "/**", "**"}
    found: List[Tuple[str, str, Any]] = []          # (source, name, value)
    for path in ros.params_files:
        try:
            raw = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise RosArgsError(f"--ros-args --params-file {path}: cannot be read as YAML: {exc}") from None
        if not isinstance(raw, dict):
            raise RosArgsError(f"--ros-args --params-file {path}: an rcl parameter file maps node names "
                               f"to ros__parameters")
        for key, block in raw.items():
            if str(key) not in names:
                continue
            if not isinstance(block, dict) or set(block) != {"ros__parameters"}:
                raise RosArgsError(f"--ros-args --params-file {path}: {key}: expected exactly one key "
                                   f"'ros__parameters'")
            for name, value in (block["ros__parameters"] or {}).items():
                found.append((f"--params-file {path}: {key}", str(name), value))
    for n, name, value in ros.params:
        if n is None or n in names:
            found.append((f"-p {n + ':' if n else ''}{name}", name, value))
        else:
            raise RosArgsError(f"--ros-args -p {n}:{name}: this command has one node, {fq}")
    out: Dict[str, Any] = {}
    for where, name, value in found:
        if name == "use_sim_time":
            continue
        if name not in known:
            raise RosArgsError(f"--ros-args {where}: {fq} has no parameter {name!r}; its parameters: "
                               f"{sorted(known)}")
        want = known[name]
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, want) or isinstance(value, bool) != (want is bool):
            raise RosArgsError(f"--ros-args {where}: {name} is a {want.__name__}, got {value!r}")
        out[name] = value
    return out


def replay_ros_args(ros: RosArgs, node: str = "mgs_player") -> Tuple[Optional[float], List[str], str, List[str]]:
    """What ``mgs replay`` applies of ``--ros-args``: (the player's ``rate`` from ``-p`` or a
    ``--params-file``, or None; topic remaps ``FROM:=TO`` for the player's ``--remap`` (checked
    against the bag and reported as those are); the player node's namespace from ``-r __ns:=``
    ("" if none); the pass-through options for rclpy).

    Raises
    ------
    RosArgsError
        A parameter the player does not have, a value of the wrong type, a remap for another node.
    """
    ns = ros.namespace or ""
    params = node_parameters(ros, node, {"rate": float}, namespace=ns)
    fq = f"{ns.rstrip('/')}/{node}"
    remaps = []
    for n, a, b in ros.remaps:
        if n is not None and n not in (node, fq, fq.lstrip("/")):
            raise RosArgsError(f"--ros-args -r {n}:{a}:={b}: mgs replay has one node, {fq}")
        remaps.append(f"{a}:={b}")
    return params.get("rate"), remaps, ns, list(ros.passthrough)
