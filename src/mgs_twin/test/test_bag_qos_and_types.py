"""QoS profiles round-trip exactly through recover; service events and one bad schema
(issue 14, items 5 and 6).

Observed before: the legacy infinite duration {2147483647, 4294967295} came back as
{2147483651, 294967295} after recover (seconds and nanoseconds added); service-event
types (pkg/srv/X_Event) were refused; one unparseable stored schema aborted reading
the whole bag.
"""
from __future__ import annotations

import struct

import yaml

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from mgs_twin.bag import (
    QosProfileSpec,
    decode_messages,
    info,
    load_schema,
    message_class,
    read_messages,
    recover,
)
from mgs_twin.bag.metadata import INFINITE_NS

HDR = b"\x00\x01\x00\x00"
#: As rosbag2 Humble writes a profile (legacy infinite durations; every field non-default
#: where it can be).
HUMBLE_QOS = """- history: 3
  depth: 0
  reliability: 2
  durability: 1
  deadline:
    sec: 2147483647
    nsec: 4294967295
  lifespan:
    sec: 3
    nsec: 500
  liveliness: 3
  liveliness_lease_duration:
    sec: 2147483647
    nsec: 4294967295
  avoid_ros_namespace_conventions: true"""


def _killed_bag(tmp_path, channels):
    """A bag folder whose single file has no summary (a killed writer), written with the
    mcap library directly: channels = [(topic, schema name, schema text, qos text)]."""
    bag = tmp_path / "old"
    bag.mkdir()
    f = open(bag / "old_0.mcap", "wb")
    w = Writer(f, compression=CompressionType.NONE)
    w.start(profile="ros2", library="rosbag2 humble")
    ids = []
    for topic, schema, text, qos in channels:
        sid = w.register_schema(schema, "ros2msg", text.encode())
        ids.append(w.register_channel(topic, "cdr", sid, {"offered_qos_profiles": qos,
                                                          "topic_type_hash": ""}))
    for k in range(10):
        for cid in ids:
            w.add_message(cid, (k + 1) * 1000, HDR + struct.pack("<d", float(k)), (k + 1) * 1000)
    w.flush()
    f.close()                       # no finish(): no summary, no footer
    return bag


def test_every_qos_field_round_trips_through_recover(tmp_path):
    text = load_schema("std_msgs/msg/Float64").text
    bag = _killed_bag(tmp_path, [("/x", "std_msgs/msg/Float64", text, HUMBLE_QOS)])
    recover(bag)
    with open(bag / "old_0.mcap", "rb") as f:
        channel = next(iter(make_reader(f).get_summary().channels.values()))
    assert channel.metadata["offered_qos_profiles"] == HUMBLE_QOS       # to the byte
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    stored = meta["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert stored == yaml.safe_load(HUMBLE_QOS)          # every field, the marker included
    assert info(bag).topics["/x"].qos_yaml == HUMBLE_QOS
    # and read as what it means: infinite, not 2147483651.294967295 s
    spec = info(bag).topics["/x"].qos[0]
    assert spec.deadline_ns == INFINITE_NS == spec.liveliness_lease_duration_ns
    assert spec.lifespan_ns == 3_000_000_500
    assert (spec.history, spec.depth, spec.reliability, spec.durability, spec.liveliness,
            spec.avoid_ros_namespace_conventions) == (
        "unknown", 0, "best_effort", "transient_local", "unknown", True)


def test_qos_spec_dict_round_trip_is_exact():
    spec = QosProfileSpec(history="keep_all", depth=7, reliability="best_effort",
                          durability="transient_local", deadline_ns=1_000_000_001,
                          lifespan_ns=INFINITE_NS, liveliness="manual_by_topic",
                          liveliness_lease_duration_ns=2, avoid_ros_namespace_conventions=True)
    assert QosProfileSpec.from_dict(spec.to_dict()) == spec
    legacy = dict(spec.to_dict(), lifespan={"sec": 2147483647, "nsec": 4294967295})
    assert QosProfileSpec.from_dict(legacy).lifespan_ns == INFINITE_NS


def test_service_events_are_written_read_and_decoded(tmp_path):
    from rclpy.serialization import serialize_message
    from std_srvs.srv import SetBool

    from mgs_twin.bag import BagWriter
    from mgs_twin.bag.reader import _deserialize_dynamic

    event_cls = message_class("std_srvs/srv/SetBool_Event")
    assert event_cls is SetBool.Event
    schema = load_schema("std_srvs/srv/SetBool_Event")
    assert schema.type_hash.startswith("RIHS01_")
    assert "MSG: service_msgs/ServiceEventInfo" in schema.text
    events = []
    for k in range(3):
        ev = SetBool.Event()
        ev.info.event_type, ev.info.sequence_number = k % 2, k
        ev.request = [SetBool.Request(data=bool(k % 2))]
        events.append(serialize_message(ev))
    w = BagWriter(tmp_path / "srv")
    w.add_topic("/switch/_service_event", "std_srvs/srv/SetBool_Event")
    for k, data in enumerate(events):
        w.write("/switch/_service_event", data, k + 1)
    w.close()
    got = [(o.info.sequence_number, o.request[0].data) for _, o in decode_messages(tmp_path / "srv")]
    assert got == [(0, False), (1, True), (2, False)]
    # not installed: decoded from the stored schema, same fields
    dyn = [_deserialize_dynamic("std_srvs/srv/SetBool_Event", m.data, schema.text)
           for m in read_messages(tmp_path / "srv")]
    assert [(d.info.sequence_number, d.request[0].data) for d in dyn] == got


def test_one_unparseable_schema_skips_only_its_topic(tmp_path):
    good = load_schema("std_msgs/msg/Float64").text
    qos = QosProfileSpec().to_dict()
    qos_text = yaml.safe_dump([qos], sort_keys=False)
    bag = _killed_bag(tmp_path, [
        ("/good", "std_msgs/msg/Float64", good, qos_text),
        ("/bad", "not_installed_pkg/msg/Thing", "float64 data\nthis is not a field ][\n", qos_text),
        ("/also_good", "not_installed_pkg/msg/Value", "float64 data\n", qos_text),
    ])
    recover(bag)
    skipped = {}
    got = {}
    for msg, obj in decode_messages(bag, skipped=skipped):
        got.setdefault(msg.topic, []).append(obj.data)
    assert set(skipped) == {"/bad"} and "does not parse" in skipped["/bad"]
    assert got == {"/good": [float(k) for k in range(10)],
                   "/also_good": [float(k) for k in range(10)]}
