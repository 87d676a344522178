"""An ordinary rclpy PI speed controller, run by a sim-time timer (issue 13, example a).

Nothing here knows the twin's lock-step protocol: the node runs with
``use_sim_time:=true``, subscribes to the twin's drivetrain state
(``/mgs/gearbox/state``, ``mgs_interfaces/DrivetrainState``) and speed
reference (``/mgs/operating_point/speed_ref``, ``std_msgs/Float64`` [rad/s]),
and publishes the q-axis current reference (``/mgs/controller/command``,
``mgs_interfaces/CurrentReference`` [A]) from a timer of period dt = 1 ms,
stamped with its clock.  The twin advances ``/clock`` one step at a time and
waits for this node's message of each step (docs/external-nodes.md).

The law is the one of ``pi_speed_controller.py`` (discrete PI with
conditional-integration anti-windup, paper Eq. 4 for the torque constant):

    e_k = w_ref,k - w_m,k
    i_q*_k = sat(K_P e_k + I_k, +-i_max),   I_{k+1} = I_k + K_I dt e_k

Run it beside a twin: ``python examples/sim_time_pi_timer.py --ros-args -p use_sim_time:=true``
(``TwinHandle.spawn`` does that with the twin's ``ROS_DOMAIN_ID``).
"""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import Float64

from mgs_interfaces.msg import CurrentReference, DrivetrainState


class TimerPISpeedController(Node):
    def __init__(self):
        super().__init__("pi_speed_controller")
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
        self.speed = None
        self.ref = None
        self.create_subscription(DrivetrainState, "/mgs/gearbox/state", self.on_state, 10)
        self.create_subscription(Float64, "/mgs/operating_point/speed_ref", self.on_ref, 10)
        self.pub = self.create_publisher(CurrentReference, "/mgs/controller/command", 10)
        self.create_timer(self.dt, self.on_timer)

    def on_state(self, msg: DrivetrainState) -> None:
        self.speed = msg.motor_speed

    def on_ref(self, msg: Float64) -> None:
        self.ref = msg.data

    def on_timer(self) -> None:
        if self.speed is None or self.ref is None:
            return
        error = self.ref - self.speed
        unlimited = self.kp * error + self.integral
        iq = min(max(unlimited, -self.iq_max), self.iq_max)
        if iq == unlimited or error * (unlimited - iq) < 0.0:
            self.integral += self.ki * self.dt * error
        msg = CurrentReference(iq_ref=iq, id_ref=0.0)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub.publish(msg)


def main(argv=None) -> int:
    rclpy.init(args=argv)
    node = TimerPISpeedController()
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
