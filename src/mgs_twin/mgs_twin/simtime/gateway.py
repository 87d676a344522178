"""Sim-time lock-step for ordinary ROS nodes: the gateway between them and the twin.

An *ordinary* node is the user's unmodified rclpy node: it runs with
``use_sim_time: true``, subscribes to the twin's topics (e.g.
``/mgs/gearbox/state``), publishes on one of them (``/mgs/controller/command``)
from a timer (``create_timer`` under sim time) or from a subscription
callback, and stamps its messages with its clock (``get_clock().now()``) or
with the stamp of the input it answers.  It knows nothing of the twin's
lock-step protocol.  The gateway makes it lock-step, as PX4 SITL and Gazebo
do for their external software: it owns ``/clock`` and advances it one
exchange step at a time, only once every ordinary node's outputs for the
step have arrived.  The contract a node may rely on is docs/external-nodes.md.

How it fits the twin's own protocol (:mod:`mgs_twin.lockstep.protocol`): each
ordinary node takes the place of one participant through a
:class:`BridgeNode`, an ordinary lock-step participant on the process's
:class:`~mgs_twin.lockstep.protocol.LocalBus` whose step k needs, besides its inputs
stamped t_k, the node's answer for step k (the pseudo-input ``@ordinary``).
The twin's participants that produce what ordinary nodes read are *gated*
(:meth:`~mgs_twin.lockstep.protocol.ParticipantNode.gate`): they do not publish those
ports on their topics; the gateway takes the bytes off the bus and publishes
them when their step is released.  Release of step k (t_k = k dt, k >= 1):

1. the inputs stamped t_k of timer-driven nodes (and the operating point,
   ``operating_point/*`` as ``std_msgs/Float64``, when it changed);
2. ``/clock`` = t_k (``rosgraph_msgs/Clock``);
3. the inputs stamped t_k of subscription-driven nodes (their callback then
   already sees ``now() == t_k``).

The node's message stamped t_k on each declared output is its output of
step k; the bridge carries it as the participant's output stamped t_{k+1}
(Jacobi, the one-step computation delay of the twin's own controller,
DESIGN.md).  Step 0 is not released: a timer under sim time first fires one
period after t = 0, so the node's outputs over the first step are the
replaced participant's initial outputs.  As soon as the answer arrives the
next step is released, before the twin's physics for the step runs, so the
node computes while the twin integrates.

A node declared with ``period_steps`` N is waited for at its steps k = j N
only; at the steps between, the gateway offers the bridge the node's last
outputs itself (zero-order hold) and sends the node no inputs.  Those steps'
``/clock`` goes out with the node's next step, after its inputs
(:meth:`SimTimeGateway.try_release`), so that the node's executor cannot
take the time of its next step before its inputs (docs/external-nodes.md).
All ordinary nodes of one twin share N.

Bad behaviour ends the run with a message naming the node and the topic: a
stale or future stamp, two messages in one step, nothing within
``step_timeout_s`` of wall time, a node that publishes but does not subscribe
``/clock``.
"""
from __future__ import annotations

import struct
import time
from collections import deque
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64

from mgs_twin.wire.conversions import PORTS
from mgs_twin.lockstep.protocol import LocalBus, ParticipantNode, data_qos, steady_clock
from ..scenario import SCENARIO_PORTS
from mgs_twin.lockstep.schedule import OperatingSchedule, ParticipantCore
from .spec import OPERATING_POINT_TOPICS, REPLY, OrdinaryNode, SimTimeError, check_together

#: /clock: reliable writer (matches rclpy's best-effort, depth-1 reader and a recorder's reliable one).
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
#: operating point: the latest value is kept for late joiners.
OPERATING_POINT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)


_CLOCK_CDR = struct.Struct("<4siI")


def clock_cdr(t_ns: int) -> bytes:
    """``rosgraph_msgs/Clock`` = ``t_ns`` as CDR bytes (little-endian encapsulation, then
    ``builtin_interfaces/Time``: int32 sec, uint32 nanosec), what ``serialize_message``
    gives, without building a message object on the critical path of a step."""
    return _CLOCK_CDR.pack(b"\x00\x01\x00\x00", t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def off_sim_time(nodes: Sequence[Node]) -> None:
    """Switch the twin's own nodes of this process off ``use_sim_time``.

    They never read their ROS clock (their timers run on the steady clock,
    their messages carry the schedule's stamps), but each would subscribe
    ``/clock``: one more delivery and Python callback in the twin's thread
    for every step the gateway releases.  The recorder's own ``/clock``
    subscription (what the bag records) is not the time source's and stays.
    """
    from rclpy.parameter import Parameter
    for n in nodes:
        if n.has_parameter("use_sim_time") and n.get_parameter("use_sim_time").value:
            n.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])


class BridgeModel:
    """The participant model that stands for an ordinary node (SteppedModel).

    Its step k returns what the node published for step k (the ``@ordinary``
    input), stamped t_{k+1} by the schedule; its initial outputs are those
    of the participant it replaces.
    """

    def __init__(self, name: str, inputs: Sequence[str], outputs: Sequence[str], initial: Mapping[str, Any]):
        self.name = name
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        missing = [p for p in self.outputs if p not in initial]
        if missing:
            raise SimTimeError(f"participant {name!r}: no initial value for outputs {missing}")
        self._initial = dict(initial)

    def initial_state(self) -> None:
        return None

    def initial_outputs(self, state: None) -> Mapping[str, Any]:
        return dict(self._initial)

    def step(self, state: None, inputs: Mapping[str, Any], t_ns: int, dt_ns: int):
        return None, dict(inputs[REPLY])


class BridgeNode(ParticipantNode):
    """The lock-step participant of an ordinary node (see the module docstring).

    Its outputs go to the LocalBus only (the node itself publishes on their
    topics); it is ready once the gateway sees the node on every topic.
    """

    def __init__(self, core: ParticipantCore, gateway: "SimTimeGateway", *, bus: LocalBus, **kwargs):
        super().__init__(core, {}, bus=bus, local_inputs=core.message_inputs, **kwargs)
        self.gateway = gateway
        self.gate(core.model.outputs)
        for pub in self._pubs.values():          # never used: the node publishes on these topics
            self.destroy_publisher(pub)
        self._pubs = {p: None for p in self._pubs}

    def matched(self) -> bool:
        return super().matched() and self.gateway.problem(self.core.name) is None

    def _step_while_possible(self) -> None:
        core = self.core
        stepped = False
        while core.can_step():
            try:
                stamp, outputs = core.step()
            except Exception as exc:  # noqa: BLE001 - reported by name
                self._fail(f"{type(exc).__name__}: {exc}")
                return
            self.gateway.try_release()       # the node computes the next step while the twin integrates
            try:
                self._publish(stamp, outputs)
            except Exception as exc:  # noqa: BLE001
                self._fail(f"{type(exc).__name__}: {exc}")
                return
            stepped = True
        if not stepped:
            self.gateway.try_release()
        if stepped and (core.t_ns - self._last_reported >= self._report_every_ns
                        or core.t_ns >= core.horizon_ns):
            self._report(ready=True)


class SimTimeGateway(Node):
    """Owns ``/clock`` and the twin's side of every ordinary node's topics.

    Parameters
    ----------
    nodes : mapping
        Participant name -> resolved :class:`OrdinaryNode`.
    bus : LocalBus
        The bus of the twin's participants in this process (all of them).
    dt_ns, end_ns : int
        Exchange step and end of the run [ns].
    """

    def __init__(self, nodes: Mapping[str, OrdinaryNode], bus: LocalBus, dt_ns: int, end_ns: int, *,
                 namespace: str = "mgs", context=None, clock_resend_s: float = 0.2,
                 resend_settle_s: float = 0.05):
        super().__init__("sim_time_gateway", namespace=namespace, context=context)
        self.decls = dict(nodes)
        self.dt_ns, self.end_ns = dt_ns, end_ns
        self.bridges: Dict[str, BridgeNode] = {}
        self.failed = False
        self.released_k = 0
        self.clock_resend_s = clock_resend_s      # [s wall] (before a node's first answer only: _tick)
        self.resend_settle_s = resend_settle_s    # [s wall] (_settle_after_resend)
        self._clock_pub = self.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
        self._ns = "/" + namespace.strip("/")
        qos = data_qos()
        msg_inputs = [p for d in self.decls.values() for p in d.inputs if p in PORTS]
        self.gated_ports: Tuple[str, ...] = tuple(dict.fromkeys(msg_inputs))
        self._pubs = {p: self.create_publisher(PORTS[p].msg_type, PORTS[p].topic, qos) for p in self.gated_ports}
        self._held: Dict[str, deque] = {p: deque() for p in self.gated_ports}
        for p in self.gated_ports:
            bus.subscribe_bytes(p, self)
        scalar = [p for d in self.decls.values() for p in d.inputs if p in SCENARIO_PORTS]
        self._scalar_pubs = {p: self.create_publisher(Float64, OPERATING_POINT_TOPICS[p], OPERATING_POINT_QOS)
                             for p in dict.fromkeys(scalar)}
        self._scalar_last: Dict[str, float] = {}
        timer_ports = [p for d in self.decls.values() if d.trigger == "timer" for p in d.inputs]
        self._before_clock = [p for p in self.gated_ports if p in timer_ports]
        self._after_clock = [p for p in self.gated_ports if p not in timer_ports]
        # with message-driven nodes only, /clock = t_{k+1} goes out as soon as every node has
        # answered step k, while the twin computes the inputs of step k+1 (_on_output): the
        # inputs come from another writer, and DDS does not order two writers' samples, so a
        # /clock sent just before them could still be in flight when the node's input callback
        # reads now() (a CI run: an answer to the inputs of 5 ms stamped 4 ms)
        self._clock_early = all(d.trigger == "message" for d in self.decls.values())
        self._clock_sent_k = 0
        # a node with period_steps N gets its inputs at its steps only: rclpy takes one message per
        # subscription and wait, so inputs of the steps between would still be queued when its timer fires
        self.period_steps = check_together(self.decls)
        self._subs = {}
        for name, d in self.decls.items():
            for p in d.outputs:
                self._subs[(name, p)] = self.create_subscription(
                    PORTS[p].msg_type, PORTS[p].topic,
                    lambda data, name=name, p=p: self._on_output(name, p, data), qos, raw=True)
        self._got: Dict[str, Dict[str, Any]] = {n: {} for n in self.decls}
        self._last: Dict[str, Dict[str, Any]] = {}     # the outputs each node's bridge holds (period_steps)
        self._accepted: Dict[Tuple[str, str], int] = {}
        self._released_at = 0.0
        self._resent_at = 0.0
        self._first_acked = False
        self._answered: set = set()          # ordinary nodes that have answered a step of this run
        self._resent = False                 # /clock was re-sent in the step being waited for
        self.resends = 0                     # /clock samples re-sent over the run
        self.own_nodes: set = set()          # fully qualified names of the twin's nodes (not ordinary)
        self.steps_released = 0
        self.wait_s = 0.0                    # wall time spent waiting for the nodes' outputs
        self.trace: Optional[List[float]] = None   # a list: the wall time [s] of every release (bench/)
        self._timer = self.create_timer(0.05, self._tick, clock=steady_clock())

    # -- wiring ----------------------------------------------------------------------
    def add_bridge(self, bridge: BridgeNode) -> None:
        self.bridges[bridge.core.name] = bridge
        # step 0 is not released: the node's outputs over it are the initial outputs
        initial = bridge.core.model.initial_outputs(None)
        self._last[bridge.core.name] = dict(initial)
        bridge.core.offer(REPLY, 0, initial)
        self._hold(bridge.core.name, 0)

    def topic(self, port: str) -> str:
        return f"{self._ns}/{PORTS[port].topic}"

    def label(self, name: str) -> str:
        d = self.decls[name]
        if d.node:
            return f"ordinary node {d.node!r} (in place of {name!r})"
        return f"the ordinary node in place of {name!r}"

    def publishers_of(self, name: str, port: str) -> List[str]:
        infos = self.get_publishers_info_by_topic(self.topic(port))
        names = []
        for i in infos:
            fq = (i.node_namespace.rstrip("/") + "/" + i.node_name)
            if fq not in self.own_nodes:
                names.append(fq)
        return names

    def problem(self, name: str) -> Optional[str]:
        """Why the ordinary node ``name`` cannot be stepped yet (None when it can)."""
        d = self.decls[name]
        for p in d.outputs:
            pubs = self.publishers_of(name, p)
            if not pubs:
                return f"{self.label(name)}: nothing publishes {self.topic(p)} (not started, or another topic)"
            if any("_UNKNOWN_" in fq for fq in pubs):
                return f"{self.label(name)}: discovering the node that publishes {self.topic(p)}"
        for p in d.inputs:
            if p in PORTS and self._pubs[p].get_subscription_count() < 1:
                return f"{self.label(name)}: nothing subscribes {self.topic(p)}"
            if p in SCENARIO_PORTS and self._scalar_pubs[p].get_subscription_count() < 1:
                return f"{self.label(name)}: nothing subscribes {self._ns}/{OPERATING_POINT_TOPICS[p]}"
        for p in d.outputs:
            no_clock = self._without_clock(name, p)
            if no_clock:
                return f"{self.label(name)}: it publishes {self.topic(p)} but {no_clock}"
        return None

    # -- the bus ---------------------------------------------------------------------
    def _receive(self, port: str, stamp_ns: int, data: bytes) -> None:
        """Bytes of a gated port from its producer in this process (LocalBus)."""
        self._held[port].append((stamp_ns, bytes(data)))

    # -- stepping ----------------------------------------------------------------------
    def try_release(self) -> None:
        """Release the next steps when every bridge is there, holds its inputs and may step.

        With the nodes' period N (``period_steps``) the steps k+1 .. K up to the nodes' next
        step K = jN go out at once, once the twin has computed the inputs of step K (the
        bridges hold the nodes' last outputs over the steps between, offered when the answer
        of the previous step arrived): the inputs stamped t_K first, then ``/clock`` = t_{k+1},
        ..., t_K.  No ``/clock`` sample between the node's steps can then be pending in the
        node's reader when the inputs of its next step arrive: rclpy's executor takes the
        timers of a wait before its subscriptions, and a ``/clock`` callback woken by such a
        sample would take the newest time (depth 1) while the inputs that came after the
        sample are not in that wait's ready set (the node's timer would fire first, on the
        inputs of its previous step).  With N = 1, K = k+1.  After the nodes' last step the
        steps left are released as the bridges reach them.
        """
        if self.failed or not self.bridges:
            return
        k = self.released_k + 1
        t = k * self.dt_ns
        if t >= self.end_ns:
            return
        per = self.period_steps
        k_due = -(-k // per) * per              # the nodes' next step (all share the period)
        t_due = k_due * self.dt_ns
        if t_due < self.end_ns:
            for b in self.bridges.values():
                c = b.core
                if not b._started or b._failed or c.t_ns != t_due or t_due + c.dt_ns > c.horizon_ns:
                    return
                for p in c.message_inputs:
                    if p != REPLY and t_due not in c._pending[p]:
                        return
            last = k_due
        else:                                   # after the nodes' last step: nobody waits
            last = self.end_ns // self.dt_ns - 1
            for b in self.bridges.values():
                c = b.core
                if not b._started or b._failed:
                    return
                reach = c.t_ns // self.dt_ns
                if c.t_ns + c.dt_ns > c.horizon_ns:
                    reach -= 1
                last = min(last, reach)
            if last < k:
                return
            t_due = last * self.dt_ns
        self.released_k = last
        due = t_due < self.end_ns and k_due == last
        self._got = {m: {} for m in self.decls} if due else {m: dict(self._last[m]) for m in self.decls}
        self._send(self._before_clock, t_due)
        sched = next(iter(self.bridges.values())).core.schedule
        for p, pub in self._scalar_pubs.items():
            v = self._scalar_value(p, t_due, sched)
            if self._scalar_last.get(p) != v:
                self._scalar_last[p] = v
                pub.publish(Float64(data=v))
        if not self._first_acked:
            # the first release: make sure the node holds its inputs before its timer fires
            # (its side of discovery may lag ours)
            for p in self._before_clock:
                self._pubs[p].wait_for_all_acked(Duration(seconds=2.0))
            for pub in self._scalar_pubs.values():
                pub.wait_for_all_acked(Duration(seconds=2.0))
            self._first_acked = True
        if self._resent:
            self._settle_after_resend()
        for kk in range(max(k, self._clock_sent_k + 1), last + 1):
            self._clock_pub.publish(clock_cdr(kk * self.dt_ns))
        self._clock_sent_k = max(self._clock_sent_k, last)
        self._send(self._after_clock, t_due)
        self._released_at = self._resent_at = time.monotonic()
        self.steps_released += last - k + 1
        if self.trace is not None:
            self.trace.append(self._released_at)

    def _settle_after_resend(self) -> None:
        """Before the ``/clock`` of a step that follows a re-sent ``/clock``: wait until the
        inputs just sent are in the nodes' readers (acknowledged), then ``resend_settle_s``.

        A node that was slow (not deaf) over the re-sent step holds that sample unread when it
        answers; its executor's next wait wakes on it at once.  Were the next ``/clock`` to reach
        the node before that wait's ``/clock`` callback takes the sample (the reader keeps the
        newest only), the node's time would move on in a wait whose ready set lacks the inputs
        sent just before, and its timer (handled before subscriptions) would fire on the inputs
        of the previous step.  With this wait between the inputs and the ``/clock``, that needs
        the node's executor to stall for longer than ``resend_settle_s`` between returning from
        a wait and taking the sample.  It happens at most once per run: the gateway re-sends
        only before each node's first answer (:meth:`_tick`).
        """
        self._resent = False
        for p in self._before_clock:
            self._pubs[p].wait_for_all_acked(Duration(seconds=2.0))
        time.sleep(self.resend_settle_s)

    def _hold(self, name: str, k: int) -> bool:
        """Offer node ``name``'s bridge its last outputs for the steps after its step k up to its
        next step (zero-order hold, ``period_steps`` > 1); False when that failed."""
        bridge = self.bridges[name]
        held = self._last[name]
        for kk in range(k + 1, k + self.period_steps):
            if kk * self.dt_ns >= self.end_ns:
                break
            try:
                bridge.core.offer(REPLY, kk * self.dt_ns, dict(held))
            except ValueError as exc:
                self.fail(name, f"{self.label(name)}: {exc}")
                return False
        return True

    def _scalar_value(self, port: str, t: int, sched: OperatingSchedule) -> float:
        for b in self.bridges.values():
            if port in b.core.model.inputs:
                return float(b.core.schedule.value(port, t))
        return float(sched.value(port, t))

    def _send(self, ports: Sequence[str], t: int) -> None:
        k = t // self.dt_ns
        for p in ports:
            if k % self.period_steps:
                continue                 # between the steps of the nodes that read it (the next send drops it)
            q = self._held[p]
            while q and q[0][0] < t:
                q.popleft()
            if q and q[0][0] == t:
                self._pubs[p].publish(q.popleft()[1])

    def _on_output(self, name: str, port: str, data) -> None:
        if self.failed:
            return
        topic = self.topic(port)
        try:
            stamp, value = PORTS[port].decode(bytes(data))
        except Exception as exc:  # noqa: BLE001 - a message the twin cannot read
            self.fail(name, f"{self.label(name)}: a message on {topic} cannot be decoded: {exc}")
            return
        k = self.released_k
        t = k * self.dt_ns
        decl = self.decls[name]
        if stamp == t and decl.due(k) and port not in self._got[name]:
            self._got[name][port] = value
            self._accepted[(name, port)] = stamp
            if len(self._got[name]) == len(decl.outputs):
                self._last[name] = dict(self._got[name])
                self._answered.add(name)
                self.wait_s += time.monotonic() - self._released_at
                bridge = self.bridges[name]
                try:
                    bridge.core.offer(REPLY, t, dict(self._got[name]))
                except ValueError as exc:
                    self.fail(name, f"{self.label(name)}: {exc}")
                    return
                if not self._hold(name, k):
                    return
                if (self._clock_early and (k + 1) * self.dt_ns < self.end_ns
                        and all(len(self._got[m]) == len(d.outputs) for m, d in self.decls.items())):
                    self._clock_pub.publish(clock_cdr((k + 1) * self.dt_ns))
                    self._clock_sent_k = k + 1
                bridge._run()
            return
        who = ", ".join(self.publishers_of(name, port)) or "?"      # graph query: only on the error path
        head = f"{self.label(name)} ({who})"
        no_clock = self._without_clock(name, port)
        if no_clock:
            self.fail(name, f"{head} published on {topic} (stamp {stamp * 1e-9:.6f} s) but {no_clock}")
        elif stamp > self.end_ns:
            self.fail(name, f"{head} published on {topic} stamped {stamp * 1e-9:.6f} s, beyond the run's end "
                            f"({self.end_ns * 1e-9:g} s): wall-clock time? run it with use_sim_time:=true "
                            f"(--ros-args -p use_sim_time:=true)")
        elif k == 0:
            self.fail(name, f"{head} published on {topic} (stamp {stamp * 1e-9:.6f} s) before the twin's first "
                            f"step at t = {self.dt_ns * 1e-9:.6f} s: publish only when your timer or input fires")
        elif 0 < stamp <= t and stamp % self.dt_ns == 0 and not decl.due(stamp // self.dt_ns):
            n = decl.period_steps      # (between its steps the twin does not wait: /clock may be further on)
            self.fail(name, f"{head} published on {topic} at t = {stamp * 1e-9:.6f} s, which is not one of its "
                            f"steps: "
                            f"declared period_steps={n} (a timer of {n * self.dt_ns * 1e-9:g} s, answering at "
                            f"t = {n * self.dt_ns * 1e-9:g} s, {2 * n * self.dt_ns * 1e-9:g} s, ...)")
        elif stamp == t:
            self.fail(name, f"{head} published twice on {topic} in the step at t = {t * 1e-9:.6f} s: "
                            f"one message per step and output")
        elif stamp == self._accepted.get((name, port)):
            self.fail(name, f"{head} published twice on {topic} in the step at t = {stamp * 1e-9:.6f} s "
                            f"(the second arrived with /clock at {t * 1e-9:.6f} s: or it is a stale stamp on "
                            f"the answer to that step): one message per step and output")
        elif stamp < t:
            self.fail(name, f"{head} published on {topic} with a stale stamp {stamp * 1e-9:.6f} s while /clock "
                            f"is {t * 1e-9:.6f} s: stamp outputs with the node's clock (get_clock().now()) "
                            f"or the stamp of the input they answer")
        else:
            self.fail(name, f"{head} published on {topic} stamped {stamp * 1e-9:.6f} s, ahead of /clock = "
                            f"{t * 1e-9:.6f} s")

    def _without_clock(self, name: str, port: str) -> Optional[str]:
        """Why a publisher of ``port`` is not on sim time (None when all subscribe /clock)."""
        clock_subs = {(i.node_namespace.rstrip("/") + "/" + i.node_name)
                      for i in self.get_subscriptions_info_by_topic("/clock")}
        for fq in self.publishers_of(name, port):
            if "_UNKNOWN_" in fq:         # the graph has the endpoint but not yet its node's name
                continue
            if fq not in clock_subs:
                return (f"{fq} does not subscribe /clock: run it with use_sim_time:=true "
                        f"(--ros-args -p use_sim_time:=true)")
        return None

    def _tick(self) -> None:
        if self.failed or self.released_k == 0:
            return
        waiting = [n for n, d in self.decls.items() if len(self._got[n]) < len(d.outputs)]
        if not waiting:
            return
        now = time.monotonic()
        t = self.released_k * self.dt_ns
        name = waiting[0]
        d = self.decls[name]
        if now - self._released_at > d.step_timeout_s:
            missing = [self.topic(p) for p in d.outputs if p not in self._got[name]]
            who = ", ".join(self.publishers_of(name, [p for p in d.outputs if p not in self._got[name]][0]))
            alive = f"publisher {who}" if who else "no publisher left on the topic: the node died"
            self.fail(name, f"{self.label(name)} published nothing on {', '.join(missing)} for the step at "
                            f"t = {t * 1e-9:.6f} s within {d.step_timeout_s:g} s of wall time ({alive}; "
                            f"it hangs, stopped publishing, or does not run on /clock)")
        elif now - self._resent_at > self.clock_resend_s and any(n not in self._answered for n in waiting):
            # /clock is best-effort for rclpy's reader, and before its first answer a node's reader may
            # not have matched our writer yet (discovery): that sample is sent again (same time: no
            # jump).  Never after a node's first answer: the lock-step keeps at most a few samples in
            # flight, which a matched reader on one host does not lose, and a node that is merely slow
            # would find the re-sent sample unread after it answers, the race of _settle_after_resend.
            self._clock_pub.publish(clock_cdr(t))
            self._resent_at = now
            self._resent = True
            self.resends += 1

    def fail(self, name: str, message: str) -> None:
        if self.failed:
            return
        self.failed = True
        self.get_logger().error(message)
        self.bridges[name]._fail(message)


def build_loop(models: Sequence[Any], ordinary: Mapping[str, OrdinaryNode], scenario, *, context,
               namespace: str = "mgs", window_steps: int = 128):
    """The twin's participant nodes for ``models`` (all in this process, on one
    LocalBus) with a :class:`BridgeNode` for every participant named in
    ``ordinary`` (its model: a :class:`BridgeModel`) and the gateway.

    Returns ``(bus, nodes, gateway)``; ``nodes`` are the participants in the
    order of ``models``.
    """
    bus = LocalBus()
    gateway = SimTimeGateway(ordinary, bus, scenario.step_ns, scenario.duration_ns, namespace=namespace,
                             context=context)
    nodes: List[ParticipantNode] = []
    producers: Dict[str, ParticipantNode] = {}
    for m in models:
        msg_in = tuple(p for p in m.inputs if p not in SCENARIO_PORTS)
        if m.name in ordinary:
            core = ParticipantCore(m, (*msg_in, REPLY), OperatingSchedule(scenario), scenario.step_ns,
                                   scenario.duration_ns)
            node = BridgeNode(core, gateway, bus=bus, namespace=namespace, context=context,
                              window_steps=window_steps)
            gateway.add_bridge(node)
        else:
            core = ParticipantCore(m, msg_in, OperatingSchedule(scenario), scenario.step_ns, scenario.duration_ns)
            node = ParticipantNode(core, {p: 0 for p in m.outputs}, namespace=namespace, context=context,
                                   window_steps=window_steps, bus=bus, local_inputs=msg_in)
        for p in m.outputs:
            producers[p] = node
        nodes.append(node)
    missing = [p for p in gateway.gated_ports if p not in producers]
    if missing:
        raise SimTimeError(f"ordinary nodes read ports {missing} that no participant of the twin produces")
    for p in gateway.gated_ports:
        producers[p].gate([p])
    gateway.own_nodes = {n.get_fully_qualified_name() for n in (*nodes, gateway)}
    return bus, nodes, gateway
