"""The lock-step protocol over ROS 2: participant node and coordinator node.

Protocol (DESIGN.md, "Time and the lock-step protocol"):

* Participants exchange port messages on reliable topics, each stamped with
  simulated time.  A participant steps from t_k when it holds all its inputs
  stamped t_k and t_k + dt does not pass the granted horizon
  (:class:`mgs_twin.lockstep.schedule.ParticipantCore`).
* The coordinator owns time.  It grants a *horizon* on ``lockstep/grant``
  (``mgs_interfaces/LockstepGrant``) rather than a handshake every step:
  participants run ahead up to it on their inputs alone and report how far
  they have got on ``lockstep/progress`` a few times per window.  Pacing is a
  choice of how horizons are granted: as fast as the slowest participant
  allows (``asap``), following the wall clock times a real-time factor, or
  by single steps on request (the ``lockstep/step`` service).
* Start-up: every participant announces ``ready`` once each of its
  publishers has matched the subscribers the wiring expects; the coordinator
  grants the first horizon only when all are ready and have matched its
  grant topic, so no message is published into the void.
* Failure: a participant that reports an error, or makes no progress for
  ``stall_timeout_s`` while it could, ends the run with an error naming it.
* ``/clock`` (rosgraph_msgs/Clock) carries the time every participant has
  reached; it is informative only (rclpy subscribes to it best-effort, depth
  1), never a handshake.
"""
from __future__ import annotations

import dataclasses
import math
import struct
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from mgs_interfaces.msg import LockstepGrant, LockstepProgress, ScenarioEvent
from mgs_interfaces.srv import Step

from mgs_twin.wire.conversions import PORTS, time_msg
from mgs_twin.lockstep.schedule import Event, ParticipantCore

GRANT_TOPIC = "lockstep/grant"
PROGRESS_TOPIC = "lockstep/progress"
STEP_SERVICE = "lockstep/step"

#: Steps a participant may run ahead of the slowest one (the horizon window).
DEFAULT_WINDOW_STEPS = 128
#: After the start the coordinator grants at least this often [s] (the same horizon
#: when nothing moved): participants in other processes take silence for a
#: coordinator that is gone (mgs_twin.guard.parent).
HEARTBEAT_S = 0.5


def data_qos(window_steps: int = DEFAULT_WINDOW_STEPS) -> QoSProfile:
    """Reliable, volatile, deep enough that no consumer within a window loses a message."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=4 * window_steps + 16,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def take_undelivered(subscription, late_before: float = 0.0) -> Optional[float]:
    """Hand ``subscription``'s callback every message waiting in its reader that the
    executor has not delivered, oldest first, up to the first one received at or after
    ``late_before`` [s, time.time()]; returns how long the oldest one received before
    ``late_before`` had waited [s], or None when there was none.

    A take beside the executor, in its thread, is safe: both take from the same queue,
    in order, and the executor's own take then finds the next message or nothing.
    """
    late = None
    while True:
        got = subscription.handle.take_message(subscription.msg_type, subscription.raw)
        if got is None:
            return late
        received = got[1]["received_timestamp"] * 1e-9
        if received < late_before and late is None:
            late = time.time() - received
        subscription.callback(got[0])
        if received >= late_before:
            return late


class DeliveryWatch:
    """Every 0.25 s, what ``node``'s subscriptions hold that the executor has not delivered
    (:func:`take_undelivered`).  A message still there that had arrived before the previous
    sweep, while the executor kept spinning (the sweeps came on time), is late: its
    subscription is named in a warning and polled every 5 ms from then on.  (A test handle
    that does not spin between its calls leaves messages waiting too; they are taken, in
    order, without a word.)

    Fresh-clone CI runs, twice: a stall at t = 0 with one participant of the process
    reporting "waits for horizon" for 3 s while the coordinator had granted (and re-granted
    every 0.5 s) to all the others in the process, and a set-point on /mgs/load/torque never
    applied within 10 s; both are subscriptions whose notifications never reached the
    EventsExecutor (``tests/test_lockstep.py`` hides one from the executor and gets the
    first stall without this).  :func:`watch` puts one on every node of an executor.
    """

    def __init__(self, node: Node, period_s: float = 0.25):
        self.node = node
        self.period_s = period_s
        self.missed: List[Any] = []
        self._last = None                 # time.time() of the previous sweep
        self._timer = node.create_timer(period_s, self.sweep, clock=steady_clock())
        # made with the node's other entities (before it joins its executor), started on a miss
        self._fast = node.create_timer(0.005, self.poll_missed, clock=steady_clock())
        self._fast.cancel()

    def sweep(self) -> None:
        now = time.time()
        spinning = self._last is not None and now - self._last < 2.5 * self.period_s
        before = self._last if spinning else 0.0
        self._last = now
        for sub in list(self.node.subscriptions):
            if sub in self.missed:
                continue
            waited = take_undelivered(sub, before)
            if waited is not None:
                self.node.get_logger().warning(
                    f"a message on {sub.topic_name} waited {waited:.2f} s undelivered by the executor "
                    f"(spinning): taken, and the topic polled every 5 ms from now on")
                self.missed.append(sub)
                self._fast.reset()

    def poll_missed(self) -> None:
        for sub in self.missed:
            take_undelivered(sub, math.inf)           # all that is there


def watch(executor, node: Node) -> Node:
    """``executor.add_node(node)``, with a :class:`DeliveryWatch` on ``node`` (every
    EventsExecutor of the twin adds its nodes this way)."""
    node._delivery_watch = DeliveryWatch(node)
    executor.add_node(node)
    return node


def steady_clock() -> Clock:
    return Clock(clock_type=ClockType.STEADY_TIME)


class LocalBus:
    """Port values between the participants of one process, without DDS.

    Four deliveries a step through the executor and Fast DDS cost more than
    everything else of the bare protocol (docs/design.md); participants that
    share a process hand each other the port values directly, in the same
    stamped, input-driven schedule, while every output still goes out on its
    topic for whoever else listens (recorder, monitor, probes, other
    processes).  Deliveries are queued and drained iteratively, never by
    recursion, and a participant already stepping only buffers what arrives
    (its own loop picks it up), so the per-topic order of messages is kept.
    """

    def __init__(self) -> None:
        self._consumers: Dict[str, List["ParticipantNode"]] = {}
        self._value_listeners: Dict[str, List["ListenerNode"]] = {}
        self._byte_listeners: Dict[str, List["ListenerNode"]] = {}
        self._queue: "deque" = deque()
        self._draining = False

    def subscribe(self, port: str, node: "ParticipantNode") -> None:
        self._consumers.setdefault(port, []).append(node)

    def subscribe_bytes(self, port: str, listener: "ListenerNode") -> None:
        """A listener of this process gets the port's CDR bytes (those a topic
        subscriber would get) without going through DDS."""
        self._byte_listeners.setdefault(port, []).append(listener)

    def subscribe_values(self, port: str, listener: "ListenerNode") -> None:
        """A listener of this process gets the port's values (what the producing model
        returned, equal to the decoded bytes) without encoding or DDS."""
        self._value_listeners.setdefault(port, []).append(listener)

    def byte_listeners(self, port: str) -> int:
        return len(self._byte_listeners.get(port, ()))

    def listeners(self, port: str) -> int:
        """Listeners of ``port`` in this process, taking bytes or values."""
        return len(self._byte_listeners.get(port, ())) + len(self._value_listeners.get(port, ()))

    def consumers(self, port: str) -> int:
        """Participants and value listeners of ``port`` in this process."""
        return len(self._consumers.get(port, ())) + len(self._value_listeners.get(port, ()))

    def publish(self, port: str, stamp_ns: int, value: Any) -> None:
        for node in self._consumers.get(port, ()):
            self._queue.append((node._deliver, port, stamp_ns, value))
        for listener in self._value_listeners.get(port, ()):
            self._queue.append((listener._receive_value, port, stamp_ns, value))
        self._drain()

    def publish_bytes(self, port: str, stamp_ns: int, data: bytes) -> None:
        for listener in self._byte_listeners.get(port, ()):
            self._queue.append((listener._receive, port, stamp_ns, data))
        self._drain()

    def _drain(self) -> None:
        if self._draining:
            return
        self._draining = True
        try:
            while self._queue:
                fn, p, stamp, v = self._queue.popleft()
                fn(p, stamp, v)
        finally:
            self._draining = False


class ParticipantNode(Node):
    """A lock-step participant: a pure model behind topics.

    Parameters
    ----------
    core : ParticipantCore
        The model with its stepping rule.
    expected_subscribers : dict
        For each output port, how many subscriptions must have matched before
        the participant declares itself ready (consumers in the wiring, plus
        a recorder or monitor that listens; not those on the ``bus``).
    bus : LocalBus, optional
        Participants of this process; inputs listed in ``local_inputs`` come
        from it instead of a topic, and outputs go to it as well as out on
        their topics.
    """

    def __init__(self, core: ParticipantCore, expected_subscribers: Mapping[str, int], *,
                 namespace: str = "mgs", context=None, window_steps: int = DEFAULT_WINDOW_STEPS,
                 bus: Optional[LocalBus] = None, local_inputs: Sequence[str] = ()):
        super().__init__(core.name, namespace=namespace, context=context,
                         parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=True)])
        self.core = core
        self.window_steps = window_steps
        self.done: Future = Future()
        self._expected = dict(expected_subscribers)
        params = getattr(core.model, "params", None)
        if params is not None and dataclasses.is_dataclass(params):   # the physics, read-only, described
            from mgs_twin.rosparams.declare import declare_parameters
            declare_parameters(self, params)
        qos = data_qos(window_steps)
        self._pubs = {p: self.create_publisher(PORTS[p].msg_type, PORTS[p].topic, qos)
                      for p in core.model.outputs}
        self._bus = bus
        local = set(local_inputs) if bus is not None else set()
        self._subs = [self._subscribe(p, qos) for p in core.message_inputs if p not in local]
        if bus is not None:
            for p in core.message_inputs:
                if p in local:
                    bus.subscribe(p, self)
        self._running = False
        self._gated: set = set()
        self._progress_pub = self.create_publisher(LockstepProgress, PROGRESS_TOPIC, CONTROL_QOS)
        self._grant_sub = self.create_subscription(LockstepGrant, GRANT_TOPIC, self._on_grant, CONTROL_QOS)
        self._started = False
        self._failed = False
        self.last_grant_mono = time.monotonic()   # when the coordinator was last heard (a grant)
        self._last_reported = -1
        self._report_every_ns = max(1, window_steps // 4) * core.dt_ns
        self._ready_timer = self.create_timer(0.02, self._announce_ready, clock=steady_clock())
        self._idle_since_tick = -1
        self._idle_timer = self.create_timer(0.5, self._report_if_blocked, clock=steady_clock())

    # -- wiring --------------------------------------------------------------
    def _subscribe(self, port: str, qos: QoSProfile):
        spec = PORTS[port]

        def on_msg(data, port=port, decode=spec.decode):
            if self._failed:
                return
            try:
                stamp, value = decode(data)
                self.core.offer(port, stamp, value)
            except ValueError as exc:
                self._fail(f"bad {port!r} message: {exc}")
                return
            self._run()

        return self.create_subscription(spec.msg_type, spec.topic, on_msg, qos, raw=True)

    def gate(self, ports: Sequence[str]) -> None:
        """Never publish ``ports`` on their topics: they go to the LocalBus only, where
        a sim-time gateway (:mod:`mgs_twin.simtime`) takes their bytes and publishes
        them to ordinary nodes when their step comes."""
        self._gated.update(ports)

    def matched(self) -> bool:
        if self._progress_pub.get_subscription_count() < 1:
            return False
        local = self._bus.listeners if self._bus is not None else (lambda p: 0)
        return all(self._pubs[p].get_subscription_count() + local(p) >= n
                   for p, n in self._expected.items())

    def _announce_ready(self) -> None:
        if self._started:
            self._ready_timer.cancel()
            return
        if self.matched():
            self._report(ready=True)

    def _report_if_blocked(self) -> None:
        """Heartbeat while blocked, saying on what (the coordinator's stall diagnosis)."""
        if not self._started or self._failed or self.done.done():
            return
        if self.core.t_ns == self._idle_since_tick:
            self._report(ready=True, force=True)
        self._idle_since_tick = self.core.t_ns

    # -- protocol --------------------------------------------------------------
    def _on_grant(self, msg: LockstepGrant) -> None:
        self.last_grant_mono = time.monotonic()
        if self._failed:
            return
        for e in msg.events:
            self.core.schedule.add(Event(e.effective_ns, e.port, e.value))
        if msg.stop:
            if not self.done.done():          # report once: the coordinator has ended the run
                self._report(ready=True, force=True)
                self.done.set_result(self.core.t_ns)
            return
        if msg.horizon_ns > self.core.horizon_ns:
            self.core.horizon_ns = msg.horizon_ns
        if not self._started:
            self._started = True
            try:
                self._refresh_routes()
                self._publish(0, self.core.initial_outputs())
            except Exception as exc:  # noqa: BLE001 - reported to the coordinator by name
                self._fail(f"{type(exc).__name__}: {exc}")
                return
            self._report(ready=True, force=True)
        self._run()

    def _deliver(self, port: str, stamp_ns: int, value: Any) -> None:
        """An input from a participant of this process (LocalBus)."""
        if self._failed:
            return
        try:
            self.core.offer(port, stamp_ns, value)
        except ValueError as exc:
            self._fail(f"bad {port!r} value: {exc}")
            return
        self._run()

    def _run(self) -> None:
        if self._running:        # a delivery while stepping: the loop below picks it up
            return
        self._running = True
        try:
            self._step_while_possible()
        finally:
            self._running = False

    def _step_while_possible(self) -> None:
        core = self.core
        stepped = False
        while core.can_step():
            try:
                stamp, outputs = core.step()
                self._publish(stamp, outputs)
            except Exception as exc:  # noqa: BLE001 - the model's error, reported by name
                self._fail(f"{type(exc).__name__}: {exc}")
                return
            stepped = True
        if stepped and (core.t_ns - self._last_reported >= self._report_every_ns
                        or core.t_ns >= core.horizon_ns):
            self._report(ready=True)

    def _refresh_routes(self) -> None:
        """Where each output goes: (publisher or None, encoder, bytes to the bus, values
        to the bus).  Subscription counts are re-read here, at every progress report,
        not at every publish: a subscriber that joins mid-run gets the port within a
        quarter window (and a volatile late joiner is promised nothing earlier)."""
        bus = self._bus
        routes = {}
        for port, pub in self._pubs.items():
            remote = port not in self._gated and pub.get_subscription_count() > 0
            local_bytes = bus is not None and bus.byte_listeners(port) > 0
            local_values = bus is not None and bus.consumers(port) > 0
            routes[port] = (pub if remote else None, PORTS[port].encode, local_bytes, local_values)
        self._routes = routes

    def _publish(self, stamp_ns: int, outputs: Mapping[str, Any]) -> None:
        bus = self._bus
        routes = self._routes
        for port, value in outputs.items():
            pub, encode, local_bytes, local_values = routes[port]
            if pub is not None or local_bytes:          # nobody listening: nothing to encode
                data = encode(value, stamp_ns)
                if pub is not None:
                    pub.publish(data)
                if local_bytes:
                    bus.publish_bytes(port, stamp_ns, data)
            if local_values:
                bus.publish(port, stamp_ns, value)

    def _report(self, ready: bool, force: bool = False, error: str = "") -> None:
        if not force and not error and self._started and self.core.t_ns == self._last_reported:
            return
        self._last_reported = self.core.t_ns
        if self._started:
            self._refresh_routes()
        core = self.core
        waiting = core.missing_inputs() or (["horizon"] if core.t_ns + core.dt_ns > core.horizon_ns else [])
        self._progress_pub.publish(LockstepProgress(participant=core.name, progress_ns=core.t_ns,
                                                    ready=ready, waiting_for=waiting, error=error))

    def _fail(self, message: str) -> None:
        self._failed = True
        t = self.core.t_ns * 1e-9
        text = f"{message} (participant {self.core.name!r} at t = {t:.6f} s)"
        self.get_logger().error(text)
        self._report(ready=True, force=True, error=text)
        if not self.done.done():
            self.done.set_result(None)


@dataclass
class RunResult:
    """What the coordinator saw of a run."""

    ok: bool
    message: str
    end_ns: int
    progress_ns: Dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    steps: int = 0
    lag_max_s: float = 0.0
    realtime_factor: float = 0.0


class CoordinatorNode(Node):
    """Owns simulated time: grants horizons, publishes /clock, watches participants.

    Parameters
    ----------
    participants : sequence of str
        Names of the participants it waits for.
    dt_ns, end_ns : int
        Exchange step and end of the run [ns].
    pacing : str
        ``"asap"`` (as fast as the slowest participant), ``"realtime"`` (the
        wall clock times ``rate``) or ``"paused"`` (horizons only on the
        ``lockstep/step`` service).
    publish_clock : bool
        Publish ``/clock`` (the time every participant has reached).  False when
        ordinary nodes are in the loop: their sim-time gateway owns ``/clock``
        (:mod:`mgs_twin.simtime`), and a second, lagging publisher would make their
        time jump back.
    """

    def __init__(self, participants: Sequence[str], dt_ns: int, end_ns: int, *,
                 namespace: str = "mgs", context=None, pacing: str = "asap", rate: float = 1.0,
                 window_steps: int = DEFAULT_WINDOW_STEPS, stall_timeout_s: float = 3.0,
                 startup_timeout_s: float = 60.0, on_progress: Optional[Callable[[int], None]] = None,
                 is_alive: Optional[Callable[[str], Optional[str]]] = None, publish_clock: bool = True,
                 is_stopped: Optional[Callable[[str], Optional[str]]] = None):
        super().__init__("coordinator", namespace=namespace, context=context)
        if pacing not in ("asap", "realtime", "paused"):
            raise ValueError(f"pacing must be asap, realtime or paused, got {pacing!r}")
        if pacing == "realtime" and not rate > 0:
            raise ValueError(f"real-time factor must be positive, got {rate!r}")
        self.participants = tuple(participants)
        self.dt_ns, self.end_ns = dt_ns, end_ns
        self.pacing, self.rate = pacing, rate
        self.window_ns = window_steps * dt_ns
        self.stall_timeout_s = stall_timeout_s
        self.startup_timeout_s = startup_timeout_s
        self.on_progress = on_progress
        self.is_alive = is_alive
        #: name -> why its process is stopped (e.g. SIGSTOP), or None: a stall names the
        #: stopped ones as its cause, the others that went silent after them apart
        self.is_stopped = is_stopped
        self.done: Future = Future()
        self.progress: Dict[str, int] = {}
        self.ready: set = set()
        self.last_heard: Dict[str, float] = {}
        self.waiting_for: Dict[str, List[str]] = {}
        self.horizon_ns = 0
        self._step_target_ns = 0
        self.started = False
        self._pending_events: List[Event] = []
        self.events: List[Event] = []
        self._last_min = -1
        self._last_change = time.monotonic()
        self._t_create = time.monotonic()
        self._wall0 = 0.0
        self._last_grant_mono = 0.0
        self.lag_max_s = 0.0
        self._grant_pub = self.create_publisher(LockstepGrant, GRANT_TOPIC, CONTROL_QOS)
        self._clock_pub = self.create_publisher(ClockMsg, "/clock", 10) if publish_clock else None
        self.create_subscription(LockstepProgress, PROGRESS_TOPIC, self._on_progress, CONTROL_QOS)
        self.create_service(Step, STEP_SERVICE, self._on_step)
        self._timer = self.create_timer(0.01, self._tick, clock=steady_clock())

    # -- public ------------------------------------------------------------------
    @property
    def min_progress_ns(self) -> int:
        if len(self.progress) < len(self.participants):
            return 0
        return min(self.progress[p] for p in self.participants)

    def schedule_event(self, port: str, value: float) -> Event:
        """A scenario change effective from the current horizon, or from the end of
        the steps requested so far (deterministic: no participant has passed it)."""
        e = Event(max(self.horizon_ns, self._step_target_ns), port, float(value))
        self._pending_events.append(e)
        if self.started:
            self._grant(self.horizon_ns)
        return e

    def stop(self, reason: str, ok: bool = True) -> None:
        """End the run now: participants get a stop grant and leave; ``done`` completes."""
        if not self.done.done():
            self._grant(self.horizon_ns, stop=True)
        self._finish(ok, reason)

    def step(self, n: int = 1) -> int:
        """Request ``n`` more exchange steps (any pacing); returns the time the twin
        will stop at.  They are granted a window at a time as the slowest
        participant progresses, so a consumer never falls more than a window behind."""
        if self.min_progress_ns >= self.horizon_ns:     # idle until now: the stall clock starts here
            self._last_change = time.monotonic()
        base = max(self.horizon_ns, self._step_target_ns)
        self._step_target_ns = min(self.end_ns, base + n * self.dt_ns)
        self._grant(min(self._step_target_ns, self.min_progress_ns + self.window_ns))
        return self._step_target_ns

    # -- internals -----------------------------------------------------------------
    def _grant(self, horizon_ns: int, stop: bool = False) -> None:
        self._last_grant_mono = time.monotonic()
        self.horizon_ns = max(self.horizon_ns, horizon_ns)
        events = [ScenarioEvent(effective_ns=e.effective_ns, port=e.port, value=e.value)
                  for e in self._pending_events]
        self.events.extend(self._pending_events)
        self._pending_events = []
        self._grant_pub.publish(LockstepGrant(horizon_ns=self.horizon_ns, dt_ns=self.dt_ns,
                                              stop=stop, events=events))

    def _on_step(self, request, response):
        response.horizon_ns = self.step(max(1, request.steps)) if self.started else self.horizon_ns
        return response

    def _on_progress(self, msg: LockstepProgress) -> None:
        if self.done.done():                  # the run has ended: nothing more to grant
            return
        name = msg.participant
        if name not in self.participants:
            return
        if msg.error:
            self._finish(False, f"participant {name!r} failed: {msg.error}")
            return
        if msg.ready:
            self.ready.add(name)
        self.last_heard[name] = time.monotonic()
        self.waiting_for[name] = list(msg.waiting_for)
        if self.started and msg.progress_ns >= self.progress.get(name, 0):
            self.progress[name] = msg.progress_ns
            self._advance()

    def _advance(self) -> None:
        m = self.min_progress_ns
        if m != self._last_min:
            self._last_min = m
            self._last_change = time.monotonic()
            if self._clock_pub is not None:
                self._clock_pub.publish(ClockMsg(clock=time_msg(m)))
            if self.on_progress is not None:
                self.on_progress(m)
        if m >= self.end_ns:
            self._grant(self.end_ns, stop=True)
            self._finish(True, "completed")
            return
        if self.pacing == "asap" and self.horizon_ns - m <= self.window_ns // 2:
            self._grant(min(self.end_ns, m + self.window_ns))
        elif self._step_target_ns > self.horizon_ns and self.horizon_ns - m <= self.window_ns // 2:
            self._grant(min(self._step_target_ns, m + self.window_ns))

    def _start(self) -> None:
        self.started = True
        self.progress = {p: 0 for p in self.participants}
        self._wall0 = time.monotonic()
        self._last_change = self._wall0
        first = 0 if self.pacing != "asap" else min(self.end_ns, self.window_ns)
        self._grant(first)

    def _tick(self) -> None:
        if self.done.done():
            return
        now = time.monotonic()
        if self.is_alive is not None:
            for p in self.participants:
                why = self.is_alive(p)
                if why:
                    where = (f"at t = {self.progress.get(p, 0) * 1e-9:.6f} s" if self.started
                             else "during start-up")
                    self._finish(False, f"participant {p!r} is gone: {why} ({where})")
                    return
        if not self.started:
            if (len(self.ready) == len(self.participants)
                    and self._grant_pub.get_subscription_count() >= len(self.participants)):
                self._start()
            elif now - self._t_create > self.startup_timeout_s:
                missing = sorted(set(self.participants) - self.ready)
                self._finish(False, f"participants {missing} did not become ready within "
                                    f"{self.startup_timeout_s:g} s (not started, or cannot match topics)")
            return
        m = self.min_progress_ns
        if self.pacing == "realtime":
            target = int(self.rate * (now - self._wall0) * 1e9)
            lag = (target - m) * 1e-9
            self.lag_max_s = max(self.lag_max_s, lag)
            h = min(self.end_ns, target // self.dt_ns * self.dt_ns, m + self.window_ns)
            if h > self.horizon_ns:
                self._grant(h)
        if now - self._last_grant_mono > HEARTBEAT_S:      # a heartbeat: the same horizon
            self._grant(self.horizon_ns)
        if m < self.horizon_ns and now - self._last_change > self.stall_timeout_s:
            self._finish(False, self._stall_diagnosis(now))

    def _stall_diagnosis(self, now: float) -> str:
        """Name who holds the run up: participants that went silent (died or hang
        in a step), else those the blocked ones wait for."""
        m = self.min_progress_ns
        silent = sorted(p for p in self.participants
                        if now - self.last_heard.get(p, 0.0) > self.stall_timeout_s)
        if silent:
            stopped = {p: self.is_stopped(p) for p in silent} if self.is_stopped is not None else {}
            cause = [p for p in silent if stopped.get(p)] or silent
            where = ", ".join(f"{p!r} at t = {self.progress[p] * 1e-9:.6f} s"
                              + (f" ({stopped[p]})" if stopped.get(p) else "") for p in cause)
            behind = [p for p in silent if p not in cause]
            # a stopped process can hold the others up where they wait for its data (a shared-
            # memory port it held, a reliable sample it never resent): those are named apart
            return (f"participant(s) {where} stopped responding: no report for "
                    f"{self.stall_timeout_s:g} s (process died or a step hangs); run stalled at "
                    f"t = {m * 1e-9:.6f} s"
                    + (f"; silent behind it: {', '.join(repr(p) for p in behind)}" if behind else ""))
        waits = "; ".join(f"{p!r} waits for {self.waiting_for.get(p) or 'nothing'}"
                          for p in self.participants)
        return f"run stalled at t = {m * 1e-9:.6f} s with every participant blocked: {waits}"

    def _finish(self, ok: bool, message: str) -> None:
        if self.done.done():
            return
        if not ok:
            self.get_logger().error(message)
            self._grant(self.horizon_ns, stop=True)
        wall = time.monotonic() - self._wall0 if self.started else 0.0
        m = self.min_progress_ns
        self.done.set_result(RunResult(
            ok=ok, message=message, end_ns=m, progress_ns=dict(self.progress), wall_s=wall,
            steps=m // self.dt_ns, lag_max_s=self.lag_max_s,
            realtime_factor=(m * 1e-9 / wall) if wall > 0 else 0.0))


class ListenerNode(Node):
    """A lock-step participant that steps no model: it consumes port messages
    (as raw CDR bytes) and reports how far it has consumed, so the coordinator
    never lets the twin outrun it (the recorder, the monitor).

    Progress is the latest stamp up to which every port in ``ports`` has
    arrived (messages on one topic arrive in order: one reliable publisher).
    Subclasses implement :meth:`on_message` (and :meth:`on_stop`), or, with
    ``takes_values = True``, :meth:`on_value`: the port values themselves —
    straight from the models of this process over the LocalBus (nothing
    encoded or decoded: the monitor's cost), decoded from the topic otherwise;
    the two are equal (conversions.py round-trips exactly).
    """

    takes_values = False

    def __init__(self, name: str, ports: Sequence[str], *, namespace: str = "mgs", context=None,
                 window_steps: int = DEFAULT_WINDOW_STEPS, dt_ns: int = 1_000_000):
        super().__init__(name, namespace=namespace, context=context,
                         parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=True)])
        self.participant_name = name
        self.ports = tuple(ports)
        self.dt_ns = dt_ns
        self.done: Future = Future()
        self.horizon_ns = 0
        self.failed = False
        self._latest = {p: -1 for p in self.ports}
        self._progress = -1
        self._last_reported = -2
        self._report_every_ns = max(1, window_steps // 4) * dt_ns
        self._started = False
        qos = data_qos(window_steps)
        self._subs: Dict[str, Any] = {}
        for p in self.ports:
            spec = PORTS[p]

            def on_msg(data, p=p):
                self._receive(p, decode_stamp(data), data)

            self._subs[p] = self.create_subscription(spec.msg_type, spec.topic, on_msg, qos, raw=True)
        self._progress_pub = self.create_publisher(LockstepProgress, PROGRESS_TOPIC, CONTROL_QOS)
        self.create_subscription(LockstepGrant, GRANT_TOPIC, self._on_grant, CONTROL_QOS)
        self._ready_timer = self.create_timer(0.02, self._announce_ready, clock=steady_clock())
        self._idle_at = -3
        self._idle_timer = self.create_timer(0.5, self._heartbeat, clock=steady_clock())

    def attach(self, bus: LocalBus, ports: Sequence[str]) -> None:
        """Take ``ports`` from the participants of this process (``bus``) instead of
        their topics: the same bytes, without a DDS delivery each."""
        for p in ports:
            if p in self._subs:
                self.destroy_subscription(self._subs.pop(p))
                if self.takes_values:
                    bus.subscribe_values(p, self)
                else:
                    bus.subscribe_bytes(p, self)

    def _receive(self, port: str, stamp_ns: int, data: bytes) -> None:
        self._consume(self.on_message, port, stamp_ns, data)

    def _receive_value(self, port: str, stamp_ns: int, value: Any) -> None:
        self._consume(self.on_value, port, stamp_ns, value)

    def _consume(self, hook, port: str, stamp_ns: int, payload: Any) -> None:
        if self.failed:
            return
        try:
            hook(port, stamp_ns, payload)
        except Exception as exc:  # noqa: BLE001 - reported to the coordinator by name
            self.fail(f"{type(exc).__name__}: {exc}")
            return
        self._latest[port] = stamp_ns
        self._update_progress()

    # -- hooks ---------------------------------------------------------------
    def on_message(self, port: str, stamp_ns: int, data: bytes) -> None:
        """One message of ``port`` stamped ``stamp_ns`` (CDR bytes as on the wire);
        a listener that takes values gets it decoded in :meth:`on_value`."""
        if self.takes_values:
            self.on_value(port, stamp_ns, PORTS[port].decode(data)[1])

    def on_value(self, port: str, stamp_ns: int, value: Any) -> None:
        """One value of ``port`` stamped ``stamp_ns`` (listeners with ``takes_values``)."""

    def on_stop(self) -> None:
        """The coordinator ended the run (completed or failed)."""

    def matched(self) -> bool:
        return (self._progress_pub.get_subscription_count() >= 1
                and all(s.get_publisher_count() >= 1 for s in self._subs.values()))

    # -- protocol ------------------------------------------------------------
    @property
    def progress_ns(self) -> int:
        return self._progress

    def _update_progress(self) -> None:
        m = min(self._latest.values())
        if m > self._progress:
            self._progress = m
            # every quarter window, and on reaching the horizon (once: a listener fed by
            # the LocalBus can be ahead of the grant it has received)
            if (m - self._last_reported >= self._report_every_ns
                    or (m >= self.horizon_ns and self._last_reported < self.horizon_ns)):
                self._report()

    def _report(self, error: str = "") -> None:
        self._last_reported = self._progress
        self._progress_pub.publish(LockstepProgress(
            participant=self.participant_name, progress_ns=max(self._progress, 0), ready=True,
            waiting_for=[p for p, t in self._latest.items() if t < self.horizon_ns], error=error))

    def _announce_ready(self) -> None:
        if self._started:
            self._ready_timer.cancel()
        elif self.matched():
            self._report()

    def _heartbeat(self) -> None:
        if self._started and not self.done.done():
            if self._progress == self._idle_at:
                self._report()
            self._idle_at = self._progress

    def _on_grant(self, msg: LockstepGrant) -> None:
        self._started = True
        self.horizon_ns = max(self.horizon_ns, msg.horizon_ns)
        if msg.stop and not self.done.done():
            try:
                self.on_stop()
            finally:
                self.done.set_result(self._progress)

    def fail(self, message: str) -> None:
        self.failed = True
        text = f"{message} (participant {self.participant_name!r} at t = {max(self._progress, 0) * 1e-9:.6f} s)"
        self.get_logger().error(text)
        self._report(error=text)


def decode_stamp(data: bytes) -> int:
    """The stamp of a message that starts with a std_msgs/Header or a
    builtin_interfaces/Time (every message the twin records), from its CDR
    bytes [ns]."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


_STAMP = struct.Struct("<iI")
