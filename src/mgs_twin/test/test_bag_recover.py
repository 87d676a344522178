"""A writer killed mid-run leaves a file that recover() makes readable again.

The child process writes raw CDR (no rclpy: writing needs none) and prints
the writer's ``flushed_message_count`` whenever it grows; the parent kills it
with SIGKILL.  After recover() every reader must open the bag and find at
least the messages of the last flush the child reported.
"""
from __future__ import annotations

import os
import random
import shutil
import struct
import textwrap
import time

import pytest

from mgs_twin.bag import (
    BagWriter,
    CorruptBagError,
    check_metadata,
    has_summary,
    info,
    read_messages,
    recover,
)

CHILD = textwrap.dedent("""
    import struct, sys
    from mgs_twin.bag import BagWriter
    bag = BagWriter(sys.argv[1], compression=sys.argv[2], flush_every_messages=500,
                    split_size_bytes=int(sys.argv[3]) or None)
    bag.add_topic("/mgs/setpoint/speed", "std_msgs/msg/Float64")
    bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    bag.write_metadata("mgs_twin", {"scenario": "killed: true\\n"})
    last = -1
    k = 0
    while True:                       # runs until killed
        t = (k + 1) * 1_000_000       # simulated stamp [ns]
        bag.write("/mgs/setpoint/speed", b"\\x00\\x01\\x00\\x00" + struct.pack("<d", k * 0.25), t)
        bag.write("/clock", b"\\x00\\x01\\x00\\x00" + struct.pack("<iI", t // 10**9, t % 10**9), t)
        k += 1
        if bag.flushed_message_count != last:
            last = bag.flushed_message_count
            print(last, flush=True)
""")

FLOAT64_CDR_HEADER = b"\x00\x01\x00\x00"  # CDR little-endian encapsulation, options 0


@pytest.mark.parametrize("compression,split_size", [("none", 0), ("zstd", 64 * 1024)])
def test_sigkill_then_recover(tmp_path, compression, split_size, kill_after_flush):
    bag_dir = tmp_path / "killed"
    # the child is killed once it reports >= 6000 flushed messages (or after 30 s)
    flushed = kill_after_flush(CHILD, [bag_dir, compression, split_size], 6000, 30.0)
    assert flushed >= 6000
    assert not (bag_dir / "metadata.yaml").exists()
    files = sorted(bag_dir.glob("*.mcap"))
    assert not has_summary(files[-1])            # the open file has no summary
    with pytest.raises(CorruptBagError, match="no (readable )?summary"):
        info(bag_dir)

    report = recover(bag_dir)
    assert files[-1].name in report.repaired
    bag = report.info
    # Tolerance: none on the lower bound - every flushed message must be back.
    assert bag.message_count >= flushed
    assert check_metadata(bag) == []
    assert bag.mgs_twin == {"scenario": "killed: true\n"}
    if split_size:
        assert len(bag.files) >= 2

    # Messages are complete pairs per step up to the end, values as written.
    speeds = [struct.unpack("<d", m.data[4:])[0]
              for m in read_messages(bag_dir, topics=["/mgs/setpoint/speed"])]
    assert speeds == [k * 0.25 for k in range(len(speeds))]

    from rosbags.highlevel import AnyReader

    with AnyReader([bag_dir]) as reader:
        n = sum(1 for conn, t, raw in reader.messages()
                if reader.deserialize(raw, conn.msgtype) is not None)
    assert n == bag.message_count

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    total = 0
    for path in bag_dir.glob("*.mcap"):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            assert reader.get_summary() is not None
            total += sum(1 for _ in reader.iter_decoded_messages())
    assert total == bag.message_count


def test_truncation_at_random_offsets(tmp_path):
    """A file cut anywhere after the last flush recovers everything flushed (seeded offsets)."""
    src = tmp_path / "src"
    writer = BagWriter(src, compression="lz4", flush_every_messages=100)
    writer.add_topic("/x", "std_msgs/msg/Float64")
    for k in range(1000):
        writer.write("/x", FLOAT64_CDR_HEADER + struct.pack("<d", float(k)), k * 1000)
    flushed_size = os.path.getsize(src / "src_0.mcap")   # 1000 messages fsynced by now
    writer.close()
    full = (src / "src_0.mcap").read_bytes()
    rng = random.Random(7)
    for trial, cut in enumerate(sorted(rng.sample(range(40, len(full)), 8))):
        bag = tmp_path / f"cut{trial}"
        bag.mkdir()
        (bag / f"cut{trial}_0.mcap").write_bytes(full[:cut])
        report = recover(bag)
        got = [struct.unpack("<d", m.data[4:])[0] for m in read_messages(bag)]
        # Complete prefix, in order, nothing invented.
        assert got == [float(k) for k in range(len(got))]
        if cut >= flushed_size:
            assert len(got) == 1000
        assert report.bytes_dropped[f"cut{trial}_0.mcap"] >= 0


def test_recover_leaves_complete_files_alone(tmp_path):
    bag_dir = tmp_path / "ok"
    w = BagWriter(bag_dir)
    w.add_topic("/x", "std_msgs/msg/Float64")
    w.write("/x", FLOAT64_CDR_HEADER + struct.pack("<d", 1.0), 5)
    w.close()
    before = (bag_dir / "ok_0.mcap").read_bytes()
    shutil.copy(bag_dir / "metadata.yaml", tmp_path / "m.yaml")
    (bag_dir / "metadata.yaml").unlink()
    report = recover(bag_dir)
    assert report.repaired == ()
    assert (bag_dir / "ok_0.mcap").read_bytes() == before
    assert check_metadata(report.info) == []


def test_recover_rejects_non_mcap(tmp_path):
    bag_dir = tmp_path / "junk"
    bag_dir.mkdir()
    (bag_dir / "junk_0.mcap").write_bytes(b"this is not an mcap file")
    with pytest.raises(CorruptBagError, match="junk_0.mcap: not an MCAP file"):
        recover(bag_dir)


def test_flush_interval_bounds_unflushed_messages(tmp_path):
    """With only the wall-time policy, a write after the interval flushes everything so far."""
    w = BagWriter(tmp_path / "t", flush_interval_s=0.05)
    w.add_topic("/x", "std_msgs/msg/Float64")
    w.write("/x", FLOAT64_CDR_HEADER + struct.pack("<d", 1.0), 1)
    assert w.flushed_message_count == 0      # within the interval: still in the open chunk
    time.sleep(0.06)
    w.write("/x", FLOAT64_CDR_HEADER + struct.pack("<d", 2.0), 2)
    assert w.flushed_message_count == 2
    # What is flushed is on disk: a copy of the file taken now recovers both messages.
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(tmp_path / "t" / "t_0.mcap", copy / "copy_0.mcap")
    assert recover(copy).info.message_count == 2
    w.close()
