"""Issue 6: ``mgs replay`` (ros2 bag play conventions) and diagnosing any bag.

One short run of the full twin (0.7 s simulated at 1500 rpm: at least one
analysis window) is recorded per module.  Its bag is replayed

* by ``mgs replay`` in a child process into a MonitorNode in this process:
  the indicators equal the live run's (and ``diagnose_bag``'s offline);
* in this process (another rclpy context) to check scheduling by log time at
  ``--rate``, ``/clock``, the stored bytes, offset/duration/until/loop, the
  pause / play_next / resume / seek services and ``--remap``.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)   # lark's sre_parse, via rosidl
    import rosidl_generator_py  # noqa: F401

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mgs_twin import cli
from mgs_twin.bag import info, read_messages
from mgs_twin.lockstep.protocol import decode_stamp
from mgs_twin.recording.replay import PlayOptions, replay_bag

pytestmark = pytest.mark.ros

MONITOR_TOPICS = ["/mgs/motor/state", "/mgs/gearbox/state", "/mgs/gearbox/vibration"]
STATE = "/mgs/gearbox/state"


@pytest.fixture(scope="module")
def live(record_default_run):
    rep, scenario, bag_dir = record_default_run("replay", "live", duration_s=0.7, speed_rpm=1500)
    assert len(rep.windows) >= 1
    return rep, scenario, bag_dir


def _same_indicators(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k in a:
        x, y = float(a[k]), float(b[k])
        assert (math.isnan(x) and math.isnan(y)) or abs(x - y) <= 1e-12 * max(1.0, abs(x)), (k, x, y)


def _child_env():
    return dict(os.environ, PYTHONUNBUFFERED="1")


class _Sink:
    """A node in its own context that keeps the raw bytes (and wall arrival times)
    of the topics it is given, plus /clock."""

    def __init__(self, domain_id, topics, clock=False, types=None, clock_topic="/clock"):
        from mgs_twin.bag import message_class
        from rosgraph_msgs.msg import Clock

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("sink", context=self.ctx)
        self.got = {t: [] for t in topics}
        self.clock = []
        qos = QoSProfile(depth=1000)
        types = {"/mgs/gearbox/state": "mgs_interfaces/msg/DrivetrainState",
                 "/mgs/motor/state": "mgs_interfaces/msg/DriveFrame",
                 "/mgs/gearbox/vibration": "mgs_interfaces/msg/VibrationFrame", **(types or {})}
        for t in topics:
            self.node.create_subscription(message_class(types[t]), t,
                                          lambda d, t=t: self.got[t].append((time.monotonic(), bytes(d))),
                                          qos, raw=True)
        if clock:
            self.node.create_subscription(
                Clock, clock_topic, lambda m: self.clock.append(m.clock.sec * 10**9 + m.clock.nanosec),
                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def spin_until(self, cond, timeout_s):
        deadline = time.monotonic() + timeout_s
        while not cond() and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.02)
        return cond()

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.mark.slow
def test_replay_into_monitor_equals_live_and_offline(live, tmp_path, domain_id):
    from mgs_twin.api import diagnose_bag
    from mgs_twin.diagnosis.monitor_node import MonitorNode

    rep, scenario, bag_dir = live
    # (a) offline, no ROS graph
    report = diagnose_bag(bag_dir, out_dir=tmp_path / "report", figures=False, log=lambda s: None)
    assert len(report["windows"]) == len(rep.windows)
    for w, r in zip(report["windows"], rep.windows):
        assert (w["t_start_s"], w["t_end_s"]) == (r.t_start_ns * 1e-9, r.t_end_ns * 1e-9)
        _same_indicators(w["indicators"], r.indicators)
        # (a twin bag's offline verdicts are against the twin's own prediction at the measured
        # operating point and leave the first steady window after a transient undiagnosed)
        if not w["reasons"].get("gear mesh", "").startswith("settling"):
            assert w["levels"] == dict(r.diagnosis.levels)
    assert (tmp_path / "report" / "report.json").is_file()

    # (b) `mgs replay` (another process) into a MonitorNode here
    class CountingMonitor(MonitorNode):
        def __init__(self, **kw):
            super().__init__(**kw)
            self.count = {}

        def on_message(self, port, stamp_ns, data):
            self.count[port] = self.count.get(port, 0) + 1
            super().on_message(port, stamp_ns, data)

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        mon = CountingMonitor(context=ctx, dt_ns=scenario.step_ns)
        ex = EventsExecutor(context=ctx)
        ex.add_node(mon)
        proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "replay", str(bag_dir), "--topics",
                                 *MONITOR_TOPICS, "--wait-for-subscribers", "20", "--domain", str(domain_id)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_child_env())
        want = scenario.n_steps + 1
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (
                proc.poll() is not None and all(mon.count.get(p, 0) == want
                                                for p in ("drive", "drivetrain", "vibration"))):
            ex.spin_once(timeout_sec=0.02)
            if proc.poll() is not None and time.monotonic() > deadline - 55 and not mon.count:
                break
        out, err = proc.communicate(timeout=30)
        ex.shutdown()
        results = list(mon.results)
        counts = dict(mon.count)
        mon.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert proc.returncode == 0, err
    assert counts == {"drive": want, "drivetrain": want, "vibration": want}, (counts, out)
    assert len(results) == len(rep.windows)
    for a, b in zip(results, rep.windows):
        assert (a.t_start_ns, a.t_end_ns) == (b.t_start_ns, b.t_end_ns)
        _same_indicators(a.indicators, b.indicators)
        assert dict(a.diagnosis.levels) == dict(b.diagnosis.levels)


def test_replay_schedules_by_log_time_at_rate_with_clock(live, domain_id, play_in_thread):
    rep, scenario, bag_dir = live
    stored = [(m.log_time_ns, m.data) for m in read_messages(bag_dir, topics=[STATE])]
    sink = _Sink(domain_id, [STATE], clock=True)
    try:
        rate = 2.0
        th, out = play_in_thread(bag_dir, PlayOptions(rate=rate, clock_hz=50.0, topics=[STATE],
                                                       wait_for_subscribers_s=10.0), domain_id)
        assert sink.spin_until(lambda: len(sink.got[STATE]) == len(stored) and not th.is_alive(), 30)
        sink.spin_until(lambda: False, 0.2)    # the last /clock
        th.join(5)
    finally:
        sink.close()
    assert "error" not in out, out.get("error")
    got = sink.got[STATE]
    assert [b for _, b in got] == [b for _, b in stored]          # the stored bytes, in order
    # scheduling: arrival (wall) follows log time / rate.  Measured (701 messages at 2x,
    # 11 runs, quiet and beside two busy loops): |lag| p99 6-15 ms, max 9-17 ms.  A fresh-clone
    # CI run once saw one message 0.21 s late: a stall of the process (host or collector),
    # after which the player publishes what is overdue at once, as rosbag2's does.  So the
    # schedule is asserted on the bulk (p99) and a stall only bounded.
    w0, t0 = got[0][0], stored[0][0]
    lag = np.abs([(w - w0) - (t - t0) * 1e-9 / rate for (w, _), (t, _) in zip(got, stored)])
    spread = f"|lag| p50 {np.median(lag) * 1e3:.1f} ms, p99 {np.percentile(lag, 99) * 1e3:.1f} ms, max {lag.max() * 1e3:.1f} ms"
    assert np.percentile(lag, 99) < 0.06 and lag.max() < 0.5, spread
    # the rate itself: wall seconds per bag second, a slope robust to a stall (Theil-Sen)
    from scipy.stats import theilslopes
    slope = theilslopes([w for w, _ in got], [t * 1e-9 for t, _ in stored])[0]
    assert abs(slope * rate - 1) < 0.02, (slope, spread)
    span = got[-1][0] - w0
    # /clock: bag time, non-decreasing, ending at the bag's end; about 50 Hz of wall time
    c = sink.clock
    assert c == sorted(c) and c[0] >= 0 and c[-1] == info(bag_dir).end_ns
    assert 0.4 * 50 * span <= len(c) <= 2.0 * 50 * span + 3
    assert out["report"].clock_messages == len(c)


def test_offset_duration_loop(live, domain_id, play_in_thread):
    rep, scenario, bag_dir = live
    opts = PlayOptions(rate=20.0, topics=[STATE], start_offset_s=0.2, playback_duration_s=0.1)
    r = replay_bag(bag_dir, opts, domain_id=domain_id, log=lambda s: None)
    assert r.published == {STATE: 101}             # stamps 0.200 .. 0.300 s inclusive
    assert (r.start_ns, r.end_ns) == (200_000_000, 300_000_000)
    # loop until stopped
    th, out = play_in_thread(bag_dir, PlayOptions(rate=20.0, topics=[STATE], loop=True,
                                                   playback_duration_s=0.1), domain_id)
    time.sleep(0.6)                                # ~ 0.1 s bag / 20 = 5 ms a loop
    out["player"].stop()
    th.join(5)
    assert out["report"].loops >= 2 and out["report"].stopped
    assert out["report"].published[STATE] >= 2 * 101


def test_pause_play_next_resume_services(live, domain_id, play_in_thread):

    rep, scenario, bag_dir = live
    stamps = [m.log_time_ns for m in read_messages(bag_dir, topics=[STATE])]
    sink = _Sink(domain_id, [STATE])
    try:
        th, out = play_in_thread(bag_dir, PlayOptions(rate=10.0, topics=[STATE], start_paused=True,
                                                       wait_for_subscribers_s=10.0), domain_id)
        call, _ = _seek_client(sink)

        assert call("is_paused")
        for _ in range(3):
            assert call("play_next")
        sink.spin_until(lambda: len(sink.got[STATE]) >= 3, 5)
        sink.spin_until(lambda: False, 0.3)              # paused: nothing more comes
        assert [decode_stamp(b) for _, b in sink.got[STATE]] == stamps[:3]
        call("resume")
        assert not call("is_paused")
        assert sink.spin_until(lambda: len(sink.got[STATE]) == len(stamps), 20)
        th.join(5)
    finally:
        sink.close()
    assert [decode_stamp(b) for _, b in sink.got[STATE]] == stamps


def test_bad_input_names_the_file(live, tmp_path, capsys):
    rep, scenario, bag_dir = live
    # not a bag
    for argv in (["replay", str(tmp_path / "nothing")], ["rerun", str(tmp_path / "nothing")],
                 ["diagnose", str(tmp_path / "nothing")]):
        assert cli.main(argv) == 2
        assert str(tmp_path / "nothing") in capsys.readouterr().err
    # truncated file: indexed readers refuse it, naming it and the remedy
    cut = tmp_path / "cut"
    shutil.copytree(bag_dir, cut)
    (cut / "metadata.yaml").unlink()
    (mcap,) = list(cut.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    for argv in (["replay", str(cut)], ["rerun", str(cut)], ["diagnose", str(cut)], ["bag", "info", str(cut)]):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert str(mcap) in err and "recover" in err, err
    # corrupt bytes inside a chunk: the CRC check names the file
    bad = tmp_path / "bad"
    shutil.copytree(bag_dir, bad)
    (mcap,) = list(bad.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    for i in range(len(data) // 3, len(data) // 3 + 64):
        data[i] ^= 0xFF
    mcap.write_bytes(bytes(data))
    assert cli.main(["replay", str(bad), "--rate", "50"]) == 2
    assert str(mcap) in capsys.readouterr().err
    assert cli.main(["rerun", str(bad)]) == 2
    assert str(mcap) in capsys.readouterr().err
    # options and topics
    assert cli.main(["replay", str(bag_dir), "--topics", "/no/such"]) == 2
    assert "/no/such" in capsys.readouterr().err
    assert cli.main(["replay", str(bag_dir), "--rate", "0"]) == 2
    assert "rate" in capsys.readouterr().err
    assert cli.main(["replay", str(bag_dir), "--start-offset", "5"]) == 2
    assert "past the bag's end" in capsys.readouterr().err


def test_rerun_refuses_a_bag_without_a_stored_scenario(tmp_path, capsys):
    from std_msgs.msg import String
    from rclpy.serialization import serialize_message

    from mgs_twin.bag import BagWriter

    w = BagWriter(tmp_path / "foreign")
    w.add_topic("/rig/note", "std_msgs/msg/String")
    w.write("/rig/note", serialize_message(String(data="x")), 1)
    w.close()
    assert cli.main(["rerun", str(tmp_path / "foreign")]) == 2
    err = capsys.readouterr().err
    assert "foreign" in err and "no stored scenario" in err


def test_clock_before_every_message(live, domain_id, play_in_thread):
    """``--clock-topics-all``: /clock carries each message's log time just before it;
    the bag's own /clock is then not replayed (one time source)."""
    rep, scenario, bag_dir = live
    stamps = [m.log_time_ns for m in read_messages(bag_dir, topics=[STATE])
              if m.log_time_ns <= 100_000_000]
    sink = _Sink(domain_id, [STATE], clock=True)
    try:
        th, out = play_in_thread(bag_dir, PlayOptions(rate=5.0, clock_each_message=True,
                                                       topics=[STATE, "/clock"], playback_duration_s=0.1,
                                                       wait_for_subscribers_s=10.0), domain_id)
        assert sink.spin_until(lambda: len(sink.got[STATE]) == len(stamps) and not th.is_alive(), 20)
        sink.spin_until(lambda: len(sink.clock) >= len(stamps), 2)
    finally:
        sink.close()
    assert "/clock" not in out["report"].published
    assert sink.clock == stamps
    assert [decode_stamp(b) for _, b in sink.got[STATE]] == stamps


def _seek_client(sink):
    """rclpy clients of the player's services with rosbag2's own types: ``call(name)``
    -> the answer's one field (``paused``, ``success``) or None; ``seek(t_ns)``."""
    from rosbag2_interfaces import srv as rb2

    types = {"is_paused": rb2.IsPaused, "play_next": rb2.PlayNext, "resume": rb2.Resume,
             "pause": rb2.Pause}
    clients = {n: sink.node.create_client(t, f"/mgs_player/{n}") for n, t in types.items()}
    seek_client = sink.node.create_client(rb2.Seek, "/mgs_player/seek")
    Seek = rb2.Seek

    def call(name):
        assert clients[name].wait_for_service(timeout_sec=10)
        fut = clients[name].call_async(types[name].Request())
        assert sink.spin_until(fut.done, 10)
        res = fut.result()
        return res.paused if name == "is_paused" else getattr(res, "success", None)

    def seek(t_ns):
        assert seek_client.wait_for_service(timeout_sec=10)
        req = Seek.Request()
        req.time.sec, req.time.nanosec = divmod(t_ns, 10**9)
        fut = seek_client.call_async(req)
        assert sink.spin_until(fut.done, 10)
        return fut.result().success

    return call, seek


def test_seek_while_paused_then_play_next(live, domain_id, play_in_thread):
    """rosbag2's seek semantics, paused: the next message is the first at or after the
    time; before the start -> the start (offset included); past the end -> false,
    nothing changes; the (timed) /clock shows the target at once."""
    rep, scenario, bag_dir = live
    stamps = [m.log_time_ns for m in read_messages(bag_dir, topics=[STATE])]
    sink = _Sink(domain_id, [STATE], clock=True)
    try:
        th, out = play_in_thread(bag_dir, PlayOptions(rate=10.0, topics=[STATE], start_paused=True,
                                                       start_offset_s=0.2, clock_hz=50.0,
                                                       wait_for_subscribers_s=10.0), domain_id)
        call, seek = _seek_client(sink)

        def next_stamp():
            n = len(sink.got[STATE])
            assert call("play_next")
            assert sink.spin_until(lambda: len(sink.got[STATE]) == n + 1, 5)
            return decode_stamp(sink.got[STATE][-1][1])

        assert call("is_paused")
        assert seek(450_400_000)                                 # between two messages
        assert sink.spin_until(lambda: 450_400_000 in sink.clock, 5)   # /clock jumped, paused
        assert next_stamp() == 451_000_000                       # the first at or after
        assert next_stamp() == 452_000_000
        assert seek(0)                                           # before the start: the start
        assert sink.spin_until(lambda: sink.clock[-1] == 200_000_000, 5)
        assert next_stamp() == 200_000_000
        assert not seek(stamps[-1] + 1)                          # past the end: refused ...
        assert next_stamp() == 201_000_000                       # ... and nothing changed
        assert seek(300_000_000)                                 # exactly on a message
        assert next_stamp() == 300_000_000
        assert call("is_paused")                         # still paused
        sink.spin_until(lambda: False, 0.3)
        assert len(sink.got[STATE]) == 5                         # nothing played by itself
        call("resume")
        assert sink.spin_until(lambda: not th.is_alive(), 20)
        sink.spin_until(lambda: False, 0.2)
    finally:
        sink.close()
    assert "error" not in out, out.get("error")
    got = [decode_stamp(b) for _, b in sink.got[STATE]]
    assert got == [451_000_000, 452_000_000, 200_000_000, 201_000_000, 300_000_000] + \
        [t for t in stamps if t > 300_000_000]
    assert out["report"].seeks == 3                              # the refused one did nothing
    assert not out["player"].seek(300_000_000)                   # playback ended: no seek


def test_seek_while_playing_backwards_and_forwards(live, domain_id, play_in_thread):
    """Seeking while playing: after the service answers, the next message is the first
    at or after the target (no older one slips out), playback goes on at the rate,
    and /clock jumps back and forth with it."""
    rep, scenario, bag_dir = live
    stamps = [m.log_time_ns for m in read_messages(bag_dir, topics=[STATE])]
    sink = _Sink(domain_id, [STATE], clock=True)

    def last():
        return decode_stamp(sink.got[STATE][-1][1]) if sink.got[STATE] else -1

    try:
        th, out = play_in_thread(bag_dir, PlayOptions(rate=1.0, topics=[STATE], clock_hz=50.0,
                                                       wait_for_subscribers_s=10.0), domain_id)
        call, seek = _seek_client(sink)
        assert sink.spin_until(lambda: last() >= 400_000_000, 10)
        assert seek(100_000_000)                                 # back
        n_back = len(sink.got[STATE])
        assert sink.spin_until(lambda: len(sink.got[STATE]) > n_back and 200_000_000 <= last() < 400_000_000, 10)
        assert seek(650_000_000)                                 # forward
        assert sink.spin_until(lambda: not th.is_alive(), 10)
        sink.spin_until(lambda: False, 0.2)
    finally:
        sink.close()
    assert "error" not in out, out.get("error")
    got = [decode_stamp(b) for _, b in sink.got[STATE]]
    # three contiguous runs of the bag: [0, a], [0.1 s, b], [0.65 s, end]
    i = next(k for k in range(1, len(got)) if got[k] < got[k - 1])
    j = next(k for k in range(i + 1, len(got)) if got[k] - got[k - 1] != scenario.step_ns)
    assert got[:i] == stamps[:i] and got[i - 1] >= 400_000_000
    assert got[i] == 100_000_000 and got[i:j] == list(range(100_000_000, got[j - 1] + 1, scenario.step_ns))
    assert got[j - 1] < 650_000_000 and got[j] == 650_000_000
    assert got[j:] == [t for t in stamps if t >= 650_000_000]
    # /clock (50 Hz): a seek publishes its target at once; back from ~0.4 s to 0.1 s once,
    # then one jump forward to 0.65 s, ending at the end
    c = sink.clock
    back = [k for k in range(1, len(c)) if c[k] < c[k - 1]]
    assert len(back) == 1, c
    assert c[back[0] - 1] >= 350_000_000 and c[back[0]] == 100_000_000, c
    fwd = [k for k in range(back[0] + 1, len(c)) if c[k] - c[k - 1] > 100_000_000]
    assert len(fwd) == 1 and c[fwd[0]] == 650_000_000, c
    assert c[-1] == stamps[-1]
    assert out["report"].seeks == 2


def test_remap_publishes_old_under_new(live, domain_id, play_in_thread):
    """``--remap OLD:=NEW``: a subscriber on NEW receives exactly the bag's messages of
    OLD (bytes, order), nothing is published on OLD; the player's /clock remaps too."""
    rep, scenario, bag_dir = live
    new = "/diag/replayed_state"
    stored = [m.data for m in read_messages(bag_dir, topics=[STATE])]
    sink = _Sink(domain_id, [STATE, new], clock=True, clock_topic="/replay/clock",
                 types={new: "mgs_interfaces/msg/DrivetrainState"})
    plain_clock = []
    from rosgraph_msgs.msg import Clock
    sink.node.create_subscription(Clock, "/clock", lambda m: plain_clock.append(m), 100)
    try:
        th, out = play_in_thread(bag_dir, PlayOptions(rate=10.0, topics=[STATE], clock_hz=40.0,
                                                       remap=[f"{STATE}:={new}", "clock:=replay/clock"],
                                                       wait_for_subscribers_s=10.0), domain_id)
        assert sink.spin_until(lambda: len(sink.got[new]) == len(stored) and not th.is_alive(), 30)
        sink.spin_until(lambda: False, 0.3)                      # anything late on OLD
    finally:
        sink.close()
    assert "error" not in out, out.get("error")
    assert [b for _, b in sink.got[new]] == stored
    assert sink.got[STATE] == [] and plain_clock == []
    assert sink.clock and sink.clock[-1] == info(bag_dir).end_ns
    r = out["report"]
    assert r.published == {STATE: len(stored)}
    assert r.remapped == {STATE: new, "/clock (player)": "/replay/clock"}
    from mgs_twin.recording.replay import format_report
    assert f"{STATE} -> {new}: {len(stored)}" in format_report(r)


def test_bad_remap_and_until_are_named(live, capsys):
    rep, scenario, bag_dir = live
    bad = [(["nocolon"], "'nocolon'"),
           ([":=/x"], "old name is empty"),
           ([f"{STATE}:=/a b"], "'/a b' is not a valid topic name"),
           (["/no/such:=/x"], "no topic /no/such is in the bag"),
           ([f"{STATE}:=/x", "/mgs/motor/state:=/x"], "would both be published on /x"),
           ([f"{STATE}:=/mgs/motor/state"], "would both be published on /mgs/motor/state"),
           ([f"{STATE}:=/x", f"{STATE}:=/y"], "already remapped"),
           (["/clock:=/c"], "no topic /clock is played"),          # --topics leaves /clock out
           ]
    for specs, words in bad:
        argv = ["replay", str(bag_dir), "--topics", STATE, "/mgs/motor/state", "--rate", "50", "-m", *specs]
        assert cli.main(argv) == 2, specs
        err = capsys.readouterr().err
        assert words in err, (specs, err)
    # the player's /clock is remappable; onto a played topic it is refused
    assert cli.main(["replay", str(bag_dir), "--topics", STATE, "--clock", "--remap", f"/clock:={STATE}"]) == 2
    assert "the player's /clock would both be published on" in capsys.readouterr().err
    with pytest.raises(ValueError, match="nocolon"):
        PlayOptions(remap=["nocolon"])
    # --playback-until-sec before the start is refused
    assert cli.main(["replay", str(bag_dir), "--start-offset", "0.3", "--playback-until-sec", "0.2"]) == 2
    assert "before the playback's start" in capsys.readouterr().err


def test_playback_until(live, domain_id):
    rep, scenario, bag_dir = live
    opts = PlayOptions(rate=20.0, topics=[STATE], start_offset_s=0.2, playback_until_s=0.25)
    r = replay_bag(bag_dir, opts, domain_id=domain_id, log=lambda s: None)
    assert r.published == {STATE: 51} and (r.start_ns, r.end_ns) == (200_000_000, 250_000_000)
    opts = PlayOptions(rate=20.0, topics=[STATE], playback_duration_s=0.1, playback_until_s=0.25)
    r = replay_bag(bag_dir, opts, domain_id=domain_id, log=lambda s: None)
    assert r.published == {STATE: 101}                           # the earlier end holds


def test_cli_remap_in_a_child_process(live, domain_id):
    """``mgs replay -m OLD:=NEW`` from the command line: the remap is the player's own
    (rcl does not also read OLD:=NEW off the command line as a legacy remap rule)."""
    rep, scenario, bag_dir = live
    new = "/cli/state"
    n = len([m for m in read_messages(bag_dir, topics=[STATE])])
    sink = _Sink(domain_id, [STATE, new], types={new: "mgs_interfaces/msg/DrivetrainState"})
    try:
        proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "replay", str(bag_dir), "--topics", STATE,
                                 "-m", f"{STATE}:={new}", "--rate", "5", "--wait-for-subscribers", "20",
                                 "--domain", str(domain_id)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_child_env())
        assert sink.spin_until(lambda: len(sink.got[new]) == n and proc.poll() is not None, 60)
        out, err = proc.communicate(timeout=30)
        sink.spin_until(lambda: False, 0.2)
    finally:
        sink.close()
    assert proc.returncode == 0, err
    assert f"{STATE} -> {new}: {n}" in out
    assert "remap rule" not in err, err
    assert len(sink.got[new]) == n and sink.got[STATE] == []


def test_ros_args_are_applied_by_replay(live, domain_id):
    """``mgs replay ... --ros-args -r OLD:=NEW -r __ns:=/NS -p rate:=X``: the remap is the player's
    own (checked against the bag, reported), the player node lives in /NS, the rate is its parameter."""
    rep, scenario, bag_dir = live
    new = "/ros_args/state"
    n = len([m for m in read_messages(bag_dir, topics=[STATE])])
    sink = _Sink(domain_id, [STATE, new], types={new: "mgs_interfaces/msg/DrivetrainState"})
    seen = set()

    def player_seen():
        seen.update(sink.node.get_node_names_and_namespaces())
        return ("mgs_player", "/replay_ns") in seen

    try:
        proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "replay", str(bag_dir), "--topics", STATE,
                                 "--wait-for-subscribers", "20", "--domain", str(domain_id),
                                 "--ros-args", "-r", f"{STATE}:={new}", "-r", "__ns:=/replay_ns",
                                 "-p", "mgs_player:rate:=5.0"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_child_env())
        assert sink.spin_until(lambda: player_seen() and len(sink.got[new]) == n and proc.poll() is not None, 60)
        out, err = proc.communicate(timeout=30)
        sink.spin_until(lambda: False, 0.2)
    finally:
        sink.close()
    assert proc.returncode == 0, err
    assert f"{STATE} -> {new}: {n}" in out and "not applied" not in err, (out, err)
    assert len(sink.got[new]) == n and sink.got[STATE] == []
    assert ("mgs_player", "/replay_ns") in seen
    # 0.7 s of bag at rate 5: 0.14 s of playing, against 0.7 s at the default rate 1
    wall = sink.got[new][-1][0] - sink.got[new][0][0]
    assert wall < 0.5, f"played over {wall:.2f} s: the rate parameter was not applied"


def test_bad_ros_args_of_replay_are_named(live, capsys):
    rep, scenario, bag_dir = live
    for ros, words in [(["-p", "nosuch:=1"], "has no parameter 'nosuch'; its parameters: ['rate']"),
                       (["-p", "rate:=fast"], "rate is a float, got 'fast'"),
                       (["-r", "/no/such:=/x"], "no topic /no/such is in the bag"),
                       (["-r", "motor:/a:=/b"], "mgs replay has one node, /mgs_player")]:
        assert cli.main(["replay", str(bag_dir), "--topics", STATE, "--ros-args", *ros]) == 2, ros
        err = capsys.readouterr().err
        assert words in err, (ros, err)
