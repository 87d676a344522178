"""The twin's own CDR codec produces what rosidl's typesupport produces (exact),
so every ROS tool and bag reader sees ordinary messages."""
from __future__ import annotations

import dataclasses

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


def _drive_varied():
    """Drive frames the attribute encoder must treat exactly as the dict one: equal
    lengths (its one-list path), unequal, empty, strided views, other dtypes, lists."""
    base = _drive(10)
    strided = rng.normal(size=20)[::2]
    yield base
    yield _drive(1)
    yield _drive(0)
    yield dataclasses.replace(base, i_c=rng.normal(size=7))                 # unequal lengths
    yield dataclasses.replace(base, i_b=np.zeros(0))                       # one empty
    yield dataclasses.replace(base, torque=strided)                        # non-contiguous
    yield dataclasses.replace(base, i_a=np.arange(10))                     # int64 array
    yield dataclasses.replace(base, omega_e=np.arange(10, dtype=np.float32))
    yield dataclasses.replace(base, u_d=[float(x) for x in range(10)])     # a list
    yield dataclasses.replace(base, u_q=rng.normal(size=10).astype(">f8"))  # big endian
    yield dataclasses.replace(base, t0_ns=np.int64(5), ump_x=np.float64(0.25), ump_y=3)


def test_attribute_encoders_equal_the_dict_encoders():
    """conversions.encode_* (generated from the values' attributes, Codec.value_encoder,
    the drive's nine arrays in one list when they fit) give the bytes of the
    dict-building reference encoders, for every kind of value those accept."""
    from mgs_twin.wire import conversions as C

    cases = {
        "command": [CurrentCommand(3.25, -0.5), CurrentCommand(np.float64(1.0), 2)],
        "drive": list(_drive_varied()),
        "drivetrain": [DrivetrainState(*rng.normal(size=16)), DrivetrainState(*range(16))],
        "vibration": VALUES["vibration"] + [
            VibrationFrame(7, 20_000, ["a", "b"], ["m", "m/s^2"], rng.normal(size=(2, 5)).T.copy().T),
            VibrationFrame(8, 20_000.0, ("a", "b"), ("m", "m"), rng.normal(size=(2, 4)).astype(np.float32))],
    }
    for port, values in cases.items():
        new, ref = getattr(C, f"encode_{port}"), getattr(C, f"encode_{port}_dict")
        for value in values:
            for stamp in (0, 2_000_000_017, np.int64(5_000)):
                assert new(value, stamp) == ref(value, stamp), (port, value)
    bad = dataclasses.replace(_drive(3), i_a="not numbers")
    for encode in (C.encode_drive, C.encode_drive_dict):
        with pytest.raises(ValueError, match="could not convert string to float"):
            encode(bad, 0)


def test_value_encoder_names_missing_and_extra_fields():
    from mgs_twin.wire.cdr import Codec

    c = Codec([("stamp", "header"), ("x", "f64")])
    with pytest.raises(ValueError, match=r"without an expression \['x'\].*for no field \['y'\]"):
        c.value_encoder({"stamp": "stamp", "y": "v.y"})


def test_f64_runs_match_field_by_field_layout():
    """A run of float64 arrays encodes as the per-field layout at every start alignment
    (the run's fast path pads the first array from the offset it finds)."""
    from mgs_twin.wire.cdr import Codec

    for prefix in ("", "x", "xy", "xyz", "wxyz"):
        c = Codec([("p", "string"), ("a", "f64[]"), ("b", "f64[]"), ("c", "f64[]"), ("z", "f64")])
        for n in (0, 1, 3):
            arrays = {k: rng.normal(size=n) for k in "abc"}
            got = c.encode({"p": prefix, **arrays, "z": 2.5})
            slow = c.encode({"p": prefix, **{k: list(a) for k, a in arrays.items()}, "z": 2.5})
            assert got == slow
            d = c.decode(got)
            assert d["p"] == prefix and d["z"] == 2.5
            for k in "abc":
                np.testing.assert_array_equal(d[k], arrays[k])
