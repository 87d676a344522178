"""The recorder node: every message of the twin into a rosbag2-compatible MCAP bag.

It takes part in the lock-step protocol (a :class:`~mgs_twin.lockstep.protocol.ListenerNode`):
the coordinator never grants a horizon more than a window beyond what the
recorder has written, so a fast run never outruns it, and every message of a
per-step topic is in the bag (counts are checked in the tests).  Messages are
stored as the bytes that came off the wire (``raw=True``), with log time =
publish time = the message's simulated stamp.  Besides the per-step port
topics it records ``/clock``, the monitor's indicators and ``/diagnostics``
(non-lock-step topics: recorded as they arrive).

A bag that cannot be written (full disk, read-only folder, a file size
limit) fails the recorder, and with it the run: the coordinator ends the run
with an error naming the recorder and the file (tests/test_recording.py);
what was flushed before stays recoverable (``mgs bag recover``), and the run
reports how many messages are on disk beside how many were accepted.  A twin
never runs unrecorded.

Bounded loss: the writer flushes (ends the chunk, writes, ``fsync``) every
``flush_interval_s`` (0.5 s wall) when messages come, and a steady-clock
timer of this node calls :meth:`BagWriter.flush_if_due` every half interval
when they stop, so every message accepted more than 0.75 s of wall time ago
is on disk; a kill or a full disk loses at most those younger than that
(and, of a half-written chunk, recover still reads every complete record).

Any other topic can be recorded beside (``record_topics``: name -> installed
type), stamped with the simulated time the recorder has reached.

``topics`` chooses which of the twin's own topics go into the bag (``mgs run
--topics`` / ``--exclude-topics``; full names, see ``api.recordable_topics``):
a topic not chosen is neither subscribed to (the non-lock-step ones) nor
written, so it is not in the bag's metadata either.  The lock-step ``ports``
are what the recorder paces the run on; a port among them whose topic is not
chosen is received but not written.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Mapping, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from mgs_interfaces.msg import ConditionIndicators
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from mgs_twin.bag import BagWriter, QosProfileSpec
from mgs_twin.wire.conversions import PORTS, type_name
from mgs_twin.lockstep.protocol import (CONTROL_QOS, DEFAULT_WINDOW_STEPS, ListenerNode, data_qos, decode_stamp,
                       steady_clock)

#: Non-lock-step topics recorded as they arrive: name -> (type, QoS).
EXTRA_TOPICS = {
    "/clock": Clock,
    "monitor/indicators": ConditionIndicators,
    "/diagnostics": DiagnosticArray,
}


class RecorderNode(ListenerNode):
    def __init__(self, bag_dir: Path, ports: Sequence[str], *, metadata: Mapping[str, str],
                 namespace: str = "mgs", context=None, window_steps: int = DEFAULT_WINDOW_STEPS,
                 dt_ns: int = 1_000_000, compression: str = "none", flush_interval_s: float = 0.5,
                 record_topics: Mapping[str, str] = (), split_size_bytes: Optional[int] = None,
                 split_duration_ns: Optional[int] = None, topics: Optional[Iterable[str]] = None,
                 **writer_options):
        # writer_options: BagWriter's other options (compression_mode, compression_format:
        # mgs_twin.recording.options, ros2 bag record's names)
        super().__init__("recorder", ports, namespace=namespace, context=context,
                         window_steps=window_steps, dt_ns=dt_ns)
        self.bag_dir = Path(bag_dir)
        self.writer = BagWriter(self.bag_dir, compression=compression, flush_interval_s=flush_interval_s,
                                split_size_bytes=split_size_bytes, split_duration_ns=split_duration_ns,
                                **writer_options)
        self.info = None
        ns = "/" + namespace.strip("/")
        chosen = None if topics is None else set(topics)
        self._topic = {}
        qos = QosProfileSpec.from_rclpy(data_qos(window_steps))
        for p in ports:
            name = self.resolve_topic_name(f"{ns}/{PORTS[p].topic}")     # as remapped (--ros-args -r)
            if chosen is not None and name not in chosen:
                continue
            self._topic[p] = name
            self.writer.add_topic(name, type_name(PORTS[p].msg_type), qos)
        self.writer.write_metadata("mgs_twin", dict(metadata))
        for topic, msg_type in EXTRA_TOPICS.items():
            full = self.resolve_topic_name(topic if topic.startswith("/") else f"{ns}/{topic}")
            if chosen is not None and full not in chosen:
                continue
            depth_qos = QoSProfile(depth=100) if topic == "/clock" else CONTROL_QOS
            self.writer.add_topic(full, type_name(msg_type), QosProfileSpec.from_rclpy(depth_qos))

            def on_extra(data, full=full):
                if not self.failed and self.info is None:
                    self._write(full, bytes(data))

            self.create_subscription(msg_type, topic, on_extra, depth_qos, raw=True)
        self._sim_now = 0
        for topic, tname in dict(record_topics).items():
            self._record_named(topic, tname, ns)
        # what was accepted is on disk within 1.5 flush intervals, even when messages stop
        # (a stalled run): the writer flushes on a write only (bag/writer.py)
        self._flush_timer = self.create_timer(flush_interval_s / 2, self._flush_due,
                                              clock=steady_clock())

    def _flush_due(self) -> None:
        if self.info is None and not self.failed:
            try:
                self.writer.flush_if_due()
            except Exception as exc:  # noqa: BLE001 - the run must stop, naming the bag
                self._write_failed("the buffered messages", exc)

    def _record_named(self, topic: str, type_name: str, ns: str) -> None:
        """Record ``topic`` (any installed type, named on the command line) as it
        arrives; log time = the simulated time the recorder has reached (the
        latest lock-step stamp it holds), as rosbag2 logs receive time in sim time."""
        from mgs_twin.bag import message_class

        full = topic if topic.startswith("/") else f"{ns}/{topic}"
        if full in self.writer.counts:
            return
        cls = message_class(type_name)
        qos = QoSProfile(depth=100)
        self.writer.add_topic(full, type_name, QosProfileSpec.from_rclpy(qos))

        def on_named(data, full=full):
            if not self.failed and self.info is None:
                self._write(full, bytes(data), stamp=self._sim_now)

        self.create_subscription(cls, full, on_named, qos, raw=True)

    def _write(self, topic: str, data: bytes, stamp: Optional[int] = None) -> None:
        """Record a non-lock-step message; a failure fails the recorder (and the run).

        Not re-raised: this runs in an executor callback, and the coordinator
        ends the run on the recorder's error report.
        """
        try:
            if stamp is None:
                stamp = decode_stamp(data)
            self.writer.write(topic, data, log_time_ns=stamp, publish_time_ns=stamp)
        except Exception as exc:  # noqa: BLE001 - the run must stop, naming the bag
            self._write_failed(topic, exc)

    def _write_failed(self, what: str, exc: Exception) -> None:
        """Fail the recorder (and the run) on a write that did not reach the bag: one message
        whichever write met the failure (a port's, a non-lock-step topic's, the timed flush;
        which one does depends on where the writer's batch ends), naming what was being
        recorded, the bag, the error's type and what it says (the file, the OS error)."""
        self.fail(f"cannot record {what} to {self.bag_dir}: {type(exc).__name__}: {exc}")

    def on_message(self, port: str, stamp_ns: int, data: bytes) -> None:
        if self.info is not None:
            return       # closed (a run ended at a deadline): messages in flight are past the recording
        if stamp_ns > self._sim_now:
            self._sim_now = stamp_ns
        topic = self._topic.get(port)
        if topic is not None:
            self.writer.write(topic, data, stamp_ns, stamp_ns)

    def _receive(self, port: str, stamp_ns: int, data: bytes) -> None:
        """A port message (from the LocalBus or its topic): :meth:`on_message` and the
        progress, as ``ListenerNode._consume`` does, in one call (issue 18 item 3: this
        runs four times a step on the stepping thread).  The writer puts it into the
        chunk with the next ``batch_messages`` (``bag/writer.py``)."""
        if self.failed:
            return
        if self.info is None:
            if stamp_ns > self._sim_now:
                self._sim_now = stamp_ns
            topic = self._topic.get(port)
            if topic is not None:
                try:
                    self.writer.write(topic, data, stamp_ns, stamp_ns)
                except Exception as exc:  # noqa: BLE001 - reported to the coordinator by name
                    self._write_failed(topic, exc)
                    return
        self._latest[port] = stamp_ns
        self._update_progress()

    def close(self):
        """Close the bag (summary, footer, metadata.yaml); its :class:`BagInfo`.

        After a failed write there is nothing to close (the file is left as it
        reached the disk, for ``mgs bag recover``): returns None.
        """
        if self.info is None and not self.failed:
            try:
                self.info = self.writer.close()
            except Exception as exc:  # noqa: BLE001 - reported by name, the run fails
                self.fail(f"cannot close the bag {self.bag_dir}: {exc}")
                raise
        return self.info

    def close_at_exit(self, log) -> None:
        """Close the bag if nobody has, at the end of a run however it ended: a failure to
        close is logged (``log(text)``), not raised, so what was recorded stays as it is."""
        if self.info is None:
            try:
                self.close()
            except Exception as exc:  # noqa: BLE001 - report, keep what was recorded
                log(f"closing the bag failed: {exc}")

    def on_stop(self) -> None:
        """Nothing yet: the stop grant and the messages still in flight on other topics
        (the final /clock, the last diagnostics) arrive in no fixed order, so whoever
        runs the twin closes the bag after spinning out the executor (api.run_twin,
        live, the test harness)."""
