"""What an ordinary node in the loop is declared as (no ROS imported here).

See :mod:`mgs_twin.simtime.gateway` and docs/external-nodes.md.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

from ..scenario import SCENARIO_PORTS

#: The pseudo-input of a bridge: the ordinary node's outputs for the step.
REPLY = "@ordinary"

#: Topics (relative to the twin's namespace) on which ordinary nodes read scenario ports [SI].
OPERATING_POINT_TOPICS = {"speed_ref": "operating_point/speed_ref",
                          "load_torque": "operating_point/load_torque",
                          "crack_depth": "operating_point/crack_depth",
                          "torque_ref": "operating_point/torque_ref"}

TRIGGERS = ("timer", "message")


class SimTimeError(ValueError):
    """A declaration of ordinary nodes that cannot work (names what is wrong)."""


@dataclass(frozen=True)
class OrdinaryNode:
    """An unmodified ROS node that takes a participant's place, lock-stepped on ``/clock``.

    Parameters
    ----------
    node : str
        Its ROS node name, used in messages (optional; the publisher found on
        the output topic is named too).
    inputs, outputs : tuple of str, optional
        Ports it reads and writes; default those of the participant it
        replaces.  Message ports are read on their topics
        (``conversions.PORTS``), scenario ports on ``operating_point/<port>``.
    trigger : "timer" or "message"
        What makes the node compute: a sim-time timer (inputs arrive before
        ``/clock``) or the arrival of an input (``/clock`` arrives first).
    step_timeout_s : float
        Wall time [s] the twin waits for the node's outputs of one step before
        the run fails naming the node and the topic.
    period_steps : int
        The node's period in exchange steps N (its timer period N dt, e.g. a
        5 ms controller at a 1 ms exchange: 5).  The twin waits for its
        outputs only at its steps k = j N (j >= 1) and holds the last ones in
        between (zero-order hold); ``/clock`` advances every step, its inputs
        are sent at its steps only (rclpy takes one message per subscription
        and wait: inputs of the steps between would still be queued when its
        timer fires).  Timer-driven nodes only (a subscription-driven node
        answers every input it gets); nodes that share an input topic share
        their period.
    """

    node: str = ""
    inputs: Optional[Tuple[str, ...]] = None
    outputs: Optional[Tuple[str, ...]] = None
    trigger: str = "timer"
    step_timeout_s: float = 2.0
    period_steps: int = 1

    def resolved(self, default_inputs: Sequence[str], default_outputs: Sequence[str]) -> "OrdinaryNode":
        """This declaration with the ports filled in, checked."""
        if self.trigger not in TRIGGERS:
            raise SimTimeError(f"ordinary node {self.node or '?'}: trigger must be one of {list(TRIGGERS)}, "
                               f"got {self.trigger!r}")
        if not (isinstance(self.step_timeout_s, (int, float)) and self.step_timeout_s > 0):
            raise SimTimeError(f"ordinary node {self.node or '?'}: step_timeout_s must be > 0 [s], "
                               f"got {self.step_timeout_s!r}")
        n = self.period_steps
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise SimTimeError(f"ordinary node {self.node or '?'}: period_steps must be an integer >= 1 "
                               f"(its period in exchange steps), got {n!r}")
        if n > 1 and self.trigger != "timer":
            raise SimTimeError(f"ordinary node {self.node or '?'}: period_steps={n} needs trigger='timer' "
                               f"(a subscription-driven node answers every input it gets, at every step)")
        ins = tuple(self.inputs if self.inputs is not None else default_inputs)
        outs = tuple(self.outputs if self.outputs is not None else default_outputs)
        from mgs_twin.wire.conversions import PORTS
        bad = [p for p in ins if p not in PORTS and p not in SCENARIO_PORTS] + [p for p in outs if p not in PORTS]
        if bad:
            raise SimTimeError(f"ordinary node {self.node or '?'}: unknown ports {bad}; topic ports "
                               f"{sorted(PORTS)}, scenario ports (inputs only) {sorted(SCENARIO_PORTS)}")
        if not outs:
            raise SimTimeError(f"ordinary node {self.node or '?'}: no outputs: the twin would have nothing "
                               f"to wait for")
        return OrdinaryNode(self.node, ins, outs, self.trigger, float(self.step_timeout_s), n)

    def due(self, k: int) -> bool:
        """Whether the node computes at exchange step k (k >= 1: step 0 is never released)."""
        return k >= 1 and k % self.period_steps == 0




def check_together(decls) -> int:
    """The period every ordinary node of one twin shares (``decls``: participant name ->
    :class:`OrdinaryNode`); raises :class:`SimTimeError` naming them when they differ.

    A slower node's inputs of its step must reach it before ``/clock`` leaves its previous
    step (docs/external-nodes.md), and a faster node's answers over that span are needed to
    compute them: the two cannot be stepped in one twin deterministically.
    """
    periods = {name: d.period_steps for name, d in decls.items()}
    if len(set(periods.values())) > 1:
        raise SimTimeError(f"ordinary nodes {sorted(periods)} declare different period_steps {periods}: the "
                           f"ordinary nodes of one twin share their period (a slower node's inputs must reach "
                           f"it before /clock leaves its previous step, and the faster node's answers are "
                           f"needed to compute them); declare one period_steps for all")
    return next(iter(periods.values()), 1)
