"""``mgs replay`` waits for acknowledgement before its publishers go (issue 14, item 4).

Observed before: the player destroyed its publishers right after the last publish,
so a subscriber that was slow or late to receive lost the tail (runs with 3,100 of
6,074 and 0 of 4,029 received) while the player printed that everything was
replayed.  Here the subscriber is a real process that the test stops (SIGSTOP) for
a while during playback, as a loaded machine or a debugger does: before the fix it
received 1,599 of 6,000; now the player waits (``--wait-for-all-acked``) and every
message arrives, or, when the wait times out, the report names the topic and
``mgs replay`` exits 1.
"""
from __future__ import annotations

import signal
import struct
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from mgs_twin import cli
from mgs_twin.bag import BagWriter
from mgs_twin.recording.replay import PlayOptions, replay_bag

pytestmark = pytest.mark.ros

SUBSCRIBER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(sys.argv[1]))
    node = rclpy.create_node("late_reader", context=ctx)
    got = []

    def on_message(m):
        got.append(m.data)
        if len(got) == 1:
            print("first", flush=True)

    node.create_subscription(Float64, "/x", on_message, QoSProfile(depth=10000))   # whole bag
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    print("ready", flush=True)
    end = time.monotonic() + float(sys.argv[2])
    while time.monotonic() < end and len(got) < int(sys.argv[3]):
        ex.spin_once(timeout_sec=0.05)
    print(len(got), int(got == [float(k) for k in range(len(got))]), flush=True)
""")

N = 3000


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("acked") / "b"
    w = BagWriter(path)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for k in range(N):
        w.write("/x", b"\x00\x01\x00\x00" + struct.pack("<d", float(k)), k * 1_000_000)
    w.close()
    return path


def _late_reader(domain_id, stop_at_s, stop_for_s, listen_s, player=None):
    """The reader process; it is stopped ``stop_at_s`` after it is ready (or, given a
    ``player`` holder, once the player has published a quarter of the bag) for
    ``stop_for_s``."""
    proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, str(domain_id), str(listen_s),
                             str(N)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"

    def pause():
        if player is None:
            time.sleep(stop_at_s)
        else:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and (
                    "p" not in player or player["p"].report.published.get("/x", 0) < N // 4):
                time.sleep(0.005)
        proc.send_signal(signal.SIGSTOP)
        time.sleep(stop_for_s)
        proc.send_signal(signal.SIGCONT)

    th = threading.Thread(target=pause, daemon=True)
    th.start()
    return proc, th


def _result(proc, th):
    th.join()
    out = [w for w in proc.communicate(timeout=60)[0].split() if w != "first"]
    return int(out[0]), out[1] == "1"


def test_a_late_subscriber_gets_the_whole_tail(bag, domain_id):
    # 3 s of bag at rate 1.5: 2 s of playback; the reader stops a quarter in, for 1 s, and
    # has half the bag to catch up on when the last message goes out (without the
    # wait: 1,264 of 3,000 received, twice)
    player = {}
    proc, th = _late_reader(domain_id, None, 1.0, listen_s=30, player=player)
    try:
        rep = replay_bag(bag, PlayOptions(rate=1.5, wait_for_subscribers_s=10,
                                          wait_for_all_acked_s=20), domain_id=domain_id,
                         log=lambda s: None, on_ready=lambda p: player.setdefault("p", p))
    finally:
        received, in_order = _result(proc, th)
    assert rep.published == {"/x": N} and rep.unconfirmed == {}
    assert received == N and in_order          # the tail too, in order


def test_a_reader_that_never_confirms_is_named(bag, domain_id, capsys):
    proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, str(domain_id), "30", str(N)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"

    def stop_at_first_message():                  # and stay stopped until the replay is over
        if proc.stdout.readline().strip() == "first":
            proc.send_signal(signal.SIGSTOP)

    th = threading.Thread(target=stop_at_first_message, daemon=True)
    th.start()
    try:
        rc = cli.main(["replay", str(bag), "--rate", "4", "--wait-for-subscribers", "10",
                       "--wait-for-all-acked", "500", "--domain", str(domain_id)])
    finally:
        th.join(timeout=10)
        proc.send_signal(signal.SIGCONT)
        proc.kill()
        proc.communicate(timeout=30)
    out = capsys.readouterr().out
    assert rc == 1
    assert "NOT CONFIRMED /x: not acknowledged by all 1 subscriber(s) within 0.5 s" in out


def test_wait_for_all_acked_counts_milliseconds_as_rosbag2(capsys):
    """rosbag2 0.26.5 (``ros2 bag play --wait-for-all-acked TIMEOUT``) takes a non-negative
    integer of milliseconds: the same here, the help names the unit and the default, and a
    fraction or a negative value is refused naming the option (exit 2, no traceback)."""
    from mgs_twin.cli import ACKED_TIMEOUT_MS, _parser

    a = _parser().parse_args(["replay", "b", "--wait-for-all-acked", "250"])
    assert a.wait_for_all_acked == 250
    assert _parser().parse_args(["replay", "b"]).wait_for_all_acked == ACKED_TIMEOUT_MS == 10_000
    with pytest.raises(SystemExit):
        _parser().parse_args(["replay", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--wait-for-all-acked MS" in out
    assert "MS milliseconds" in out and "(default 10000 ms; 0: do not wait" in out
    for bad in ("0.5", "-1", "ten"):
        assert cli.main(["replay", "nothing", "--wait-for-all-acked", bad]) == 2
        err = capsys.readouterr().err
        assert "--wait-for-all-acked" in err and "Traceback" not in err, (bad, err)
