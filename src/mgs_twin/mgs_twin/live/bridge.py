"""``mgs live``: the twin beside a test rig, in real time (issue 7).

What runs (one process, two threads: the twin's ``EventsExecutor``, :class:`LiveTwin`, and
the rig bridge's own, :class:`RigThread`, so that a slow twin never delays the rig's
diagnosis; the two meet only through queues, see "Threads" below):

* the full twin (controller, motor, gearbox: the healthy prediction) paced
  to the wall clock (``CoordinatorNode`` pacing ``"realtime"``, rate 1);
* the twin's monitor (:class:`~mgs_twin.diagnosis.monitor_node.MonitorNode`) on the
  prediction, publishing ``monitor: <subsystem>`` on ``/diagnostics``; its evaluation
  in a process of its own (``worker=True``, as in ``mgs run``);
* the recorder (:class:`LiveRecorderNode`, a RecorderNode that also writes
  the ``mgs_live`` metadata record at the end) for the twin's ports;
* the rig bridge (:class:`RigBridgeNode`): subscribes to the rig's topics
  (:mod:`mgs_twin.rig.config`), converts them to SI, rejects garbage
  (counted, never followed), feeds a second ConditionMonitor with the rig's
  signals (the same indicators, the same healthy baseline table; it evaluates in a
  process of its own, :mod:`mgs_twin.live.rig_monitor`), records
  the rig's messages as they came off the wire into the same bag, makes the
  twin follow the rig's operating point, and reports on ``/diagnostics``, named as
  diagnostic_updater names them and as the monitor does (``node: task``, the node
  ``rig_bridge``; ``hardware_id`` ``rig:<config name>``; :func:`status_name`):

  ``rig_bridge: <subsystem>``     the diagnosis of the rig's signals (gear mesh, shafts,
                                  motor current; the twin's is ``monitor: <subsystem>``)
  ``rig_bridge: residual``        rig − twin for the key indicators of the latest windows
  ``rig_bridge: signal <name>``   per rig signal: OK, WARN (values rejected, dropped or late
                                  frames), STALE (no data for ``stale_after_s``: the rig
                                  stopped publishing)
  ``rig_bridge: rig clock``       the estimated offset of the rig's clock (WARN above 50 ms:
                                  compensated)
  ``rig_bridge: realtime``        real-time factor and lag behind the rig (WARN / ERROR:
                                  cannot keep up)

Start-up: the bridge comes up first; :func:`wait_for_rig` checks that every
configured topic is published with its configured type, waits for a valid
operating point and for the rig monitor's first windows (the rig's own
diagnosis needs no twin), then the twin is built at that operating point
into the same executor.  The rig's messages that arrive while it is built
are queued (reliable, depth 2000) and taken afterwards.

Measured (2-core machine shared with other work, emulator at 1000 rpm, 5 N*m)
-----------------------------------------------------------------------------
Hidden 50 % crack: gear mesh ERROR 1.6-1.9 s after ``mgs live`` started
(rig discovery and twin start-up included).  Healthy, 600 s (``mgs live
--duration 600``): no WARN or ERROR on any rig subsystem over ~2,500
windows.  Real time: 12 s on an idle machine RTF 1.00, lag p50 17 ms,
p99 111 ms; the 600 s run while other engineers' jobs ran: 565 s simulated
(RTF 0.94), lag p50 8.9 s, p99 34.5 s, reported as ERROR ("CANNOT KEEP UP")
throughout.  The cost: the twin alone runs 1.29x real time here (``mgs run
--duration 5 --no-bag``), the bridge takes ~10 % of a core (profile:
1 kHz encoder messages), the emulator ~0.3-0.5 of the other core.

Alarm rule
----------
A rig subsystem is reported at the lowest level of its last three evaluated
windows (a run rule, as the Western Electric zone rules, Montgomery 2009,
ch. 6): each window scores ~25 gear-mesh indicators against 3 σ limits, so
single windows of a healthy rig reach WARN now and then (1 of 69 windows
measured here, one indicator at +3.6 σ); three in a row at 1.5 % each is
~3e-6 per window, under 0.01 false alarms in 10 minutes (2,500 windows of
0.24 s at 1000 rpm), while a 50 % crack (every window ERROR) is confirmed
0.72 s after its first window.  The unconfirmed window level is in the
status message and its ``window_level`` value.

Time bases
----------
* Twin: simulated time t_sim [ns] from 0; the coordinator maps it to the
  wall clock, so wall(t_sim) = sim0_wall + t_sim (``sim0_wall`` is this
  host's ``time.time_ns()`` when the coordinator started granting).
* Rig: its own stamps (its drivers' clock).  Clock offset estimate
  (minimum-delay filter, as NTP's clock filter, Mills 1991): for each stamped
  message d = stamp − receive wall time = offset − latency; with latency ≥ 0
  the largest d over the last 2 s is the offset to within the smallest
  latency.  Rig stamp s maps to twin time s − offset − sim0_wall.
* Bag: twin messages at their simulated stamps; rig messages with log time
  = receive time in twin time (rosbag2's convention: log time is receive
  time) and publish time = the rig's own stamp.

Following the rig
-----------------
Every 0.1 s the bridge compares the rig's operating point (the speed
reference when the rig publishes one, else the mean measured speed over
0.3 s; the mean brake torque over 0.3 s) with the twin's; a change beyond
max(1 %, 0.5 rad/s) in speed or max(5 %, 0.1 N*m) in load held for two
ticks is scheduled on the coordinator (``schedule_event``: effective at the
current horizon, deterministic within the twin).  The twin starts at the
rig's operating point as measured before start-up.

Real-time contract
------------------
lag = (now − sim0_wall) − t_sim: how far the twin's simulated time trails
the wall clock, i.e. the rig (whose stamps are wall time).  Reported every
0.5 s with the real-time factor over the last 2 s; WARN ("lagging") at
``lag_warn_s`` (default 0.25 s: a transient lag, logged once and counted in
``lagging_reports``), ERROR ("CANNOT KEEP UP") at 4 × ``lag_warn_s``: logged
as an error every 5 s while it lasts, and ``realtime_kept = false`` in the
bag's ``mgs_live`` metadata and in the report.  p50/p99/max of the
lag are in the report and the metadata.  The coordinator never skips
simulated time, so a twin that cannot keep up falls behind visibly: it does
not drift silently.

A rig that goes silent
----------------------
Each silence of a rig signal longer than ``stale_after_s`` is an episode
(``SignalStats.silences``: when its data stopped and when it came back, wall
seconds since start), reported as STALE while it lasts and listed in the
summary.  Policy: when a signal the twin follows (``shaft``, ``brake_torque``)
has been silent for ``rig_timeout_s`` (``mgs live --rig-timeout``, default 5 s)
the rig is *lost*: the run stops there and FAILS (``mgs live`` exits 1), the
message naming the signal and when its data stopped.  Shorter silences leave
the run OK.  The summary's verdict per rig subsystem says when it was made and,
when the rig's data stopped after it, that no verdict was made since.

Threads
-------
The rig bridge (its subscriptions, the rig monitor, its statuses) runs in a thread
of its own (:class:`RigThread`: it takes what waits in its subscriptions every 10 ms,
no executor): a twin step that takes long (a slow machine, a tiny exchange step)
holds the twin's thread, never the rig's verdicts (the GIL is shared: Python
hands it over every 5 ms, and waits and numpy release it; tested with a twin
slowed to a sleep per step, tests/test_live_threads.py).  The rig messages'
receive time is the middleware's (``received_timestamp``), not when they are taken.  What crosses
between them goes through queues (``collections.deque``, atomic appends):
the rig's messages for the bag (written by the twin's thread, which owns the
bag writer: :meth:`RigBridgeNode.drain_to_bag`, after every executor turn and
before the bag is closed) and the operating-point changes for the coordinator
(:meth:`RigBridgeNode.apply_follow_events`).  The bridge only reads the twin's
state (the coordinator's progress, the twin monitor's latest results).

Shaft speed against the reference
---------------------------------
A shaft unit wrong by a constant factor (rpm configured for a driver that
publishes rad/s: 9.55x) passes every limit.  While the rig publishes a speed
reference above 10 rad/s, the measured mean speed must stay within
``SPEED_RATIO_TOL`` (0.8-1.25x) of it; a ratio outside for
``SPEED_MISMATCH_S`` (3 s) in a row is a WARN on ``rig_bridge: signal shaft``, logged
once and in the summary, naming the ratio and the configured unit that would
fit it when one does (within 5 %).
"""
from __future__ import annotations

import collections
import datetime as _dt
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Deque, Dict, List, Optional, Tuple

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from mgs_monitor.monitor import ConditionMonitor, WindowResult

from mgs_twin.bag import QosProfileSpec, message_class
from mgs_twin.wire.cdr import Codec
from mgs_twin.guard import interrupt
from mgs_twin.guard.shm import ros_context
from mgs_twin.wire.conversions import PORTS, time_msg, time_ns
from mgs_twin.lockstep.protocol import CONTROL_QOS, steady_clock, watch
from mgs_twin.recording.recorder import RecorderNode
from mgs_twin.lockstep.runtime import Twin
from mgs_twin.rig.config import RigConfig, SignalConfig

NS = 1_000_000_000
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
#: indicators compared in ``rig_bridge: residual``.
RESIDUAL_KEYS = ("vib.rms", "vib.kurtosis", "vib.fm4", "vib.ser_mesh1", "vib.sb_db_mesh1",
                 "gear.ser_mesh1", "cur.fe_amp", "iq.mean", "op.pinion_speed", "op.load_torque")
CLOCK_OFFSET_WARN_S = 0.05
#: the bridge node's name: the first part of its /diagnostics status names
BRIDGE_NODE = "rig_bridge"
#: the subsystems the rig's monitor diagnoses (``rig_bridge: <subsystem>``)
SUBSYSTEMS = ("gear mesh", "shafts", "motor current")


def status_name(task: str) -> str:
    """The /diagnostics status name of the bridge's ``task``: ``"rig_bridge: <task>"``
    (diagnostic_updater's ``node: task``, as ``diagnostics_msg`` of the monitor): a
    subsystem of the rig's diagnosis (``gear mesh``), ``residual``, ``signal <name>``,
    ``rig clock`` or ``realtime``."""
    return f"{BRIDGE_NODE}: {task}"


#: the status names of the rig's diagnosis, one per subsystem
RIG_DIAGNOSIS = tuple(status_name(s) for s in SUBSYSTEMS)
#: Silence [s] of a followed rig signal (shaft, brake_torque) after which the rig is lost
#: (module docstring, "A rig that goes silent").
RIG_TIMEOUT_S = 5.0
#: Rig signals the twin follows: their silence loses the rig.
FOLLOWED_SIGNALS = ("shaft", "brake_torque")
#: Measured / reference shaft speed accepted, and for how long [s] it may be outside.
SPEED_RATIO_TOL = (0.8, 1.25)
SPEED_MISMATCH_S = 3.0
#: Windows in a row a rig subsystem must hold WARN (ERROR) before it is reported
#: (module docstring, "Alarm rule").
CONFIRM_WINDOWS = 3
#: the bridge's periodic work [s]: following the rig, statuses (every 5th), staleness
TICK_S = 0.1
#: reliable, 2 s of the 1 kHz encoder: a busy moment of the executor loses nothing.
RIG_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
#: common rig types decoded by generated CDR decoders (mgs_twin.wire.cdr; ~10x cheaper than
#: rclpy deserialisation): std_msgs/Header = builtin_interfaces/Time + string frame_id.
_FAST = {
    "sensor_msgs/msg/JointState": Codec([("stamp", "time"), ("frame_id", "string"), ("name", "string[]"),
                                         ("position", "f64[]"), ("velocity", "f64[]"), ("effort", "f64[]")]),
    "geometry_msgs/msg/WrenchStamped": Codec([("stamp", "time"), ("frame_id", "string"),
                                              *[(f"{k}_{a}", "f64") for k in ("force", "torque") for a in "xyz"]]),
    "std_msgs/msg/Float64": Codec([("data", "f64")]),
}
#: rig types decoded with the twin's own codec (conversions.py), by port.
_PROJECT_TYPES = {"mgs_interfaces/msg/VibrationFrame": "vibration", "mgs_interfaces/msg/DriveFrame": "drive"}


def confirmed_levels(results: List[WindowResult], subsystem: str, n: int = CONFIRM_WINDOWS) -> List[str]:
    """The run rule over a sequence of window results (module docstring, "Alarm rule"):
    after each evaluated window, the lowest level of the last ``n`` evaluated ones
    ("OK" until ``n`` are in); UNKNOWN windows are skipped."""
    order = {"OK": 0, "WARN": 1, "ERROR": 2}
    hist: Deque[int] = collections.deque(maxlen=n)
    out = []
    for r in results:
        lv = r.diagnosis.levels.get(subsystem)
        if lv not in order:
            continue
        hist.append(order[lv])
        out.append(("OK", "WARN", "ERROR")[min(hist) if len(hist) == n else 0])
    return out


#: Rig messages kept from before the twin's clock started, written at log time 0 (~30 s of the
#: emulator's 1,200 messages/s).
EARLY_RIG_MESSAGES = 40_000


class LiveError(RuntimeError):
    """The live twin cannot start (the message names the rig topic or value)."""


# ------------------------------------------------------------------ per signal state
@dataclass
class SignalStats:
    """What the bridge saw of one rig signal (counters are cumulative)."""

    name: str
    received: int = 0
    rejected: int = 0
    dropped: int = 0          # frames missing in the sequence (gaps in sample times)
    late: int = 0             # frames older than one already received
    stale_episodes: int = 0
    last_reason: str = ""
    last_rejected_mono: float = -1e9
    last_issue_mono: float = -1e9
    last_recv_mono: Optional[float] = None
    stale: bool = False
    recovered_mono: float = -1e9
    next_t0_ns: Optional[int] = None
    #: silences longer than stale_after_s: [stopped, resumed or None] (wall s since start)
    silences: List[List[Optional[float]]] = field(default_factory=list)


def decode_rig_message(sig: SignalConfig, cls, data: bytes) -> Tuple[Optional[int], Any]:
    """(the rig's own stamp [ns] or None when ``sig`` is unstamped, the decoded message)
    of one rig message's CDR bytes ``data`` (``cls``: its message class); raises on garbage.

    The live bridge and ``mgs diagnose`` of a live bag (mgs_twin.diagnosis.live_bag) decode alike.
    """
    if sig.type in _PROJECT_TYPES:            # the project's frames: the numpy codec
        stamp, msg = PORTS[_PROJECT_TYPES[sig.type]].decode(data)
    elif sig.type in _FAST:                  # common types: generated CDR decoders (dicts)
        msg = _FAST[sig.type].decode(data)
        stamp = msg["stamp"] if sig.stamped else None
    else:
        msg = deserialize_message(data, cls)
        stamp = time_ns(msg.header.stamp) if sig.stamped else None
    return stamp, msg


class RigBridgeNode(Node):
    """The rig's topics into the rig monitor, the bag and the twin's operating point
    (module docstring)."""

    def __init__(self, config: RigConfig, monitor: ConditionMonitor, *, context=None,
                 writer_getter: Callable[[], Any] = lambda: None, lag_warn_s: float = 0.25,
                 namespace: str = "mgs"):
        super().__init__(BRIDGE_NODE, namespace=namespace, context=context)
        self.config = config
        self.monitor = monitor
        self._writer_getter = writer_getter
        self._early: List[Tuple[SignalConfig, bytes, int]] = []   # rig messages before the bag opened
        self.early_rig_dropped = 0
        self.lag_warn_s = lag_warn_s
        self.coordinator = None           # set by run_live once the twin exists
        #: run rule: a subsystem is reported at the lowest level of its last N evaluated windows
        self.confirm_windows = CONFIRM_WINDOWS
        self._run_levels: Dict[str, Deque[int]] = {}
        self._last_tick = time.monotonic()
        self._blocked_until = 0.0
        self.twin_monitor = None          # the MonitorNode (for residuals)
        self.mono0 = time.monotonic()
        self.stats: Dict[str, SignalStats] = {s: SignalStats(s) for s in config.signals}
        self.results: List[Tuple[float, WindowResult]] = []     # (wall s since start, result)
        #: per result: the wall time (s since start) by which the rig's data up to its
        #: window's end had arrived -- a verdict is about that moment of the rig, which a
        #: monitor in its own process (or its last windows, handed over at the close)
        #: reports later
        self.results_data_s: List[float] = []
        self._vibration_ends: Deque[Tuple[int, float]] = collections.deque()   # (rig-rel end ns, wall s)
        self.diag_log: List[Tuple[float, str, int, str]] = []   # (wall s, name, level, message)
        self.residuals: List[Dict[str, float]] = []
        self.follow_events: List[Tuple[float, str, float]] = []
        self.lags: List[float] = []
        self.rtf_last = math.nan
        self.realtime_kept = True
        self.lagging_reports = 0
        self.bag_errors = 0
        self.realtime_worst = OK
        self.rig_timeout_s = RIG_TIMEOUT_S
        self.lost: Optional[str] = None            # why the rig is lost (the run stops)
        self._mismatch_since: Optional[float] = None
        self.unit_warning = ""                     # the shaft speed / reference mismatch, once found
        self.sim0_wall_ns: Optional[int] = None
        self.rig_epoch_ns: Optional[int] = None
        self._offsets: Deque[Tuple[float, int]] = collections.deque()
        self.offset_ns: Optional[int] = None
        self._d_min, self._d_min_t = 0, -1e9     # smallest d of about the last 2 s (delay spread)
        self._speeds: Deque[Tuple[float, float]] = collections.deque()
        self._loads: Deque[Tuple[float, float]] = collections.deque()
        self._speed_ref: Optional[Tuple[float, float]] = None
        self._last_shaft_speed = math.nan
        self._float_angle: Optional[Tuple[int, float, float]] = None
        self._imu: List[Tuple[int, float]] = []
        self.twin_op: Optional[List[float]] = None       # [speed rad/s, load N*m]
        self._pending_change = 0
        self._progress_hist: Deque[Tuple[float, int]] = collections.deque()
        self._tick_n = 0
        self._shaft_n = 0
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", CONTROL_QOS)
        self._topics_in_bag: Dict[str, str] = {}
        #: crossing to the twin's thread (module docstring, "Threads")
        self._to_bag: Deque[Tuple[SignalConfig, bytes, int, Optional[int]]] = collections.deque()
        self._events_out: Deque[Tuple[float, str, float]] = collections.deque()
        self.rig_subscriptions: List[Tuple[Any, Callable[..., None]]] = []
        handlers = {"shaft": self._on_shaft, "speed_ref": self._on_speed_ref,
                    "brake_torque": self._on_brake, "vibration": self._on_vibration,
                    "currents": self._on_currents}
        for name, sig in config.signals.items():
            cls = message_class(sig.type)

            def cb(data, name=name, sig=sig, cls=cls, h=handlers[name], recv_wall=None):
                self._receive(name, sig, cls, bytes(data), h, recv_wall)

            self.rig_subscriptions.append((self.create_subscription(cls, sig.topic, cb, RIG_QOS, raw=True), cb))
        self.tick_timer = self.create_timer(TICK_S, self._tick, clock=steady_clock())

    # ------------------------------------------------------------- time bases
    def wall_s(self) -> float:
        return time.monotonic() - self.mono0

    def _rig_rel(self, stamp_ns: int) -> int:
        """Rig stamp relative to the rig epoch (the monitor's time base; keeps float
        conversions inside the monitor exact to well under a sample)."""
        if self.rig_epoch_ns is None:
            self.rig_epoch_ns = stamp_ns // NS * NS
        return stamp_ns - self.rig_epoch_ns

    def _observe_offset(self, stamp_ns: int, recv_wall_ns: int) -> None:
        now = time.monotonic()
        d = stamp_ns - recv_wall_ns
        q = self._offsets                 # sliding-window maximum: d decreasing along the deque
        while q and q[-1][1] <= d:
            q.pop()
        q.append((now, d))
        while now - q[0][0] > 2.0:
            q.popleft()
        self.offset_ns = q[0][1]
        self._d_min = d if now - self._d_min_t > 2.0 or d < self._d_min else self._d_min
        if d == self._d_min:
            self._d_min_t = now

    def _bag_write(self, sig: SignalConfig, data: bytes, recv_wall_ns: int, stamp_ns: Optional[int]) -> None:
        """Record one rig message as received: log time = receive time on the twin's clock, publish
        time = the rig's own stamp (or the receive wall time of an unstamped type).  A message
        received before the twin's clock started (or before the bag was open) is kept, in receive
        order, and written at log time 0 once the bag is open (a bag's log times cannot be
        negative), so a live bag holds every rig message from the start; at most
        ``EARLY_RIG_MESSAGES`` are kept (the rest counted in ``early_rig_dropped``)."""
        pub = stamp_ns if stamp_ns is not None and stamp_ns >= 0 else recv_wall_ns
        w = self._writer_getter()
        if w is None or self.sim0_wall_ns is None:
            if len(self._early) < EARLY_RIG_MESSAGES:
                self._early.append((sig, data, pub))
            else:
                self.early_rig_dropped += 1
            return
        if self._early:
            early, self._early = self._early, []
            for e_sig, e_data, e_pub in early:
                self._bag_append(w, e_sig, e_data, 0, e_pub)
        self._bag_append(w, sig, data, max(recv_wall_ns - self.sim0_wall_ns, 0), pub)

    def drain_to_bag(self) -> None:
        """Write the rig messages received so far into the bag (or keep them as early
        messages, :meth:`_bag_write`); called by the thread that owns the bag writer."""
        q = self._to_bag
        while q:
            sig, data, recv_wall, stamp = q.popleft()
            try:
                self._bag_write(sig, data, recv_wall, stamp)
            except Exception as exc:  # noqa: BLE001 - counted and reported; the twin runs on
                self.bag_errors += 1
                if self.bag_errors == 1:
                    self.get_logger().error(f"cannot record the rig's {sig.topic} into the bag: {exc}")

    def apply_follow_events(self) -> None:
        """Schedule the operating-point changes decided by :meth:`_follow` on the coordinator
        (the twin's thread: the coordinator is not thread-safe)."""
        q, c = self._events_out, self.coordinator
        while q and c is not None and not c.done.done():
            wall, port, v = q.popleft()
            e = c.schedule_event(port, v)         # effective at the current horizon: deterministic
            self.follow_events.append((wall, port, v))
            self.get_logger().info(f"following the rig: {port} = {v:.4g} from t = {e.effective_ns * 1e-9:.3f} s")

    def _bag_append(self, w, sig: SignalConfig, data: bytes, log_t: int, pub: int) -> None:
        if sig.topic not in self._topics_in_bag:
            w.add_topic(sig.topic, sig.type, QosProfileSpec.from_rclpy(RIG_QOS))
            self._topics_in_bag[sig.topic] = sig.type
        w.write(sig.topic, data, log_time_ns=log_t, publish_time_ns=pub)

    def _reject(self, st: SignalStats, reason: str) -> None:
        st.rejected += 1
        st.last_reason = reason
        st.last_rejected_mono = time.monotonic()

    def take_all(self) -> int:
        """Take every rig message waiting in the subscriptions' queues and handle it (without
        an executor: :class:`RigThread`); the receive time is the middleware's, when it
        gives one.  Returns how many were taken."""
        n = 0
        for sub, cb in self.rig_subscriptions:
            while True:
                with sub.handle:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                if got is None:
                    break
                info = got[1] if len(got) > 1 else None
                recv = info.get("received_timestamp", 0) if isinstance(info, dict) else 0
                cb(got[0], recv_wall=recv if recv > 0 else None)
                n += 1
        return n

    def _receive(self, name: str, sig: SignalConfig, cls, data: bytes, handler,
                 recv_wall: Optional[int] = None) -> None:
        if recv_wall is None:
            recv_wall = time.time_ns()
        st = self.stats[name]
        st.received += 1
        now = time.monotonic()
        if st.stale:
            st.stale = False
            st.recovered_mono = now
            if st.silences and st.silences[-1][1] is None:
                st.silences[-1][1] = now - self.mono0
            self.get_logger().info(f"rig {name} ({sig.topic}): data again after "
                                   f"{now - (st.last_recv_mono or now):.2f} s")
        st.last_recv_mono = now
        try:
            stamp, msg = decode_rig_message(sig, cls, data)
        except Exception as exc:  # noqa: BLE001 - a malformed message is rejected and counted
            self._reject(st, f"cannot decode as {sig.type}: {exc}")
            return
        if stamp is not None and stamp > 0:
            self._observe_offset(stamp, recv_wall)
        elif self.offset_ns is not None:
            stamp = recv_wall + self.offset_ns       # unstamped: receive time on the rig's clock
        else:
            stamp = None
        # recorded as received, garbage included, by the thread that owns the bag (drain_to_bag)
        self._to_bag.append((sig, data, recv_wall, stamp if sig.stamped else None))
        if stamp is None:
            return                                   # no clock estimate yet: cannot place it in time
        handler(st, sig, msg, stamp)

    # ------------------------------------------------------------- handlers
    def _check(self, st: SignalStats, what: str, values, limit: float, unit: str) -> bool:
        """Finite and |value| <= limit (a scalar or an array); else counted and rejected."""
        if isinstance(values, float):
            if math.isfinite(values) and abs(values) <= limit:
                return True
            values = [values]
        a = np.asarray(values, dtype=float)
        if a.size == 0:
            self._reject(st, f"{what}: empty")
            return False
        if not np.all(np.isfinite(a)):
            self._reject(st, f"{what}: NaN or infinite value")
            return False
        m = float(np.max(np.abs(a)))
        if m > limit:
            self._reject(st, f"{what} {m:.4g} {unit} exceeds the limit {limit:.4g} {unit}")
            return False
        return True

    def _sequence(self, st: SignalStats, t0_ns: int, n: int, period_ns: float) -> bool:
        """Detect dropped / late frames from the sample times; False: drop (late)."""
        nxt = st.next_t0_ns
        if nxt is not None:
            if t0_ns < nxt - period_ns / 2:
                st.late += 1
                st.last_issue_mono = time.monotonic()
                return False
            if t0_ns > nxt + period_ns / 2:
                st.dropped += max(1, int(round((t0_ns - nxt) / (n * period_ns))))
                st.last_issue_mono = time.monotonic()
        st.next_t0_ns = int(round(t0_ns + n * period_ns))
        return True

    def _on_shaft(self, st: SignalStats, sig: SignalConfig, msg, stamp: int) -> None:
        lim = self.config.limits.max_speed
        if sig.type == "std_msgs/msg/Float64":
            w = float(msg["data"]) * sig.scale
            if not self._check(st, "speed", w, lim, "rad/s"):
                return
            t = self._rig_rel(stamp)
            if self._float_angle is None:
                theta = 0.0
            else:
                t_prev, th_prev, w_prev = self._float_angle
                if t <= t_prev:
                    st.late += 1
                    return
                theta = th_prev + 0.5 * (w + w_prev) * (t - t_prev) * 1e-9    # trapezoid
            self._float_angle = (t, theta, w)
            rho = self.monitor.p.gear_order
            self.monitor.push_shaft(t, theta, w, theta * rho, w * rho)
        else:
            names, pos, vel = msg["name"], msg["position"], msg["velocity"]
            try:
                ip = names.index(sig.pinion_joint)
            except ValueError:
                self._reject(st, f"joint {sig.pinion_joint!r} not in {list(names)}")
                return
            if len(pos) <= ip or len(vel) <= ip:
                self._reject(st, "JointState without position and velocity of the pinion")
                return
            th, w = float(pos[ip]) * sig.angle_scale, float(vel[ip]) * sig.scale
            if not (self._check(st, "speed", w, lim, "rad/s") and self._check(st, "angle", th, 1e12, "rad")):
                return
            rho = self.monitor.p.gear_order
            tg, wg = th * rho, w * rho
            if sig.gear_joint and sig.gear_joint in names:
                ig = names.index(sig.gear_joint)
                if len(pos) > ig and len(vel) > ig and math.isfinite(pos[ig]) and math.isfinite(vel[ig]):
                    tg, wg = float(pos[ig]) * sig.angle_scale, float(vel[ig]) * sig.scale
            self._shaft_gap(st, stamp)
            self.monitor.push_shaft(self._rig_rel(stamp), th, w, tg, wg)
        self._last_shaft_speed = w
        self._speeds.append((time.monotonic(), w))
        self._shaft_n += 1
        if self._shaft_n % 10 == 0:
            self._poll()

    def _shaft_gap(self, st: SignalStats, stamp: int) -> None:
        """Count a gap of more than 2.5 typical sample intervals as dropped messages
        (the typical interval: a running minimum of the stamp differences)."""
        last = getattr(self, "_shaft_last", None)
        self._shaft_last = stamp
        if last is None:
            return
        d = stamp - last
        if d <= 0:
            st.late += 1
            st.last_issue_mono = time.monotonic()
            return
        self._shaft_dt = min(getattr(self, "_shaft_dt", d), d)
        if d > 2.5 * self._shaft_dt:
            st.dropped += int(round(d / self._shaft_dt)) - 1
            st.last_issue_mono = time.monotonic()

    def _on_speed_ref(self, st: SignalStats, sig: SignalConfig, msg, stamp: int) -> None:
        w = float(msg["data"]) * sig.scale
        if self._check(st, "speed reference", w, self.config.limits.max_speed, "rad/s"):
            self._speed_ref = (time.monotonic(), w)

    def _on_brake(self, st: SignalStats, sig: SignalConfig, msg, stamp: int) -> None:
        if sig.type == "std_msgs/msg/Float64":
            tau = float(msg["data"]) * sig.scale
        else:
            tau = float(msg[f"torque_{sig.axis}"]) * sig.scale
        if not self._check(st, "brake torque", tau, self.config.limits.max_torque, "N*m"):
            return
        self._loads.append((time.monotonic(), tau))
        if math.isfinite(self._last_shaft_speed):
            self.monitor.push_operating_point(self._rig_rel(stamp), self._last_shaft_speed, tau)

    def _on_vibration(self, st: SignalStats, sig: SignalConfig, msg, stamp: int) -> None:
        lim = self.config.limits.max_acceleration
        if sig.type == "sensor_msgs/msg/Imu":
            # one sample a message: gathered into frames placed by their first stamp, so a
            # frame must hold consecutive samples only; a rejected sample or a gap (or a
            # step back) in the stamps ends the frame being gathered, and _sequence then
            # counts the missing samples as dropped (or the late ones as late)
            period = NS / sig.sample_rate
            a = float(getattr(msg.linear_acceleration, sig.axis)) * sig.scale
            if not self._check(st, "acceleration", a, lim, "m/s^2"):
                self._push_imu(st, sig)
                return
            if self._imu and abs(stamp - self._imu[-1][0] - period) > period / 2:
                self._push_imu(st, sig)
            self._imu.append((stamp, a))
            if len(self._imu) >= sig.frame_samples:
                self._push_imu(st, sig)
            return
        v = msg
        if sig.channel not in v.channels:
            self._reject(st, f"channel {sig.channel!r} not in the frame's channels {list(v.channels)}")
            return
        x = v.samples[list(v.channels).index(sig.channel)] * sig.scale
        if not self._check(st, "acceleration", x, lim, "m/s^2"):
            return
        if not (v.sample_rate > 0 and self._sequence(st, v.t0_ns, x.size, NS / v.sample_rate)):
            return
        self._push_vibration(v.t0_ns, v.sample_rate, x[None, :])

    def _push_imu(self, st: SignalStats, sig: SignalConfig) -> None:
        """Push the Imu samples gathered so far as one frame (consecutive samples)."""
        if not self._imu:
            return
        t0 = self._imu[0][0]
        x = np.array([[v for _, v in self._imu]])
        self._imu = []
        if self._sequence(st, t0, x.shape[1], NS / sig.sample_rate):
            self._push_vibration(t0, sig.sample_rate, x)

    def _push_vibration(self, t0_ns: int, rate: float, x: np.ndarray) -> None:
        """One accepted vibration frame [m/s^2] (rig stamp of its first sample) to the
        monitor, remembering when the data up to its end arrived (``results_data_s``)."""
        t0 = self._rig_rel(t0_ns)
        self._data_arrived(t0 + round(x.shape[1] * NS / rate))
        self.monitor.push_vibration(t0, rate, (self.monitor.p.vibration_channel,), x)
        self._poll()

    def _data_arrived(self, end_ns: int) -> None:
        """The rig's vibration is in up to ``end_ns`` (rig-relative) now (``results_data_s``)."""
        self._vibration_ends.append((end_ns, self.wall_s()))

    def _on_currents(self, st: SignalStats, sig: SignalConfig, msg, stamp: int) -> None:
        i = [np.asarray(getattr(msg, n), dtype=float) * sig.scale for n in ("i_a", "i_b", "i_c")]
        iq = np.asarray(msg.i_q, dtype=float) * sig.scale
        n = i[0].size
        if any(a.size != n for a in (*i, iq)):
            self._reject(st, "phase currents and i_q of different lengths")
            return
        if not self._check(st, "current", np.concatenate([*i, iq]), self.config.limits.max_current, "A"):
            return
        if msg.sample_period_ns <= 0:
            self._reject(st, f"sample_period_ns = {msg.sample_period_ns}")
            return
        t0 = int(msg.t0_ns)
        if not self._sequence(st, t0, n, float(msg.sample_period_ns)):
            return
        self.monitor.push_current(self._rig_rel(t0), NS / msg.sample_period_ns, i[0], i[1], i[2], iq)
        self._poll()

    # ------------------------------------------------------------- monitor, residuals
    def _poll(self) -> None:
        for r in self.monitor.poll():
            self._take_result(r)

    def _take_result(self, r: WindowResult) -> None:
        now = self.wall_s()
        q = self._vibration_ends          # frames in stamp order; windows end in order
        while q and q[0][0] < r.t_end_ns:
            q.popleft()                   # ended before this window's end: no later window needs it
        self.results.append((now, r))
        self.results_data_s.append(q[0][1] if q else now)
        self._publish_rig_diagnosis(r)

    def close_monitor(self) -> None:
        """At the end of the run: a rig monitor in its own process (live/rig_monitor.py)
        evaluates what it was handed and stops; its last windows are taken as any other."""
        close = getattr(self.monitor, "close", None)
        if close is not None:
            for r in close():
                self._take_result(r)

    def _sim_ns(self) -> int:
        c = self.coordinator
        return c.min_progress_ns if c is not None and c.started else 0

    def _publish(self, statuses: List[DiagnosticStatus]) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = time_msg(self._sim_ns())
        arr.status = statuses
        t = self.wall_s()
        for s in statuses:
            self.diag_log.append((t, s.name, s.level[0], s.message))
        self._diag_pub.publish(arr)

    def _status(self, name: str, level: int, message: str, values: Dict[str, Any] = {}) -> DiagnosticStatus:
        st = DiagnosticStatus(level=bytes([level]), name=name, message=f"{LEVEL_NAMES[level]}: {message}",
                              hardware_id=f"rig:{self.config.name}")
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return st

    def _publish_rig_diagnosis(self, r: WindowResult) -> None:
        codes = {"OK": OK, "WARN": WARN, "ERROR": ERROR, "UNKNOWN": STALE}
        out = []
        for sub in sorted(r.diagnosis.levels):
            lvl = codes.get(r.diagnosis.levels[sub], STALE)
            vals = {"window_start_s": f"{r.t_start_ns * 1e-9:.6f}", "window_end_s": f"{r.t_end_ns * 1e-9:.6f}",
                    "time_base": "rig stamps since the rig epoch", "window_level": LEVEL_NAMES[lvl]}
            if r.diagnosis.crack_estimate is not None:
                vals["crack_estimate"] = f"{r.diagnosis.crack_estimate:.3f}"
            reason = r.diagnosis.reasons.get(sub, "")
            if lvl != STALE:
                hist = self._run_levels.setdefault(sub, collections.deque(maxlen=self.confirm_windows))
                hist.append(lvl)
                held = min(hist) if len(hist) == self.confirm_windows else OK
                if held < lvl:
                    reason = (f"window {LEVEL_NAMES[lvl]} not confirmed ({self.confirm_windows} windows in a "
                              f"row needed): {reason}")
                lvl = held
            out.append(self._status(status_name(sub), lvl, reason, vals))
        twin = self.twin_monitor.results[-1] if self.twin_monitor is not None and self.twin_monitor.results else None
        if twin is not None and r.valid:
            res = {k: r.indicators[k] - twin.indicators[k] for k in RESIDUAL_KEYS
                   if k in r.indicators and k in twin.indicators}
            self.residuals.append(res)
            out.append(self._status(status_name("residual"), OK, "rig - twin (healthy prediction), latest windows",
                                    {k: f"{v:.6g}" for k, v in res.items()}))
        self._publish(out)

    # ------------------------------------------------------------- periodic
    def _rig_op(self, now: float, window_s: float = 0.3) -> Tuple[Optional[float], Optional[float]]:
        """The rig's operating point: speed reference (else mean measured speed) and mean
        brake torque over the last ``window_s`` [rad/s, N*m]."""
        for dq in (self._speeds, self._loads):
            while dq and now - dq[0][0] > 1.0:
                dq.popleft()
        speeds = [w for t, w in self._speeds if now - t <= window_s]
        loads = [x for t, x in self._loads if now - t <= window_s]
        if self._speed_ref is not None and now - self._speed_ref[0] < max(1.0, self.config.stale_after_s):
            speed = self._speed_ref[1]
        else:
            speed = float(np.mean(speeds)) if speeds else None
        load = float(np.mean(loads)) if loads else None
        return speed, load

    def _follow(self, now: float) -> None:
        c = self.coordinator
        if c is None or not c.started or self.twin_op is None:
            return
        speed, load = self._rig_op(now)
        changes = []
        if speed is not None and abs(speed - self.twin_op[0]) > max(0.01 * abs(self.twin_op[0]), 0.5):
            changes.append(("speed_ref", speed))
        if load is not None and abs(load - self.twin_op[1]) > max(0.05 * abs(self.twin_op[1]), 0.1):
            changes.append(("load_torque", load))
        if not changes:
            self._pending_change = 0
            return
        self._pending_change += 1
        if self._pending_change < 2:
            return
        self._pending_change = 0
        for port, v in changes:                   # scheduled by the twin's thread (apply_follow_events)
            self.twin_op[0 if port == "speed_ref" else 1] = v
            self._events_out.append((self.wall_s(), port, v))

    def _tick(self) -> None:
        now = time.monotonic()
        if now - self._last_tick > 0.5:           # the executor did not run (start-up, a long step):
            self._blocked_until = now + 0.3       # take the queued rig messages before judging staleness
        self._last_tick = now
        c = self.coordinator
        if c is not None and c.started and self.sim0_wall_ns is None:
            self.sim0_wall_ns = time.time_ns() - int((now - c._wall0) * NS)
        self._follow(now)
        self._check_speed_against_reference(now)
        self._tick_n += 1
        if self._tick_n % 5:
            return
        statuses = [self._realtime_status(now), self._clock_status()]
        if now >= self._blocked_until:
            statuses += [self._signal_status(now, s) for s in self.config.signals]
        self._publish(statuses)

    def _realtime_status(self, now: float) -> DiagnosticStatus:
        c = self.coordinator
        if c is None or not c.started or self.sim0_wall_ns is None:
            return self._status(status_name("realtime"), STALE, "twin not started yet")
        sim = c.min_progress_ns
        lag = (time.time_ns() - self.sim0_wall_ns - sim) * 1e-9
        self.lags.append(lag)
        self._progress_hist.append((now, sim))
        while len(self._progress_hist) > 2 and now - self._progress_hist[0][0] > 2.0:
            self._progress_hist.popleft()
        (t_a, s_a), (t_b, s_b) = self._progress_hist[0], self._progress_hist[-1]
        self.rtf_last = (s_b - s_a) * 1e-9 / (t_b - t_a) if t_b > t_a else math.nan
        level = OK if lag < self.lag_warn_s else WARN if lag < 4 * self.lag_warn_s else ERROR
        vals = {"realtime_factor": f"{self.rtf_last:.3f}", "lag_s": f"{lag:.4f}",
                "sim_time_s": f"{sim * 1e-9:.3f}"}
        if level == OK:
            msg = f"keeping up with the rig: RTF {self.rtf_last:.2f}, lag {lag * 1e3:.0f} ms"
        elif level == WARN:
            msg = (f"lagging behind the rig: {lag:.2f} s behind the wall clock (RTF {self.rtf_last:.2f} "
                   f"over 2 s; ERROR at {4 * self.lag_warn_s:g} s)")
            if self.realtime_worst < WARN:
                self.get_logger().warning(msg)
        else:
            msg = (f"CANNOT KEEP UP with the rig: lag {lag:.2f} s behind the wall clock "
                   f"(RTF {self.rtf_last:.2f} over 2 s); the twin's prediction is late")
            self.realtime_kept = False
            if level > self.realtime_worst or self._tick_n % 50 == 0:
                self.get_logger().error(msg)
        self.lagging_reports += level == WARN
        self.realtime_worst = max(self.realtime_worst, level)
        return self._status(status_name("realtime"), level, msg, vals)

    def _clock_status(self) -> DiagnosticStatus:
        if self.offset_ns is None:
            return self._status(status_name("rig clock"), STALE, "no stamped rig message yet")
        off = self.offset_ns * 1e-9
        spread = (self.offset_ns - self._d_min) * 1e-9
        vals = {"clock_offset_s": f"{off:.6f}", "delay_spread_s": f"{spread:.6f}"}
        if abs(off) > CLOCK_OFFSET_WARN_S:
            return self._status(status_name("rig clock"), WARN, f"rig clock offset {off:+.3f} s from this host "
                                f"(estimated, compensated)", vals)
        return self._status(status_name("rig clock"), OK, f"rig clock offset {off * 1e3:+.1f} ms", vals)

    def _signal_status(self, now: float, name: str) -> DiagnosticStatus:
        st = self.stats[name]
        sig = self.config.signals[name]
        vals = {"topic": sig.topic, "received": st.received, "rejected": st.rejected,
                "dropped_frames": st.dropped, "late_frames": st.late, "stale_episodes": st.stale_episodes}
        silent = (now - st.last_recv_mono) if st.last_recv_mono is not None else now - self.mono0
        if silent > self.config.stale_after_s:
            if not st.stale and st.last_recv_mono is not None:     # an episode: data that stopped
                st.stale = True
                st.stale_episodes += 1
                st.silences.append([st.last_recv_mono - self.mono0, None])
                vals["stale_episodes"] = st.stale_episodes
                self.get_logger().warning(f"rig {name} ({sig.topic}): no data for {silent:.2f} s")
            if (name in FOLLOWED_SIGNALS and st.last_recv_mono is not None and self.lost is None
                    and silent >= self.rig_timeout_s):
                self.lost = (f"rig lost: no data on {sig.topic} ({name}) since {st.last_recv_mono - self.mono0:.2f} s "
                             f"wall, {silent:.1f} s (the limit: {self.rig_timeout_s:g} s, --rig-timeout)")
                self.get_logger().error(self.lost)
            return self._status(status_name(f"signal {name}"), STALE, f"no data for {silent:.1f} s on {sig.topic} "
                                f"(rig stopped publishing?); the twin keeps its last operating point", vals)
        if now - st.last_rejected_mono < 5.0:
            return self._status(status_name(f"signal {name}"), WARN, f"rejected {st.rejected} values "
                                f"(last: {st.last_reason}); not followed", vals)
        if now - st.last_issue_mono < 5.0:
            return self._status(status_name(f"signal {name}"), WARN, f"dropped frames: {st.dropped}, late frames: "
                                f"{st.late} (since start)", vals)
        if name == "shaft" and self.unit_warning and self._mismatch_since is not None:
            return self._status(status_name(f"signal {name}"), WARN, self.unit_warning, vals)
        extra = f", data again {now - st.recovered_mono:.1f} s ago" if now - st.recovered_mono < 10 else ""
        return self._status(status_name(f"signal {name}"), OK, f"receiving{extra}", vals)

    def _check_speed_against_reference(self, now: float) -> None:
        """The measured shaft speed against the rig's speed reference (module docstring,
        "Shaft speed against the reference")."""
        ref = self._speed_ref
        speeds = [w for t, w in self._speeds if now - t <= 0.3]
        if ref is None or now - ref[0] > 1.0 or abs(ref[1]) < 10.0 or not speeds:
            self._mismatch_since = None
            return
        ratio = float(np.mean(speeds)) / ref[1]
        if SPEED_RATIO_TOL[0] <= ratio <= SPEED_RATIO_TOL[1]:
            self._mismatch_since = None
            return
        if self._mismatch_since is None:
            self._mismatch_since = now
        if now - self._mismatch_since < SPEED_MISMATCH_S or self.unit_warning:
            return
        from mgs_twin.rig.config import UNITS
        sig = self.config.signals["shaft"]
        fits = [u for u, f in UNITS["speed"].items() if u != sig.unit and abs(ratio * f / sig.scale - 1) < 0.05]
        ref_rpm, meas_rpm = ref[1] * 60 / (2 * math.pi), ratio * ref[1] * 60 / (2 * math.pi)
        self.unit_warning = (
            f"measured shaft speed is {ratio:.3g}x the rig's speed reference ({meas_rpm:.1f} rpm against "
            f"{ref_rpm:.1f} rpm for {SPEED_MISMATCH_S:g} s): check 'unit' of signals.shaft in "
            f"{self.config.source} (configured {sig.unit!r}"
            + (f"; the data fit {' or '.join(repr(u) for u in fits)})" if fits else ")"))
        self.get_logger().warning(self.unit_warning)

    def summary_metadata(self) -> Dict[str, str]:
        q = np.percentile(self.lags, [50, 99]) if self.lags else [math.nan, math.nan]
        return {"rig_config": self.config.text, "rig_name": self.config.name,
                "realtime_kept": "true" if self.realtime_kept else "false",
                "realtime_lagging_reports": str(self.lagging_reports),
                "rig_bag_errors": str(self.bag_errors),
                "lag_p50_s": f"{q[0]:.4f}", "lag_p99_s": f"{q[1]:.4f}",
                "lag_max_s": f"{max(self.lags) if self.lags else math.nan:.4f}",
                "clock_offset_s": f"{(self.offset_ns or 0) * 1e-9:.6f}",
                "rig_lost": self.lost or "",
                "rig_data_stopped": "; ".join(f"{n}: {a:.2f}-" + (f"{b:.2f} s" if b is not None else "end")
                                              for n, s in self.stats.items() for a, b in s.silences),
                "shaft_unit_warning": self.unit_warning,
                "counters": "; ".join(f"{n}: received {s.received}, rejected {s.rejected}, dropped "
                                      f"{s.dropped}, late {s.late}, stale {s.stale_episodes}"
                                      for n, s in self.stats.items())}


class LiveRecorderNode(RecorderNode):
    """The twin's recorder, writing the ``mgs_live`` metadata record (real-time flag,
    lag percentiles, clock offset, rig counters) just before it closes the bag; the rig
    bridge writes the rig's messages into its writer (one thread: the twin's executor)."""

    def __init__(self, *args, final_metadata: Callable[[], Dict[str, str]], **kwargs):
        super().__init__(*args, **kwargs)
        self._final_metadata = final_metadata

    def close(self):
        if self.info is None:
            try:
                self.writer.write_metadata("mgs_live", self._final_metadata())
            except Exception as exc:  # noqa: BLE001 - the bag must still be closed
                self.get_logger().error(f"cannot write the mgs_live metadata: {exc}")
        return super().close()


class LiveTwin(Twin):
    """:class:`mgs_twin.lockstep.runtime.Twin` built into an existing context and executor, so
    the twin's participants, coordinator and listeners share one EventsExecutor in one thread
    (splitting the twin over two executors in two threads measured 0.4-0.65x real time here:
    every lock-step hop then waits for the GIL); the rig bridge, which exchanges no lock-step
    message, spins in its own thread (:class:`RigThread`)."""

    def __init__(self, spec, context, executor, *, pacing: str = "realtime", rate: float = 1.0,
                 stall_timeout_s: float = 5.0, extra_nodes: Callable[[Any], Any] = lambda ctx: ()):
        self.spec = spec
        self.context = context
        self.executor = executor
        self._wire(spec.participants, extra_nodes, pacing=pacing, rate=rate, stall_timeout_s=stall_timeout_s)


def _spin(executor, seconds: float) -> None:
    """Spin ``executor`` for ``seconds``; None: the node spins in its own thread, just wait."""
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        if executor is None:
            time.sleep(min(0.01, max(0.0, t_end - time.monotonic())))
        else:
            executor.spin_once(timeout_sec=0.01)


class RigThread:
    """The rig bridge in a thread of its own (module docstring, "Threads"): every
    ``period_s`` it takes the rig's messages waiting in the bridge's subscriptions
    (:meth:`RigBridgeNode.take_all`) and runs the bridge's periodic work
    (:meth:`RigBridgeNode._tick`, every ``TICK_S``).  An exception there ends the
    thread and is kept in ``error`` (run_live then ends the run, naming it).

    No executor: a second EventsExecutor spun in this thread beside the twin's starved
    both (measured under load: this thread ran ~2 times a second, the twin at 0.3x
    real time); taking in batches every 10 ms is ~100 hand-overs of the GIL a second
    instead of one per message (~1,300), and the messages wait in their reader queues
    meanwhile (``RIG_QOS``: 2 s of the encoder)."""

    def __init__(self, bridge: "RigBridgeNode", period_s: float = 0.01):
        import threading
        self.error: Optional[BaseException] = None
        self.bridge = bridge
        self.period_s = period_s
        bridge.tick_timer.cancel()                # ticked from here
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, name="mgs-rig-bridge", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        b = self.bridge
        next_tick = time.monotonic()
        try:
            while not self._stop.wait(self.period_s):
                b.take_all()
                now = time.monotonic()
                if now >= next_tick:
                    next_tick = max(next_tick + TICK_S, now)
                    b._tick()
        except BaseException as exc:  # noqa: BLE001 - reported by run_live, which ends the run
            self.error = exc

    def alive(self) -> bool:
        return self.thread.is_alive()

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=10.0)


def wait_for_rig(bridge: RigBridgeNode, executor, wait_s: float,
                 log: Callable[[str], None] = print) -> Tuple[float, float]:
    """Wait until every configured rig topic is published with its configured type and
    the bridge holds a valid operating point; returns (speed [rad/s], load [N*m]).

    Raises :class:`LiveError` naming the topic that never appeared, the type that
    does not match, or the signal whose values were all rejected.
    """
    config = bridge.config
    deadline = time.monotonic() + wait_s
    seen: Dict[str, str] = {}
    while True:
        _spin(executor, 0.05)
        advertised = {}                       # publishers' types only (our subscriptions declare the config's)
        for sig in config.signals.values():
            types = sorted({i.topic_type for i in bridge.get_publishers_info_by_topic(sig.topic)})
            if types:
                advertised[sig.topic] = types
        for sig in config.signals.values():
            if sig.topic in advertised:
                if sig.type not in advertised[sig.topic]:
                    raise LiveError(f"rig topic {sig.topic} ({sig.signal}) is published as "
                                    f"{advertised[sig.topic]}, but {config.source} configures "
                                    f"{sig.type}: fix the 'type' of signals.{sig.signal}")
                seen[sig.topic] = sig.type
        st = bridge.stats
        valid = {n: st[n].received - st[n].rejected for n in st}
        need = {"shaft": 20, "brake_torque": 20, **({"speed_ref": 1} if "speed_ref" in st else {})}
        if len(seen) == len(config.signals) and all(valid[n] >= k for n, k in need.items()):
            break
        if interrupt.requested():
            raise LiveError(f"interrupted ({interrupt.requested()}) while waiting for the rig")
        if time.monotonic() > deadline:
            missing = [f"{s.topic} ({s.signal})" for s in config.signals.values() if s.topic not in seen]
            if missing:
                raise LiveError(f"rig topics never appeared within {wait_s:g} s: {', '.join(missing)} "
                                f"(is the rig running, on this ROS domain? `mgs rig-emulator` "
                                f"stands in for {config.source})")
            why = "; ".join(f"{n} on {config.signals[n].topic}: received {st[n].received}, rejected "
                            f"{st[n].rejected}" + (f" (last: {st[n].last_reason})" if st[n].rejected else "")
                            for n, k in need.items() if valid[n] < k)
            raise LiveError(f"no valid operating point from the rig within {wait_s:g} s: {why}")
    # the operating point now, while the rig's data is fresh (a rig or a loaded machine may
    # deliver nothing in the next seconds: then this one holds, not None)
    up_speed, up_load = bridge._rig_op(time.monotonic(), window_s=1.0)
    # the rig's own diagnosis needs no twin: let its first windows be judged before the
    # twin is built (the executor does not run while it is)
    t_diag = time.monotonic() + 3.0
    while len(bridge.results) < bridge.confirm_windows and time.monotonic() < t_diag:
        _spin(executor, 0.01)
    speed, load = bridge._rig_op(time.monotonic(), window_s=1.0)
    speed = up_speed if speed is None else speed
    load = up_load if load is None else load
    if speed is None or load is None:
        raise LiveError(f"no valid operating point from the rig in the last second "
                        f"({'shaft speed' if speed is None else 'brake torque'} missing on "
                        f"{config.signals['shaft' if speed is None else 'brake_torque'].topic}): "
                        f"the rig stopped publishing while the twin was starting")
    log(f"rig {config.name!r}: all {len(seen)} topics up; operating point {speed * 60 / (2 * math.pi):.1f} rpm, "
        f"{load:.2f} N*m")
    return speed, load


# ------------------------------------------------------------------ start-up and the run
def rig_monitor(config: RigConfig) -> ConditionMonitor:
    """The monitor of the rig's signals: the twin's parameters and shipped healthy
    baseline / crack calibration (the same indicators as the twin's monitor)."""
    from mgs_twin.diagnosis.baselines import load_shipped
    from mgs_twin.diagnosis.monitoring import twin_monitor_params
    table, calibrations = load_shipped()
    p = twin_monitor_params(require_vibration=config.get("vibration") is not None,
                      require_current=config.get("currents") is not None)
    return ConditionMonitor(p, baseline=table, calibrations=calibrations)


@dataclass
class LiveReport:
    """What ``mgs live`` saw (times are wall seconds since ``run_live`` started)."""

    ok: bool
    message: str
    wall_s: float
    sim_s: float
    startup_s: float                 # until the twin was granted its first step
    bag_dir: Optional[Path]
    clock_offset_s: float
    lag_p50_s: float
    lag_p99_s: float
    lag_max_s: float
    realtime_factor: float           # sim / wall over the run
    realtime_kept: bool
    counters: Dict[str, SignalStats]
    rig_windows: List[Tuple[float, WindowResult]]
    twin_windows: List[WindowResult]
    diagnostics: List[Tuple[float, str, int, str]]
    residuals: List[Dict[str, float]]
    follow_events: List[Tuple[float, str, float]] = field(default_factory=list)
    unit_warning: str = ""
    #: per rig window: the wall time by which the rig's data up to its end had arrived
    rig_windows_data_s: List[float] = field(default_factory=list)

    def data_stopped(self) -> List[Tuple[str, float, Optional[float]]]:
        """Every silence of a rig signal: (signal, stopped, resumed or None) [wall s]."""
        return sorted(((n, a, b) for n, s in self.counters.items() for a, b in s.silences),
                      key=lambda x: x[1])

    def first(self, name: str, levels=(WARN, ERROR)) -> Optional[float]:
        """Wall time of the first status ``name`` at one of ``levels``, or None."""
        return next((t for t, n, lv, _ in self.diagnostics if n == name and lv in levels), None)

    def summary(self) -> str:
        lines = [f"live run {'completed' if self.ok else 'FAILED'}: {self.sim_s:.2f} s simulated in "
                 f"{self.wall_s:.2f} s wall ({self.message})",
                 f"  real time: {'kept' if self.realtime_kept else 'NOT KEPT'}; lag behind the rig p50 "
                 f"{self.lag_p50_s * 1e3:.1f} ms, p99 {self.lag_p99_s * 1e3:.1f} ms, max {self.lag_max_s * 1e3:.1f} ms",
                 f"  rig clock offset {self.clock_offset_s:+.4f} s (estimated, compensated)"]
        for n, s in self.counters.items():
            lines.append(f"  rig {n:13s} received {s.received}, rejected {s.rejected}, dropped {s.dropped}, "
                         f"late {s.late}, stale episodes {s.stale_episodes}")
        stops = self.data_stopped()
        for n, a, b in stops:
            lines.append(f"  rig {n} data stopped at {a:.2f} s wall, "
                         + (f"back at {b:.2f} s" if b is not None else "never came back"))
        if self.unit_warning:
            lines.append(f"  WARN: {self.unit_warning}")
        worst: Dict[str, int] = {}
        last: Dict[str, Tuple[float, int, str]] = {}
        for t, n, lv, msg in self.diagnostics:
            if n in RIG_DIAGNOSIS:
                if lv != STALE:
                    worst[n] = max(worst.get(n, OK), lv)
                last[n] = (t, lv, msg)
        data_s = self.rig_windows_data_s[-1] if self.rig_windows_data_s else None
        for n, (t, lv, msg) in sorted(last.items()):
            about = t if data_s is None else min(t, data_s)    # the moment of the rig it is about
            on = f", on the rig's data to {about:.2f} s" if about < t - 0.5 else ""
            later = [a for _, a, _b in stops if a >= about - 0.5]
            since = (f"; the rig's data stopped at {min(later):.2f} s: no verdict since" if later else "")
            lines.append(f"  {n}: worst {LEVEL_NAMES[worst.get(n, STALE)]}; last (at {t:.2f} s wall{on}{since}) {msg}")
        ft = self.first(status_name("gear mesh"))
        if ft is not None:
            lines.append(f"  first gear-mesh alarm on the rig at {ft:.2f} s wall")
        if self.bag_dir is not None:
            lines.append(f"  bag: {self.bag_dir}")
        return "\n".join(lines)


def run_live(config: RigConfig, *, bag_dir: Optional[Path] = None, record: bool = True,
             duration_s: float = 0.0, domain_id: Optional[int] = None, wait_s: float = 15.0,
             lag_warn_s: float = 0.25, rig_timeout_s: float = RIG_TIMEOUT_S,
             log: Callable[[str], None] = print, ros_args=None,
             on_twin: Optional[Callable[["LiveTwin"], None]] = None, rig_thread: bool = True,
             monitor_processes: bool = True) -> LiveReport:
    """Run the twin beside the rig ``config`` for ``duration_s`` of wall time (0: until
    Ctrl-C); see the module docstring.  Raises LiveError / RigConfigError at start-up.
    ``on_twin(twin)`` sees the twin once it is built, before its first step (tests slow it).
    ``rig_thread=False``: the rig bridge in the twin's executor and thread, as before issue 18
    (for comparison: a slow twin then delays the rig's verdicts).  ``monitor_processes=False``:
    the rig's and the twin's monitors evaluate in this process (as before; for comparison).
    A rig silent for ``rig_timeout_s`` ends the run as failed ("A rig that goes silent").
    The run holds its ROS domain (:mod:`mgs_twin.guard.domain_lock`).  ``ros_args``
    (:class:`mgs_twin.rosparams.RosArgs`): remaps and pass-through options go to every node
    (``rclpy.init``), ``-p``/``--params-file`` set the twin's models' parameters as for
    ``mgs run`` (checked before anything starts)."""
    from mgs_twin.guard.domain_lock import describe_run, domain_lock
    from mgs_twin.guard.inputs import effective_domain
    if not config.signals:
        raise LiveError(f"rig {config.name!r} ({config.source}) is known only from its recordings: it gives no "
                        f"'signals' (the live topics of its shaft, brake torque, vibration, ...), which mgs live "
                        f"follows (ros2_ws/rigs/emulator.yaml documents them); its recordings are diagnosed with "
                        f"mgs bag import, mgs baseline learn and mgs diagnose --baseline")
    if not (math.isfinite(rig_timeout_s) and rig_timeout_s > 0):
        raise LiveError(f"--rig-timeout {rig_timeout_s!r} s must be positive")
    if ros_args is not None and ros_args.namespace not in (None, "/mgs"):
        raise LiveError(f"--ros-args -r __ns:={ros_args.namespace}: mgs live keeps the twin in /mgs "
                        f"(the rig's topics are described in its config)")
    if ros_args is not None and not ros_args.empty:      # a bad parameter is refused before anything runs
        from mgs_twin.rosparams.files import overrides_from_ros_args
        from mgs_twin.scenario import load_scenario
        try:
            overrides_from_ros_args(ros_args, load_scenario("default"))
        except ValueError as exc:         # ParameterError, ScenarioError: named
            raise LiveError(str(exc)) from None
    run = describe_run(f"live run beside rig {config.name!r} (mgs live)", bag=bag_dir if record else "none")
    with domain_lock(effective_domain(domain_id), run):
        return _run_live(config, bag_dir=bag_dir, record=record, duration_s=duration_s, domain_id=domain_id,
                         wait_s=wait_s, lag_warn_s=lag_warn_s, rig_timeout_s=rig_timeout_s, log=log,
                         ros_args=ros_args, on_twin=on_twin, rig_thread=rig_thread,
                         monitor_processes=monitor_processes)


def _run_live(config: RigConfig, *, bag_dir, record, duration_s, domain_id, wait_s, lag_warn_s,
              rig_timeout_s, log, ros_args=None, on_twin=None, rig_thread=True,
              monitor_processes=True) -> LiveReport:
    from mgs_twin.api import ALL_PORTS, _params_yaml, software_version
    from mgs_twin.lockstep.protocol import DEFAULT_WINDOW_STEPS
    from mgs_twin.diagnosis.monitor_node import MonitorNode
    from mgs_twin.diagnosis.monitoring import MONITOR_PORTS
    from mgs_twin.lockstep.runtime import TwinSpec
    from mgs_twin.scenario import ScenarioError, load_scenario
    from mgs_twin.shipped import default_bags_root

    mono0 = time.monotonic()
    if not (math.isfinite(duration_s) and duration_s >= 0):
        raise LiveError(f"duration {duration_s!r} s must be >= 0 (0: until Ctrl-C)")
    if record:
        bag_dir = Path(bag_dir) if bag_dir is not None else (
            default_bags_root() / f"live_{config.name}_{_dt.datetime.now():%Y%m%d_%H%M%S}")
        if bag_dir.exists() and any(bag_dir.iterdir()):
            raise FileExistsError(f"bag folder {bag_dir} exists and is not empty: choose another --bag")
    made: Dict[str, Any] = {}

    def writer():
        rec = made.get("recorder")
        return rec.writer if rec is not None and rec.info is None else None

    from rclpy.experimental import EventsExecutor
    rcl = ros_args.rcl_args() if ros_args is not None else []
    context = ros_context(domain_id=domain_id, args=rcl or None)
    executor = EventsExecutor(context=context)
    rig_mon = rig_monitor(config)
    if monitor_processes:                 # its evaluation in a process of its own (live/rig_monitor.py)
        from mgs_twin.live.rig_monitor import RigMonitorWorker
        rig_mon = RigMonitorWorker(rig_mon)
    bridge = RigBridgeNode(config, rig_mon, context=context, lag_warn_s=lag_warn_s,
                           writer_getter=writer)
    bridge.mono0 = mono0
    bridge.rig_timeout_s = rig_timeout_s
    rig = None
    if rig_thread:
        rig = RigThread(bridge)               # the rig's own thread (module docstring, "Threads")
    else:
        watch(executor, bridge)
    twin = None
    try:
        speed, load = wait_for_rig(bridge, None if rig_thread else executor, wait_s, log)
        # the run ends after duration_s of wall time (a twin that lags has simulated less);
        # the scenario only has to be longer
        sim_s = math.ceil(duration_s) + 60 if duration_s else 7 * 86400
        try:
            scenario = load_scenario("default").with_overrides(
                speed_rpm=speed * 60 / (2 * math.pi), load_nm=min(max(load, 0.0), 10.0), crack=0.0,
                duration_s=float(sim_s))
        except ScenarioError as exc:
            raise LiveError(f"the rig's operating point cannot be simulated: {exc}") from None
        listeners = {"monitor": MONITOR_PORTS}
        if record:
            listeners["recorder"] = ALL_PORTS
        parameters = {}
        if ros_args is not None and not ros_args.empty:
            from mgs_twin.rosparams.files import overrides_from_ros_args
            try:
                parameters = overrides_from_ros_args(ros_args, scenario)
            except ValueError as exc:
                raise LiveError(str(exc)) from None
        spec = TwinSpec(scenario=scenario, physics="full", listeners=listeners, window_steps=DEFAULT_WINDOW_STEPS,
                        parameters=parameters)
        metadata = {"scenario": scenario.text, "scenario_source": scenario.source,
                    "parameters": _params_yaml(scenario, parameters or None),      # with --ros-args' overrides
                    "software_version": software_version(),
                    "physics": "full", "layout": "one process (mgs live)"}

        def extra_nodes(ctx):
            mon = MonitorNode(context=ctx, dt_ns=scenario.step_ns, worker=monitor_processes)
            made["monitor"] = mon
            nodes = [mon]
            if record:
                made["recorder"] = LiveRecorderNode(bag_dir, ALL_PORTS, metadata=metadata, context=ctx,
                                                    dt_ns=scenario.step_ns,
                                                    final_metadata=bridge.summary_metadata)
                nodes.append(made["recorder"])
            return nodes

        twin = LiveTwin(spec, context, executor, extra_nodes=extra_nodes)
        bridge.twin_monitor = made["monitor"]
        # the rig's reference: the twin's own healthy prediction beside it (issue 12), the table until then
        if monitor_processes:
            bridge.monitor.follow_twin(lambda: made["monitor"].results)
        else:
            from mgs_twin.diagnosis.live_reference import LiveTwinReference
            bridge.monitor.table = LiveTwinReference(bridge.monitor.table, lambda: made["monitor"].results)
        bridge.twin_op = [speed, load]
        bridge.coordinator = twin.coordinator
        startup = [math.nan]

        def on_progress(t_ns: int) -> None:
            if math.isnan(startup[0]):
                startup[0] = time.monotonic() - mono0

        twin.coordinator.on_progress = on_progress
        if on_twin is not None:
            on_twin(twin)
        log(f"live twin up in {time.monotonic() - mono0:.1f} s; following the rig "
            f"({'for %g s' % duration_s if duration_s else 'until Ctrl-C'})")
        c = twin.coordinator

        def stop(why: str, ok: bool = True) -> None:
            """End the run where the twin is (every participant sees the stop grant)."""
            c.stop(why, ok=ok)
            for _ in range(20):
                executor.spin_once(timeout_sec=0.01)

        try:
            deadline = None
            while not c.done.done():
                executor.spin_once(timeout_sec=0.1)
                bridge.drain_to_bag()
                bridge.apply_follow_events()
                if rig is not None and not rig.alive() and bridge.lost is None:
                    bridge.lost = f"the rig bridge failed: {type(rig.error).__name__}: {rig.error}"
                if deadline is None and c.started:
                    deadline = time.monotonic() + duration_s if duration_s else math.inf
                if deadline is not None and time.monotonic() >= deadline and not c.done.done():
                    stop(f"{duration_s:g} s of wall time beside the rig")
                if bridge.lost is not None and not c.done.done():
                    stop(bridge.lost, ok=False)
                if interrupt.requested() and not c.done.done():   # Ctrl-C: the way to end a live run
                    stop(f"interrupted ({interrupt.requested()})")
            for _ in range(20):
                executor.spin_once(timeout_sec=0.01)
            result = c.done.result()
        except KeyboardInterrupt:
            stop("interrupted (Ctrl-C)")
            result = c.done.result()
    finally:
        if rig is not None:
            rig.stop()                   # no more rig messages: what was received goes into the bag
        bridge.drain_to_bag()
        bridge.close_monitor()
        rec = made.get("recorder")
        if rec is not None:
            rec.close_at_exit(log)
        executor.shutdown()
        bridge.destroy_node()
        if twin is not None:
            twin.shutdown()              # the twin's nodes and the context
        elif context.ok():
            rclpy.shutdown(context=context)
    meta = bridge.summary_metadata()
    return LiveReport(
        ok=result.ok, message=result.message, wall_s=time.monotonic() - mono0, sim_s=result.end_ns * 1e-9,
        startup_s=startup[0], bag_dir=bag_dir if record else None,
        clock_offset_s=(bridge.offset_ns or 0) * 1e-9, lag_p50_s=float(meta["lag_p50_s"]),
        lag_p99_s=float(meta["lag_p99_s"]), lag_max_s=float(meta["lag_max_s"]),
        realtime_factor=result.realtime_factor, realtime_kept=bridge.realtime_kept,
        counters=dict(bridge.stats), rig_windows=list(bridge.results),
        twin_windows=list(made["monitor"].results), diagnostics=list(bridge.diag_log),
        residuals=list(bridge.residuals), follow_events=list(bridge.follow_events),
        unit_warning=bridge.unit_warning, rig_windows_data_s=list(bridge.results_data_s))
