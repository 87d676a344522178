"""Recover salvages records, not chunks; keeps compression; reports CRC failures; writes
nothing on a healthy bag (issue 14, item 2).

Observed before: the complete messages inside a cut chunk were dropped (399 of 399
at a 10 % cut); a zstd bag came back uncompressed; a chunk whose CRC failed gave
"nothing to repair", rc 0; "nothing to repair" still rewrote metadata.yaml, turning
v4-v8 into v9 and ros_distro into jazzy.
"""
from __future__ import annotations

import struct

import pytest
import yaml

from mcap.reader import make_reader

from mgs_twin import cli
from mgs_twin.bag import BagWriter, format_recovery, info, read_messages, recover

HDR = b"\x00\x01\x00\x00"


def _one_chunk_killed(tmp_path, compression, n=400):
    """n messages in one open chunk, flushed (fsync) but the writer never closed."""
    w = BagWriter(tmp_path / "src", compression=compression, flush_interval_s=3600)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for k in range(n):
        w.write("/x", HDR + struct.pack("<d", float(k)), (k + 1) * 1000)
    w.flush()
    data = (tmp_path / "src" / "src_0.mcap").read_bytes()
    w._abandon()
    return data


def _bag_with(tmp_path, name, data):
    bag = tmp_path / name
    bag.mkdir()
    (bag / f"{name}_0.mcap").write_bytes(data)
    return bag


def _values(bag):
    return [struct.unpack("<d", m.data[4:])[0] for m in read_messages(bag)]


def test_cut_chunk_gives_back_every_complete_message(tmp_path):
    data = _one_chunk_killed(tmp_path, "none")
    record = 31 + 12                                   # a Float64 message record [B]
    first = data.index(HDR + struct.pack("<d", 0.0)) - 31      # its first message record
    for fraction in (0.1, 0.5, 0.97):
        cut = int(len(data) * fraction)
        bag = _bag_with(tmp_path, f"cut{int(fraction * 100)}", data[:cut])
        rep = recover(bag)
        complete = min(400, max(0, (cut - first) // record))
        assert _values(bag) == [float(k) for k in range(complete)], fraction   # all, exactly
        if complete < 400:                             # the cut is inside the chunk
            assert rep.files[0].messages_from_cut_chunk == complete
            assert "complete messages read from it" in format_recovery(rep)


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compression_is_kept(tmp_path, compression):
    data = _one_chunk_killed(tmp_path, compression, n=3000)
    bag = _bag_with(tmp_path, "c", data)
    recover(bag)
    assert info(bag).files[0].compression == compression
    assert _values(bag) == [float(k) for k in range(3000)]


def test_zstd_cut_chunk_gives_back_its_complete_blocks(tmp_path):
    """A cut zstd chunk yields what its complete compressed blocks hold (a zstd frame
    decodes block by block; 128 kB blocks), never an altered message."""
    data = _one_chunk_killed(tmp_path, "zstd", n=20000)        # ~860 kB uncompressed
    chunk_end = len(data) - 9 - 2 - 4 - 20000 * 16         # the message index follows it
    bag = _bag_with(tmp_path, "z", data[:int(chunk_end * 0.9)])
    rep = recover(bag)
    got = _values(bag)
    assert got == [float(k) for k in range(len(got))]
    assert 10000 <= len(got) < 20000 and rep.files[0].messages_from_cut_chunk == len(got)


def test_crc_failure_is_skipped_reported_and_the_rest_read(tmp_path, capsys):
    w = BagWriter(tmp_path / "crc", flush_every_messages=100)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for k in range(1000):
        w.write("/x", HDR + struct.pack("<d", float(k)), (k + 1) * 1000)
    w.close()
    path = tmp_path / "crc" / "crc_0.mcap"
    with open(path, "rb") as f:
        third = make_reader(f).get_summary().chunk_indexes[3]
    raw = bytearray(path.read_bytes())
    raw[third.chunk_start_offset + third.chunk_length - 20] ^= 0x10      # in a message's data
    path.write_bytes(bytes(raw))
    assert cli.main(["bag", "recover", str(tmp_path / "crc")]) == 0
    out = capsys.readouterr().out
    assert "CRC mismatch: skipped with its 100 messages" in out and "1 damaged chunk(s)" in out
    got = _values(tmp_path / "crc")
    assert got == [float(k) for k in range(1000) if not 300 <= k < 400]   # chunk 3 only


def test_garbage_metadata_is_regenerated(tmp_path):
    w = BagWriter(tmp_path / "g")
    w.add_topic("/x", "std_msgs/msg/Float64")
    w.write("/x", HDR + bytes(8), 5)
    w.close()
    (tmp_path / "g" / "metadata.yaml").write_bytes(b"\x00\xff garbage")
    rep = recover(tmp_path / "g")
    assert rep.repaired == () and rep.metadata.startswith("regenerated")
    assert (tmp_path / "g" / "metadata.yaml.broken").read_bytes() == b"\x00\xff garbage"
    assert info(tmp_path / "g").message_count == 1


@pytest.mark.parametrize("version,distro", [(4, "foxy"), (8, "humble"), (9, "jazzy")])
def test_healthy_bag_of_any_version_is_left_alone(tmp_path, capsys, version, distro):
    w = BagWriter(tmp_path / "h")
    w.add_topic("/x", "std_msgs/msg/Float64")
    w.write("/x", HDR + bytes(8), 5)
    w.close()
    meta = tmp_path / "h" / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text())
    doc["rosbag2_bagfile_information"]["version"] = version
    doc["rosbag2_bagfile_information"]["ros_distro"] = distro
    meta.write_text(yaml.safe_dump(doc, sort_keys=False))
    before = {p.name: p.read_bytes() for p in (tmp_path / "h").iterdir()}
    assert cli.main(["bag", "recover", str(tmp_path / "h")]) == 0
    assert "nothing to repair" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in (tmp_path / "h").iterdir()} == before
