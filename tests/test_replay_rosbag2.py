"""Issue 16 item 2: ``mgs replay`` as ``ros2 bag play`` (Jazzy) — the player's services
with rosbag2's own types (``rosbag2_interfaces``, built from its vendored .srv files)
called by rclpy clients, ``-d/--delay``, ``-e/-x`` regular expressions,
``--exclude-topics`` and ``--qos-profile-overrides-path``.

One short twin run (0.3 s simulated) is recorded per module and played back in
this process (its own rclpy context) into a sink node in another context.
"""
from __future__ import annotations

import time

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbag2_interfaces")

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbag2_interfaces import srv as rb2

from mgs_twin import cli
from mgs_twin.bag import info, read_messages
from mgs_twin.lockstep.protocol import decode_stamp
from mgs_twin.recording.replay import PlayOptions, plan_topics

pytestmark = pytest.mark.ros

STATE = "/mgs/gearbox/state"
NODE = "/mgs_player"


@pytest.fixture(scope="module")
def bag(record_default_run):
    return record_default_run("rb2", duration_s=0.3)[2]


class _Sink:
    """Raw subscriber of the state topic plus rclpy clients of the player's services."""

    def __init__(self, domain_id):
        from mgs_interfaces.msg import DrivetrainState

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node("rb2_sink", context=self.ctx)
        self.got = []
        self.node.create_subscription(DrivetrainState, STATE, lambda d: self.got.append(decode_stamp(bytes(d))),
                                      QoSProfile(depth=5000), raw=True)
        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._clients = {}

    def spin_until(self, cond, timeout_s):
        deadline = time.monotonic() + timeout_s
        while not cond() and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.02)
        return cond()

    def call(self, name, srv_type, **fields):
        """Call ``/mgs_player/<name>`` (rosbag2_interfaces type) and return the response."""
        cli_ = self._clients.get(name)
        if cli_ is None:
            cli_ = self._clients[name] = self.node.create_client(srv_type, f"{NODE}/{name}")
        assert cli_.wait_for_service(timeout_sec=10), name
        req = srv_type.Request()
        for k, v in fields.items():
            setattr(req, k, v)
        fut = cli_.call_async(req)
        assert self.spin_until(fut.done, 15), name
        return fut.result()

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def test_pause_resume_toggle_is_paused_rates_play_stop(bag, domain_id, play_in_thread):
    """Every control service of rosbag2's Jazzy player, with its types, answers as rosbag2's:
    is_paused, pause, resume, toggle_paused, get_rate, set_rate (> 0 only), play (false
    while a playback runs) and stop (the playback ends, reported stopped)."""
    sink = _Sink(domain_id)
    try:
        th, out = play_in_thread(bag, PlayOptions(rate=0.05, topics=[STATE], start_paused=True), domain_id)
        assert sink.call("is_paused", rb2.IsPaused).paused is True
        assert sink.call("get_rate", rb2.GetRate).rate == pytest.approx(0.05)
        assert sink.call("set_rate", rb2.SetRate, rate=2.5).success is True
        assert sink.call("get_rate", rb2.GetRate).rate == pytest.approx(2.5)
        for bad in (0.0, -1.0, float("nan")):
            assert sink.call("set_rate", rb2.SetRate, rate=bad).success is False
        assert sink.call("get_rate", rb2.GetRate).rate == pytest.approx(2.5)   # unchanged
        sink.call("toggle_paused", rb2.TogglePaused)
        assert sink.call("is_paused", rb2.IsPaused).paused is False
        sink.call("pause", rb2.Pause)
        assert sink.call("is_paused", rb2.IsPaused).paused is True
        sink.call("toggle_paused", rb2.TogglePaused)
        assert sink.call("is_paused", rb2.IsPaused).paused is False
        sink.call("set_rate", rb2.SetRate, rate=0.01)                  # slow: still playing at stop
        sink.call("pause", rb2.Pause)
        sink.call("resume", rb2.Resume)
        assert sink.call("is_paused", rb2.IsPaused).paused is False
        assert sink.call("play", rb2.Play).success is False            # one playback at a time
        sink.call("stop", rb2.Stop)
        th.join(10)
        assert not th.is_alive()
    finally:
        sink.close()
    assert out["report"].stopped
    assert out["report"].published[STATE] < len(list(read_messages(bag, topics=[STATE])))


def test_play_next_and_burst(bag, domain_id, play_in_thread):
    """play_next publishes one message when paused (false when playing); burst(n) publishes
    n at once and says so; burst(0) the rest of the playback; after the last, play_next
    answers false (and the player exits).  The sink receives the bag's messages in order, none twice."""
    stamps = [m.log_time_ns for m in read_messages(bag, topics=[STATE])]
    sink = _Sink(domain_id)
    try:
        th, out = play_in_thread(bag, PlayOptions(rate=1.0, topics=[STATE], start_paused=True,
                                         wait_for_subscribers_s=10.0), domain_id)
        assert sink.call("play_next", rb2.PlayNext).success is True
        assert sink.spin_until(lambda: len(sink.got) == 1, 10)
        assert sink.call("burst", rb2.Burst, num_messages=5).actually_burst == 5
        assert sink.spin_until(lambda: len(sink.got) == 6, 10)
        sink.spin_until(lambda: False, 0.3)                        # paused: nothing more comes
        assert sink.got == stamps[:6]
        rest = sink.call("burst", rb2.Burst, num_messages=0).actually_burst
        assert rest == len(stamps) - 6
        assert sink.spin_until(lambda: len(sink.got) == len(stamps), 20)
        th.join(10)          # the playback has ended: the player exits, as ros2 bag play does
        assert not th.is_alive()
    finally:
        sink.close()
    assert out["player"].play_next() is False                      # nothing left
    assert sink.got == stamps
    assert out["report"].published[STATE] == len(stamps)


def test_burst_and_play_next_refused_while_playing(bag, domain_id, play_in_thread):
    sink = _Sink(domain_id)
    try:
        th, out = play_in_thread(bag, PlayOptions(rate=0.02, topics=[STATE]), domain_id)
        assert sink.call("burst", rb2.Burst, num_messages=3).actually_burst == 0
        assert sink.call("play_next", rb2.PlayNext).success is False
        sink.call("stop", rb2.Stop)
        th.join(10)
    finally:
        sink.close()


def test_seek_with_rosbag2_type(bag, domain_id, play_in_thread):
    """~/seek (rosbag2_interfaces/srv/Seek): paused, the next message is the first at or after it."""
    stamps = [m.log_time_ns for m in read_messages(bag, topics=[STATE])]
    sink = _Sink(domain_id)
    try:
        th, out = play_in_thread(bag, PlayOptions(topics=[STATE], start_paused=True, wait_for_subscribers_s=10.0),
                        domain_id)
        req_t = stamps[100] - 400_000                              # between two messages
        from builtin_interfaces.msg import Time
        t = Time(sec=req_t // 10**9, nanosec=req_t % 10**9)
        assert sink.call("seek", rb2.Seek, time=t).success is True
        assert sink.call("play_next", rb2.PlayNext).success is True
        assert sink.spin_until(lambda: len(sink.got) == 1, 10)
        past = stamps[-1] + 1
        assert sink.call("seek", rb2.Seek, time=Time(sec=past // 10**9, nanosec=past % 10**9)).success is False
        sink.call("stop", rb2.Stop)
        th.join(10)
    finally:
        sink.close()
    assert sink.got == [stamps[100]]


def test_delay_holds_the_first_message(bag, domain_id, play_in_thread):
    """-d/--delay S: nothing is published for S s of wall time, then the playback runs."""
    sink = _Sink(domain_id)
    try:
        t0 = time.monotonic()
        th, out = play_in_thread(bag, PlayOptions(rate=5.0, topics=[STATE], delay_s=1.5), domain_id)
        assert sink.spin_until(lambda: len(sink.got) > 0, 20)
        first = time.monotonic() - t0
        th.join(20)
    finally:
        sink.close()
    assert first >= 1.5
    assert out["report"].published[STATE] > 0


def test_topic_filters_as_rosbag2(bag):
    """Play's filter: --topics OR a whole-name --regex match, minus --exclude-topics and
    --exclude-regex matches; a bad pattern or an unknown topic is named."""
    bi = info(bag)
    all_topics = set(bi.topics)
    plan = plan_topics(bi, PlayOptions(regex=r"/mgs/gearbox/.*"), bag)
    assert set(plan.played) == {"/mgs/gearbox/state", "/mgs/gearbox/vibration"}
    with pytest.raises(ValueError, match="leaves nothing to play"):   # whole name, as regex_match
        plan_topics(bi, PlayOptions(regex="gearbox"), bag)
    plan = plan_topics(bi, PlayOptions(topics=["/clock"], regex=r"/mgs/motor/.*"), bag)
    assert set(plan.played) == {"/clock", "/mgs/motor/state"}
    plan = plan_topics(bi, PlayOptions(exclude_regex=r"/mgs/.*"), bag)
    assert set(plan.played) == {t for t in all_topics if not t.startswith("/mgs/")}
    plan = plan_topics(bi, PlayOptions(exclude_topics=["/clock", "/diagnostics"]), bag)
    assert set(plan.played) == all_topics - {"/clock", "/diagnostics"}
    with pytest.raises(ValueError, match=r"--regex '\(' is not a valid regular expression"):
        PlayOptions(regex="(")
    with pytest.raises(ValueError, match=r"no topic\(s\) \['/nope'\]"):
        plan_topics(bi, PlayOptions(exclude_topics=["/nope"]), bag)


def test_cli_refuses_bad_filters_and_overrides(bag, tmp_path, capsys):
    assert cli.main(["replay", str(bag), "-x", "[", "--wait-for-all-acked", "0"]) == 2
    assert "--exclude-regex '[' is not a valid regular expression" in capsys.readouterr().err
    bad = tmp_path / "qos.yaml"
    bad.write_text("/mgs/gearbox/state:\n  reliability: sometimes\n")
    assert cli.main(["replay", str(bag), "--qos-profile-overrides-path", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "reliability" in err and "sometimes" in err
    bad.write_text("/mgs/gearbox/state:\n  depht: 3\n")
    assert cli.main(["replay", str(bag), "--qos-profile-overrides-path", str(bad)]) == 2
    assert "unknown key 'depht'" in capsys.readouterr().err
    assert cli.main(["replay", str(bag), "-d", "-1"]) == 2
    assert "delay [s] must be a number >= 0" in capsys.readouterr().err
    assert cli.main(["replay", str(bag), "-s", "sqlite3"]) == 2
    assert "-s sqlite3, but the bag's storage is mcap" in capsys.readouterr().err


def test_qos_profile_overrides_apply_to_the_publisher(bag, tmp_path, domain_id, play_in_thread):
    """--qos-profile-overrides-path: the player's publisher of the topic offers the file's
    profile (seen by another node through the graph), the others keep the recorded one."""
    from mgs_twin.bag.qos_overrides import load_qos_overrides

    f = tmp_path / "overrides.yaml"
    f.write_text("/mgs/gearbox/state:\n  reliability: best_effort\n  history: keep_last\n  depth: 7\n"
                 "  durability: volatile\n")
    sink = _Sink(domain_id)
    try:
        th, out = play_in_thread(bag, PlayOptions(topics=[STATE, "/mgs/motor/state"], start_paused=True,
                                         qos_overrides=load_qos_overrides(f)), domain_id)

        def pubs(topic):
            return [p for p in sink.node.get_publishers_info_by_topic(topic) if p.node_name == "mgs_player"]

        assert sink.spin_until(lambda: pubs(STATE) and pubs("/mgs/motor/state"), 10)
        state, motor = pubs(STATE)[0].qos_profile, pubs("/mgs/motor/state")[0].qos_profile
        sink.call("stop", rb2.Stop)
        th.join(10)
    finally:
        sink.close()
    assert state.reliability == ReliabilityPolicy.BEST_EFFORT
    assert motor.reliability == ReliabilityPolicy.RELIABLE
