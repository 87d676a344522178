"""An ordinary rclpy node that misbehaves on purpose (tests/test_sim_time.py).

``--mode`` picks the fault, from t = ``--after`` [s] of sim time on:

* ``stale``: stamps its command five steps in the past;
* ``twice``: publishes its command twice per step;
* ``silent``: stops publishing (the process lives on);
* ``hang``: its timer callback sleeps forever;
* ``die``: exits with code 3;
* ``now``: a subscription-driven node stamping with ``now()`` (correct when
  declared ``trigger="message"``);
* ``every_clock``: answers every ``/clock`` sample it gets (a deep subscription
  of its own: it sees the samples between its declared steps, which the gateway sends in
  a burst before the step's inputs), stamped with that sample's time;
* ``slow``: answers with the stamp of the drivetrain state it holds [ms] as its
  command, and takes ``--slow-s`` (0.5 s) of wall time over its step at ``--after``
  and, with ``--slow-count`` N > 1, at every ``--slow-every``-th step after it, N
  slow steps in all.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from mgs_interfaces.msg import CurrentReference, DrivetrainState


class Misbehaving(Node):
    def __init__(self, mode: str, after_s: float, slow_s: float = 0.5, slow_count: int = 1, slow_every: int = 5):
        super().__init__("misbehaving_controller")
        self.mode, self.after_ns = mode, int(after_s * 1e9)
        self.slow_s, self.slow_left, self.slow_every = slow_s, slow_count, slow_every
        self.pub = self.create_publisher(CurrentReference, "/mgs/controller/command", 10)
        if mode == "now":
            self.create_subscription(DrivetrainState, "/mgs/gearbox/state", self.on_state, 10)
        elif mode == "every_clock":
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            from rosgraph_msgs.msg import Clock
            self.create_subscription(DrivetrainState, "/mgs/gearbox/state", self.on_input, 10)
            self.create_subscription(Clock, "/clock", self.on_clock,
                                     QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        else:
            self.create_subscription(DrivetrainState, "/mgs/gearbox/state", self.on_input, 10)
            self.create_timer(0.001, self.on_timer)
        self.input_ns = 0
        self.next_slow_ns = self.after_ns

    def on_input(self, msg):
        self.input_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def on_clock(self, msg):
        t = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if t > 0 and t >= self.after_ns:
            self.send(t)

    def on_state(self, msg):
        self.send(self.get_clock().now().nanoseconds)

    def send(self, t_ns: int, stamp_ns=None, value=1.0):
        msg = CurrentReference(iq_ref=value)
        s = t_ns if stamp_ns is None else stamp_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(s, 1_000_000_000)
        self.pub.publish(msg)

    def on_timer(self):
        t = self.get_clock().now().nanoseconds
        if self.mode == "slow":
            if self.slow_left and t >= self.next_slow_ns:
                self.slow_left -= 1
                self.next_slow_ns = t + self.slow_every * 1_000_000      # steps of 1 ms
                time.sleep(self.slow_s)
            self.send(t, value=self.input_ns * 1e-6)
            return
        if t < self.after_ns:
            self.send(t)
            return
        if self.mode == "stale":
            self.send(t, t - 5_000_000)
        elif self.mode == "twice":
            self.send(t)
            self.send(t)
        elif self.mode == "silent":
            pass
        elif self.mode == "hang":
            time.sleep(3600)
        elif self.mode == "die":
            os._exit(3)
        else:
            self.send(t)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mode", required=True, choices=["stale", "twice", "silent", "hang", "die", "now", "ok", "slow",
                                                       "every_clock"])
    ap.add_argument("--after", type=float, default=0.01)
    ap.add_argument("--slow-s", type=float, default=0.5)
    ap.add_argument("--slow-count", type=int, default=1)
    ap.add_argument("--slow-every", type=int, default=5)
    args, ros_args = ap.parse_known_args(argv)
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = Misbehaving(args.mode, args.after, args.slow_s, args.slow_count, args.slow_every)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
