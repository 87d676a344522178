"""Ordinary ROS 2 nodes in the loop: sim-time lock-step on ``/clock`` (issue 13).

:mod:`mgs_twin.simtime.spec` declares an ordinary node (no ROS imported);
:mod:`mgs_twin.simtime.gateway` holds the gateway and the bridge participants.
The contract a node may rely on is docs/external-nodes.md.
"""
from .spec import OPERATING_POINT_TOPICS, REPLY, TRIGGERS, OrdinaryNode, SimTimeError

__all__ = ["OPERATING_POINT_TOPICS", "REPLY", "TRIGGERS", "OrdinaryNode", "SimTimeError"]
