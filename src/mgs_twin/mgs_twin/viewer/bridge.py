"""``--foxglove [PORT]``: the ROS graph's topics over the Foxglove WebSocket protocol.

A :class:`FoxgloveBridge` joins the ROS domain of ``mgs run`` / ``mgs live`` /
``mgs replay`` in its own rclpy context and serves every topic it discovers
(polled every ``poll_s``; ``/rosout`` and ``/parameter_events`` left out) on a
``foxglove-sdk`` WebSocket server (``foxglove.start_server``, protocol
``foxglove.websocket.v1``, default ``ws://127.0.0.1:8765``, what Foxglove and
Lichtblick open by default).

Each topic is one channel: message encoding ``cdr``, schema encoding
``ros2msg`` with the schema text of the installed type
(:func:`mgs_twin.bag.load_schema`, the text rosbag2 stores in MCAP), so a viewer
decodes the bytes as they came off the wire: the bridge forwards them as they
are (``raw=True`` subscriptions, no decode).  A topic whose type is not
installed is skipped (logged once, naming it).

Nothing here slows the twin: the bridge subscribes on the ROS side only while a
WebSocket client is subscribed to the channel (``/clock`` always, for the time), and with best-effort QoS (it
matches reliable and best-effort publishers alike, and a reliable publisher
never waits for it).  The foxglove-sdk server keeps at most 1024 messages per
client and drops the oldest past that (its ``message_backlog_size``).

Times: a message's log time is its stamp when its type starts with a
``std_msgs/Header`` or a ``builtin_interfaces/Time`` (every message the twin
publishes: simulated time), else the latest ``/clock``, else the wall clock;
``/clock`` is also broadcast as the server's time (``Capability.Time``), so
the viewer's clock follows simulated time.

Beside every ``mgs_interfaces/msg/ConditionIndicators`` topic the bridge serves
``.../indicator_array`` (``mgs_interfaces/msg/IndicatorArray``: {name, value,
unit} records, :mod:`.indicators`), so a message path selects an indicator by name.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Set

from .indicators import CONDITION_INDICATORS_TYPE, INDICATOR_ARRAY_TYPE, indicator_array, indicator_array_topic

#: The Foxglove app's (and Lichtblick's) default connection port.
DEFAULT_PORT = 8765
#: Topics not served (ROS's own logging and parameter traffic).
IGNORED_TOPICS = ("/rosout", "/parameter_events")
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
_STAMPED_FIRST_FIELDS = ("std_msgs/Header", "Header", "builtin_interfaces/Time")


def stamped_first(schema_text: str) -> bool:
    """Whether a ``ros2msg`` schema's first field is a Header or a Time (its CDR
    bytes then start with the stamp: :func:`mgs_twin.lockstep.protocol.decode_stamp`)."""
    for line in schema_text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("=" * 10):
            return False
        return line.split()[0] in _STAMPED_FIRST_FIELDS
    return False


@dataclass
class _Served:
    topic: str
    type_name: str
    channel: object
    stamped: bool
    derived: Optional[str] = None      # the derived IndicatorArray topic, for ConditionIndicators
    subscription: object = None
    clients: Set[int] = field(default_factory=set)


class FoxgloveBridge:
    """Serve the topics of a ROS domain to Foxglove WebSocket clients (module docstring).

    Parameters
    ----------
    port : int
        TCP port (0: a free one; :attr:`port` tells which).
    host : str
        Address to bind (default: this host only).
    domain_id : int or None
        ROS domain to join (None: ``ROS_DOMAIN_ID``, else 0).
    poll_s : float
        Period of topic discovery and of (un)subscribing [s wall].
    log : callable
        Where the bridge reports (skipped topics, the address).

    Use as a context manager (``with FoxgloveBridge(...) as b:``) or
    :meth:`start` / :meth:`stop`.
    """

    def __init__(self, port: int = DEFAULT_PORT, *, host: str = "127.0.0.1",
                 domain_id: Optional[int] = None, poll_s: float = 0.1, name: str = "mgs_twin",
                 log: Callable[[str], None] = print):
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise ValueError(f"--foxglove port must be an integer 0-65535, got {port!r}")
        self._want_port = port
        self.host = host
        self.domain_id = domain_id
        self.poll_s = float(poll_s)
        self.name = name
        self.log = log
        self._lock = threading.Lock()
        self._served: Dict[str, _Served] = {}          # ROS topic -> served
        self._by_channel: Dict[int, _Served] = {}      # channel id -> served (derived: the source)
        self._derived: Dict[str, object] = {}          # derived topic -> channel
        self._derived_clients: Dict[str, Set[int]] = {}
        self._skipped: Set[str] = set()
        self._clock_ns: Optional[int] = None
        self._server = None
        self._ctx = None
        self._node = None
        self._thread = None
        self._executor = None
        self._done = threading.Event()
        #: messages forwarded per served topic (derived topics included)
        self.forwarded: Dict[str, int] = {}

    # -- life cycle --------------------------------------------------------------
    @property
    def port(self) -> int:
        """The port the server listens on."""
        return self._server.port if self._server is not None else self._want_port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def start(self) -> "FoxgloveBridge":
        """Start the WebSocket server and the ROS side.

        Raises
        ------
        OSError
            The port cannot be bound (named).
        """
        import foxglove
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from mgs_twin.guard.shm import ros_context
        from mgs_twin.lockstep.protocol import decode_stamp
        self._decode_stamp = decode_stamp       # resolved once: _forward runs for every message
        self._fctx = foxglove.Context()
        bridge = self

        class Listener(foxglove.ServerListener):
            def on_subscribe(self, client, channel):
                bridge._on_subscribe(client.id, channel.id)

            def on_unsubscribe(self, client, channel):
                bridge._on_unsubscribe(client.id, channel.id)

        try:
            self._server = foxglove.start_server(
                name=self.name, host=self.host, port=self._want_port, context=self._fctx,
                server_listener=Listener(), capabilities=[foxglove.Capability.Time],
                supported_encodings=["cdr"])
        except Exception as exc:  # noqa: BLE001 - foxglove raises its own error types
            raise OSError(f"--foxglove: cannot serve on {self.host}:{self._want_port}: {exc}") from None
        try:
            self._ctx = ros_context(args=[], domain_id=self.domain_id)
            self._node = rclpy.create_node("mgs_foxglove_bridge", context=self._ctx)
            self._executor = SingleThreadedExecutor(context=self._ctx)
            self._executor.add_node(self._node)
            self._node.create_timer(self.poll_s, self._poll)
        except BaseException:
            self.stop()                # the server does not outlive a failed start
            raise
        self._thread = threading.Thread(target=self._spin, name="mgs_foxglove_bridge", daemon=True)
        self._thread.start()
        self.log(f"foxglove: serving the ROS topics on {self.url} (Foxglove / Lichtblick: open "
                 f"connection -> Foxglove WebSocket; layout docs/foxglove/layout.json)")
        return self

    def _spin(self) -> None:
        while not self._done.is_set() and self._ctx.ok():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception as exc:  # noqa: BLE001 - keep serving; say what failed
                if self._done.is_set():
                    return
                self.log(f"foxglove: {type(exc).__name__}: {exc}")

    def stop(self) -> None:
        """Stop serving (idempotent)."""
        self._done.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._node is not None:
            if getattr(self, "_executor", None) is not None:
                self._executor.shutdown(timeout_sec=1.0)
            self._node.destroy_node()
            self._node = None
        if self._ctx is not None and self._ctx.ok():
            import rclpy
            rclpy.shutdown(context=self._ctx)
        if self._server is not None:
            self._server.stop()
            self._server = None

    def __enter__(self) -> "FoxgloveBridge":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- what is served ------------------------------------------------------------
    def served_topics(self) -> List[str]:
        """The topics advertised so far (derived ones included)."""
        with self._lock:
            return sorted([*self._served, *self._derived])

    def _poll(self) -> None:
        """Executor thread: advertise new topics, (un)subscribe as clients ask."""
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._served or topic in self._derived or topic in self._skipped:
                continue
            if topic in IGNORED_TOPICS or topic.startswith("/_") or "/_" in topic:
                continue
            if len(types) != 1:
                self._skip(topic, f"{len(types)} types on it ({', '.join(types)})")
                continue
            self._advertise(topic, types[0])
        with self._lock:
            served = list(self._served.values())
        for s in served:
            want = (bool(s.clients) or bool(s.derived and self._derived_clients.get(s.derived))
                    or s.type_name == CLOCK_TYPE)      # /clock always: the server's time
            if want and s.subscription is None:
                self._subscribe(s)
            elif not want and s.subscription is not None:
                self._node.destroy_subscription(s.subscription)
                s.subscription = None

    def _skip(self, topic: str, why: str) -> None:
        self._skipped.add(topic)
        self.log(f"foxglove: not serving {topic}: {why}")

    def _advertise(self, topic: str, type_name: str) -> None:
        import foxglove
        from mgs_twin.bag import UnknownTypeError, load_schema, message_class

        try:
            message_class(type_name)
            schema = load_schema(type_name)
        except UnknownTypeError as exc:
            self._skip(topic, str(exc))
            return
        channel = foxglove.Channel(topic, message_encoding="cdr", context=self._fctx,
                                   schema=foxglove.Schema(name=type_name, encoding="ros2msg",
                                                          data=schema.text.encode("utf-8")))
        s = _Served(topic, type_name, channel, stamped_first(schema.text))
        with self._lock:
            self._served[topic] = s
            self._by_channel[channel.id()] = s
            self.forwarded[topic] = 0
        if type_name == CONDITION_INDICATORS_TYPE:
            derived = indicator_array_topic(topic)
            names = {t for t, _ in self._node.get_topic_names_and_types()}
            if derived not in names and derived not in self._served:
                text = load_schema(INDICATOR_ARRAY_TYPE).text
                dch = foxglove.Channel(derived, message_encoding="cdr", context=self._fctx,
                                       schema=foxglove.Schema(name=INDICATOR_ARRAY_TYPE, encoding="ros2msg",
                                                              data=text.encode("utf-8")))
                with self._lock:
                    s.derived = derived
                    self._derived[derived] = dch
                    self._derived_clients[derived] = set()
                    self._by_channel[dch.id()] = s
                    self.forwarded[derived] = 0

    def _subscribe(self, s: _Served) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        from mgs_twin.bag import message_class

        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
        s.subscription = self._node.create_subscription(
            message_class(s.type_name), s.topic, lambda data, s=s: self._forward(s, data), qos, raw=True)

    def _clients_of(self, channel_id: int) -> Optional[Set[int]]:
        """The client set of a channel (a served topic's or its derived topic's); None: unknown.
        Call with the lock held."""
        s = self._by_channel.get(channel_id)
        if s is None:
            return None
        return s.clients if s.channel.id() == channel_id else self._derived_clients[s.derived]

    def _on_subscribe(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            clients = self._clients_of(channel_id)
            if clients is not None:
                clients.add(client_id)

    def _on_unsubscribe(self, client_id: int, channel_id: int) -> None:
        with self._lock:
            clients = self._clients_of(channel_id)
            if clients is not None:
                clients.discard(client_id)

    # -- forwarding (executor thread) ----------------------------------------------------
    def _forward(self, s: _Served, data) -> None:
        data = bytes(data)
        if s.stamped and len(data) >= 12:
            t_ns = self._decode_stamp(data)
        elif self._clock_ns is not None:
            t_ns = self._clock_ns
        else:
            t_ns = time.time_ns()
        if s.type_name == CLOCK_TYPE and len(data) >= 12:
            # a Clock's first field is its Time: decoded above as t_ns (stamped)
            self._clock_ns = t_ns if s.stamped else self._decode_stamp(data)
            self._server.broadcast_time(self._clock_ns)
        if s.clients:
            s.channel.log(data, log_time=t_ns)
            self.forwarded[s.topic] += 1
        if s.derived and self._derived_clients.get(s.derived):
            from rclpy.serialization import deserialize_message, serialize_message
            from mgs_interfaces.msg import ConditionIndicators

            arr = indicator_array(deserialize_message(data, ConditionIndicators))
            self._derived[s.derived].log(serialize_message(arr), log_time=t_ns)
            self.forwarded[s.derived] += 1
