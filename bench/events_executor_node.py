"""The timer-driven PI example (examples/sim_time_pi_timer.py), the same node class, spun by
``rclpy.experimental.EventsExecutor`` instead of rclpy's default SingleThreadedExecutor.

Only for the extra row of bench/external_node.py (what a node on the event executor gets);
the examples themselves stay ordinary rclpy nodes on the default executor.

    python bench/events_executor_node.py --ros-args -p use_sim_time:=true
"""
from __future__ import annotations

import sys
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from sim_time_pi_timer import TimerPISpeedController  # noqa: E402


def main(argv=None) -> int:
    rclpy.init(args=argv)
    node = TimerPISpeedController()
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            # with a timeout: spin() without one busy-waits here (notes/ros-wheels.md)
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
