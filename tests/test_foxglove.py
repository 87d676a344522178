"""Issue 16 item 4: ``--foxglove [PORT]`` serves the topics over the Foxglove WebSocket
protocol (foxglove-sdk), tested with a real WebSocket client (``websockets``) speaking
``foxglove.websocket.v1``: it reads the advertisements, subscribes, and decodes the
messages with the advertised ``ros2msg`` schema (mcap-ros2-support's decoder, not
the installed classes), for a replayed bag of the twin.  The indicators also come as
{name, value, unit} records (``.../indicator_array``) that a message path selects by name.
"""
from __future__ import annotations

import asyncio
import json
import math
import struct
import threading
import time

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

from mgs_twin import cli
from mgs_twin.bag import deserialize, info, read_messages
from mgs_twin.recording.replay import PlayOptions
from mgs_twin.scenario import load_scenario
from mgs_twin.viewer.bridge import FoxgloveBridge, stamped_first

pytestmark = pytest.mark.ros

STATE = "/mgs/gearbox/state"
IND = "/mgs/monitor/indicators"
ARRAY = "/mgs/monitor/indicator_array"
#: foxglove-sdk 0.30 speaks "foxglove.sdk.v1": the messages of the ws-protocol spec's
#: "foxglove.websocket.v1" under a new name (Lichtblick accepts it since its PR #819)
SUBPROTOCOL = "foxglove.sdk.v1"


@pytest.fixture(scope="module")
def bag(record_default_run):
    rep, _, bag_dir = record_default_run("fox", timeout_s=90, duration_s=0.7, speed_rpm=1500)
    assert len(rep.windows) >= 1
    return bag_dir


def _decoder(channel):
    """A decoder built from the channel's advertisement alone (schema name, encoding, text)."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
    schema = Schema(id=1, name=channel["schemaName"], encoding="ros2msg",
                    data=channel["schema"].encode("utf-8"))
    return DecoderFactory().decoder_for("cdr", schema)


async def _client(url, topics, want, resume, timeout_s=60.0):
    """Connect, wait for ``topics`` to be advertised, subscribe, call ``resume()`` and
    collect binary MessageData frames until ``want(frames)``; (channels, frames)."""
    channels, frames = {}, {t: [] for t in topics}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        deadline = time.monotonic() + timeout_s
        server_info = None
        while not all(t in channels for t in topics):
            msg = json.loads(await asyncio.wait_for(ws.recv(), max(0.1, deadline - time.monotonic())))
            if msg["op"] == "serverInfo":
                server_info = msg
            elif msg["op"] == "advertise":
                for ch in msg["channels"]:
                    channels[ch["topic"]] = ch
        assert server_info is not None and "time" in server_info["capabilities"]
        sub_ids = {i + 1: t for i, t in enumerate(topics)}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": i, "channelId": channels[t]["id"]} for i, t in sub_ids.items()]}))
        await asyncio.sleep(0)
        await resume()
        while not want(frames) and time.monotonic() < deadline:
            try:
                raw = await asyncio.wait_for(ws.recv(), 1.0)
            except asyncio.TimeoutError:
                continue
            if isinstance(raw, bytes) and raw[0] == 0x01:              # MessageData
                sub_id, log_time = struct.unpack_from("<IQ", raw, 1)
                frames[sub_ids[sub_id]].append((log_time, raw[13:]))
    return channels, frames


def test_replay_over_foxglove_decodes_with_the_advertised_schema(bag, domain_id, play_in_thread):
    bi = info(bag)
    state = list(read_messages(bag, topics=[STATE]))
    inds = list(read_messages(bag, topics=[IND]))
    assert len(inds) >= 1
    with FoxgloveBridge(0, domain_id=domain_id, log=lambda s: None) as bridge:
        url = bridge.url
        th, out = play_in_thread(bag, PlayOptions(rate=1.0, topics=[STATE, IND], start_paused=True), domain_id)
        player = out["player"]

        async def resume():
            # the bridge subscribes on the ROS side once a client has subscribed: wait for it
            t0 = time.monotonic()
            while time.monotonic() - t0 < 20 and not all(
                    player._pubs[t].get_subscription_count() >= 1 for t in (STATE, IND)):
                await asyncio.sleep(0.05)
            await asyncio.sleep(0.5)       # discovery of the bridge's readers by the writers
            player.resume()

        channels, frames = asyncio.run(_client(
            url, [STATE, IND, ARRAY], lambda f: len(f[STATE]) >= len(state) and len(f[ARRAY]) >= len(inds),
            resume))
        th.join(30)
    # every message, in order, as the bytes in the bag, stamped with its simulated time
    assert [d for _, d in frames[STATE]] == [m.data for m in state]
    assert [t for t, _ in frames[STATE]] == [m.log_time_ns for m in state]
    assert channels[STATE]["schemaName"] == "mgs_interfaces/msg/DrivetrainState"
    assert channels[STATE]["schema"] == bi.topics[STATE].schema_text
    decode = _decoder(channels[STATE])
    for (_, data), m in zip(frames[STATE][::50], state[::50]):
        got, ref = decode(data), deserialize(m.type, m.data)
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == (ref.header.stamp.sec, ref.header.stamp.nanosec)
        for name in ("motor_speed", "input_torque", "output_torque", "mesh_force", "dte"):
            assert getattr(got, name) == getattr(ref, name), name
    # the indicators by name: the same numbers as the parallel arrays of the bag
    decode = _decoder(channels[ARRAY])
    assert channels[ARRAY]["schemaName"] == "mgs_interfaces/msg/IndicatorArray"
    for (_, data), m in zip(frames[ARRAY], inds):
        arr, ref = decode(data), deserialize(m.type, m.data)
        assert [i.name for i in arr.indicators] == list(ref.names)
        assert [i.unit for i in arr.indicators] == list(ref.units)
        for i, v in zip(arr.indicators, ref.values):
            assert (math.isnan(i.value) and math.isnan(v)) or i.value == v
        by_name = {i.name: i.value for i in arr.indicators}
        k = list(ref.names).index("vib.kurtosis") if "vib.kurtosis" in ref.names else 0
        assert by_name[ref.names[k]] == ref.values[k] or math.isnan(ref.values[k])
    assert len(frames[IND]) == len(inds)


def test_stamped_first_reads_the_first_field():
    assert stamped_first("std_msgs/Header header\nfloat64 x\n")
    assert stamped_first("# a comment\n\nbuiltin_interfaces/Time clock\n")
    assert not stamped_first("string[] names\nstd_msgs/Header header\n")


def test_foxglove_option_and_a_port_in_use(bag, domain_id, capsys):
    ap = cli._parser()
    assert ap.parse_args(["replay", "b", "--foxglove"]).foxglove == 8765
    assert ap.parse_args(["replay", "b", "--foxglove", "9001"]).foxglove == 9001
    assert ap.parse_args(["run", "--foxglove", "0"]).foxglove == 0
    assert ap.parse_args(["live", "--foxglove"]).foxglove == 8765
    assert ap.parse_args(["replay", "b"]).foxglove is None
    assert cli.main(["replay", str(bag), "--foxglove", "70000"]) == 2
    assert "must be a TCP port 0-65535" in capsys.readouterr().err
    with FoxgloveBridge(0, domain_id=domain_id, log=lambda s: None) as held:
        port = held.port
        assert port > 0
        rc = cli.main(["replay", str(bag), "--foxglove", str(port), "--domain", str(domain_id)])
    assert rc == 2
    err = capsys.readouterr().err
    assert f"cannot serve on 127.0.0.1:{port}" in err and "Address already in use" in err


def test_shipped_layout_paths_exist(bag):
    """docs/foxglove/layout.json: every message path names a topic the twin (or the bridge)
    serves, a field of its type, and every indicator picked by name is one the monitor
    reports; the panels cover speeds, torques, mesh force, DTE, phase currents,
    indicators and diagnostics."""
    import re
    from pathlib import Path

    from mgs_twin.bag import message_class

    doc = json.loads((Path(__file__).resolve().parents[1] / "docs" / "foxglove" / "layout.json").read_text())
    bi = info(bag)
    types = {n: t.type for n, t in bi.topics.items()}
    types[ARRAY] = "mgs_interfaces/msg/IndicatorArray"
    names = {n for m in read_messages(bag, topics=[IND]) for n in deserialize(types[IND], m.data).names}
    paths = [p["value"] for c in doc["configById"].values() for p in c.get("paths", [])]
    paths += [c["topicPath"] for c in doc["configById"].values() if "topicPath" in c]
    assert len(paths) >= 15
    for p in paths:
        topic, _, rest = p.partition(".")
        assert topic in types, p
        cls = message_class(types[topic])
        field = re.match(r"[a-z_0-9]+", rest).group(0)
        assert field in cls.get_fields_and_field_types(), p
        for picked in re.findall(r'\{name=="([^"]+)"\}', p):
            assert picked in names, p
    text = json.dumps(doc)
    for what in ("motor_speed", "input_torque", "mesh_force", ".dte", "i_a[0]", "i_b[0]", "i_c[0]",
                 "indicator_array", "DiagnosticSummary"):
        assert what in text, what
    kinds = {k.split("!")[0] for k in doc["configById"]}
    assert {"Plot", "RawMessages", "DiagnosticSummary"} <= kinds

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(doc["layout"])) == sorted(doc["configById"])


@pytest.mark.slow
def test_live_run_over_foxglove(domain_id):
    """A twin run paced to the wall clock (``mgs run --rate 1 --foxglove``): a client that
    subscribes mid-run receives the drivetrain state as it is computed, stamped in
    simulated time, in order, decodable with the advertised schema, and the server's
    time follows /clock."""
    from mgs_twin.api import run_twin

    # 10 s of wall time: the bridge advertises a topic once it has discovered it, which took
    # longer than a 3 s run on a loaded CI machine (0 frames: the client subscribed after the end)
    scenario = load_scenario("default").with_overrides(duration_s=10.0)
    out = {}
    with FoxgloveBridge(0, domain_id=domain_id, log=lambda s: None) as bridge:
        th = threading.Thread(target=lambda: out.update(rep=run_twin(
            scenario, record=False, rate=1.0, domain_id=domain_id, log=lambda s: None, timeout_s=120)),
            daemon=True)
        th.start()

        async def collect():
            times = []
            async with websockets.connect(bridge.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
                channels = {}
                deadline = time.monotonic() + 60
                while STATE not in channels and time.monotonic() < deadline:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), 60))
                    if msg["op"] == "advertise":
                        channels.update({c["topic"]: c for c in msg["channels"]})
                # mid-run: wait until /clock (the server's Time frames) is 1 s into the run; the
                # run's start (its participants, the monitor's worker process) can take a
                # while after the topics are advertised, and at t = 0 the motor is at rest
                while time.monotonic() < deadline:
                    try:
                        raw = await asyncio.wait_for(ws.recv(), 1.0)
                    except asyncio.TimeoutError:
                        continue
                    if isinstance(raw, bytes) and raw[0] == 0x02 and struct.unpack_from("<Q", raw, 1)[0] >= 10**9:
                        break
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": 7, "channelId": channels[STATE]["id"]}]}))
                frames = []
                while len(frames) < 200 and time.monotonic() < deadline:
                    try:
                        raw = await asyncio.wait_for(ws.recv(), 1.0)
                    except asyncio.TimeoutError:
                        continue
                    if isinstance(raw, bytes) and raw[0] == 0x01:
                        frames.append((struct.unpack_from("<IQ", raw, 1), raw[13:]))
                    elif isinstance(raw, bytes) and raw[0] == 0x02:        # Time (from /clock)
                        times.append(struct.unpack_from("<Q", raw, 1)[0])
                return channels, frames, times

        channels, frames, times = asyncio.run(collect())
        th.join(120)
    assert out["rep"].ok, out["rep"].message
    assert len(frames) >= 200
    decode = _decoder(channels[STATE])
    stamps = []
    for (sub_id, log_time), data in frames:
        assert sub_id == 7
        m = decode(data)
        t = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        assert t == log_time
        assert math.isfinite(m.mesh_force) and m.motor_speed > 0
        stamps.append(t)
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert all(g % scenario.step_ns == 0 for g in gaps)           # whole steps of the run
    # best effort by design (the bridge never holds the twin back): at most 5 % lost
    assert (stamps[-1] - stamps[0]) // scenario.step_ns + 1 <= 1.05 * len(stamps)
    assert 0 < stamps[0] < scenario.duration_ns
    # the server's time is /clock's, in simulated time, non-decreasing, beside the messages
    # (foxglove-sdk passes on fewer Time frames than /clock messages: measured 5 for ~300)
    assert len(times) >= 1 and times == sorted(times) and times[-1] <= scenario.duration_ns
