"""The twin's own CDR codec produces what rosidl's typesupport produces (exact),
so every ROS tool and bag reader sees ordinary messages."""
from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from mgs_controller.ports import CurrentCommand
from mgs_gearbox.ports import DrivetrainState, VibrationFrame
from mgs_motor.ports import DriveFrame
from mgs_twin.wire.conversions import PORTS, time_ns

rng = np.random.default_rng(7)


def _drive(n):
    a = lambda: rng.normal(size=n)
    return DriveFrame(t0_ns=123_456_789, sample_period_ns=100_000, i_a=a(), i_b=a(), i_c=a(), i_d=a(),
                      i_q=a(), u_d=a(), u_q=a(), torque=a(), omega_e=a(), ump_x=1.5, ump_y=-2.5,
                      ump_stiffness=2.9e6)


VALUES = {
    "command": [CurrentCommand(3.25, -0.5)],
    "drive": [_drive(10), _drive(1), _drive(0)],
    "drivetrain": [DrivetrainState(*rng.normal(size=16))],
    "vibration": [VibrationFrame(1_000_050_000, 20_000.0, ("bearing1_y_acc", "dte"), ("m/s^2", "m"),
                                 rng.normal(size=(2, 20))),
                  VibrationFrame(0, 20_000.0, ("a",), ("m",), np.zeros((1, 0)))],
}


def _has_empty_sequence(value) -> bool:
    return any(np.size(getattr(value, f)) == 0 for f in ("i_a", "samples") if hasattr(value, f))


def _fields_equal(value, msg, port):
    if port == "command":
        assert (msg.iq_ref, msg.id_ref) == (value.iq_ref, value.id_ref)
    elif port == "drivetrain":
        for f in DrivetrainState.__dataclass_fields__:
            assert getattr(msg, f) == getattr(value, f), f
    elif port == "drive":
        assert time_ns(msg.first_sample_stamp) == value.t0_ns
        for f in ("i_a", "i_b", "i_c", "i_d", "i_q", "u_d", "u_q", "torque", "omega_e"):
            np.testing.assert_array_equal(np.asarray(getattr(msg, f)), getattr(value, f))
        assert (msg.ump_x, msg.ump_y, msg.ump_stiffness) == (value.ump_x, value.ump_y, value.ump_stiffness)
    else:
        assert list(msg.channel_names) == list(value.channels)
        assert msg.samples_per_channel == value.samples.shape[1]
        np.testing.assert_array_equal(np.asarray(msg.samples), value.samples.ravel())


@pytest.mark.parametrize("port", list(VALUES))
def test_codec_matches_rosidl(port):
    spec = PORTS[port]
    for value in VALUES[port]:
        stamp = 2_000_000_017
        data = spec.encode(value, stamp)
        msg = deserialize_message(data, spec.msg_type)          # ours -> rosidl
        assert time_ns(msg.header.stamp) == stamp
        _fields_equal(value, msg, port)
        again = serialize_message(msg)                          # rosidl -> ours
        got_stamp, got = spec.decode(again)
        assert got_stamp == stamp
        assert spec.encode(got, stamp) == data                  # byte-identical round trip
        # same layout: rosidl's bytes differ only in padding it leaves uninitialised and
        # trailing bytes after empty sequences (notes/ros-wheels.md); with no empty
        # sequence the lengths agree exactly
        if _has_empty_sequence(value):
            assert len(again) >= len(data)
        else:
            assert len(again) == len(data)


def test_string_sequence_cache_keyed_by_alignment():
    """A tuple of strings is encoded once per alignment (off mod 4) and reused: the bytes
    equal the uncached encoding (a list) wherever the sequence starts."""
    from mgs_twin.wire.cdr import Codec

    names = ("a", "bc", "def", "ghij", "klmno")
    for prefix in ("", "x", "xy", "xyz", "wxyz"):
        c = Codec([("p", "string"), ("names", "string[]"), ("more", "string[]"), ("v", "f64")])
        ref = c.encode({"p": prefix, "names": list(names), "more": list(names[::-1]), "v": 1.5})
        for _ in range(3):
            got = c.encode({"p": prefix, "names": names, "more": names[::-1], "v": 1.5})
            assert got == ref
            assert c.decode(got) == {"p": prefix, "names": list(names), "more": list(names[::-1]), "v": 1.5}
    c = Codec([("p", "string"), ("names", "string[]")])
    for prefix in ("", "x", "xy", "xyz", "", "xy"):   # one codec, changing offsets
        assert c.encode({"p": prefix, "names": names}) == c.encode({"p": prefix, "names": list(names)})
