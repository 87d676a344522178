"""Split files (by size, by log-time duration) and chunk compression."""
from __future__ import annotations

import random
import struct

import pytest

from mgs_twin.bag import BagWriter, check_metadata, read_messages, read_metadata_yaml

HDR = b"\x00\x01\x00\x00"  # CDR little-endian encapsulation header


def _string_cdr(text: str) -> bytes:
    """std_msgs/String in CDR: header, uint32 length incl. NUL, bytes, NUL."""
    raw = text.encode() + b"\x00"
    return HDR + struct.pack("<I", len(raw)) + raw


def _write(bag_dir, n: int, payload: int, **options):
    rng = random.Random(3)
    w = BagWriter(bag_dir, **options)
    w.add_topic("/a", "std_msgs/msg/String")
    w.add_topic("/b", "std_msgs/msg/Float64")
    w.write_metadata("mgs_twin", {"software_version": "test"})
    sent = []
    for k in range(n):
        t = (k + 1) * 1_000_000
        text = "".join(rng.choice("abcd") for _ in range(payload))
        w.write("/a", _string_cdr(text), t)
        w.write("/b", HDR + struct.pack("<d", k / 7), t)
        sent.append(text)
    return w.close(), sent


def test_split_by_duration(tmp_path):
    bag, _ = _write(tmp_path / "d", 200, 10, split_duration_ns=50_000_000)
    assert [f.path for f in bag.files] == [f"d_{i}.mcap" for i in range(4)]
    # 50 ms of 1 ms steps per file, 2 topics each: exactly 100 messages per file.
    assert [f.message_count for f in bag.files] == [100] * 4
    assert all(f.end_ns - f.start_ns < 50_000_000 for f in bag.files)
    assert bag.counts == {"/a": 200, "/b": 200}
    assert bag.mgs_twin == {"software_version": "test"}   # in every file; first one reported
    meta = read_metadata_yaml(tmp_path / "d")
    assert meta["relative_file_paths"] == [f.path for f in bag.files]
    assert [f["message_count"] for f in meta["files"]] == [100] * 4
    assert check_metadata(bag) == []
    times = [m.log_time_ns for m in read_messages(tmp_path / "d")]
    assert times == sorted(times) and len(times) == 400

    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "d"]) as reader:
        assert sum(1 for _ in reader.messages()) == 400


def test_split_by_size(tmp_path):
    limit = 16 * 1024
    # Fixed cost of one closed file (header, schemas, channels, summary, footer and
    # metadata records) measured on a one-step bag, minus that step's messages.
    one, _ = _write(tmp_path / "one", 1, 1000)
    per_file = one.files[0].size_bytes - (len(_string_cdr("x" * 1000)) + 12 + 62)
    bag, sent = _write(tmp_path / "s", 100, 1000, split_size_bytes=limit)
    assert len(bag.files) >= 6        # ~1.05 kB per step, 100 steps, 16 kiB files
    for f in bag.files:
        # Tolerance 512 B: the rosbag2 record lists more files as the bag grows.
        assert f.size_bytes <= limit + per_file + 512, (f, per_file)
    got = [m.data for m in read_messages(tmp_path / "s", topics=["/a"])]
    assert got == [_string_cdr(s) for s in sent]
    assert check_metadata(bag) == []


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_chunk_compression_round_trip(tmp_path, compression):
    plain, sent = _write(tmp_path / "p", 300, 200, compression="none")
    packed, _ = _write(tmp_path / "c", 300, 200, compression=compression)
    assert packed.files[0].compression == compression
    assert plain.files[0].compression == "none"
    # Text over 4 letters compresses to well under 60 % (2 bits of entropy per 8-bit byte).
    assert packed.files[0].size_bytes < 0.6 * plain.files[0].size_bytes
    assert [m.data for m in read_messages(tmp_path / "c")] == \
        [m.data for m in read_messages(tmp_path / "p")]
    meta = read_metadata_yaml(tmp_path / "c")
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""

    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "c"]) as reader:
        texts = [reader.deserialize(raw, c.msgtype).data
                 for c, _, raw in reader.messages() if c.topic == "/a"]
    assert texts == sent
