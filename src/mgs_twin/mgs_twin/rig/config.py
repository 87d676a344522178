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
:mod:`mgs_twin.live.bridge`).  ``shaft`` and ``brake_torque`` are required (the
operating point the twin follows); ``vibration`` and ``currents`` are what
the monitor diagnoses (at least one).  ``limits`` bound the values the twin
accepts from the rig (a value outside is counted and rejected, never
followed); ``stale_after_s`` is how long a signal may be silent before it
is reported STALE.

The rig's description (gearbox, speed, channels, recording)
-----------------------------------------------------------
Everything downstream (mesh orders, sideband families, report figures, MCSA
lines) follows these optional sections; without them the rig is the twin's
own (one stage, pinion 55 / gear 75 teeth, 3 pole pairs, channel
``bearing1_y_acc`` in m/s^2)::

    gearbox:
      reference_shaft: input             # the shaft whose angle the analysis tracks
      shafts: [input, intermediate, output]
      stages:                            # teeth: an integer, or null when unknown
        - {name: s1, driver: input, driven: intermediate, driver_teeth: 32, driven_teeth: null}
        - {name: s2, driver: intermediate, driven: output, driver_teeth: null, driven_teeth: null}
      bearings:                          # optional, where known
        - {name: b1, shaft: input, rollers: 8, roller_diameter_mm: 7.9,
           pitch_diameter_mm: 34.5, contact_angle_deg: 0}
    speed:                               # where the reference shaft's speed comes from
      source: vibration                  # encoder | tacho | nominal | vibration | none
      shaft: input                       # the shaft the signal belongs to
      track_stage: s1                    # vibration: the stage whose mesh line is tracked
      nominal_hz: 30                     # nominal: the constant [Hz]; else informational
      pulses_per_rev: 1                  # tacho
      channel: a1                        # vibration: the channel tracked (default: the analysed one)
      column: tacho                      # tacho: the pulse-train column; encoder: the angle column
      angle_unit: rad                    # encoder column's unit (rad, deg, rev)
    vibration_channels:                  # unit: a known unit, or "unknown" (never left out)
      - {name: a1, column: a1, position: "housing, direction 1", unit: unknown}
      - {name: acc_y, column: 2, position: bearing 1 y, unit: g, sensitivity: 1.0}
    current_channels:
      - {name: i_a, column: ia, unit: A}
    motor: {pole_pairs: 3}
    recording:                           # how `mgs bag import` reads a DAQ file
      sample_rate: 5000                  # [Hz], or null; a file's own rate (WAV, .mat) wins
      sample_rate_source: "quoted by third parties, unconfirmed"
      load_unit: "%"                     # the unit of `--load` (the operating point)
      frame_samples: 1000                # samples per VibrationFrame message
      time_column: t                     # optional: sample times [s]; the file's own rate, must be uniform

``column`` names a CSV header (or a 0-based index; a .mat variable; a WAV
channel index); ``sensitivity`` multiplies the raw value into ``unit``.  A
config with a ``recording`` section needs no live ``signals``.  A stage whose
teeth are unknown has no mesh order, and a shaft behind it no order: their
indicators are not computed (and the report says so), nothing is guessed.
``source: none`` (no speed signal at all) is the same as ``vibration``: the
angle is demodulated from the tracked stage's mesh line.  A tacho or encoder
column is imported as an extra channel (``tacho`` / ``encoder``) of the same
frames, on the DAQ's time base.  ``--sample-rate`` must agree with a file's
own rate.  Bearings (``Bearing.orders``: BPFO, BPFI, FTF, BSF) and current
channels are described and part of the geometry a reference is tied to, but
not yet analysed on a rig's recording (no bearing-fault indicators; current
channels are not imported).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

from mgs_twin.guard.inputs import load_yaml, number_hint, read_text_file, short_repr
from mgs_twin.scenario import MAX_BRAKE_NM, RATED_SPEED_RPM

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
_TOP_KEYS = {"name", "description", "signals", "limits", "stale_after_s", "namespace", "gearbox", "speed",
             "vibration_channels", "current_channels", "motor", "recording"}
SPEED_SOURCES = ("encoder", "tacho", "nominal", "vibration", "none")
UNKNOWN_UNIT = "unknown"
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
    gearbox: "GearboxDescription" = None           # type: ignore[assignment]
    speed: "SpeedSource" = None                    # type: ignore[assignment]
    vibration_channels: Tuple["Channel", ...] = ()
    current_channels: Tuple["Channel", ...] = ()
    pole_pairs: int = 3
    recording: Optional["RecordingFormat"] = None

    def __post_init__(self) -> None:
        if self.gearbox is None:
            object.__setattr__(self, "gearbox", TWIN_GEARBOX)
        if self.speed is None:
            object.__setattr__(self, "speed", SpeedSource("encoder", self.gearbox.reference_shaft))
        if not self.vibration_channels:
            object.__setattr__(self, "vibration_channels", TWIN_CHANNELS)

    def get(self, signal: str) -> Optional[SignalConfig]:
        return self.signals.get(signal)

    def channel(self, name: str) -> "Channel":
        """The vibration channel ``name`` (RigConfigError naming the configured ones)."""
        for c in self.vibration_channels:
            if c.name == name:
                return c
        raise RigConfigError(f"{self.source}: no vibration channel {short_repr(name)}; the rig configures "
                             f"{[c.name for c in self.vibration_channels]}")

    def geometry(self) -> Dict[str, Any]:
        """What a healthy reference is tied to: the gearbox, the speed source and the
        channels (name, unit, position) — a reference learned with other geometry
        is refused (:mod:`mgs_twin.rig.reference`)."""
        g = self.gearbox
        return {"rig": self.name,
                "reference_shaft": g.reference_shaft, "shafts": list(g.shafts),
                "stages": [[st.name, st.driver, st.driven, st.driver_teeth, st.driven_teeth] for st in g.stages],
                "channels": [[c.name, c.unit, c.position] for c in self.vibration_channels],
                "bearings": [[b.name, b.shaft, b.rollers, b.roller_diameter_mm, b.pitch_diameter_mm,
                              b.contact_angle_deg] for b in g.bearings],
                "pole_pairs": self.pole_pairs}

    def monitor_params(self, **overrides):
        """:class:`mgs_monitor.monitor.MonitorParams` of this rig: the first stage on the
        reference shaft gives z_pinion / z_gear, the pole pairs, the first vibration
        channel and its unit, the mesh and shaft orders (``meshes``, ``shafts``)."""
        from mgs_monitor.monitor import MonitorParams
        g = self.gearbox
        st = g.stages[0]
        if st.driver_teeth is None or st.driven_teeth is None:
            raise RigConfigError(f"{self.source}: gearbox.stages[0] ({st.name}): the streaming monitor needs "
                                 f"both tooth counts of the first stage, got {st.driver_teeth} / "
                                 f"{st.driven_teeth} (the rig-bag path, mgs diagnose --rig, does not)")
        ch = self.vibration_channels[0]
        # the rig config does not describe its drive's speed loop: MonitorParams.speed_loop_rate_hz
        # keeps its 0 (no speed-sampling aliases fitted) unless an override gives the rate
        kw = dict(z_pinion=st.driver_teeth, z_gear=st.driven_teeth, pole_pairs=self.pole_pairs,
                  vibration_channel=ch.name, vibration_unit=ch.unit,
                  meshes=tuple(g.mesh_orders().items()), shafts=tuple(g.shaft_orders().items()))
        kw.update(overrides)
        return MonitorParams(**kw)


@dataclass(frozen=True)
class Stage:
    """One gear stage: the driving and the driven shaft and their teeth (None: unknown)."""

    name: str
    driver: str
    driven: str
    driver_teeth: Optional[int]
    driven_teeth: Optional[int]


@dataclass(frozen=True)
class Bearing:
    """A rolling bearing where known (for its defect orders; Randall 2011, §5.5)."""

    name: str
    shaft: str
    rollers: int
    roller_diameter_mm: float
    pitch_diameter_mm: float
    contact_angle_deg: float = 0.0

    def orders(self) -> Dict[str, float]:
        """Defect orders per revolution of its shaft (outer race fixed) [1]:
        BPFO = N/2 (1 − d/D cos α), BPFI = N/2 (1 + d/D cos α),
        FTF = ½ (1 − d/D cos α), BSF = D/(2d) (1 − (d/D cos α)²)."""
        r = self.roller_diameter_mm / self.pitch_diameter_mm * math.cos(math.radians(self.contact_angle_deg))
        n = self.rollers
        return {"bpfo": n / 2 * (1 - r), "bpfi": n / 2 * (1 + r), "ftf": 0.5 * (1 - r),
                "bsf": self.pitch_diameter_mm / (2 * self.roller_diameter_mm) * (1 - r * r)}


@dataclass(frozen=True)
class GearboxDescription:
    """Shafts and stages; orders are per revolution of ``reference_shaft``."""

    reference_shaft: str
    shafts: Tuple[str, ...]
    stages: Tuple[Stage, ...]
    bearings: Tuple[Bearing, ...] = ()

    def shaft_orders(self) -> Dict[str, float]:
        """Shaft -> its rate in reference-shaft orders [1], for the shafts whose chain of
        tooth counts from the reference shaft is known (the others are left out)."""
        out = {self.reference_shaft: 1.0}
        changed = True
        while changed:
            changed = False
            for st in self.stages:
                if st.driver_teeth is None or st.driven_teeth is None:
                    continue
                ratio = st.driver_teeth / st.driven_teeth          # driven rate / driver rate
                if st.driver in out and st.driven not in out:
                    out[st.driven] = out[st.driver] * ratio
                    changed = True
                elif st.driven in out and st.driver not in out:
                    out[st.driver] = out[st.driven] / ratio
                    changed = True
        return {s: out[s] for s in self.shafts if s in out}

    def mesh_orders(self) -> Dict[str, float]:
        """Stage -> its mesh frequency in reference-shaft orders (teeth × that shaft's
        order), for the stages where one side's teeth and shaft order are known."""
        so = self.shaft_orders()
        out = {}
        for st in self.stages:
            if st.driver_teeth is not None and st.driver in so:
                out[st.name] = st.driver_teeth * so[st.driver]
            elif st.driven_teeth is not None and st.driven in so:
                out[st.name] = st.driven_teeth * so[st.driven]
        return out

    def unknown(self) -> List[str]:
        """What the description leaves unknown, in words (for the report)."""
        so, mo = self.shaft_orders(), self.mesh_orders()
        out = [f"shaft {s}: order unknown (tooth counts)" for s in self.shafts if s not in so]
        out += [f"stage {st.name}: mesh order unknown" for st in self.stages if st.name not in mo]
        return out


@dataclass(frozen=True)
class SpeedSource:
    """Where the reference shaft's speed comes from (module docstring, ``speed``)."""

    source: str
    shaft: str
    track_stage: str = ""
    nominal_hz: Optional[float] = None
    pulses_per_rev: int = 1
    channel: str = ""              # vibration: the channel whose mesh line is tracked ("": the analysed one)
    column: Any = None             # tacho / encoder: the file column of the pulse train / the angle
    angle_scale: float = 1.0       # encoder: column value * angle_scale = angle [rad]


@dataclass(frozen=True)
class Channel:
    """A measured channel: its name, where it is read from, where it sits, its unit."""

    name: str
    column: Any
    position: str
    unit: str                 # a unit of UNITS, or "unknown"
    sensitivity: float = 1.0  # raw value * sensitivity = value [unit]


@dataclass(frozen=True)
class RecordingFormat:
    """How a DAQ file of this rig is read (``mgs bag import``)."""

    sample_rate: Optional[float]
    sample_rate_source: str = ""
    load_unit: str = ""
    frame_samples: int = 1000
    time_column: Any = None   # a column of sample times [s]: the file's own rate, checked against the others


TWIN_GEARBOX = GearboxDescription("pinion", ("pinion", "gear"),
                                  (Stage("s1", "pinion", "gear", 55, 75),))
TWIN_CHANNELS = (Channel("bearing1_y_acc", "bearing1_y_acc", "bearing 1 housing, y", "m/s^2"),)


def rigs_dir() -> Path:
    """The folder of the shipped rig configs (``ros2_ws/rigs``; package data, :mod:`mgs_twin.shipped`)."""
    from mgs_twin.shipped import shipped_path
    return shipped_path("rigs")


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
    recording = _recording(source, raw["recording"]) if "recording" in raw else None
    if recording is not None and sigs is None:
        signals: Dict[str, SignalConfig] = {}
    else:
        if not isinstance(sigs, dict) or not sigs:
            raise RigConfigError(f"{source}: 'signals' is required (a mapping signal -> topic, type, unit; "
                                 f"a rig known only from its recordings gives 'recording' instead)")
        signals = {str(k): _signal(source, k, v) for k, v in sigs.items()}
        missing = [s for s, (_, _, req) in SIGNALS.items() if req and s not in signals]
        if missing:
            raise RigConfigError(f"{source}: signals {missing} are required (the operating point the twin follows)")
        if "vibration" not in signals and "currents" not in signals:
            raise RigConfigError(f"{source}: give 'vibration' or 'currents' (or both): nothing to diagnose otherwise")
    gearbox = _gearbox(source, raw["gearbox"]) if "gearbox" in raw else TWIN_GEARBOX
    speed = _speed(source, raw.get("speed"), gearbox) if "speed" in raw else SpeedSource(
        "encoder", gearbox.reference_shaft)
    vib_ch = _channels(source, "vibration_channels", raw["vibration_channels"], "acceleration") \
        if "vibration_channels" in raw else ()
    cur_ch = _channels(source, "current_channels", raw["current_channels"], "current") \
        if "current_channels" in raw else ()
    if speed.channel and vib_ch and speed.channel not in [c.name for c in vib_ch]:
        raise RigConfigError(f"{source}: speed.channel {short_repr(speed.channel)} is not one of the vibration_channels "
                             f"{[c.name for c in vib_ch]}")
    pole_pairs = 3
    if "motor" in raw:
        m = raw["motor"]
        if not isinstance(m, dict) or set(m) - {"pole_pairs"}:
            raise RigConfigError(f"{source}: motor: a mapping with 'pole_pairs', got {short_repr(m)}")
        pole_pairs = _int(source, "motor", "pole_pairs", m.get("pole_pairs", 3))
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
                     source=source, text=text, gearbox=gearbox, speed=speed, vibration_channels=vib_ch,
                     current_channels=cur_ch, pole_pairs=pole_pairs, recording=recording)


def _int(source, where, key, v, lo=1) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise _err(source, where, f"'{key}' must be an integer >= {lo}, got {short_repr(v)}")
    return v


def _name(source, where, key, v) -> str:
    if not isinstance(v, str) or not v.strip():
        raise _err(source, where, f"'{key}' is required (a non-empty string), got {short_repr(v)}")
    return v.strip()


def _gearbox(source: str, raw: Any) -> GearboxDescription:
    where = "gearbox"
    if not isinstance(raw, dict) or set(raw) - {"reference_shaft", "shafts", "stages", "bearings"}:
        raise _err(source, where, "a mapping with reference_shaft, shafts, stages (and bearings), "
                                  f"got {short_repr(raw)}")
    shafts = raw.get("shafts")
    if not isinstance(shafts, list) or not shafts or not all(isinstance(x, str) and x for x in shafts) \
            or len(set(shafts)) != len(shafts):
        raise _err(source, where, f"'shafts' must be a list of distinct shaft names, got {short_repr(shafts)}")
    ref = _name(source, where, "reference_shaft", raw.get("reference_shaft", shafts[0]))
    if ref not in shafts:
        raise _err(source, where, f"reference_shaft {short_repr(ref)} is not one of the shafts {shafts}")
    stages_raw = raw.get("stages")
    if not isinstance(stages_raw, list) or not stages_raw:
        raise _err(source, where, f"'stages' must be a non-empty list, got {short_repr(stages_raw)}")
    keys = {"name", "driver", "driven", "driver_teeth", "driven_teeth"}
    stages = []
    for i, st in enumerate(stages_raw):
        w = f"gearbox.stages[{i}]"
        if not isinstance(st, dict) or set(st) - keys:
            raise _err(source, w, f"a mapping with keys {sorted(keys)}, got {short_repr(st)}")
        nm = _name(source, w, "name", st.get("name", f"s{i + 1}"))
        drv, dvn = _name(source, w, "driver", st.get("driver")), _name(source, w, "driven", st.get("driven"))
        for sh in (drv, dvn):
            if sh not in shafts:
                raise _err(source, w, f"shaft {short_repr(sh)} is not one of the shafts {shafts}")
        teeth = []
        for key in ("driver_teeth", "driven_teeth"):
            v = st.get(key)
            if v is None:
                if key not in st:
                    raise _err(source, w, f"'{key}' is required: the number of teeth, or null when unknown")
                teeth.append(None)
            else:
                teeth.append(_int(source, w, key, v))
        stages.append(Stage(nm, drv, dvn, teeth[0], teeth[1]))
    names = [st.name for st in stages]
    if len(set(names)) != len(names):
        raise _err(source, where, f"stage names must be distinct, got {names}")
    bearings = []
    for i, b in enumerate(raw.get("bearings") or ()):
        w = f"gearbox.bearings[{i}]"
        bkeys = {"name", "shaft", "rollers", "roller_diameter_mm", "pitch_diameter_mm", "contact_angle_deg"}
        if not isinstance(b, dict) or set(b) - bkeys:
            raise _err(source, w, f"a mapping with keys {sorted(bkeys)}, got {short_repr(b)}")
        sh = _name(source, w, "shaft", b.get("shaft"))
        if sh not in shafts:
            raise _err(source, w, f"shaft {short_repr(sh)} is not one of the shafts {shafts}")
        bearings.append(Bearing(_name(source, w, "name", b.get("name", f"b{i + 1}")), sh,
                                _int(source, w, "rollers", b.get("rollers")),
                                _number(source, w, "roller_diameter_mm", b.get("roller_diameter_mm")),
                                _number(source, w, "pitch_diameter_mm", b.get("pitch_diameter_mm")),
                                _number(source, w, "contact_angle_deg", b.get("contact_angle_deg", 0.0), 0.0,
                                        lo_open=False)))
    return GearboxDescription(ref, tuple(shafts), tuple(stages), tuple(bearings))


def _speed(source: str, raw: Any, gearbox: GearboxDescription) -> SpeedSource:
    where = "speed"
    keys = {"source", "shaft", "track_stage", "nominal_hz", "pulses_per_rev", "channel", "column", "angle_unit"}
    if not isinstance(raw, dict) or set(raw) - keys:
        raise _err(source, where, f"a mapping with keys {sorted(keys)}, got {short_repr(raw)}")
    src = raw.get("source")
    if src not in SPEED_SOURCES:
        raise _err(source, where, f"'source' must be one of {list(SPEED_SOURCES)}, got {short_repr(src)}")
    shaft = _name(source, where, "shaft", raw.get("shaft", gearbox.reference_shaft))
    if shaft != gearbox.reference_shaft:
        raise _err(source, where, f"shaft {short_repr(shaft)}: the speed signal must belong to the reference shaft "
                                  f"{short_repr(gearbox.reference_shaft)} (set gearbox.reference_shaft)")
    track = ""
    if src in ("vibration", "none"):
        mo = gearbox.mesh_orders()
        track = raw.get("track_stage", next(iter(mo), ""))
        if track not in mo:
            raise _err(source, where, f"track_stage {short_repr(track)}: speed from the vibration tracks a mesh line "
                                      f"of known order; stages with a known mesh order: {sorted(mo)}")
    nominal = None
    if raw.get("nominal_hz") is not None:
        nominal = _number(source, where, "nominal_hz", raw["nominal_hz"])
    if src == "nominal" and nominal is None:
        raise _err(source, where, "'nominal_hz' [Hz] is required with source: nominal")
    ppr = _int(source, where, "pulses_per_rev", raw.get("pulses_per_rev", 1))
    ch = raw.get("channel", "")
    if not isinstance(ch, str):
        raise _err(source, where, f"'channel' must be a vibration channel's name, got {short_repr(ch)}")
    col = raw.get("column")
    if col is not None and (isinstance(col, bool) or not isinstance(col, (str, int))):
        raise _err(source, where, f"'column' is a column name or a 0-based index, got {short_repr(col)}")
    au = raw.get("angle_unit", "rad")
    if au not in UNITS["angle"]:
        raise _err(source, where, f"angle_unit {short_repr(au)}: known {list(UNITS['angle'])}")
    return SpeedSource(src, shaft, track, nominal, ppr, ch, col, UNITS["angle"][au])


def _channels(source: str, key: str, raw: Any, quantity: str) -> Tuple[Channel, ...]:
    if not isinstance(raw, list) or not raw:
        raise _err(source, key, f"a non-empty list of channels (name, column, position, unit), got {short_repr(raw)}")
    out = []
    ckeys = {"name", "column", "position", "unit", "sensitivity"}
    for i, c in enumerate(raw):
        w = f"{key}[{i}]"
        if not isinstance(c, dict) or set(c) - ckeys:
            raise _err(source, w, f"a mapping with keys {sorted(ckeys)}, got {short_repr(c)}")
        nm = _name(source, w, "name", c.get("name"))
        if "unit" not in c or c["unit"] is None:
            raise _err(source, w, f"channel {short_repr(nm)}: 'unit' is required — one of {list(UNITS[quantity])}, "
                                  f"or '{UNKNOWN_UNIT}' when the recording does not say (the analysis "
                                  f"is then unit-free)")
        unit = str(c["unit"]).strip()
        if unit != UNKNOWN_UNIT and unit not in UNITS[quantity]:
            raise _err(source, w, f"channel {short_repr(nm)}: unit {short_repr(unit)} is not a {quantity} unit; known: "
                                  f"{list(UNITS[quantity])} or '{UNKNOWN_UNIT}'")
        col = c.get("column", nm)
        if isinstance(col, bool) or not isinstance(col, (str, int)) or (isinstance(col, int) and col < 0):
            raise _err(source, w, f"channel {short_repr(nm)}: 'column' is a column name or a 0-based index, got {short_repr(col)}")
        pos = c.get("position", "")
        if not isinstance(pos, str):
            raise _err(source, w, f"channel {short_repr(nm)}: 'position' must be a string, got {short_repr(pos)}")
        sens = _number(source, w, "sensitivity", c.get("sensitivity", 1.0))
        out.append(Channel(nm, col, pos, unit, sens))
    names = [c.name for c in out]
    if len(set(names)) != len(names):
        raise _err(source, key, f"channel names must be distinct, got {names}")
    return tuple(out)


def _recording(source: str, raw: Any) -> RecordingFormat:
    where = "recording"
    keys = {"sample_rate", "sample_rate_source", "load_unit", "frame_samples", "time_column"}
    if not isinstance(raw, dict) or set(raw) - keys:
        raise _err(source, where, f"a mapping with keys {sorted(keys)}, got {short_repr(raw)}")
    fs = raw.get("sample_rate")
    fs = None if fs is None else _number(source, where, "sample_rate", fs)
    tc = raw.get("time_column")
    if tc is not None and (isinstance(tc, bool) or not isinstance(tc, (str, int))):
        raise _err(source, where, f"'time_column' is a column name or a 0-based index, got {short_repr(tc)}")
    return RecordingFormat(fs, str(raw.get("sample_rate_source", "")), str(raw.get("load_unit", "")),
                           _int(source, where, "frame_samples", raw.get("frame_samples", 1000), 16), tc)


def load_rig_config(path_or_name: Optional[str | Path] = None) -> RigConfig:
    """A rig configuration from a YAML file, or a shipped one by name (default ``emulator``)."""
    p = Path(path_or_name) if path_or_name is not None else rigs_dir() / "emulator.yaml"
    if not p.exists() and path_or_name is not None and not str(path_or_name).endswith((".yaml", ".yml")):
        p = rigs_dir() / f"{path_or_name}.yaml"
    if not p.exists():
        shipped = sorted(x.stem for x in rigs_dir().glob("*.yaml"))
        raise RigConfigError(f"rig configuration {path_or_name!s} not found (a YAML file, or one of {shipped})")
    return parse_rig_config(read_text_file(p, "rig configuration", RigConfigError), source=str(p.name))
