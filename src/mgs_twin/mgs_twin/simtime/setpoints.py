"""Set-points and load on ordinary topics (issue 13, item 2).

Any node may set the twin's operating point by publishing ``std_msgs/Float64``
on (relative to the twin's namespace, SI units):

==========================  ================  ====================================
topic                       scenario port     allowed (the scenario's limits)
==========================  ================  ====================================
``setpoint/speed``          ``speed_ref``     0 .. rated speed (1500 rpm) [rad/s]
``load/torque``             ``load_torque``   0 .. the brake's 10 N*m [N*m]
``fault/crack_depth``       ``crack_depth``   [0, 1) [1]
==========================  ================  ====================================

A value is applied at the next exchange-step boundary that no participant
has passed when it is received, at the same step for every participant (an
:class:`~mgs_twin.lockstep.schedule.Event` added to every participant's schedule of
this process; with participants in other processes, at the coordinator's
horizon, carried in its next grant, the internal mechanism).  Each applied
value is published as ``mgs_interfaces/ScenarioEvent`` on ``setpoint/applied``
(recorded in the bag) and kept in :attr:`SetpointNode.applied`.  A value
outside the limits, or not finite, is refused: logged as an error naming
topic, value and limits, kept in :attr:`SetpointNode.refused`, never applied.

Which step a value lands at depends on when it arrives: a node in the loop
that publishes it in its step k (before its outputs of step k) lands at a
step fixed by the schedule; a free-running publisher lands wherever the twin
is.  Either way the step is recorded.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence

from rclpy.node import Node
from std_msgs.msg import Float64

from mgs_interfaces.msg import ScenarioEvent

from mgs_twin.lockstep.protocol import CONTROL_QOS
from ..scenario import MAX_BRAKE_NM, RATED_SPEED_RPM, RPM_TO_RAD_S
from mgs_twin.lockstep.schedule import Event

#: topic (relative) -> (port, lower bound, upper bound, upper bound included, unit)
SETPOINT_TOPICS = {
    "setpoint/speed": ("speed_ref", 0.0, RATED_SPEED_RPM * RPM_TO_RAD_S, True, "rad/s"),
    "load/torque": ("load_torque", 0.0, MAX_BRAKE_NM, True, "N*m"),
    "fault/crack_depth": ("crack_depth", 0.0, 1.0, False, "1"),
}
APPLIED_TOPIC = "setpoint/applied"


@dataclass(frozen=True)
class Refused:
    """A set-point that was not applied, and why."""

    topic: str
    value: float
    reason: str


class SetpointNode(Node):
    """Takes set-points from topics and applies them to the twin (see the module docstring).

    Parameters
    ----------
    cores : callable
        Returns the :class:`~mgs_twin.lockstep.schedule.ParticipantCore` of every
        participant, when all run in this process; None otherwise.
    coordinator : callable
        Returns the :class:`~mgs_twin.lockstep.protocol.CoordinatorNode` (its ``events``
        list records what was applied; it carries the event when ``cores`` is None).
    """

    def __init__(self, cores: Callable[[], Optional[Sequence]], coordinator: Callable, *,
                 namespace: str = "mgs", context=None):
        super().__init__("setpoints", namespace=namespace, context=context)
        self._cores = cores
        self._coordinator = coordinator
        self._ns = "/" + namespace.strip("/")
        self.applied: List[Event] = []
        self.refused: List[Refused] = []
        self._applied_pub = self.create_publisher(ScenarioEvent, APPLIED_TOPIC, CONTROL_QOS)
        for topic in SETPOINT_TOPICS:
            self.create_subscription(Float64, topic, lambda msg, topic=topic: self.on_setpoint(topic, msg.data),
                                     CONTROL_QOS)

    def on_setpoint(self, topic: str, value: float) -> Optional[Event]:
        """Apply ``value`` received on ``topic`` (relative name); None when refused."""
        port, lo, hi, hi_ok, unit = SETPOINT_TOPICS[topic]
        full = f"{self._ns}/{topic}"
        inside = math.isfinite(value) and lo <= value and (value <= hi if hi_ok else value < hi)
        if not inside:
            bound = f"[{lo:g}, {hi:g}{']' if hi_ok else ')'}"
            why = f"{full}: {value!r} {unit} is outside the scenario's limits {bound} {unit}: refused, not applied"
            self.refused.append(Refused(full, value, why))
            self.get_logger().error(why)
            return None
        coordinator = self._coordinator()
        if coordinator is None or not coordinator.started or coordinator.done.done():
            why = f"{full}: {value!r} {unit} arrived while the twin is not running: refused, not applied"
            self.refused.append(Refused(full, value, why))
            self.get_logger().error(why)
            return None
        cores = self._cores()
        if cores:
            t = max(c.t_ns for c in cores)                # the next boundary nobody has passed
            for c in cores:
                last = c.schedule.events
                same = [e.effective_ns for e in last if e.port == port]
                t = max([t, *same])
            event = Event(t, port, float(value))
            for c in cores:
                c.schedule.add(event)
            coordinator.events.append(event)
        else:
            event = coordinator.schedule_event(port, float(value))
        self.applied.append(event)
        self._applied_pub.publish(ScenarioEvent(effective_ns=event.effective_ns, port=port, value=float(value)))
        return event
