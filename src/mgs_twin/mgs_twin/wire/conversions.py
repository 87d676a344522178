"""All message <-> port-value mapping of the twin, in one place (STYLE.md 1).

Each lock-step port that crosses a topic has a :class:`PortSpec`: its topic
(relative to the twin's namespace), its rosidl message type and the two
functions that map a pure port value (``mgs_controller.ports``,
``mgs_motor.ports``, ``mgs_gearbox.ports``) to the CDR bytes of that message
stamped with simulated time, and back.  The bytes are encoded directly
(:mod:`mgs_twin.wire.cdr`, which explains why); arrays are read back with
``np.frombuffer`` (no copy).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Dict, Tuple

import numpy as np
from builtin_interfaces.msg import Time
from mgs_interfaces.msg import CurrentReference, DriveFrame, DrivetrainState, VibrationFrame

from mgs_controller.ports import CurrentCommand
from mgs_twin.wire.cdr import Codec
from mgs_gearbox import ports as gearbox_ports
from mgs_motor import ports as motor_ports

NS_PER_S = 1_000_000_000


def type_name(msg_type) -> str:
    """The ROS type name of a message class, ``pkg/msg/Type`` (as bags store it)."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def time_msg(t_ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=t_ns // NS_PER_S, nanosec=t_ns % NS_PER_S)


def time_ns(t: Time) -> int:
    """Integer nanoseconds from builtin_interfaces/Time."""
    return t.sec * NS_PER_S + t.nanosec


# -- controller/command ---------------------------------------------------------

_COMMAND = Codec([("stamp", "header"), ("iq_ref", "f64"), ("id_ref", "f64")])


def encode_command_dict(v: CurrentCommand, stamp_ns: int) -> bytes:
    return _COMMAND.encode({"stamp": stamp_ns, "iq_ref": float(v.iq_ref), "id_ref": float(v.id_ref)})


#: ``encode_command_dict`` without the dict (the same bytes, tests/test_cdr.py): the ports
#: are encoded on the stepping thread, so each ``encode_*`` is generated straight from the
#: value's attributes (``Codec.value_encoder``); the ``*_dict`` form is the reference.
encode_command = _COMMAND.value_encoder({"stamp": "stamp", "iq_ref": "float(v.iq_ref)",
                                         "id_ref": "float(v.id_ref)"})


def decode_command(data: bytes) -> Tuple[int, CurrentCommand]:
    d = _COMMAND.decode(data)
    return d["stamp"], CurrentCommand(iq_ref=d["iq_ref"], id_ref=d["id_ref"])


# -- motor/state ------------------------------------------------------------------

_DRIVE_ARRAYS = ("i_a", "i_b", "i_c", "i_d", "i_q", "u_d", "u_q", "torque", "omega_e")
_DRIVE = Codec([("stamp", "header"), ("t0_ns", "time"), ("sample_period_ns", "i64"),
                *[(n, "f64[]") for n in _DRIVE_ARRAYS], ("ump_x", "f64"), ("ump_y", "f64"),
                ("ump_stiffness", "f64")])


def encode_drive_dict(v: "motor_ports.DriveFrame", stamp_ns: int) -> bytes:
    d = {n: getattr(v, n) for n in _DRIVE_ARRAYS}
    d.update(stamp=stamp_ns, t0_ns=int(v.t0_ns), sample_period_ns=int(v.sample_period_ns),
             ump_x=float(v.ump_x), ump_y=float(v.ump_y), ump_stiffness=float(v.ump_stiffness))
    return _DRIVE.encode(d)


encode_drive = _DRIVE.value_encoder({
    "stamp": "stamp", "t0_ns": "int(v.t0_ns)", "sample_period_ns": "int(v.sample_period_ns)",
    **{n: f"v.{n}" for n in _DRIVE_ARRAYS},
    "ump_x": "float(v.ump_x)", "ump_y": "float(v.ump_y)", "ump_stiffness": "float(v.ump_stiffness)"})


def decode_drive(data: bytes) -> Tuple[int, "motor_ports.DriveFrame"]:
    d = _DRIVE.decode(data)
    return d.pop("stamp"), motor_ports.DriveFrame(**d)


# -- gearbox/state ------------------------------------------------------------------

_DRIVETRAIN_FIELDS = tuple(gearbox_ports.DrivetrainState.__dataclass_fields__)
_DRIVETRAIN = Codec([("stamp", "header"), *[(f, "f64") for f in _DRIVETRAIN_FIELDS]])


def encode_drivetrain_dict(v: "gearbox_ports.DrivetrainState", stamp_ns: int) -> bytes:
    d = {f: float(getattr(v, f)) for f in _DRIVETRAIN_FIELDS}
    d["stamp"] = stamp_ns
    return _DRIVETRAIN.encode(d)


encode_drivetrain = _DRIVETRAIN.value_encoder({"stamp": "stamp",
                                               **{f: f"float(v.{f})" for f in _DRIVETRAIN_FIELDS}})


def decode_drivetrain(data: bytes) -> Tuple[int, "gearbox_ports.DrivetrainState"]:
    d = _DRIVETRAIN.decode(data)
    return d.pop("stamp"), gearbox_ports.DrivetrainState(**d)


# -- gearbox/vibration ----------------------------------------------------------------

_VIBRATION = Codec([("stamp", "header"), ("t0_ns", "time"), ("sample_rate", "f64"),
                    ("channels", "string[]"), ("units", "string[]"),
                    ("samples_per_channel", "u32"), ("samples", "f64[]")])


def encode_vibration_dict(v: "gearbox_ports.VibrationFrame", stamp_ns: int) -> bytes:
    samples = np.asarray(v.samples, dtype=np.float64)
    return _VIBRATION.encode({"stamp": stamp_ns, "t0_ns": int(v.t0_ns), "sample_rate": float(v.sample_rate),
                              "channels": tuple(v.channels), "units": tuple(v.units),
                              "samples_per_channel": int(samples.shape[1]), "samples": samples.ravel()})


encode_vibration = _VIBRATION.value_encoder(
    {"stamp": "stamp", "t0_ns": "int(v.t0_ns)", "sample_rate": "float(v.sample_rate)",
     "channels": "tuple(v.channels)", "units": "tuple(v.units)",
     "samples_per_channel": "int(_samples.shape[1])", "samples": "_samples.ravel()"},
    prelude=["_samples = np.asarray(v.samples, dtype=np.float64)"])


def decode_vibration(data: bytes) -> Tuple[int, "gearbox_ports.VibrationFrame"]:
    d = _VIBRATION.decode(data)
    n = d["samples_per_channel"]
    samples = d["samples"].reshape(len(d["channels"]), n)
    return d["stamp"], gearbox_ports.VibrationFrame(
        t0_ns=d["t0_ns"], sample_rate=d["sample_rate"], channels=tuple(d["channels"]),
        units=tuple(d["units"]), samples=samples)


def _check_complete() -> None:
    """Every field of every port value crosses the wire (a field left out would
    silently take its default on the receiving side)."""
    for cls, codec in ((CurrentCommand, _COMMAND), (motor_ports.DriveFrame, _DRIVE),
                       (gearbox_ports.DrivetrainState, _DRIVETRAIN)):
        missing = set(cls.__dataclass_fields__) - {n for n, _ in codec.fields}
        if missing:
            raise RuntimeError(f"conversions: {cls.__name__} fields {sorted(missing)} are not encoded")


_check_complete()


@dataclass(frozen=True)
class PortSpec:
    """How one port crosses a topic."""

    port: str
    topic: str                 # relative to the twin's namespace
    msg_type: type             # the rosidl type on the wire (what other tools decode)
    encode: Callable[[Any, int], bytes]            # (value, stamp_ns) -> CDR bytes
    decode: Callable[[bytes], Tuple[int, Any]]     # CDR bytes -> (stamp_ns, value)


PORTS: Dict[str, PortSpec] = {
    "command": PortSpec("command", "controller/command", CurrentReference, encode_command, decode_command),
    "drive": PortSpec("drive", "motor/state", DriveFrame, encode_drive, decode_drive),
    "drivetrain": PortSpec("drivetrain", "gearbox/state", DrivetrainState, encode_drivetrain,
                           decode_drivetrain),
    "vibration": PortSpec("vibration", "gearbox/vibration", VibrationFrame, encode_vibration,
                          decode_vibration),
}
