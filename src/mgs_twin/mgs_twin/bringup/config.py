"""The bring-up file of ``mgs up`` and of the ``mgs_twin`` fixture (no ROS imported here).

``ros2 launch`` is not on PyPI; a bring-up file says what to start beside the
twin, in YAML::

    scenario: default                 # shipped name or a scenario file (relative to this file)
    overrides: {duration_s: 2.0, speed_rpm: 1200}   # Scenario.with_overrides keywords
    startup_timeout_s: 20             # wall time for every node to be ready [s]
    nodes:
      - name: pi                      # prefix of its output lines; unique
        command: [python3, examples/sim_time_pi_timer.py]
        replaces: controller          # in the loop in place of this participant (optional)
        node: pi_speed_controller     # its ROS node name (messages; readiness of nodes out of the loop)
        trigger: timer                # or message (OrdinaryNode.trigger)
        params: {crossover: 20.0}     # -> --ros-args -p crossover:=20.0 (use_sim_time:=true is added)
        params_file: params/pi.yaml   # -> --params-file (relative to this file)
        remaps: {/mgs/controller/command: /mgs/controller/command}   # -> -r FROM:=TO
        env: {RCUTILS_COLORIZED_OUTPUT: "0"}
        cwd: .                        # relative to this file (default: the file's folder)

A node without ``replaces`` runs beside the twin (a dashboard, a logger); it
is ready once its ROS node ``node`` is in the graph.  A wrong key, type or
value is refused, naming the file and the field, before anything starts.
"""
from __future__ import annotations

import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import yaml

TOP_KEYS = {"scenario", "overrides", "startup_timeout_s", "nodes"}
NODE_KEYS = {"name", "command", "replaces", "node", "trigger", "params", "params_file", "remaps", "env", "cwd",
             "step_timeout_s"}
PARTICIPANTS = ("controller", "motor", "gearbox")


class BringupError(ValueError):
    """A bring-up file that cannot be run (names the file and the field)."""


@dataclass(frozen=True)
class NodeSpec:
    """One process to start (see the module docstring for the fields)."""

    name: str
    command: Tuple[str, ...]
    replaces: Optional[str] = None
    node: str = ""
    trigger: str = "timer"
    params: Mapping[str, Any] = field(default_factory=dict)
    params_file: Optional[Path] = None
    remaps: Mapping[str, str] = field(default_factory=dict)
    env: Mapping[str, str] = field(default_factory=dict)
    cwd: Optional[Path] = None
    step_timeout_s: float = 2.0

    def argv(self) -> List[str]:
        """The command line with its ROS arguments."""
        ros: List[str] = []
        params = dict(self.params)
        params.setdefault("use_sim_time", True)
        for k, v in params.items():
            ros += ["-p", f"{k}:={_ros_value(v)}"]
        if self.params_file is not None:
            ros += ["--params-file", str(self.params_file)]
        for a, b in self.remaps.items():
            ros += ["-r", f"{a}:={b}"]
        return [*self.command, "--ros-args", *ros] if ros else list(self.command)


@dataclass(frozen=True)
class Bringup:
    path: Path
    scenario: str
    overrides: Mapping[str, Any]
    nodes: Tuple[NodeSpec, ...]
    startup_timeout_s: float = 20.0

    def replace(self) -> Dict[str, Any]:
        """``replace=`` for the harness: an OrdinaryNode per node in the loop."""
        from ..simtime.spec import OrdinaryNode
        return {n.replaces: OrdinaryNode(node=n.node, trigger=n.trigger, step_timeout_s=n.step_timeout_s)
                for n in self.nodes if n.replaces}


def _ros_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_ros_value(x) for x in v) + "]"
    return str(v)


def load_bringup(path) -> Bringup:
    """Read and check a bring-up file; :class:`BringupError` names the file and the field."""
    path = Path(path)
    where = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise BringupError(f"{where}: no such bring-up file") from None
    except yaml.YAMLError as exc:
        raise BringupError(f"{where}: not YAML: {exc}") from None
    if not isinstance(data, dict):
        raise BringupError(f"{where}: expected a mapping with keys {sorted(TOP_KEYS)}")
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise BringupError(f"{where}: unknown key(s) {unknown}; known: {sorted(TOP_KEYS)}")
    base = path.resolve().parent
    scenario = data.get("scenario", "default")
    if not isinstance(scenario, str):
        raise BringupError(f"{where}: field 'scenario' must be a name or a path, got {scenario!r}")
    if Path(scenario).suffix:
        scenario = str((base / scenario).resolve())
    overrides = data.get("overrides") or {}
    if not isinstance(overrides, dict):
        raise BringupError(f"{where}: field 'overrides' must be a mapping, got {overrides!r}")
    timeout = data.get("startup_timeout_s", 20.0)
    if not (isinstance(timeout, (int, float)) and not isinstance(timeout, bool) and timeout > 0
            and math.isfinite(timeout)):
        raise BringupError(f"{where}: field 'startup_timeout_s' must be a number > 0 [s], got {timeout!r}")
    raw = data.get("nodes") or []
    if not isinstance(raw, list):
        raise BringupError(f"{where}: field 'nodes' must be a list, got {type(raw).__name__}")
    nodes: List[NodeSpec] = []
    for i, n in enumerate(raw):
        f = f"{where}: nodes[{i}]"
        if not isinstance(n, dict):
            raise BringupError(f"{f}: expected a mapping, got {n!r}")
        unknown = sorted(set(n) - NODE_KEYS)
        if unknown:
            raise BringupError(f"{f}: unknown key(s) {unknown}; known: {sorted(NODE_KEYS)}")
        name = n.get("name")
        if not isinstance(name, str) or not name:
            raise BringupError(f"{f}: field 'name' must be a non-empty string, got {name!r}")
        f = f"{where}: node {name!r}"
        if any(x.name == name for x in nodes):
            raise BringupError(f"{f}: the name is used twice")
        cmd = n.get("command")
        if isinstance(cmd, str):
            cmd = shlex.split(cmd)
        if not (isinstance(cmd, list) and cmd and all(isinstance(c, (str, int, float)) for c in cmd)):
            raise BringupError(f"{f}: field 'command' must be a command line (a list or a string), got {cmd!r}")
        rep = n.get("replaces")
        if rep is not None and rep not in PARTICIPANTS:
            raise BringupError(f"{f}: field 'replaces' must be one of {list(PARTICIPANTS)}, got {rep!r}")
        if rep is not None and any(x.replaces == rep for x in nodes):
            raise BringupError(f"{f}: participant {rep!r} is replaced twice")
        trigger = n.get("trigger", "timer")
        if trigger not in ("timer", "message"):
            raise BringupError(f"{f}: field 'trigger' must be timer or message, got {trigger!r}")
        node = n.get("node", "")
        if not isinstance(node, str):
            raise BringupError(f"{f}: field 'node' must be a ROS node name, got {node!r}")
        if rep is None and not node:
            raise BringupError(f"{f}: a node out of the loop needs field 'node' (its ROS node name) to know "
                               f"when it is ready")
        for key in ("params", "remaps", "env"):
            v = n.get(key) or {}
            if not isinstance(v, dict):
                raise BringupError(f"{f}: field {key!r} must be a mapping, got {v!r}")
        env = {str(k): str(v) for k, v in (n.get("env") or {}).items()}
        remaps = {str(k): str(v) for k, v in (n.get("remaps") or {}).items()}
        pf = n.get("params_file")
        if pf is not None:
            pf = (base / str(pf)).resolve()
            if not pf.is_file():
                raise BringupError(f"{f}: field 'params_file': no such file {pf}")
        cwd = (base / str(n.get("cwd", "."))).resolve()
        if not cwd.is_dir():
            raise BringupError(f"{f}: field 'cwd': no such folder {cwd}")
        st = n.get("step_timeout_s", 2.0)
        if not (isinstance(st, (int, float)) and not isinstance(st, bool) and st > 0):
            raise BringupError(f"{f}: field 'step_timeout_s' must be a number > 0 [s], got {st!r}")
        nodes.append(NodeSpec(name=name, command=tuple(str(c) for c in cmd), replaces=rep, node=node,
                              trigger=trigger, params=dict(n.get("params") or {}), params_file=pf,
                              remaps=remaps, env=env, cwd=cwd, step_timeout_s=float(st)))
    return Bringup(path=path, scenario=scenario, overrides=dict(overrides), nodes=tuple(nodes),
                   startup_timeout_s=float(timeout))
