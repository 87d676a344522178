"""rosbag2's compression in the writer (``--compression-mode file|message``): a clean bag
reads back (project reader and rosbags agree), and a writer killed mid-run with file
compression leaves closed ``.mcap.zstd`` files and an open ``.mcap`` that
:func:`recover` turns into one plain bag with every flushed message."""
from __future__ import annotations

import struct
import textwrap

import pytest

from mgs_twin.bag import BagWriter, check_metadata, info, read_messages, recover

CHILD = textwrap.dedent("""
    import struct, sys
    from mgs_twin.bag import BagWriter
    bag = BagWriter(sys.argv[1], flush_every_messages=200, split_size_bytes=32 * 1024,
                    compression_mode="file", compression_format="zstd")
    bag.add_topic("/x", "std_msgs/msg/Float64")
    last, k = -1, 0
    while True:                       # runs until killed
        bag.write("/x", b"\\x00\\x01\\x00\\x00" + struct.pack("<d", k * 0.5), (k + 1) * 1_000_000)
        k += 1
        if bag.flushed_message_count != last:
            last = bag.flushed_message_count
            print(last, flush=True)
""")


def _values(bag):
    return [struct.unpack_from("<d", m.data, 4)[0] for m in read_messages(bag)]


@pytest.mark.parametrize("mode", ["file", "message"])
def test_clean_bag_reads_back(tmp_path, mode):
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "b"
    w = BagWriter(bag, split_size_bytes=8192, compression_mode=mode, compression_format="zstd")
    w.add_topic("/x", "std_msgs/msg/Float64")
    for k in range(3000):
        w.write("/x", b"\x00\x01\x00\x00" + struct.pack("<d", k * 0.5), (k + 1) * 1_000_000)
    bi = w.close()
    assert bi.message_count == 3000 and len(bi.files) >= 3
    assert _values(bag) == [k * 0.5 for k in range(3000)]
    with Reader(bag) as r:
        assert [struct.unpack_from("<d", d, 4)[0] for _, _, d in r.messages()] == _values(bag)
    assert check_metadata(bi) == []
    suffix = ".mcap.zstd" if mode == "file" else ".mcap"
    assert all(f.path.endswith(suffix) for f in bi.files)


def test_writer_options_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="compression_mode='folder'"):
        BagWriter(tmp_path / "a", compression_mode="folder", compression_format="zstd")
    with pytest.raises(ValueError, match="a mode needs the format zstd"):
        BagWriter(tmp_path / "b", compression_mode="file")
    with pytest.raises(ValueError, match="compression_format='lz4' is not allowed"):
        BagWriter(tmp_path / "c", compression_mode="file", compression_format="lz4")


def test_killed_file_compressed_writer_is_recovered(tmp_path, kill_after_flush):
    bag = tmp_path / "killed"
    last = kill_after_flush(CHILD, [bag], 6000, 60.0)     # SIGKILL at >= 6000 flushed (or after 60 s)
    packed = sorted(p.name for p in bag.glob("*.mcap.zstd"))
    assert len(packed) >= 2 and not (bag / "metadata.yaml").exists()
    rep = recover(bag)
    bi = info(bag)
    assert {f.path for f in bi.files} >= {p[:-len(".zstd")] for p in packed}
    values = _values(bag)
    assert len(values) >= last
    assert values == [k * 0.5 for k in range(len(values))]       # every file, in order, nothing lost
    assert check_metadata(bi) == []
    assert sorted(p.name for p in bag.glob("*.mcap.zstd")) == packed   # kept (keep_original)
    assert rep.info.message_count == len(values)
