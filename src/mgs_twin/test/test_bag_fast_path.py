"""The writer's fast paths for messages write exactly what mcap's Writer.add_message writes."""
from __future__ import annotations

import io
import struct

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from mgs_twin.bag import BagWriter
from mgs_twin.bag.writer import _add_message, _add_staged, _fast_path_ok


class _Topic:
    """What _add_staged reads of a topic: its channel id and MCAP sequence counter."""

    def __init__(self, channel_id: int):
        self.channel_id = channel_id
        self.sequence = 0


def _messages(n, seed=5):
    rng_i = np.random.default_rng(seed)
    out = []
    for k in range(n):
        ch = int(rng_i.integers(3))
        data = bytes(rng_i.integers(0, 256, size=int(rng_i.integers(4, 300)), dtype=np.uint8))
        t = max(int(k * 1_000_000 - rng_i.integers(0, 2) * 500_000), 0)      # not always monotone
        out.append((ch, t, data, t + 7))
    return out


@pytest.mark.parametrize("chunk_size", [1 << 20, 700])      # one chunk / many chunk rollovers
@pytest.mark.parametrize("batch", [1, 7, 64, 400])
def test_fast_paths_are_byte_identical_to_mcap(chunk_size, batch):
    files = []
    for mode in ("mcap", "fast", "staged"):
        stream = io.BytesIO()
        w = Writer(stream, chunk_size=chunk_size, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        assert _fast_path_ok(w)
        schema = w.register_schema(name="std_msgs/msg/Float64", encoding="ros2msg", data=b"float64 data")
        chans = [w.register_channel(topic=f"/t{i}", message_encoding="cdr", schema_id=schema)
                 for i in range(3)]
        topics = [_Topic(c) for c in chans]
        msgs = _messages(400)
        if mode == "staged":
            for i in range(0, len(msgs), batch):
                _add_staged(w, [(topics[ch], data, t, pt) for ch, t, data, pt in msgs[i:i + batch]])
        else:
            for ch, t, data, pt in msgs:
                args = (chans[ch], t, data, pt, topics[ch].sequence)
                topics[ch].sequence += 1
                (_add_message(w, *args) if mode == "fast" else w.add_message(*args))
        w.finish()
        files.append(stream.getvalue())
    assert files[0] == files[1] == files[2]
    summary = make_reader(io.BytesIO(files[2])).get_summary()
    assert summary.statistics.message_count == 400
    assert (chunk_size == 700) == (summary.statistics.chunk_count > 1)


def _bag_bytes(tmp_path, case, **options):
    (tmp_path / case).mkdir()
    w = BagWriter(tmp_path / case / "bag", flush_interval_s=3600, chunk_size_bytes=4096, **options)
    w.add_topic("/a", "std_msgs/msg/Float64")
    w.add_topic("/b", "std_msgs/msg/Float64")
    w.write_metadata("m", {"k": "v"})
    for k in range(1000):
        data = b"\x00\x01\x00\x00" + struct.pack("<d", k * 0.5)
        w.write("/a" if k % 3 else "/b", data, k * 1000, k * 1000 - (k % 2))
        if k == 600:
            w.write_metadata("mid", {"at": str(k)})        # between messages: order kept
            w.flush()
    info = w.close()
    assert info.message_count == 1000
    files = sorted((tmp_path / case / "bag").glob("*.mcap"))
    assert (len(files) > 1) == ("split_size_bytes" in options)
    return b"".join(p.read_bytes() for p in files)


def test_batched_writes_give_the_same_file_as_single_writes(tmp_path):
    """BagWriter(batch_messages=N) stages N messages and puts them into the chunk in one
    call: the file is byte for byte the one of writing each at once (batch 1), whatever
    N, with a mid-run flush and metadata record, a count bound on the flushes, message
    compression and a split size (where batching is off)."""
    for i, extra in enumerate(({}, {"flush_every_messages": 50},
                               {"compression_mode": "message", "compression_format": "zstd"},
                               {"split_size_bytes": 20_000})):
        ref = _bag_bytes(tmp_path, f"{i}_1", batch_messages=1, **extra)
        for n in (2, 64, 5000):
            assert _bag_bytes(tmp_path, f"{i}_{n}", batch_messages=n, **extra) == ref, (extra, n)


def test_staged_messages_count_and_go_to_disk_on_flush(tmp_path):
    """Accepted messages are counted at once and are on disk after a flush or close."""
    from mgs_twin.bag import recover
    import shutil

    w = BagWriter(tmp_path / "s", flush_interval_s=3600, batch_messages=64)
    w.add_topic("/a", "std_msgs/msg/Float64")
    for k in range(10):
        w.write("/a", b"\x00\x01\x00\x00" + struct.pack("<d", k), k)
    assert w.counts == {"/a": 10} and w.accepted_message_count == 10 and w.flushed_message_count == 0
    w.flush()
    assert w.flushed_message_count == 10
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(tmp_path / "s" / "s_0.mcap", copy / "copy_0.mcap")
    assert recover(copy).info.message_count == 10
    assert w.close().message_count == 10


def test_batch_option_range_is_checked(tmp_path):
    for bad in (0, 70_000, 2.5):
        with pytest.raises(ValueError, match=r"batch_messages=.* is out of range; allowed: integer in \[1, 65536\]"):
            BagWriter(tmp_path / f"x{bad}", batch_messages=bad)
