"""Rig configuration: which topics a test rig's drivers publish, their types and units.

A YAML file (``ros2_ws/rigs/<name>.yaml``; the default ``emulator.yaml`` is
what ``mgs rig-emulator`` publishes) names, for each measured signal, the
topic, the message type and the unit; ``load_rig_config`` validates it once
into a :class:`RigConfig` (errors name the file, the signal and the key)::

    name: emulator
    signals:
      shaft:        {topic: /rig/encoder, type: sensor_msgs/msg/JointState,
                     pinion_joint: pinion, gear_joint: gear, angle_unit: rad, unit: rad/s}
      speed_ref:    {topic: /rig/speed_ref, type: std_msgs/msg/Float64, unit: rpm}
      brake_torque: {topic: /rig/brake, type: geometry_msgs/msg/WrenchStamped, axis: z, unit: N*m}
      vibration:    {topic: /rig/accel, type: mgs_interfaces/msg/VibrationFrame,
                     channel: bearing1_y_acc, unit: m/s^2}
      currents:     {topic: /rig/currents, type: mgs_interfaces/msg/DriveFrame, unit: A}

Signals and the types accepted for each:

=============  =====================================================  ==============================
signal         types                                                  units
=============  =====================================================  ==============================
shaft          sensor_msgs/msg/JointState (position + velocity),      speed: rad/s, rpm, Hz (rev/s);
               std_msgs/msg/Float64 (speed only: angle integrated)    angle: rad, deg, rev
speed_ref      std_msgs/msg/Float64 (optional; else measured speed)   rad/s, rpm, Hz
brake_torque   geometry_msgs/msg/WrenchStamped (torque.<axis>),       N*m, N*mm, mN*m
               std_msgs/msg/Float64
vibration      mgs_interfaces/msg/VibrationFrame (one channel),       m/s^2, g, mm/s^2
               sensor_msgs/msg/Imu (linear_acceleration.<axis>,
               one sample a message at ``sample_rate`` [Hz])
currents       mgs_interfaces/msg/DriveFrame (i_a, i_b, i_c, i_q)     A, mA
=============  =====================================================  ==============================

Unstamped types (std_msgs/Float64) are stamped with their receive time on
the rig's clock (receive wall time + the estimated clock offset,
:mod:`mgs_twin.live`).  ``shaft`` and ``brake_torque`` are required (the
operating point the twin follows); ``vibration`` and ``currents`` are what
the monitor diagnoses (at least one).  ``limits`` bound the values the twin
accepts from the rig (a value outside is counted and rejected, never
followed); ``stale_after_s`` is how long a signal may be silent before it
is reported STALE.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple

from .guard.inputs import load_yaml, number_hint, read_text_file, short_repr
from .scenario import MAX_BRAKE_NM, RATED_SPEED_RPM

TWO_PI = 2.0 * math.pi
G0 = 9.80665  # standard gravity [m/s^2] (CGPM 1901)

#: unit -> factor to SI, per quantity.
UNITS: Dict[str, Dict[str, float]] = {
    "speed": {"rad/s": 1.0, "rpm": TWO_PI / 60.0, "Hz": TWO_PI, "rev/s": TWO_PI},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0, "rev": TWO_PI},
    "torque": {"N*m": 1.0, "Nm": 1.0, "N*mm": 1e-3, "mN*m": 1e-3},
    "acceleration": {"m/s^2": 1.0, "m/s2": 1.0, "g": G0, "mm/s^2": 1e-3},
    "current": {"A": 1.0, "mA": 1e-3},
}

#: signal -> (quantity, accepted types, required)
SIGNALS: Dict[str, Tuple[str, Tuple[str, ...], bool]] = {
    "shaft": ("speed", ("sensor_msgs/msg/JointState", "std_msgs/msg/Float64"), True),
    "speed_ref": ("speed", ("std_msgs/msg/Float64",), False),
    "brake_torque": ("torque", ("geometry_msgs/msg/WrenchStamped", "std_msgs/msg/Float64"), True),
    "vibration": ("acceleration", ("mgs_interfaces/msg/VibrationFrame", "sensor_msgs/msg/Imu"), False),
    "currents": ("current", ("mgs_interfaces/msg/DriveFrame",), False),
}

_SIGNAL_KEYS = {"topic", "type", "unit", "angle_unit", "pinion_joint", "gear_joint", "axis", "channel",
                "sample_rate", "frame_samples"}
_TOP_KEYS = {"name", "description", "signals", "limits", "stale_after_s", "namespace"}
_LIMIT_KEYS = {"max_speed_rpm", "max_torque_nm", "max_acceleration", "max_current"}


class RigConfigError(ValueError):
    """A rig configuration that cannot be used (the message names file, signal and key)."""


@dataclass(frozen=True)
class SignalConfig:
    """One measured signal: topic, ROS type, unit and its factor to SI."""

    signal: str
    topic: str
    type: str
    unit: str
    scale: float                     # value [unit] * scale = SI value
    angle_unit: str = "rad"
    angle_scale: float = 1.0
    pinion_joint: str = "pinion"
    gear_joint: str = ""
    axis: str = "z"
    channel: str = "bearing1_y_acc"
    sample_rate: float = 0.0         # [Hz] Imu only
    frame_samples: int = 200         # Imu samples gathered into one monitor frame

    @property
    def stamped(self) -> bool:
        return self.type != "std_msgs/msg/Float64"


@dataclass(frozen=True)
class RigLimits:
    """Values the twin accepts from the rig (SI after conversion)."""

    max_speed: float = 2.0 * RATED_SPEED_RPM * TWO_PI / 60.0   # [rad/s]: twice the rating
    max_torque: float = 2.0 * MAX_BRAKE_NM                     # [N*m]: twice the brake range
    max_acceleration: float = 5000.0                           # [m/s^2]: ~500 g, an IEPE range
    max_current: float = 100.0                                 # [A]


@dataclass(frozen=True)
class RigConfig:
    name: str
    signals: Mapping[str, SignalConfig]
    limits: RigLimits = field(default_factory=RigLimits)
    stale_after_s: float = 0.5
    description: str = ""
    source: str = "<string>"
    text: str = ""

    def get(self, signal: str) -> Optional[SignalConfig]:
        return self.signals.get(signal)


def rigs_dir() -> Path:
    return Path(__file__).resolve().parents[3] / "ros2_ws" / "rigs"


def _err(source: str, where: str, msg: str) -> RigConfigError:
    return RigConfigError(f"{source}: {where}: {msg}")


def _number(source, where, key, v, lo=0.0, lo_open=True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or abs(v) > 1e300 or not math.isfinite(v) \
            or (v <= lo if lo_open else v < lo):
        raise _err(source, where, f"'{key}' must be a finite number {'>' if lo_open else '>='} {lo:g}, "
                                  f"got {short_repr(v)}{number_hint(v)}")
    return float(v)


def _signal(source: str, name: str, raw: Any) -> SignalConfig:
    where = f"signals.{name}"
    if name not in SIGNALS:
        raise _err(source, "signals", f"unknown signal {short_repr(name)}; known: {sorted(SIGNALS)}")
    if not isinstance(raw, dict):
        raise _err(source, where, f"must be a mapping with topic, type, unit; got {short_repr(raw)}")
    unknown = set(raw) - _SIGNAL_KEYS
    if unknown:
        raise _err(source, where, f"unknown keys {short_repr(sorted(map(str, unknown)))}; "
                                  f"allowed {sorted(_SIGNAL_KEYS)}")
    quantity, types, _ = SIGNALS[name]
    for key in ("topic", "type", "unit"):
        if not isinstance(raw.get(key), str) or not raw[key].strip():
            raise _err(source, where, f"'{key}' is required (a non-empty string), got {short_repr(raw.get(key))}")
    typ = raw["type"].strip()
    if typ.count("/") == 1:                     # "std_msgs/Float64" -> "std_msgs/msg/Float64"
        typ = typ.replace("/", "/msg/")
    if typ not in types:
        raise _err(source, where, f"type {short_repr(raw['type'])} is not accepted for {name}; accepted: {list(types)}")
    unit = raw["unit"].strip()
    if unit not in UNITS[quantity]:
        raise _err(source, where, f"unit {short_repr(unit)} cannot be converted to {quantity} "
                                  f"(SI); known units: {list(UNITS[quantity])}")
    kw: Dict[str, Any] = {}
    if "angle_unit" in raw:
        au = raw["angle_unit"]
        if not isinstance(au, str) or au not in UNITS["angle"]:
            raise _err(source, where, f"angle_unit {short_repr(au)} cannot be converted to rad; known: {list(UNITS['angle'])}")
        kw.update(angle_unit=au, angle_scale=UNITS["angle"][au])
    for key in ("pinion_joint", "gear_joint", "channel"):
        if key in raw:
            if not isinstance(raw[key], str):
                raise _err(source, where, f"'{key}' must be a string, got {short_repr(raw[key])}")
            kw[key] = raw[key]
    if "axis" in raw:
        if not isinstance(raw["axis"], str) or raw["axis"] not in ("x", "y", "z"):
            raise _err(source, where, f"'axis' must be x, y or z, got {short_repr(raw['axis'])}")
        kw["axis"] = raw["axis"]
    if typ == "sensor_msgs/msg/Imu":
        if "sample_rate" not in raw:
            raise _err(source, where, "'sample_rate' [Hz] is required for sensor_msgs/msg/Imu samples")
        kw["sample_rate"] = _number(source, where, "sample_rate", raw["sample_rate"])
    if "frame_samples" in raw:
        v = raw["frame_samples"]
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise _err(source, where, f"'frame_samples' must be an integer >= 1, got {short_repr(v)}")
        kw["frame_samples"] = v
    topic = raw["topic"].strip()
    if not topic.startswith("/"):
        raise _err(source, where, f"topic {short_repr(topic)} must be absolute (start with '/'): rig drivers "
                                  f"live outside the twin's namespace")
    return SignalConfig(signal=name, topic=topic, type=typ, unit=unit, scale=UNITS[quantity][unit], **kw)


def parse_rig_config(text: str, source: str = "<string>") -> RigConfig:
    """Parse and validate rig YAML ``text`` (``source`` names it in errors)."""
    raw = load_yaml(text, source, RigConfigError)
    if not isinstance(raw, dict):
        raise RigConfigError(f"{source}: a rig configuration is a mapping with 'name' and 'signals'"
                             + (" (the file is empty)" if raw is None else ""))
    unknown = set(raw) - _TOP_KEYS
    if unknown:
        raise RigConfigError(f"{source}: unknown keys {short_repr(sorted(map(str, unknown)))}; "
                             f"allowed {sorted(_TOP_KEYS)}")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise RigConfigError(f"{source}: 'name' is required (a non-empty string)")
    sigs = raw.get("signals")
    if not isinstance(sigs, dict) or not sigs:
        raise RigConfigError(f"{source}: 'signals' is required (a mapping signal -> topic, type, unit)")
    signals = {str(k): _signal(source, k, v) for k, v in sigs.items()}
    missing = [s for s, (_, _, req) in SIGNALS.items() if req and s not in signals]
    if missing:
        raise RigConfigError(f"{source}: signals {missing} are required (the operating point the twin follows)")
    if "vibration" not in signals and "currents" not in signals:
        raise RigConfigError(f"{source}: give 'vibration' or 'currents' (or both): nothing to diagnose otherwise")
    topics = [s.topic for s in signals.values()]
    dup = sorted({t for t in topics if topics.count(t) > 1})
    if dup:
        raise RigConfigError(f"{source}: topics {dup} are configured for more than one signal")
    lim_raw = raw.get("limits") or {}
    if not isinstance(lim_raw, dict) or set(lim_raw) - _LIMIT_KEYS:
        raise RigConfigError(f"{source}: 'limits' must be a mapping with keys from {sorted(_LIMIT_KEYS)}")
    d = RigLimits()
    limits = RigLimits(
        max_speed=_number(source, "limits", "max_speed_rpm", lim_raw["max_speed_rpm"]) * TWO_PI / 60.0
        if "max_speed_rpm" in lim_raw else d.max_speed,
        max_torque=_number(source, "limits", "max_torque_nm", lim_raw.get("max_torque_nm", d.max_torque)),
        max_acceleration=_number(source, "limits", "max_acceleration",
                                 lim_raw.get("max_acceleration", d.max_acceleration)),
        max_current=_number(source, "limits", "max_current", lim_raw.get("max_current", d.max_current)))
    stale = _number(source, "top level", "stale_after_s", raw.get("stale_after_s", 0.5))
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        raise RigConfigError(f"{source}: 'description' must be a string")
    return RigConfig(name=name, signals=signals, limits=limits, stale_after_s=stale, description=desc,
                     source=source, text=text)


def load_rig_config(path_or_name: Optional[str | Path] = None) -> RigConfig:
    """A rig configuration from a YAML file, or a shipped one by name (default ``emulator``)."""
    p = Path(path_or_name) if path_or_name is not None else rigs_dir() / "emulator.yaml"
    if not p.exists() and path_or_name is not None and not str(path_or_name).endswith((".yaml", ".yml")):
        p = rigs_dir() / f"{path_or_name}.yaml"
    if not p.exists():
        shipped = sorted(x.stem for x in rigs_dir().glob("*.yaml"))
        raise RigConfigError(f"rig configuration {path_or_name!s} not found (a YAML file, or one of {shipped})")
    return parse_rig_config(read_text_file(p, "rig configuration", RigConfigError), source=str(p.name))
