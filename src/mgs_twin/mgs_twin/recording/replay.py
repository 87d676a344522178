"""``mgs replay BAG``: republish a bag over ROS 2 in the conventions of ``ros2 bag play``.

The rosbag2 player is not on PyPI for Jazzy (notes/ros-wheels.md), so the
twin brings its own, matching the ``ros2 bag play`` options that matter here:

==========================  ===============================================
``--rate X``                playback speed: bag time advances X times wall time
``--clock [HZ]``            publish ``/clock`` (rosgraph_msgs/Clock) with the
                            bag time from a wall timer at HZ (default 40 Hz)
``--clock-topics-all``      publish ``/clock`` before every message, stamped
                            with its log time (exact simulated time)
``--topics T ...``          only these topics
``-e/--regex RE``           also the topics whose whole name matches RE
``-x/--exclude-regex RE``   not the topics whose whole name matches RE
``--exclude-topics T ...``  not these topics (rosbag2's filter: bag/filters.py)
``-d/--delay S``            sleep S s (wall) before playing, each loop
``--qos-profile-overrides-path FILE``  publish with these QoS profiles
                            (rosbag2's format: bag/qos_overrides.py)
``--remap OLD:=NEW ...``    publish the bag's topic OLD under the name NEW
(``-m``)                    (also the player's ``/clock``); a spec that is not
                            ``OLD:=NEW``, an OLD that is not played or two
                            topics ending up on one name: refused, named,
                            before anything is published
``--loop``                  start again at the end
``--start-offset S``        skip the first S seconds of the bag
``--playback-duration S``   stop S bag seconds after the start (offset included)
``--playback-until-sec S``  stop at bag time S (a timestamp, as ros2 bag play's;
                            for the twin's bags: the simulated time); with
                            ``--playback-duration``, the earlier end holds
``-p/--start-paused``       start paused (resume or step with the services)
``--wait-for-all-acked MS`` at the end, wait up to MS ms (wall, default 10000;
                            0: do not wait) until every reliable subscriber has
                            acknowledged every message, before the publishers
                            go (``ros2 bag play --wait-for-all-acked``, in ms)
==========================  ===============================================

Nothing lost at the end: the publishers are destroyed only once every
matched reliable subscription has acknowledged what was published
(``Publisher.wait_for_all_acked``) or the timeout has passed; a topic whose
delivery could not be confirmed is named in the report (``unconfirmed``) and
``mgs replay`` exits 1.  Before, a slow reader lost the tail: 5,208 of 6,000
messages reached a keep-all subscriber taking 2 ms a message
(``tests/test_replay_acked.py``).

Messages are scheduled by **log time** (for the twin's bags: the simulated
stamp) and published as the stored CDR bytes (``Publisher.publish(bytes)``,
no decode/encode round trip), with publishers of the installed message
classes (:func:`mgs_twin.bag.message_class`) and the QoS the recording
offered (reliability, durability; history keep-all when reliable, so a slow
reader never loses a message: ``_lossless``).  A topic whose type is
not installed cannot be published and is skipped with a warning naming it.

Playback control without a keyboard: the services of rosbag2's Jazzy player,
with its own types (``rosbag2_interfaces``, vendored from ros2/rosbag2 0.26.5 in
``src/rosbag2_interfaces`` and built by ``scripts/setup.sh``), under the player
node (default ``/mgs_player``), so a client written for ``ros2 bag play`` works:

=================  =======================  =========================================
``~/pause``        ``srv/Pause``            pause (the clock stops)
``~/resume``       ``srv/Resume``           resume at the current rate
``~/toggle_paused`` ``srv/TogglePaused``    pause or resume
``~/is_paused``    ``srv/IsPaused``         ``paused``
``~/get_rate``     ``srv/GetRate``          ``rate``
``~/set_rate``     ``srv/SetRate``          ``rate`` > 0 -> ``success`` (else false, unchanged)
``~/play_next``    ``srv/PlayNext``         when paused, publish the next message now
                                            (``success``: whether one was published)
``~/burst``        ``srv/Burst``            when paused, publish ``num_messages`` at once
                                            (0: the rest of the playback);
                                            ``actually_burst``; 0 when playing
``~/seek``         ``srv/Seek``             jump to bag time ``time`` (below)
``~/stop``         ``srv/Stop``             end the playback
``~/play``         ``srv/Play``             start a playback: ``success`` false while
                                            one runs (rosbag2's answer), which with
                                            ``mgs replay`` is always (it exits at the
                                            end, as ``ros2 bag play`` does)
=================  =======================  =========================================

The rate is also the node parameter ``rate`` (settable at run time).

``~/seek`` (request ``builtin_interfaces/Time time``, response ``bool success``)
jumps to a bag time, as rosbag2's player does: a time before the start (the
start offset included) goes to the start; a time past the end of the playback
answers ``success: false`` and changes nothing (rosbag2 Jazzy answers true and
ends the playback); otherwise playback continues with the
first message logged at or after the time (forwards or backwards), paused or
playing as before, and the clock jumps to the time (a timed ``/clock`` with
the target time is published before the service answers).  Once playback has ended (no ``--loop``) the player is
gone and a seek answers false.  No message older than the target is published
after the service has answered: messages are published under the same lock
the services take.  The clock holds at the target until the player has
(re)opened the bag there and holds its first message (tens of ms; more on a
loaded machine or a big bag), as at the start of the playback and of each
loop: it then runs on from the target, so ``/clock`` does not jump past the
messages while they are read, and the first message is not late.

When ``/clock`` is published by the player (``--clock`` or
``--clock-topics-all``) the bag's own ``/clock`` topic is not replayed, so
there is one time source.  The player's ``/clock`` publisher is reliable,
keep-all, which matches both rclpy's best-effort time-source subscription
and a reliable recorder.
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rosbag2_interfaces import srv as rb2

from mgs_twin.bag import BagMessage, UnknownTypeError, info, message_class, read_messages
from mgs_twin.wire.conversions import time_msg, time_ns

#: Default rate of ``--clock`` without a value [Hz] (ros2 bag play's default).
DEFAULT_CLOCK_HZ = 40.0


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def parse_remap(spec: str) -> Tuple[str, str]:
    """``"OLD:=NEW"`` -> ``(OLD, NEW)`` as absolute topic names (``a/b`` is ``/a/b``,
    as ros2 bag play resolves them against its node's namespace ``/``).

    Raises
    ------
    ValueError
        Not of that form, or a side is not a valid topic name (names the spec).
    """
    from rclpy.exceptions import NameValidationException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    if not isinstance(spec, str) or spec.count(":=") != 1:
        raise ValueError(f"bad --remap {spec!r}: expected OLD:=NEW (one ':=' between two topic names)")
    old, new = (x.strip() for x in spec.split(":="))
    if not old or not new:
        raise ValueError(f"bad --remap {spec!r}: expected OLD:=NEW, the "
                         f"{'old' if not old else 'new'} name is empty")
    old, new = _absolute(old), _absolute(new)
    for which, name in (("old", old), ("new", new)):
        try:
            validate_full_topic_name(name)
        except NameValidationException as exc:
            first = str(exc).splitlines()[0]
            raise ValueError(f"bad --remap {spec!r}: the {which} name {name!r} is not a valid "
                             f"topic name ({first})") from None
    return old, new


def parse_remaps(specs: Union[None, Mapping[str, str], Sequence[str]]) -> Dict[str, str]:
    """OLD -> NEW for ``--remap`` specs (``"OLD:=NEW"`` strings or a mapping);
    the same OLD twice, or OLD == NEW, is refused naming the specs."""
    if not specs:
        return {}
    items = ([f"{k}:={v}" for k, v in specs.items()] if isinstance(specs, Mapping)
             else [specs] if isinstance(specs, str) else list(specs))
    out: Dict[str, str] = {}
    given: Dict[str, str] = {}
    for spec in items:
        old, new = parse_remap(spec)
        if old in out:
            raise ValueError(f"bad --remap {spec!r}: {old} is already remapped by {given[old]!r}")
        if old == new:
            raise ValueError(f"bad --remap {spec!r}: the old and the new name are the same")
        out[old], given[old] = new, spec
    return out


@dataclass(frozen=True)
class PlayOptions:
    """Options of a playback (``ros2 bag play`` names; times in seconds of bag time).

    rate : playback speed factor [-] (> 0)
    clock_hz : publish ``/clock`` at this wall rate [Hz]; None = no timed clock
    clock_each_message : publish ``/clock`` before every message [-]
    topics : only these topics (None = all, unless ``regex`` is given)
    regex : also the topics whose whole name matches this regular expression
    exclude_regex : not the topics whose whole name matches this regular expression
    exclude_topics : not these topics
    delay_s : wall time to sleep before playing, and before each loop [s]
    qos_overrides : topic -> QoS override (:func:`mgs_twin.bag.qos_overrides.load_qos_overrides`)
    remap : publish topic OLD as NEW: ``"OLD:=NEW"`` strings or a mapping OLD -> NEW
    loop : repeat until stopped
    start_offset_s : skip this much of the bag's beginning [s]
    playback_duration_s : play this much bag time from the start offset [s]; None = to the end
    playback_until_s : stop at this bag time [s] (a timestamp of the bag's log time); None = to the end
    start_paused : begin paused
    wait_for_subscribers_s : before playing, wait up to this long [s wall] until
        every played topic has a matched subscription (0 = do not wait)
    wait_for_all_acked_s : after playing, wait up to this long [s wall] until every
        reliable subscriber has acknowledged every message (0 = do not wait)
    """

    rate: float = 1.0
    clock_hz: Optional[float] = None
    clock_each_message: bool = False
    topics: Optional[Sequence[str]] = None
    regex: Optional[str] = None
    exclude_regex: Optional[str] = None
    exclude_topics: Optional[Sequence[str]] = None
    delay_s: float = 0.0
    qos_overrides: Optional[Mapping[str, Mapping]] = None
    remap: Union[None, Mapping[str, str], Sequence[str]] = None
    loop: bool = False
    start_offset_s: float = 0.0
    playback_duration_s: Optional[float] = None
    playback_until_s: Optional[float] = None
    start_paused: bool = False
    wait_for_subscribers_s: float = 0.0
    wait_for_all_acked_s: float = 10.0

    def __post_init__(self) -> None:
        def positive(name: str, v) -> None:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")

        def non_negative(name: str, v) -> None:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {v!r}")

        positive("rate", self.rate)
        if self.clock_hz is not None:
            positive("clock rate [Hz]", self.clock_hz)
        non_negative("start offset [s]", self.start_offset_s)
        non_negative("delay [s]", self.delay_s)
        from mgs_twin.bag.filters import compile_regex
        compile_regex("--regex", self.regex)                  # fails on a bad pattern
        compile_regex("--exclude-regex", self.exclude_regex)
        non_negative("wait for subscribers [s]", self.wait_for_subscribers_s)
        non_negative("wait for all acked [s]", self.wait_for_all_acked_s)
        if self.playback_duration_s is not None:
            positive("playback duration [s]", self.playback_duration_s)
        if self.playback_until_s is not None:
            non_negative("playback until [s]", self.playback_until_s)
        object.__setattr__(self, "remap", parse_remaps(self.remap))   # fails on a bad spec

    @property
    def publishes_clock(self) -> bool:
        return self.clock_hz is not None or self.clock_each_message


class PlaybackClock:
    """Bag time as a function of wall (steady) time: ``bag = anchor + rate * (wall - wall0)``.

    Pausing freezes it; :meth:`jump` moves it (play_next, seek, loop); :meth:`hold`
    freezes it apart from pausing while the player reads the bag anew at a position
    (seek, start, loop), :meth:`release` lets it run on from there.  Thread-safe
    through the player's condition variable (callers hold it).
    """

    def __init__(self, start_ns: int, rate: float, paused: bool = False):
        self.rate = float(rate)
        self.paused = paused
        self.held = False
        self._anchor_ns = int(start_ns)
        self._wall0 = time.monotonic_ns()

    def now(self) -> int:
        if self.paused or self.held:
            return self._anchor_ns
        return self._anchor_ns + int((time.monotonic_ns() - self._wall0) * self.rate)

    def jump(self, bag_ns: int) -> None:
        self._anchor_ns = int(bag_ns)
        self._wall0 = time.monotonic_ns()

    def set_rate(self, rate: float) -> None:
        self.jump(self.now())
        self.rate = float(rate)

    def pause(self) -> None:
        if not self.paused:
            self.jump(self.now())
            self.paused = True

    def resume(self) -> None:
        if self.paused:
            self.jump(self._anchor_ns)
            self.paused = False

    def hold(self) -> None:
        """Freeze at the current time until :meth:`release` (pausing is apart)."""
        if not self.held:
            self.jump(self.now())
            self.held = True

    def release(self) -> None:
        """Run on from the time held (at once, unless paused)."""
        if self.held:
            self.jump(self._anchor_ns)
            self.held = False

    def wall_until(self, bag_ns: int) -> float:
        """Wall seconds until the clock reaches ``bag_ns`` (inf when paused or held)."""
        if self.paused or self.held:
            return math.inf
        return (bag_ns - self.now()) / self.rate * 1e-9


@dataclass
class PlayReport:
    """What a playback did: messages per topic, loops completed, wall time [s],
    bag time span played [ns], clock messages published."""

    published: Dict[str, int] = field(default_factory=dict)
    skipped_topics: Dict[str, str] = field(default_factory=dict)
    loops: int = 0
    wall_s: float = 0.0
    start_ns: int = 0
    end_ns: int = 0
    clock_messages: int = 0
    stopped: bool = False
    remapped: Dict[str, str] = field(default_factory=dict)
    seeks: int = 0
    #: published name -> why its delivery is not confirmed (acknowledgement timeout)
    unconfirmed: Dict[str, str] = field(default_factory=dict)
    acked_wait_s: float = 0.0

    @property
    def message_count(self) -> int:
        return sum(self.published.values())


def _lossless(qos: QoSProfile) -> QoSProfile:
    """``qos`` with keep-all history when it is reliable.

    The twin's topics are lossless because the lock-step never lets a producer
    outrun its listeners by more than the history depth; a player has no such
    flow control, so with the recorded keep-last depth a reader that falls
    behind a fast replay lost the oldest unacknowledged samples (measured: 14
    of 701 under load at --rate 10).  History is not part of QoS matching, so
    every subscriber the recorded profile matched still matches; best-effort
    profiles stay as recorded."""
    if qos.reliability == ReliabilityPolicy.RELIABLE:
        qos.history = HistoryPolicy.KEEP_ALL
    return qos


def _rclpy_qos(spec) -> QoSProfile:
    """rclpy QoS from a recorded offered profile (history, depth, reliability, durability)."""
    history = HistoryPolicy.KEEP_ALL if spec.history == "keep_all" else HistoryPolicy.KEEP_LAST
    reliability = (ReliabilityPolicy.BEST_EFFORT if spec.reliability == "best_effort"
                   else ReliabilityPolicy.RELIABLE)
    durability = (DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                  else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=history, depth=max(1, spec.depth), reliability=reliability,
                      durability=durability)


@dataclass(frozen=True)
class TopicPlan:
    """What a playback publishes: the bag topics played (in the bag's order) and
    the name each is published under; the name of the player's own /clock (None:
    no clock published)."""

    played: Dict[str, str]
    clock_name: Optional[str]


def plan_topics(bag, options: PlayOptions, bag_dir) -> TopicPlan:
    """Check ``--topics`` and ``--remap`` against the bag (before any ROS start-up).

    Raises
    ------
    ValueError
        A selected topic the bag does not hold; a remap whose OLD is not played;
        two topics (or a topic and the player's /clock) on one name.  Each names it.
    """
    from mgs_twin.bag.filters import select_topics

    named = list(options.topics or ()) + list(options.exclude_topics or ())
    unknown = [t for t in named if t not in bag.topics]
    if unknown:
        raise ValueError(f"{bag_dir}: no topic(s) {unknown} in the bag; "
                         f"it has {sorted(bag.topics)}")
    listed = list(options.topics or ())
    wanted = select_topics(listed + [t for t in bag.topics if t not in listed], topics=listed,
                           regex=options.regex, exclude_regex=options.exclude_regex,
                           exclude_topics=options.exclude_topics)
    if not wanted:
        raise ValueError(f"{bag_dir}: the topic selection (--topics, --regex, --exclude-regex, "
                         f"--exclude-topics) leaves nothing to play; the bag has {sorted(bag.topics)}")
    if options.publishes_clock and "/clock" in wanted:
        wanted.remove("/clock")   # one time source: the player's
    remap = dict(options.remap or {})
    clock_name = None
    if options.publishes_clock:
        clock_name = remap.get("/clock", "/clock")
    for old, new in remap.items():
        if old not in wanted and not (old == "/clock" and options.publishes_clock):
            where = "in the bag" if old not in bag.topics else "played (not among --topics)"
            raise ValueError(f"bad --remap {old}:={new}: no topic {old} is {where}; "
                             f"played: {sorted(wanted)}")
    played = {name: remap.get(name, name) for name in wanted}
    owners: Dict[str, List[str]] = {}
    for name, out in played.items():
        owners.setdefault(out, []).append(name)
    if clock_name is not None:
        owners.setdefault(clock_name, []).append("the player's /clock")
    for out, names in owners.items():
        if len(names) > 1:
            raise ValueError(f"bad --remap: {' and '.join(names)} would both be published on {out}")
    return TopicPlan(played=played, clock_name=clock_name)


class Player(Node):
    """Republishes a bag (see the module docstring); :meth:`play` blocks,
    the services need an executor spinning this node in another thread."""

    def __init__(self, bag_dir, options: PlayOptions = PlayOptions(), *, context=None,
                 node_name: str = "mgs_player", log: Callable[[str], None] = print, namespace: str = ""):
        super().__init__(node_name, namespace=namespace, context=context)
        self.declare_parameter("rate", float(options.rate))
        self.bag_dir = Path(bag_dir)
        self.options = options
        self.log = log
        self.bag = info(self.bag_dir)
        plan = plan_topics(self.bag, options, self.bag_dir)
        wanted = list(plan.played)
        self.report = PlayReport(published={})
        self._pubs = {}
        self._names: Dict[str, str] = {}      # bag topic -> published name
        for name in wanted:
            t = self.bag.topics[name]
            try:
                cls = message_class(t.type)
            except UnknownTypeError as exc:
                self.report.skipped_topics[name] = str(exc)
                log(f"replay: skipping {name}: {exc}")
                continue
            qos = _lossless(_rclpy_qos(t.qos[0]) if t.qos else QoSProfile(depth=10))
            override = (options.qos_overrides or {}).get(name)
            if override is not None:               # as given: the user's choice, not made lossless
                from mgs_twin.bag.qos_overrides import apply_overrides
                qos = apply_overrides(_rclpy_qos(t.qos[0]) if t.qos else QoSProfile(depth=10),
                                      override)
            self._names[name] = plan.played[name]
            self._pubs[name] = self.create_publisher(cls, plan.played[name], qos)
            self.report.published[name] = 0
            if plan.played[name] != name:
                self.report.remapped[name] = plan.played[name]
        for name in sorted(set(options.qos_overrides or {}) - set(self._pubs)):
            log(f"replay: --qos-profile-overrides-path names {name}, which is not played: ignored")
        if not self._pubs and not options.publishes_clock:
            raise ValueError(f"{self.bag_dir}: nothing to play (selected topics {wanted}; "
                             f"skipped: {self.report.skipped_topics or 'none'})")
        self._clock_name = plan.clock_name
        self._clock_pub = (self.create_publisher(Clock, plan.clock_name, _lossless(QoSProfile(depth=10)))
                           if options.publishes_clock else None)
        if plan.clock_name not in (None, "/clock"):
            self.report.remapped["/clock (player)"] = plan.clock_name
        self.start_ns, self.end_ns = playback_span(self.bag, options, self.bag_dir)
        self._cond = threading.Condition()
        self._stop = False
        self._seek_ns: Optional[int] = None
        self._next_requests = 0
        self._next_done: List[threading.Event] = []
        self.clock = PlaybackClock(self.start_ns, options.rate, paused=options.start_paused)
        self._next_tick = 0.0
        self.create_service(rb2.Pause, "~/pause", self._on_pause)
        self.create_service(rb2.Resume, "~/resume", self._on_resume)
        self.create_service(rb2.TogglePaused, "~/toggle_paused", self._on_toggle_paused)
        self.create_service(rb2.IsPaused, "~/is_paused", self._on_is_paused)
        self.create_service(rb2.GetRate, "~/get_rate", self._on_get_rate)
        self.create_service(rb2.SetRate, "~/set_rate", self._on_set_rate)
        self.create_service(rb2.PlayNext, "~/play_next", self._on_play_next)
        self.create_service(rb2.Burst, "~/burst", self._on_burst)
        self.create_service(rb2.Seek, "~/seek", self._on_seek)
        self.create_service(rb2.Stop, "~/stop", self._on_stop)
        self.create_service(rb2.Play, "~/play", self._on_play)
        self.add_on_set_parameters_callback(self._on_parameters)

    # -- control (any thread) ------------------------------------------------
    def pause(self) -> None:
        with self._cond:
            self.clock.pause()
            self._cond.notify_all()

    def resume(self) -> None:
        with self._cond:
            self.clock.resume()
            self._cond.notify_all()

    def toggle_paused(self) -> None:
        with self._cond:
            if self.clock.paused:
                self.clock.resume()
            else:
                self.clock.pause()
            self._cond.notify_all()

    def is_paused(self) -> bool:
        with self._cond:
            return self.clock.paused

    def set_rate(self, rate: float) -> None:
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"rate must be positive, got {rate!r}")
        with self._cond:
            self.clock.set_rate(rate)
            self._cond.notify_all()

    def play_next(self, timeout_s: float = 2.0) -> bool:
        """When paused: publish the next message now (the clock jumps to its
        log time).  True if one was published."""
        done = threading.Event()
        with self._cond:
            if not self.clock.paused or self._stop:
                return False
            self._next_requests += 1
            self._next_done.append(done)
            self._cond.notify_all()
        done.wait(timeout_s)
        return getattr(done, "published", False)

    def seek(self, bag_ns: int) -> bool:
        """Jump to bag time ``bag_ns`` (rosbag2's seek; see the module docstring).
        False (nothing changed) past the end of the playback or once it has ended."""
        with self._cond:
            if self._stop or bag_ns > self.end_ns:
                return False
            target = max(int(bag_ns), self.start_ns)
            self._seek_ns = target
            self.clock.jump(target)
            self.clock.hold()             # until the playback thread holds the first message there
            if self.options.clock_hz is not None:   # a timed /clock shows the jump at once
                self._publish_clock(target)
                self._next_tick = time.monotonic() + 1.0 / self.options.clock_hz
            self.report.seeks += 1
            self._cond.notify_all()
            return True

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()

    def burst(self, num_messages: int) -> int:
        """When paused: publish ``num_messages`` messages at once (0: every message left
        in the playback), as rosbag2's ``burst``; how many were published (0 when
        playing)."""
        n = 0
        while num_messages == 0 or n < num_messages:
            if not self.play_next():
                break
            n += 1
        return n

    # -- services (rosbag2_interfaces types; the executor thread) ---------------
    def _on_pause(self, request, response):
        self.pause()
        return response

    def _on_resume(self, request, response):
        self.resume()
        return response

    def _on_toggle_paused(self, request, response):
        self.toggle_paused()
        return response

    def _on_is_paused(self, request, response):
        response.paused = self.is_paused()
        return response

    def _on_get_rate(self, request, response):
        with self._cond:
            response.rate = float(self.clock.rate)
        return response

    def _on_set_rate(self, request, response):
        try:
            self.set_rate(float(request.rate))
        except ValueError as exc:
            self.log(f"replay: ~/set_rate refused: {exc}")
            response.success = False
            return response
        response.success = True
        return response

    def _on_play_next(self, request, response):
        response.success = self.play_next()
        return response

    def _on_burst(self, request, response):
        response.actually_burst = self.burst(int(request.num_messages))
        return response

    def _on_seek(self, request, response):
        response.success = self.seek(time_ns(request.time))
        return response

    def _on_stop(self, request, response):
        self.stop()
        return response

    def _on_play(self, request, response):
        # rosbag2: false while another playback runs; mgs replay's one playback runs
        # until the player exits
        response.success = False
        return response

    def _on_parameters(self, params):
        for p in params:
            if p.name == "rate":
                try:
                    self.set_rate(float(p.value))
                except (TypeError, ValueError) as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # -- playback (the calling thread) ----------------------------------------
    def wait_for_subscribers(self, timeout_s: float) -> List[str]:
        """Wait until every played topic (and the player's /clock) has a subscriber;
        the topics still without one."""
        deadline = time.monotonic() + timeout_s
        while True:
            pubs = {self._names[n]: p for n, p in self._pubs.items()}
            if self._clock_pub is not None:
                pubs[self._clock_name] = self._clock_pub
            missing = [n for n, p in pubs.items() if p.get_subscription_count() < 1]
            if not missing or time.monotonic() >= deadline or self._stop:
                return missing
            time.sleep(0.02)

    def wait_for_acks(self, timeout_s: float) -> Dict[str, str]:
        """Wait until every reliable subscriber has acknowledged everything published, at
        most ``timeout_s`` [s wall] in all; published name -> reason, for each topic
        not confirmed (best-effort publishers confirm at once: nothing to wait for)."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        pubs = [(self._names[n], p) for n, p in self._pubs.items()]
        if self._clock_pub is not None:
            pubs.append((self._clock_name, self._clock_pub))
        out: Dict[str, str] = {}
        for name, pub in pubs:
            remaining = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
                out[name] = (f"not acknowledged by all {pub.get_subscription_count()} "
                             f"subscriber(s) within {timeout_s:g} s: the tail may be lost")
        return out

    def _publish_clock(self, t_ns: int) -> None:
        self._clock_pub.publish(Clock(clock=time_msg(t_ns)))
        self.report.clock_messages += 1

    def _tick(self) -> float:
        """Publish a timed /clock if due; wall seconds to the next tick (inf: none)."""
        if self.options.clock_hz is None:
            return math.inf
        now = time.monotonic()
        if now >= self._next_tick:
            self._publish_clock(min(self.clock.now(), self.end_ns))
            period = 1.0 / self.options.clock_hz
            self._next_tick = max(self._next_tick + period, now + 0.5 * period)
        return max(0.0, self._next_tick - now)

    def _wait_until(self, t_ns: int) -> str:
        """With the lock held: block until the message at bag time ``t_ns`` is due.
        ``"go"`` (publish it now, still holding the lock), ``"seek"`` (a seek is
        pending: read again from its target) or ``"stop"``."""
        while not self._stop:
            if self._seek_ns is not None:
                return "seek"
            # the first message of a new reading is in hand: the clock runs on from its position
            self.clock.release()
            if self.clock.paused and self._next_requests:
                self._next_requests -= 1
                self.clock.jump(t_ns)
                return "go"
            remaining = self.clock.wall_until(t_ns)
            if remaining <= 0:
                return "go"
            self._cond.wait(timeout=min(remaining, self._tick(), 0.25))
        return "stop"

    def _messages(self, from_ns: int) -> Iterator[BagMessage]:
        for msg in read_messages(self.bag_dir, topics=list(self._pubs), start_ns=from_ns):
            if msg.log_time_ns < from_ns:
                continue
            if msg.log_time_ns > self.end_ns:
                return
            yield msg

    def _take_seek(self) -> int:
        target, self._seek_ns = self._seek_ns, None
        return target

    def play(self) -> PlayReport:
        """Play the bag (once, or until stopped with ``loop``); returns the report."""
        rep = self.report
        rep.start_ns, rep.end_ns = self.start_ns, self.end_ns
        if self.options.wait_for_subscribers_s > 0:
            missing = self.wait_for_subscribers(self.options.wait_for_subscribers_s)
            if missing:
                self.log(f"replay: no subscriber after {self.options.wait_for_subscribers_s:g} s "
                         f"on {missing}; playing anyway")
        t0 = time.monotonic()
        if not self._delay():
            rep.stopped = True
            return rep
        with self._cond:
            if self._seek_ns is None:        # a seek before the start holds
                self.clock.jump(self.start_ns)
            self.clock.hold()                # until the first message is read (_wait_until)
            pos = self._take_seek() if self._seek_ns is not None else self.start_ns
        each = self.options.clock_each_message
        try:
            while True:
                sought = False
                messages = self._messages(pos)
                try:
                    for msg in messages:
                        with self._cond:
                            status = self._wait_until(msg.log_time_ns)
                            if status == "stop":
                                rep.stopped = True
                                return rep
                            if status == "seek":
                                pos, sought = self._take_seek(), True
                                break
                            # published under the lock: no message older than a seek's
                            # target goes out after the seek service has answered
                            if each:
                                self._publish_clock(msg.log_time_ns)
                            self._pubs[msg.topic].publish(msg.data)
                            rep.published[msg.topic] += 1
                            self._after_publish()
                            self._tick()
                finally:
                    messages.close()
                if sought:
                    continue
                with self._cond:
                    if self._seek_ns is not None and not self._stop:
                        pos = self._take_seek()      # sought while the last message went out
                        continue
                    rep.loops += 1
                    if not self.options.loop:
                        # let the clock reach the end, as the bag's last message
                        if self.options.clock_hz is not None and not self._stop:
                            self._publish_clock(self.end_ns)
                        self._stop = True            # ended: a later seek answers false
                        return rep
                if not self._delay():
                    rep.stopped = True
                    return rep
                with self._cond:
                    self.clock.jump(self.start_ns)
                    self.clock.hold()
                    pos = self.start_ns
        finally:
            rep.wall_s = time.monotonic() - t0
            with self._cond:
                self._stop = True
                for d in self._next_done:
                    d.set()
                self._next_done.clear()

    def _delay(self) -> bool:
        """Sleep ``delay_s`` of wall time (``-d/--delay``, before each loop); False if
        stopped meanwhile."""
        if self.options.delay_s <= 0:
            return True
        deadline = time.monotonic() + self.options.delay_s
        with self._cond:
            while not self._stop:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return True
                if self._seek_ns is None:        # the clock waits at the start meanwhile
                    self.clock.jump(self.start_ns)
                self._cond.wait(timeout=min(remaining, self._tick(), 0.25))
        return False

    def _after_publish(self) -> None:
        """With the lock held: answer a waiting play_next."""
        if self._next_done and self.clock.paused:
            d = self._next_done.pop(0)
            d.published = True
            d.set()


def playback_span(bag, options: PlayOptions, bag_dir) -> Tuple[int, int]:
    """(start, end) bag times [ns] of a playback: the start offset, and the earliest of
    the bag's end, start + ``playback_duration_s`` and ``playback_until_s``.

    Raises
    ------
    ValueError
        The start is past the bag's end, or the end before the start (named).
    """
    start = bag.start_ns + int(round(options.start_offset_s * 1e9))
    if bag.message_count and start > bag.end_ns:
        raise ValueError(f"{bag_dir}: start offset {options.start_offset_s:g} s is past "
                         f"the bag's end ({bag.duration_ns * 1e-9:g} s long)")
    end = bag.end_ns
    if options.playback_duration_s is not None:
        end = min(end, start + int(round(options.playback_duration_s * 1e9)))
    if options.playback_until_s is not None:
        until = int(round(options.playback_until_s * 1e9))
        if until < start:
            raise ValueError(f"{bag_dir}: --playback-until-sec {options.playback_until_s:g} is before "
                             f"the playback's start ({start * 1e-9:g} s of bag time)")
        end = min(end, until)
    return start, end


def replay_bag(bag_dir, options: PlayOptions = PlayOptions(), *, domain_id: Optional[int] = None,
               node_name: str = "mgs_player", log: Callable[[str], None] = print,
               on_ready: Optional[Callable[[object], None]] = None, namespace: str = "",
               rcl_args: Sequence[str] = ()) -> PlayReport:
    """Play ``bag_dir`` in a private rclpy context (the CLI's ``mgs replay``).

    ``namespace`` is the player node's (its services; the bag's topics are
    absolute, as with ``ros2 bag play --ros-args -r __ns:=...``); ``rcl_args``
    (``--log-level`` ...) go to ``rclpy.init`` after a ``--ros-args``.

    The player's services are served from a background executor thread while
    this thread publishes; Ctrl-C stops cleanly.  ``on_ready(player)`` is
    called once the node exists (tests use it to reach the player).

    Raises
    ------
    NotABagError, CorruptBagError
        ``bag_dir`` is not a readable bag (names the file).
    ValueError
        A bad option or a topic the bag does not hold.
    """
    import rclpy
    from mgs_twin.guard.shm import ros_context
    from rclpy.executors import SingleThreadedExecutor

    bag = info(bag_dir)   # fail on a bad bag, topic, remap or span before any ROS start-up
    plan_topics(bag, options, bag_dir)
    playback_span(bag, options, bag_dir)
    # args=[]: rcl would otherwise read the command line, where an OLD:=NEW of --remap
    # is a (deprecated) global remap rule of its own
    args = ["mgs", "--ros-args", *rcl_args] if rcl_args else []
    ctx = ros_context(args=args, domain_id=domain_id)
    player = None
    executor = None
    spinner = None
    try:
        player = Player(bag_dir, options, context=ctx, node_name=node_name, log=log, namespace=namespace)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(player)
        done = threading.Event()

        def spin():
            while not done.is_set() and ctx.ok():
                executor.spin_once(timeout_sec=0.05)

        spinner = threading.Thread(target=spin, name="mgs_player_services", daemon=True)
        spinner.start()
        if on_ready is not None:
            on_ready(player)
        try:
            rep = player.play()
            if options.wait_for_all_acked_s > 0:
                t_wait = time.monotonic()
                rep.unconfirmed = player.wait_for_acks(options.wait_for_all_acked_s)
                rep.acked_wait_s = time.monotonic() - t_wait
                for name, why in rep.unconfirmed.items():
                    log(f"replay: {name}: {why}")
            return rep
        except KeyboardInterrupt:
            player.stop()
            player.report.stopped = True
            return player.report
        finally:
            done.set()
            spinner.join(timeout=2.0)
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if player is not None:
            player.destroy_node()
        if ctx.ok():
            rclpy.shutdown(context=ctx)


def format_report(rep: PlayReport) -> str:
    lines = [f"replayed {rep.message_count} messages on {len(rep.published)} topics in "
             f"{rep.wall_s:.2f} s wall ({(rep.end_ns - rep.start_ns) * 1e-9:.3f} s of bag time"
             f"{f', {rep.loops} loops' if rep.loops > 1 else ''}"
             f"{', stopped' if rep.stopped else ''})"]
    for name, n in sorted(rep.published.items()):
        lines.append(f"  {name}" + (f" -> {rep.remapped[name]}" if name in rep.remapped else "")
                     + f": {n}")
    if rep.clock_messages:
        clock = rep.remapped.get("/clock (player)")
        lines.append(f"  /clock (player){f' -> {clock}' if clock else ''}: {rep.clock_messages}")
    if rep.seeks:
        lines.append(f"  seeks: {rep.seeks}")
    for name, why in rep.skipped_topics.items():
        lines.append(f"  skipped {name}: {why}")
    for name, why in rep.unconfirmed.items():
        lines.append(f"  NOT CONFIRMED {name}: {why}")
    if rep.acked_wait_s and not rep.unconfirmed:
        lines.append(f"  every reliable subscriber acknowledged every message "
                     f"({rep.acked_wait_s:.2f} s wait)")
    return "\n".join(lines)
