"""An ordinary rclpy PI speed controller driven by its input subscription (issue 13, example b).

The same PI law as ``sim_time_pi_timer.py``, written the other common way:
the node computes in the callback of the drivetrain state it subscribes to
and stamps its command with the stamp of that state (the sample it
answers).  It runs with ``use_sim_time:=true`` like any node beside a
simulator; it needs no timer.  Declared to the twin as
``OrdinaryNode(trigger="message")``: the twin publishes ``/clock`` before
the inputs of the step (docs/external-nodes.md).
"""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import Float64

from mgs_interfaces.msg import CurrentReference, DrivetrainState


class SubscriberPISpeedController(Node):
    def __init__(self):
        super().__init__("pi_speed_controller_sub")
        self.declare_parameter("crossover", 20.0)        # omega_c [rad/s]
        self.declare_parameter("inertia", 0.063)         # J_d [kg m^2]
        self.declare_parameter("torque_constant", 0.7875)  # K_t [N m/A]
        self.declare_parameter("iq_max", 25.0)           # [A]
        self.declare_parameter("period", 0.001)          # dt [s], the twin's exchange step
        wc = self.get_parameter("crossover").value
        self.kp = wc * self.get_parameter("inertia").value / self.get_parameter("torque_constant").value
        self.ki = self.kp * wc / 4.0
        self.iq_max = self.get_parameter("iq_max").value
        self.dt = self.get_parameter("period").value
        self.integral = 0.0
        self.get_logger().info(f"PI speed loop: K_P = {self.kp:.4f} A s/rad, K_I = {self.ki:.4f} A/rad, "
                               f"period {self.dt:g} s")
        self.ref = None
        self.create_subscription(Float64, "/mgs/operating_point/speed_ref", self.on_ref, 10)
        self.create_subscription(DrivetrainState, "/mgs/gearbox/state", self.on_state, 10)
        self.pub = self.create_publisher(CurrentReference, "/mgs/controller/command", 10)

    def on_ref(self, msg: Float64) -> None:
        self.ref = msg.data

    def on_state(self, msg: DrivetrainState) -> None:
        if self.ref is None:
            return
        error = self.ref - msg.motor_speed
        unlimited = self.kp * error + self.integral
        iq = min(max(unlimited, -self.iq_max), self.iq_max)
        if iq == unlimited or error * (unlimited - iq) < 0.0:
            self.integral += self.ki * self.dt * error
        out = CurrentReference(iq_ref=iq, id_ref=0.0)
        out.header.stamp = msg.header.stamp
        self.pub.publish(out)


def main(argv=None) -> int:
    rclpy.init(args=argv)
    node = SubscriberPISpeedController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
