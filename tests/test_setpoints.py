"""Set-points and load on ordinary topics (mgs_twin/simtime/setpoints.py): applied at the
next step boundary, at the same step for every participant, recorded; refused outside the
scenario's limits."""
import hashlib

import pytest
import rclpy
from std_msgs.msg import Float64

from mgs_twin.simtime import OrdinaryNode  # noqa: F401 - the package the set-points live in

pytestmark = pytest.mark.ros


class Publisher:
    """An ordinary node in another context on the twin's domain (as a user's script would be)."""

    def __init__(self, domain_id):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("user_setpoints", context=self.ctx)
        self.pubs = {}

    def publish(self, twin, topic, value):
        if topic not in self.pubs:
            self.pubs[topic] = self.node.create_publisher(Float64, topic, 10)
            twin.wait_until(lambda: self.pubs[topic].get_subscription_count() >= 1, 10.0, f"a subscriber of {topic}")
        self.pubs[topic].publish(Float64(data=value))

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def digest(twin):
    h = hashlib.sha256()
    for stamp, data in sorted(twin.probe.received["drivetrain"]):
        h.update(stamp.to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def test_a_load_on_the_topic_lands_at_the_next_step_and_equals_set_load(mgs_twin):
    a = mgs_twin("default", physics="trivial", duration_s=0.2, ports=("drivetrain",))
    a.run_until(0.1)
    user = Publisher(a.domain_id)
    try:
        user.publish(a, "/mgs/load/torque", 8.0)
        a.wait_until(lambda: a.setpoints.applied, 10.0, "the set-point applied")
        user.publish(a, "/mgs/load/torque", 12.0)              # beyond the brake's 10 N*m
        user.publish(a, "/mgs/setpoint/speed", float("nan"))
        a.wait_until(lambda: len(a.setpoints.refused) == 2, 10.0, "two set-points refused")
    finally:
        user.close()
    (e,) = a.setpoints.applied
    assert (e.effective_ns, e.port, e.value) == (100_000_000, "load_torque", 8.0)
    assert "/mgs/load/torque: 12.0 N*m is outside the scenario's limits [0, 10] N*m" in a.setpoints.refused[0].reason
    assert "/mgs/setpoint/speed: nan rad/s is outside" in a.setpoints.refused[1].reason
    a.run_until(0.2)
    b = mgs_twin("default", physics="trivial", duration_s=0.2, ports=("drivetrain",))
    b.run_until(0.1)
    assert b.set_load(8.0) == pytest.approx(0.1)
    b.run_until(0.2)
    assert digest(a) == digest(b)
    # the bag has what was received and what was applied
    a.close()
    from mgs_twin.bag.info import info
    topics = info(a.bag_dir).topics
    assert topics["/mgs/load/torque"].message_count == 2
    assert topics["/mgs/setpoint/speed"].message_count == 1
    assert topics["/mgs/setpoint/applied"].message_count == 1


def test_set_points_reach_an_ordinary_node_on_the_operating_point_topic(mgs_twin):
    """The twin's own controller replaced by an ordinary node: the speed set-point from a
    topic reaches it on /mgs/operating_point/speed_ref at the step it is applied."""
    import sys
    from pathlib import Path
    from mgs_twin.simtime import OrdinaryNode as ON
    script = Path(__file__).resolve().parents[1] / "examples" / "sim_time_pi_timer.py"
    twin = mgs_twin("default", replace={"controller": ON(node="pi_speed_controller")}, duration_s=0.4,
                    ports=("drivetrain", "command"), record=False)
    twin.spawn("controller", [sys.executable, str(script), "--ros-args", "-p", "use_sim_time:=true"])
    twin.run_until(0.2)
    user = Publisher(twin.domain_id)
    try:
        user.publish(twin, "/mgs/setpoint/speed", 0.0)
        twin.wait_until(lambda: twin.setpoints.applied, 10.0, "the set-point applied")
    finally:
        user.close()
    assert twin.setpoints.applied[0].effective_ns == 200_000_000
    cmd = twin.collect("command", 0.2, 0.4)
    # reference 0 from t = 0.2 s: the node's answer at /clock = 0.2 s (applied from 0.201 s) brakes
    assert cmd["iq_ref"][cmd["t"] >= 0.2015].max() < 0.0
