"""``mgs live`` beside ``mgs rig-emulator`` (issue 7), and the rig configuration.

The emulator runs in its own process (as a rig would), the live twin in the
test's process, on a private ROS domain.  The alarm and real-time tests use the
from-bag emulator (``--from-bag``: a twin bag recorded once per session, published
without physics, so the live twin has the machine to itself, issue 18); the tests of
what only the physics emulator can do (operating-point steps, a pause, garbage values)
use it.  Durations are short for the suite;
the 10-minute healthy run of the issue is the same test with
``MGS_LIVE_HEALTHY_S=600``, and ``MGS_LIVE_STRICT_RT=1`` also asserts that
real time is kept (lag p99 < 0.25 s): run it on an otherwise idle machine::

    MGS_LIVE_HEALTHY_S=600 MGS_LIVE_STRICT_RT=1 .venv/bin/python -m pytest tests/test_live.py -k healthy -q -s
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mgs_twin.rig.config import RigConfigError, load_rig_config, parse_rig_config

HEALTHY_S = float(os.environ.get("MGS_LIVE_HEALTHY_S", "20"))

GOOD = """
name: t
signals:
  shaft: {topic: /r/enc, type: sensor_msgs/JointState, unit: rpm}
  brake_torque: {topic: /r/brake, type: std_msgs/msg/Float64, unit: N*m}
  vibration: {topic: /r/acc, type: sensor_msgs/msg/Imu, unit: g, sample_rate: 20000}
"""


# ---------------------------------------------------------------- configuration (no ROS)
def test_default_config_is_the_emulators():
    c = load_rig_config()
    assert c.name == "emulator"
    assert {s: c.signals[s].topic for s in c.signals} == {
        "shaft": "/rig/encoder", "speed_ref": "/rig/speed_ref", "brake_torque": "/rig/brake",
        "vibration": "/rig/accel", "currents": "/rig/currents"}


def test_config_units_and_short_type_names():
    c = parse_rig_config(GOOD, "good.yaml")
    assert c.signals["shaft"].type == "sensor_msgs/msg/JointState"
    assert c.signals["shaft"].scale == pytest.approx(2 * 3.141592653589793 / 60, rel=1e-12)
    assert c.signals["vibration"].scale == pytest.approx(9.80665, rel=1e-12)
    assert c.signals["brake_torque"].stamped is False


@pytest.mark.parametrize("edit, words", [
    (("unit: g", "unit: furlong"), ["signals.vibration", "furlong", "acceleration"]),
    (("type: sensor_msgs/JointState", "type: sensor_msgs/msg/Imu"), ["signals.shaft", "not accepted"]),
    (("  brake_torque: {topic: /r/brake, type: std_msgs/msg/Float64, unit: N*m}\n", ""), ["brake_torque", "required"]),
    (("topic: /r/enc", "topic: r/enc"), ["signals.shaft", "absolute"]),
    (("topic: /r/acc", "topic: /r/enc"), ["/r/enc", "more than one signal"]),
    ((", sample_rate: 20000", ""), ["signals.vibration", "sample_rate"]),
    (("  shaft:", "  spindle: {topic: /x, type: std_msgs/msg/Float64, unit: rpm}\n  shaft:"), ["unknown signal", "spindle"]),
])
def test_config_errors_name_what_is_wrong(edit, words):
    with pytest.raises(RigConfigError) as e:
        parse_rig_config(GOOD.replace(*edit), "bad.yaml")
    for w in ["bad.yaml", *words]:
        assert w in str(e.value)


# ---------------------------------------------------------------- live against the emulator
def _from_bag(domain, bag, *args):
    """``mgs rig-emulator --from-bag BAG --loop`` in its own process, once it publishes (a rig
    already running when ``mgs live`` starts)."""
    from mgs_twin.rig.from_bag import EmulatorProcess
    return EmulatorProcess(bag, domain, "--loop", *args)


def _emulator(domain, *args):
    return subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "rig-emulator", "--domain", str(domain),
                             *map(str, args)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _stop(p):
    """Stop the emulator (SIGINT: it shuts its node down cleanly); its stderr."""
    if hasattr(p, "lines"):                 # an EmulatorProcess (from-bag)
        return p.stop()
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    try:
        return p.communicate(timeout=10)[1]
    except subprocess.TimeoutExpired:
        p.kill()
        return p.communicate()[1]


def _levels(rep, name):
    return [(t, lv, msg) for t, n, lv, msg in rep.diagnostics if n == name]


@pytest.mark.ros
def test_topic_that_never_appears_is_a_clear_error(domain_id):
    from mgs_twin.live.bridge import LiveError, run_live
    t0 = time.monotonic()
    with pytest.raises(LiveError) as e:
        run_live(load_rig_config(), record=False, duration_s=1, domain_id=domain_id, wait_s=1.5, log=lambda s: None)
    assert "never appeared" in str(e.value) and "/rig/encoder (shaft)" in str(e.value)
    assert time.monotonic() - t0 < 10


@pytest.mark.ros
@pytest.mark.slow
def test_hidden_crack_raises_gear_mesh_alarm_within_5_s(domain_id, tmp_path, live_recordings):
    """Issue 7: hidden 50 % crack -> WARN/ERROR for the gear mesh within 5 s of wall
    time (counted from the start of ``run_live``, rig discovery and twin start-up
    included); everything in one bag."""
    from mgs_twin.bag import info
    from mgs_twin.bag.reader import read_messages
    from mgs_twin.live.bridge import ERROR, WARN, confirmed_levels, run_live
    emu = _from_bag(domain_id, live_recordings["cracked"])
    try:
        rep = run_live(load_rig_config(), bag_dir=tmp_path / "bag", duration_s=5.0, domain_id=domain_id,
                       wait_s=20, log=lambda s: None)
    finally:
        _stop(emu)
    assert rep.ok, rep.message
    first = rep.first("rig_bridge: gear mesh", (WARN, ERROR))
    assert first is not None and first <= 5.0, rep.summary()
    # the twin is the healthy prediction: by the same run rule its gear mesh stays OK
    assert set(confirmed_levels(rep.twin_windows, "gear mesh")) <= {"OK"}
    assert rep.residuals and "vib.ser_mesh1" in rep.residuals[-1]
    # /diagnostics in one convention (tests/test_diagnostics_conventions.py): ``node: task``
    # with a hardware_id, the bridge's statuses and the twin monitor's alike, in the bag too
    tasks = ["gear mesh", "shafts", "motor current", "residual", "rig clock", "realtime",
             *(f"signal {s}" for s in load_rig_config().signals)]
    names = {n for _, n, _, _ in rep.diagnostics}
    assert "rig_bridge: residual" in names and names <= {f"rig_bridge: {t}" for t in tasks}, names
    from mgs_twin.bag import deserialize
    seen = {}
    for m in read_messages(tmp_path / "bag", topics=["/diagnostics"]):
        for st in deserialize(m.type, m.data).status:
            seen[st.name] = st.hardware_id
    assert {n for n in seen if n.startswith("monitor: ")} == {f"monitor: {s}" for s in tasks[:3]}, seen
    # (the bag holds what was published while it was open: a subset of the bridge's statuses)
    assert "rig_bridge: gear mesh" in seen and {n for n in seen if not n.startswith("monitor: ")} <= names, seen
    assert all(seen[n] == ("mgs_twin" if n.startswith("monitor: ") else "rig:emulator") for n in seen), seen
    bi = info(tmp_path / "bag")
    for topic in ("/rig/encoder", "/rig/accel", "/rig/currents", "/rig/brake", "/mgs/gearbox/vibration",
                  "/diagnostics"):
        assert bi.topics[topic].message_count > 0, topic
    # rig messages: log time = receive time in twin time, publish time = the rig's own (wall) stamp
    rig = list(read_messages(tmp_path / "bag", topics=["/rig/accel"]))
    assert 0 <= rig[0].log_time_ns <= 6e9 and rig[0].publish_time_ns > 1.6e18
    meta = bi.metadata["mgs_live"]
    assert meta["rig_name"] == "emulator" and meta["realtime_kept"] in ("true", "false")
    assert float(meta["lag_p99_s"]) >= 0


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("duration_s", [HEALTHY_S])
def test_healthy_rig_raises_no_alarm_and_keeps_real_time(domain_id, duration_s, live_recordings):
    """Issue 7: healthy emulator -> no WARN/ERROR on any rig subsystem over the run; the
    twin keeps pace (lag p99 reported and bounded)."""
    from mgs_twin.live.bridge import ERROR, OK, WARN, run_live
    emu = _from_bag(domain_id, live_recordings["healthy"])
    try:
        rep = run_live(load_rig_config(), record=False, duration_s=duration_s, domain_id=domain_id,
                       wait_s=20, log=lambda s: None)
    finally:
        _stop(emu)
    assert rep.ok, rep.message
    print(rep.summary())
    n_windows = len(rep.rig_windows)
    assert n_windows >= 0.8 * duration_s / 0.24        # 4 revolutions at 1000 rpm = 0.24 s
    for sub in ("gear mesh", "shafts", "motor current"):
        alarms = [x for x in _levels(rep, f"rig_bridge: {sub}") if x[1] in (WARN, ERROR)]
        assert not alarms, alarms[:3]
    # the real-time contract: reported every 0.5 s, the flag says what the statuses said
    rt = _levels(rep, "rig_bridge: realtime")
    assert len(rt) >= 1.5 * duration_s
    assert rep.realtime_kept == (not any(lv == ERROR for _, lv, _m in rt)), rep.summary()
    assert np.isfinite(rep.lag_p99_s) and rep.lag_p50_s <= rep.lag_p99_s <= rep.lag_max_s
    # kept, with a bounded lag, on an otherwise idle machine (MGS_LIVE_STRICT_RT=1): the twin
    # alone runs ~1.3x real time here, so other work on the 2 cores makes it lag (reported)
    if os.environ.get("MGS_LIVE_STRICT_RT"):
        assert rep.realtime_kept and rep.lag_p99_s < 1.0, rep.summary()
        late = [(t, m) for t, lv, m in rt if lv != OK and t > rep.startup_s + 1.0]
        assert rep.lag_p99_s < 0.25 and not late, late[:3]
    assert rep.sim_s > 0.5 * duration_s


@pytest.mark.ros
@pytest.mark.slow
def test_drops_clock_offset_stop_and_garbage_are_reported_and_recovered(domain_id):
    """Issue 7: dropped frames, a rig clock 3 s ahead, a rig that stops publishing for
    2 s and NaN / 1e6 rpm encoder values: the twin runs on, each condition has its
    named status, the data's return is seen, and the garbage is never followed."""
    from mgs_twin.live.bridge import STALE, WARN, run_live
    emu = _emulator(domain_id, "--drop", 0.05, "--clock-offset", 3.0, "--pause-at", 4.0, "--pause-for", 2.0,
                    "--bad-values", 0.002, "--duration", 40)
    try:
        rep = run_live(load_rig_config(), record=False, duration_s=9.0, domain_id=domain_id, wait_s=20,
                       log=lambda s: None)
    finally:
        _stop(emu)
    assert rep.ok, rep.message
    assert rep.sim_s > 4.5                                # the twin kept running through it all
    assert rep.clock_offset_s == pytest.approx(3.0, abs=0.05)
    clock = _levels(rep, "rig_bridge: rig clock")
    assert clock and clock[-1][1] == WARN and "rig clock offset +" in clock[-1][2], clock[-3:]
    vib = _levels(rep, "rig_bridge: signal vibration")
    assert any(lv == WARN and "dropped frames" in m for _, lv, m in vib), vib[-5:]
    assert rep.counters["vibration"].dropped > 0
    for sig in ("shaft", "vibration", "currents", "brake_torque"):
        st = _levels(rep, f"rig_bridge: signal {sig}")
        stale = [t for t, lv, m in st if lv == STALE and "no data" in m]
        assert stale, (sig, st[-5:])
        assert any(lv != STALE for t, lv, _ in st if t > stale[-1]), (sig, "no recovery", st[-5:])
        assert rep.counters[sig].stale_episodes == 1
    shaft = rep.counters["shaft"]
    assert shaft.rejected > 0
    assert any(lv == WARN and "rejected" in m for _, lv, m in _levels(rep, "rig_bridge: signal shaft"))
    lim = load_rig_config().limits.max_speed
    assert all(v <= lim for _, port, v in rep.follow_events if port == "speed_ref")
    # the rig monitor resumed after the pause: windows after the data came back
    t_back = max(t for t, lv, m in _levels(rep, "rig_bridge: signal vibration") if lv == STALE)
    assert any(t > t_back for t, r in rep.rig_windows if r.valid)


@pytest.mark.ros
@pytest.mark.slow
def test_twin_follows_the_rigs_operating_point(domain_id):
    """The operator changes the brake torque to 8 N*m and the speed to 1200 rpm: the twin
    schedules both (from the rig's measured brake torque and speed reference) and its
    predicted coupling torque and speed follow."""
    from mgs_twin.live.bridge import run_live
    # the steps at 9 and 11 s of the emulator's time: the live twin is up only after the rig came
    # up, its monitor's first windows (up to 3 s) and its own start; with steps at 2.5 and 4 s a
    # fresh-clone CI run started it after the speed step (taken as the initial point: no event)
    emu = _emulator(domain_id, "--load-step", "9:8", "--speed-step", "11:1200", "--duration", 40)
    try:
        rep = run_live(load_rig_config(), record=False, duration_s=12.0, domain_id=domain_id, wait_s=20,
                       log=lambda s: None)
    finally:
        _stop(emu)
    assert rep.ok, rep.message
    loads = [v for _, p, v in rep.follow_events if p == "load_torque"]
    speeds = [v for _, p, v in rep.follow_events if p == "speed_ref"]
    assert loads and loads[-1] == pytest.approx(8.0, abs=0.3), rep.follow_events
    assert speeds and speeds[-1] == pytest.approx(1200 * 2 * 3.141592653589793 / 60, rel=1e-9), rep.follow_events
    last = rep.twin_windows[-1]
    assert last.indicators["op.load_torque"] > 6.5          # the twin's own prediction moved


def test_cli_bad_rig_config_is_exit_2(tmp_path, capsys):
    from mgs_twin.cli import main
    bad = tmp_path / "rig.yaml"
    bad.write_text(GOOD.replace("unit: rpm", "unit: furlong/fortnight"))
    assert main(["live", "--rig", str(bad), "--no-bag", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "rig.yaml" in err and "signals.shaft" in err and "furlong/fortnight" in err


def test_a_rig_known_only_from_its_recordings_is_refused_naming_what_live_needs(capsys):
    # the shipped spectraquest config describes recordings (no live signals): it was KeyError: 'shaft'
    # after waiting for the rig's topics
    from mgs_twin.cli import main
    assert main(["live", "--rig", "spectraquest", "--no-bag", "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "known only from its recordings" in err and "spectraquest.yaml" in err and "mgs baseline learn" in err


@pytest.mark.ros
def test_topic_of_the_wrong_type_is_a_clear_error(domain_id):
    """The rig publishes /rig/encoder as std_msgs/Float64, the configuration says JointState."""
    import rclpy
    from std_msgs.msg import Float64
    from mgs_twin.live.bridge import LiveError, run_live
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("wrong_rig", context=ctx)
    try:
        node.create_publisher(Float64, "/rig/encoder", 10)
        with pytest.raises(LiveError) as e:
            run_live(load_rig_config(), record=False, duration_s=1, domain_id=domain_id, wait_s=5,
                     log=lambda s: None)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    msg = str(e.value)
    assert "/rig/encoder (shaft)" in msg and "std_msgs/msg/Float64" in msg and "sensor_msgs/msg/JointState" in msg


def test_fast_decoders_match_rclpy_serialization():
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from mgs_twin.live.bridge import _FAST
    m = JointState(name=["pinion", "gear"], position=[1.5, -2.25], velocity=[104.7, 76.8])
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 1_797_161_000, 123, "encoder"
    d = _FAST["sensor_msgs/msg/JointState"].decode(serialize_message(m))
    assert d["stamp"] == 1_797_161_000_000_000_123 and d["name"] == ["pinion", "gear"]
    assert list(d["position"]) == [1.5, -2.25] and list(d["velocity"]) == [104.7, 76.8]
    w = WrenchStamped()
    w.header.frame_id, w.wrench.torque.z, w.wrench.force.x = "brake", 4.5, -1.0
    d = _FAST["geometry_msgs/msg/WrenchStamped"].decode(serialize_message(w))
    assert (d["torque_z"], d["force_x"], d["torque_x"]) == (4.5, -1.0, 0.0)
    enc = _FAST["sensor_msgs/msg/JointState"].encode(
        {"stamp": 5, "frame_id": "e", "name": ["p"], "position": [1.0], "velocity": [2.0], "effort": []})
    from rclpy.serialization import deserialize_message
    back = deserialize_message(enc, JointState)
    assert back.header.stamp.nanosec == 5 and list(back.velocity) == [2.0]


# ---------------------------------------------------------------- Imu accelerometer input
IMU_RIG = """
name: imu
signals:
  shaft: {topic: /r/enc, type: sensor_msgs/JointState, unit: rad/s}
  brake_torque: {topic: /r/brake, type: std_msgs/msg/Float64, unit: N*m}
  vibration: {topic: /r/acc, type: sensor_msgs/msg/Imu, unit: g, axis: y, sample_rate: 20000,
              frame_samples: 100}
"""


def _imu_bytes(stamp_ns: int, a_y: float) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
    m.linear_acceleration.y = a_y
    return serialize_message(m)


@pytest.mark.ros
def test_imu_samples_become_monitor_frames_at_their_own_times(domain_id):
    """sensor_msgs/Imu, one sample a message (20 kHz, unit g, axis y): every 100 samples
    reach the monitor as one frame, in m/s², at the stamps' times.  A rejected sample (NaN)
    or a missing one (a gap in the stamps) ends the frame being gathered, so no sample
    after it is moved one period early (before: the samples after a NaN were); the NaN
    is counted as rejected, and both holes in the sample stream as dropped."""
    import rclpy
    from sensor_msgs.msg import Imu

    from mgs_twin.live.bridge import RigBridgeNode
    from mgs_twin.diagnosis.monitoring import default_monitor

    cfg = parse_rig_config(IMU_RIG, "imu.yaml")
    sig = cfg.signals["vibration"]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        mon = default_monitor()
        bridge = RigBridgeNode(cfg, mon, context=ctx)
        t0, period = 5 * 10 ** 9, 50_000                       # rig clock [ns], 20 kHz
        pushed = []
        real_push = mon.push_vibration
        mon.push_vibration = lambda t, fs, ch, x: (pushed.append((t, fs, np.array(x))), real_push(t, fs, ch, x))
        values = {}
        for k in range(400):
            if k == 250:                                       # a message the rig lost
                continue
            a = float("nan") if k == 120 else 0.01 * k
            values[k] = a
            bridge._receive("vibration", sig, Imu, _imu_bytes(t0 + k * period, a), bridge._on_vibration)
        st = bridge.stats["vibration"]
        assert st.rejected == 1 and st.dropped == 2
        # every pushed sample sits at its own stamp: frame start + j * period
        epoch = bridge.rig_epoch_ns
        n_pushed = 0
        for t, fs, x in pushed:
            assert fs == 20000.0 and x.shape[0] == 1
            k0 = round((t + epoch - t0) / period)
            assert t + epoch == t0 + k0 * period
            for j, v in enumerate(x[0]):
                assert v == pytest.approx(values[k0 + j] * 9.80665, rel=1e-12), (k0, j)
            n_pushed += x.shape[1]
        assert n_pushed >= 300        # all but the last partial frame (and the two bad ones)
        bridge.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.ros
@pytest.mark.slow
def test_ros_args_remaps_apply_to_the_live_twin(domain_id):
    """``mgs live --ros-args -r /mgs/gearbox/state:=/live_twin/state``: the twin publishes its
    drivetrain state under the new name (seen from another process's view: a node in its own
    context), nothing under the old one, and still runs beside the rig."""
    import threading

    import rclpy
    from rclpy.experimental import EventsExecutor

    from mgs_interfaces.msg import DrivetrainState
    from mgs_twin.live.bridge import run_live
    from mgs_twin.rosparams import split_ros_args

    _, ros = split_ros_args(["--ros-args", "-r", "/mgs/gearbox/state:=/live_twin/state"])
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("remap_sink", context=ctx)
    got = {"/live_twin/state": 0, "/mgs/gearbox/state": 0}
    for topic in got:
        node.create_subscription(DrivetrainState, topic, lambda m, t=topic: got.__setitem__(t, got[t] + 1), 100)
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    emu = _emulator(domain_id, "--duration", 30)
    try:
        run_live(load_rig_config(), record=False, duration_s=3.0, domain_id=domain_id, wait_s=20,
                 log=lambda s: None, ros_args=ros)
    finally:
        _stop(emu)
        stop.set()
        th.join(5)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert got["/live_twin/state"] > 10 and got["/mgs/gearbox/state"] == 0, got


@pytest.mark.ros
def test_wait_for_rig_keeps_the_operating_point_when_the_rig_pauses_at_start(domain_id):
    """A rig (here a node publishing the configured topics in this process) that goes quiet
    right after it is up: the bridge waits up to 3 s for the rig monitor's first windows, and
    its speed and torque of the last second are then empty.  The operating point seen when
    the rig came up holds (before: None, and a TypeError formatting it, seen on a loaded
    machine in test_drops_clock_offset_stop_and_garbage_are_reported_and_recovered)."""
    import math

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64

    from mgs_twin.live.bridge import RigBridgeNode, rig_monitor, wait_for_rig

    cfg = parse_rig_config("""
name: t
signals:
  shaft: {topic: /r/enc, type: sensor_msgs/msg/JointState, unit: rad/s}
  brake_torque: {topic: /r/brake, type: std_msgs/msg/Float64, unit: N*m}
  vibration: {topic: /r/acc, type: sensor_msgs/msg/Imu, unit: m/s^2, sample_rate: 20000}
""", "t.yaml")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        bridge = RigBridgeNode(cfg, rig_monitor(cfg), context=ctx)
        rig = rclpy.create_node("quiet_rig", context=ctx)
        enc = rig.create_publisher(JointState, "/r/enc", 100)
        brake = rig.create_publisher(Float64, "/r/brake", 100)
        rig.create_publisher(Imu, "/r/acc", 100)             # advertised, silent: no windows
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(bridge)
        deadline = time.monotonic() + 10
        while not all(bridge.count_publishers(t) for t in ("/r/enc", "/r/brake", "/r/acc")) \
                and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        t0 = time.time_ns()
        for k in range(30):                                  # 100 rad/s, 5 N*m, then nothing
            m = JointState(name=["pinion"], position=[100.0 * k * 1e-3], velocity=[100.0])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t0 + k * 1_000_000, 10**9)
            enc.publish(m)
            brake.publish(Float64(data=5.0))
        t_start = time.monotonic()
        speed, load = wait_for_rig(bridge, ex, wait_s=10, log=lambda s: None)
        assert time.monotonic() - t_start >= 3.0               # it waited for windows that never came
        assert speed == pytest.approx(100.0, rel=1e-12) and load == pytest.approx(5.0, rel=1e-12)
        assert math.isfinite(speed)
        ex.shutdown()
        rig.destroy_node()
        bridge.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
