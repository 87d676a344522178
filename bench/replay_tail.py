"""What reaches a slow or late reader of ``mgs replay``: with and without the ack wait.

Not a speed benchmark: it prints, per case, how many of the bag's messages a
reader in another process received, with ``--wait-for-all-acked`` 0 (the
publishers go at once, as before issue 14) and 20 s.  Two readers
(keep-last 10,000, reliable; ``std_msgs/Float64`` on ``/x``):

* ``late``: the reader process is stopped (SIGSTOP) a quarter into the
  playback for 1 s (a loaded machine, a debugger): it has half the bag to
  catch up on when the last message goes out;
* ``slow``: the reader takes ``--slow-ms`` per message in its callback: it
  has received (and acknowledged) samples it has not taken yet when the
  player ends.

    .venv/bin/python bench/replay_tail.py [--messages 3000] [--rate 1.5] [--slow-ms 2]

The machine's load is printed beside (``os.getloadavg``): the shared machine
changes the figures.
"""
from __future__ import annotations

import argparse
import os
import signal
import struct
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from pathlib import Path

from _machine import print_reference

READER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(sys.argv[1]))
    node = rclpy.create_node("bench_reader", context=ctx)
    slow, n, got = float(sys.argv[2]), int(sys.argv[3]), []
    def cb(m):
        got.append(m.data)
        if slow:
            time.sleep(slow)
    node.create_subscription(Float64, "/x", cb, QoSProfile(depth=10000))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    print("ready", flush=True)
    end = time.monotonic() + float(sys.argv[4])
    while time.monotonic() < end and len(got) < n:
        ex.spin_once(timeout_sec=0.05)
    print(len(got), flush=True)
""")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=3000)
    ap.add_argument("--rate", type=float, default=1.5)
    ap.add_argument("--slow-ms", type=float, default=2.0)
    a = ap.parse_args()
    print_reference()    # not a speed figure: the machine's state beside the counts

    from mgs_twin.bag import BagWriter
    from mgs_twin.lockstep.domain import private_domain
    from mgs_twin.recording.replay import PlayOptions, replay_bag

    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "b"
        w = BagWriter(bag)
        w.add_topic("/x", "std_msgs/msg/Float64")
        for k in range(a.messages):
            w.write("/x", b"\x00\x01\x00\x00" + struct.pack("<d", float(k)), k * 1_000_000)
        w.close()
        print(f"{a.messages} messages, 1 ms apart, played at rate {a.rate:g}; "
              f"load {os.getloadavg()[0]:.1f}")
        for case in ("late", "slow"):
            for wait in (0.0, 20.0):
                with private_domain() as d:
                    slow = a.slow_ms * 1e-3 if case == "slow" else 0.0
                    proc = subprocess.Popen([sys.executable, "-c", READER, str(d), str(slow),
                                             str(a.messages), "60"], stdout=subprocess.PIPE,
                                            text=True)
                    assert proc.stdout.readline().strip() == "ready"
                    holder = {}

                    def stop():
                        while "p" not in holder or holder["p"].report.published.get(
                                "/x", 0) < a.messages // 4:
                            time.sleep(0.005)
                        proc.send_signal(signal.SIGSTOP)
                        time.sleep(1.0)
                        proc.send_signal(signal.SIGCONT)

                    th = threading.Thread(target=stop, daemon=True)
                    if case == "late":
                        th.start()
                    rep = replay_bag(bag, PlayOptions(rate=a.rate, wait_for_subscribers_s=10,
                                                      wait_for_all_acked_s=wait),
                                     domain_id=d, log=lambda s: None,
                                     on_ready=lambda p: holder.setdefault("p", p))
                    if case == "late":
                        th.join()
                    got = int(proc.communicate(timeout=120)[0].split()[-1])
                    print(f"  {case:4s} reader, wait for acks {wait:4.0f} s: received {got:5d} "
                          f"of {a.messages} (waited {rep.acked_wait_s:.2f} s, unconfirmed: "
                          f"{sorted(rep.unconfirmed) or 'none'}; load {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
