"""A bag being written is never rewritten under its writer (issue 14, item 1).

Observed: ``mgs bag recover`` on a bag still being written replaced the file
under the writer; the run then reported 24,149 messages while the .mcap held
2,685.  The writer now holds an flock on the bag folder; recover refuses,
naming the writing process, and changes nothing; once the writer is gone
(killed: the kernel drops the lock) recover works and keeps the original.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

from mgs_twin import cli
from mgs_twin.bag import BagInUseError, BagWriter, info, lock_holder, read_messages, recover

CHILD = textwrap.dedent("""
    import struct, sys, time
    from mgs_twin.bag import BagWriter
    bag = BagWriter(sys.argv[1], flush_every_messages=100)
    bag.add_topic("/x", "std_msgs/msg/Float64")
    k = 0
    while True:                       # runs until killed
        bag.write("/x", b"\\x00\\x01\\x00\\x00" + struct.pack("<d", float(k)), (k + 1) * 1000)
        k += 1
        if k == 1000:
            print("written", flush=True)
        if k >= 1000:
            time.sleep(0.001)
""")


def test_recover_refuses_a_bag_being_written_and_works_after_the_writer_died(tmp_path, capsys):
    bag = tmp_path / "live"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(bag)], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "written"
        holder = lock_holder(bag)
        assert holder is not None and f"pid {proc.pid}" in holder and "writing" in holder
        before = sorted(p.name for p in bag.iterdir())
        with pytest.raises(BagInUseError, match=rf"in use: pid {proc.pid} .* holds its lock"):
            recover(bag)
        assert cli.main(["bag", "recover", str(bag)]) == 2
        err = capsys.readouterr().err
        assert f"pid {proc.pid}" in err and "being written" in err
        # readers say it is being written, not that it is broken
        assert cli.main(["bag", "info", str(bag)]) == 2
        assert "being written" in capsys.readouterr().err
        assert sorted(p.name for p in bag.iterdir()) == before       # nothing replaced
        size = (bag / "live_0.mcap").stat().st_size
        time.sleep(0.3)
        assert (bag / "live_0.mcap").stat().st_size > size          # the writer goes on
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    assert lock_holder(bag) is None                                   # the kernel dropped it
    original = (bag / "live_0.mcap").read_bytes()
    rep = recover(bag)
    assert rep.info.message_count >= 1000
    assert (bag / "live_0.mcap.broken").read_bytes() == original      # kept, byte for byte
    assert not (bag / ".mgs_bag.lock").exists()
    values = [m.data for m in read_messages(bag)]
    assert len(values) == rep.info.message_count


def test_two_writers_of_one_folder_and_recover_in_the_same_process(tmp_path):
    w = BagWriter(tmp_path / "b")
    w.add_topic("/x", "std_msgs/msg/Float64")
    with pytest.raises(BagInUseError, match="in use"):
        recover(tmp_path / "b")
    w.write("/x", b"\x00\x01\x00\x00" + bytes(8), 1)
    w.close()
    assert lock_holder(tmp_path / "b") is None
    assert not (tmp_path / "b" / ".mgs_bag.lock").exists()     # a closed bag holds no lock file
    assert recover(tmp_path / "b").changed is False


def test_originals_deleted_only_when_asked(tmp_path):
    w = BagWriter(tmp_path / "k", flush_every_messages=10)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for k in range(50):
        w.write("/x", b"\x00\x01\x00\x00" + bytes(8), k)
    w.flush()
    data = (tmp_path / "k" / "k_0.mcap").read_bytes()
    w._abandon()                          # as if its process had died: file and lock let go
    for keep in (True, False):
        bag = tmp_path / f"copy_{keep}"
        bag.mkdir()
        (bag / f"copy_{keep}_0.mcap").write_bytes(data)
        args = ["bag", "recover", str(bag)] + ([] if keep else ["--no-keep-original"])
        assert cli.main(args) == 0
        assert (bag / f"copy_{keep}_0.mcap.broken").exists() is keep
        assert info(bag).message_count == 50
