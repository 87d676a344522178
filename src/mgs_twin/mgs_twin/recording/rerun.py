"""``mgs rerun BAG``: run a bag's stored scenario again and compare with the recording.

A twin bag stores, as the MCAP metadata record ``mgs_twin``, the scenario
text (``scenario``), where it came from (``scenario_source``), the physics
(``physics``), the model parameters the run was given (``parameter_overrides``:
participant -> overrides, from ``--params`` or ``--ros-args -p``) and the
software version (``software_version``).  The re-run applies the stored
overrides (and says so) and uses the batch runner (:func:`mgs_twin.lockstep.schedule.run_batch`: no ROS, the same
models, cores and Jacobi schedule as the ROS run, DESIGN.md "Time and the
lock-step protocol"), encodes every per-step output with the same codec the
participants publish with (``conversions.PORTS[port].encode``) and compares
the bytes with the bag's, message by message in stamp order.

Result: ``identical`` (every per-step message equal byte for byte, same
counts), or, per topic, the number of differing messages, the first
differing stamp and, per field, the largest absolute and relative
difference (relative to the largest magnitude of the recorded field).  With
the same software a run is deterministic, so any difference means the
software (or the machine's floating point) changed: the stored and current
software versions are reported side by side.

A recorded bag that ends early or has gaps (a recovered bag of a killed run,
or one whose damaged chunks recover skipped) is compared over the steps it
holds, matched by stamp; the missing messages are reported, not counted as
differences.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from mgs_twin.bag import NotABagError, info, load_schema, read_messages
from mgs_twin.wire.conversions import PORTS, type_name
from mgs_twin.scenario import ScenarioError, parse_scenario

#: Ports recorded once per exchange step (plus the initial output at t = 0).
STEP_PORTS = ("command", "drive", "drivetrain", "vibration")


@dataclass
class FieldDiff:
    """Largest difference of one field over a topic: absolute [field unit], relative [-]."""

    name: str
    max_abs: float = 0.0
    max_rel: float = 0.0
    first_stamp_ns: Optional[int] = None
    only_in: str = ""          # "recording" / "re-run": the field exists on one side only


@dataclass
class TopicDiff:
    """Comparison of one per-step topic."""

    topic: str
    port: str
    recorded: int
    rerun: int
    compared: int
    differing: int = 0
    first_stamp_ns: Optional[int] = None
    fields: Dict[str, FieldDiff] = field(default_factory=dict)
    stamp_mismatch: Optional[str] = None

    @property
    def identical(self) -> bool:
        return self.differing == 0 and self.stamp_mismatch is None and self.recorded == self.rerun


@dataclass
class RerunReport:
    """What ``mgs rerun`` found."""

    bag: Path
    scenario_name: str
    stored_version: str
    current_version: str
    topics: Dict[str, TopicDiff]
    steps: int
    wall_s: float = 0.0
    #: the stored parameter overrides the re-run applied (participant -> overrides)
    parameters: Dict[str, Dict[str, Any]] = field(default_factory=dict)

    @property
    def identical(self) -> bool:
        return all(t.identical for t in self.topics.values())

    @property
    def agrees(self) -> bool:
        """No differing message over what both hold (a recovered bag with gaps agrees)."""
        return all(t.differing == 0 and t.stamp_mismatch is None for t in self.topics.values())

    @property
    def same_software(self) -> bool:
        return self.stored_version == self.current_version


def _flatten(obj: Any, prefix: str = "") -> Dict[str, Any]:
    """Field name (dotted for nested messages) -> value, of a decoded message."""
    out: Dict[str, Any] = {}
    names = [n for n in dir(obj) if not n.startswith("_")]
    for n in names:
        v = getattr(obj, n)
        key = prefix + n
        if callable(v):
            continue
        if hasattr(v, "_type") or (hasattr(v, "__slots__") and not isinstance(v, (list, tuple, str))):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


class _Decoders:
    """Decoders from ``ros2msg`` schema text (mcap-ros2-support's dynamic decoder),
    so a recorded message is read with the schema it was recorded with even when
    the installed definition has changed since."""

    def __init__(self) -> None:
        self._cache: Dict[Tuple[str, str], Any] = {}

    def decode(self, type_name: str, schema_text: str, data: bytes) -> Dict[str, Any]:
        from mgs_twin.bag.reader import schema_decoder

        key = (type_name, schema_text)
        if key not in self._cache:
            self._cache[key] = schema_decoder(type_name, schema_text)
        return _flatten(self._cache[key](data))


def _mark(fd: FieldDiff, stamp: int, value: float) -> None:
    if value > 0:
        fd.first_stamp_ns = stamp if fd.first_stamp_ns is None else fd.first_stamp_ns
        fd.max_abs = max(fd.max_abs, value)


def _compare_values(a: Dict[str, Any], b: Dict[str, Any], stamp: int, diffs: Dict[str, FieldDiff],
                    scale: Dict[str, float]) -> None:
    """Fold the field differences of one recorded (``a``) / re-run (``b``) message pair
    into ``diffs``; ``scale`` collects the largest recorded magnitude per field."""
    for name in sorted(set(a) | set(b)):
        fd = diffs.setdefault(name, FieldDiff(name))
        if name not in a or name not in b:
            fd.only_in = "re-run" if name not in a else "recording"
            _mark(fd, stamp, math.inf)
            continue
        x, y = a[name], b[name]
        if isinstance(x, (str, bytes)) or (isinstance(x, (list, tuple)) and x and isinstance(x[0], str)):
            _mark(fd, stamp, 0.0 if x == y else math.inf)   # a difference of kind, not size
            continue
        try:
            xa = np.asarray(x, dtype=np.float64)
            ya = np.asarray(y, dtype=np.float64)
        except (TypeError, ValueError):
            _mark(fd, stamp, 0.0 if x == y else math.inf)
            continue
        if xa.shape != ya.shape:
            _mark(fd, stamp, math.inf)
            continue
        if xa.size == 0:
            continue
        finite = np.abs(xa[np.isfinite(xa)])
        if finite.size:
            scale[name] = max(scale.get(name, 0.0), float(np.max(finite)))
        with np.errstate(invalid="ignore"):
            d = np.abs(xa - ya)
        d = np.where(np.isnan(xa) & np.isnan(ya), 0.0, d)
        d = np.where(np.isnan(d), math.inf, d)
        _mark(fd, stamp, float(np.max(d)))


def _bag_topic_of(bag_topics: Dict[str, Any], port: str) -> Optional[str]:
    spec = PORTS[port]
    want = type_name(spec.msg_type)
    for name, t in bag_topics.items():
        if name.endswith("/" + spec.topic) and t.type == want:
            return name
    return None


def stored_overrides(meta: Dict[str, str], bag_dir: Path) -> Dict[str, Dict[str, Any]]:
    """The model parameter overrides a twin bag was recorded with (``parameter_overrides``
    of its ``mgs_twin`` metadata: YAML, participant -> {name: value}); {} when none.

    Raises ValueError naming the bag and the field when the stored text is not such a
    mapping (the values themselves are checked by the models, as for ``mgs run``)."""
    import yaml

    text = meta.get("parameter_overrides", "") or ""
    try:
        raw = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as exc:
        raise ValueError(f"{bag_dir}: the stored parameter_overrides do not parse: {exc}") from None
    raw = raw or {}
    if not isinstance(raw, dict) or not all(isinstance(v, dict) for v in raw.values()):
        raise ValueError(f"{bag_dir}: the stored parameter_overrides are not a mapping of participant to "
                         f"parameters: {text[:200]!r}")
    return {str(k): dict(v) for k, v in raw.items() if v}


def _flat_overrides(parameters: Dict[str, Dict[str, Any]]) -> str:
    """``participant.name=value, ...`` (nested fields dotted), for the output."""
    def walk(prefix: str, d: Dict[str, Any]):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from walk(f"{prefix}{k}.", v)
            else:
                yield f"{prefix}{k}={v!r}"
    return ", ".join(walk("", parameters))


def rerun_bag(bag_dir, *, log=print) -> RerunReport:
    """Re-run the scenario stored in ``bag_dir`` in the batch runner and compare.

    Raises
    ------
    NotABagError, CorruptBagError
        Not a readable bag (names the file).
    ValueError
        The bag holds no ``mgs_twin`` metadata (not a twin bag) or its stored
        scenario does not parse (names the bag).
    """
    import time

    from mgs_twin.api import software_version
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import run_batch

    bag_dir = Path(bag_dir)
    bi = info(bag_dir)
    meta = bi.mgs_twin
    if not meta or "scenario" not in meta:
        raise ValueError(f"{bag_dir}: no stored scenario (MCAP metadata 'mgs_twin' with "
                         f"'scenario'); not a bag recorded by the twin, cannot re-run it")
    try:
        scenario = parse_scenario(meta["scenario"], source=f"{bag_dir.name}: stored scenario")
    except ScenarioError as exc:
        raise ValueError(f"{bag_dir}: the stored scenario does not parse: {exc}") from None
    replaced = meta.get("replaced_by") or meta.get("replaced_participants")
    if replaced:
        raise ValueError(f"{bag_dir}: recorded with participants replaced ({replaced.replace(';', '; ')}); "
                         f"the batch runner has only the twin's own models and cannot reproduce this run: "
                         f"re-run the test that recorded it")
    physics = meta.get("physics", "full")
    parameters = stored_overrides(meta, bag_dir)
    topics = {p: _bag_topic_of(bi.topics, p) for p in STEP_PORTS}
    topics = {p: t for p, t in topics.items() if t is not None}
    if not topics:
        raise ValueError(f"{bag_dir}: none of the per-step topics "
                         f"{[PORTS[p].topic for p in STEP_PORTS]} is in the bag")
    # the recording, per port, as (stamp, bytes) in log-time order
    recorded: Dict[str, List[Tuple[int, bytes]]] = {p: [] for p in topics}
    by_topic = {t: p for p, t in topics.items()}
    for msg in read_messages(bag_dir, topics=list(by_topic)):
        recorded[by_topic[msg.topic]].append((msg.log_time_ns, bytes(msg.data)))
    log(f"re-running {scenario.name!r} ({scenario.n_steps} steps of {scenario.step_ns / 1000:g} us, "
        f"physics {physics}) in the batch runner"
        + (f", with the stored parameter overrides {_flat_overrides(parameters)}" if parameters else ""))
    t0 = time.monotonic()
    rerun: Dict[str, List[Tuple[int, bytes]]] = {p: [] for p in topics}

    def sink(port: str, stamp: int, value: Any) -> None:
        if port in rerun:
            rerun[port].append((stamp, PORTS[port].encode(value, stamp)))

    models = build_models(("controller", "motor", "gearbox"), scenario, physics, parameters)
    res = run_batch(models, scenario, sink=sink, keep=())
    wall = time.monotonic() - t0
    out: Dict[str, TopicDiff] = {}
    decoders = _Decoders()
    for port, topic in topics.items():
        rec, new = recorded[port], rerun[port]
        type_name = bi.topics[topic].type
        stored_schema = bi.topics[topic].schema_text
        current_schema = load_schema(type_name).text
        # matched by stamp (one message per port and step): a recovered bag's gaps (a
        # damaged chunk skipped) and its missing tail are missing, not different
        by_stamp = dict(new)
        td = TopicDiff(topic, port, recorded=len(rec), rerun=len(new), compared=0)
        scale: Dict[str, float] = {}
        for i, (ts, a) in enumerate(rec):
            b = by_stamp.get(ts)
            if b is None:
                td.stamp_mismatch = (f"message {i}: recorded stamp {ts} ns, which the re-run "
                                     "does not have (an extra message)")
                td.first_stamp_ns = ts if td.first_stamp_ns is None else td.first_stamp_ns
                break
            td.compared += 1
            if a == b:
                continue
            td.differing += 1
            td.first_stamp_ns = ts if td.first_stamp_ns is None else td.first_stamp_ns
            _compare_values(decoders.decode(type_name, stored_schema, a),
                            decoders.decode(type_name, current_schema, b), ts, td.fields, scale)
        for name, fd in td.fields.items():
            s = scale.get(name, 0.0)
            fd.max_rel = fd.max_abs / s if s > 0 and math.isfinite(fd.max_abs) else (
                0.0 if fd.max_abs == 0 else math.inf)
        td.fields = {k: v for k, v in td.fields.items() if v.max_abs > 0}
        out[topic] = td
    return RerunReport(bag=bag_dir, scenario_name=scenario.name,
                       stored_version=meta.get("software_version", "unknown"),
                       current_version=software_version(), topics=out, steps=res.steps, wall_s=wall,
                       parameters=parameters)


def format_rerun(rep: RerunReport) -> str:
    """Lines for a person."""
    lines = [f"software: recorded with {rep.stored_version}, re-run with {rep.current_version}"
             f"{' (same)' if rep.same_software else ' (DIFFERENT)'}",
             f"re-ran {rep.steps} steps in {rep.wall_s:.2f} s wall (batch runner)",
             "parameters: the stored overrides applied: " + _flat_overrides(rep.parameters)
             if rep.parameters else "parameters: the models' defaults (no overrides stored)"]
    for td in rep.topics.values():
        head = f"  {td.topic}: "
        tail = ""
        if td.recorded < td.rerun:
            tail = (f" (bag ends early or has gaps: {td.recorded} of {td.rerun} messages "
                    "recorded)")
        elif td.recorded > td.rerun:
            tail = f" (bag holds {td.recorded - td.rerun} more messages than the re-run)"
        if td.stamp_mismatch:
            lines.append(head + f"stamps differ: {td.stamp_mismatch}" + tail)
        elif td.differing == 0:
            lines.append(head + f"identical over {td.compared} messages" + tail)
        else:
            lines.append(head + f"{td.differing} of {td.compared} messages differ, first at "
                         f"t = {td.first_stamp_ns * 1e-9:.6f} s" + tail)
            for fd in td.fields.values():
                if fd.only_in:
                    lines.append(f"      {fd.name:18s} only in the {fd.only_in} (message definition changed)")
                    continue
                lines.append(f"      {fd.name:18s} max |diff| {fd.max_abs:.3e}  max rel {fd.max_rel:.3e}  "
                             f"first at t = {fd.first_stamp_ns * 1e-9:.6f} s")
    complete = all(t.recorded == t.rerun for t in rep.topics.values())
    if rep.identical:
        lines.append("result: IDENTICAL (every per-step message equal byte for byte)")
    elif complete or any(t.differing or t.stamp_mismatch for t in rep.topics.values()):
        lines.append("result: DIFFERENT" + ("" if not rep.same_software else
                                            " with the same software version: not deterministic?"))
    else:
        lines.append("result: identical over the messages recorded; the bag ends early or has "
                     "gaps")
    return "\n".join(lines)


__all__ = ["FieldDiff", "RerunReport", "STEP_PORTS", "TopicDiff", "format_rerun", "rerun_bag",
           "stored_overrides", "NotABagError"]
