"""After a full disk: what is on disk is reported, and what was accepted is on disk in
bounded time (issue 14, item 3).

Observed before: after a disk-full stop the run printed 1,756 messages while 874
were recoverable.  The writer now tells accepted from flushed, ``messages_on_disk``
counts what ``recover`` will give back (the run prints it), and a timer-driven
``flush_if_due`` puts every accepted message on disk within 1.5 flush intervals
even when no more messages come.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

from mgs_twin.bag import recover

FULL_DISK_CHILD = textwrap.dedent("""
    import resource, signal, struct, sys
    from mgs_twin.bag import BagWriter, BagWriteError, messages_on_disk
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # EFBIG instead of being killed, as ENOSPC
    w = BagWriter(sys.argv[1], flush_every_messages=int(sys.argv[2]))
    w.add_topic("/x", "std_msgs/msg/String")
    resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    payload = b"\\x00\\x01\\x00\\x00" + struct.pack("<I", 301) + b"y" * 300 + b"\\x00"
    try:
        for n in range(100_000):
            w.write("/x", payload, n)
    except BagWriteError as exc:
        pass
    print(w.accepted_message_count, w.flushed_message_count, messages_on_disk(sys.argv[1]))
""")


def test_full_disk_reports_what_is_on_disk_and_loses_at_most_one_flush(tmp_path):
    for every in (50, 400):
        bag = tmp_path / f"full{every}"
        out = subprocess.run([sys.executable, "-c", FULL_DISK_CHILD, str(bag), str(every)],
                             capture_output=True, text=True, timeout=60)
        accepted, flushed, on_disk = map(int, out.stdout.split())
        rep = recover(bag)
        got = rep.info.message_count
        assert got == on_disk                       # reported = what recover gives back
        assert flushed <= got <= accepted
        assert accepted - got <= every              # at most the messages since the last flush
        # a half-written chunk gives back its complete records too
        assert got > flushed or accepted == flushed


IDLE_CHILD = textwrap.dedent("""
    import struct, sys, time
    from mgs_twin.bag import BagWriter
    w = BagWriter(sys.argv[1], flush_interval_s=0.2)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for k in range(50):
        w.write("/x", b"\\x00\\x01\\x00\\x00" + struct.pack("<d", k), k + 1)
    print("accepted", w.flushed_message_count, flush=True)
    while True:                         # no more messages; the recorder's timer does this
        w.flush_if_due()
        time.sleep(0.1)
""")


def test_accepted_messages_reach_the_disk_when_messages_stop(tmp_path):
    bag = tmp_path / "idle"
    proc = subprocess.Popen([sys.executable, "-c", IDLE_CHILD, str(bag)], stdout=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stdout.readline().split()
        assert line[0] == "accepted" and int(line[1]) < 50      # still in the open chunk
        time.sleep(0.2 * 1.5 + 0.15)                             # 1.5 intervals and a margin
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    assert recover(bag).info.message_count == 50
