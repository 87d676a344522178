"""``mgs rig-emulator --from-bag``: a recorded twin run published as a rig's drivers would
(mgs_twin.rig.from_bag, issue 18 item 4)."""
from __future__ import annotations

import math
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from mgs_twin.rig.from_bag import FromBagError, FromBagOptions, load_recording


def _bag_with(path, topics=(("/x", "std_msgs/msg/Float64"),), metadata=None):
    from mgs_twin.bag import BagWriter
    w = BagWriter(path)
    for t, ty in topics:
        w.add_topic(t, ty)
        w.write(t, b"\x00\x01\x00\x00" + b"\x00" * 8, log_time_ns=1)
    for k, v in (metadata or {}).items():
        w.write_metadata(k, v)
    w.close()
    return path


# ---------------------------------------------------------------- bad input (no ROS)
def test_not_a_bag_is_named(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(FromBagError) as e:
        load_recording(tmp_path)
    assert str(tmp_path) in str(e.value) and "not a bag" in str(e.value)
    with pytest.raises(FromBagError) as e:
        load_recording(tmp_path / "nowhere")
    assert "nowhere" in str(e.value) and "no such bag" in str(e.value)


def test_bag_without_the_topics_names_what_it_has(tmp_path):
    bag = _bag_with(tmp_path / "b", topics=(("/some/topic", "std_msgs/msg/Float64"),))
    with pytest.raises(FromBagError) as e:
        load_recording(bag)
    msg = str(e.value)
    assert "/mgs/gearbox/state" in msg and "/rig/vibration" in msg and "/some/topic" in msg and "b:" in msg


def test_live_bag_is_refused_by_name(tmp_path):
    bag = _bag_with(tmp_path / "live", metadata={"mgs_live": {"rig_name": "emulator"}})
    with pytest.raises(FromBagError) as e:
        load_recording(bag)
    assert "live bag" in str(e.value) and "live:" in str(e.value)


def test_cli_bad_input_is_exit_2(tmp_path, capsys):
    from mgs_twin.cli import main
    bag = _bag_with(tmp_path / "b")
    assert main(["rig-emulator", "--from-bag", str(bag)]) == 2
    assert "mgs rig-emulator:" in capsys.readouterr().err
    assert main(["rig-emulator", "--from-bag", str(bag), "--crack", "0.5"]) == 2
    assert "--crack" in capsys.readouterr().err
    assert main(["rig-emulator", "--from-bag", str(bag), "--drop-rate", "2"]) == 2
    assert "drop_rate" in capsys.readouterr().err


# ---------------------------------------------------------------- what is published (no ROS)
@pytest.mark.ros
@pytest.mark.slow
def test_frames_are_the_bags_data_at_its_own_times(live_recordings):
    """Without noise the published arrays are the bag's: encoder = gearbox/state at every
    1 ms stamp, accelerometers = the 8 bearing channels of gearbox/vibration, the currents =
    motor/state, all cut into 10 ms frames from --from on; with noise the difference has the
    sensors' rms (0.02 m/s², 0.01 A, and in i_q that current noise's q-axis part), seeded."""
    from mgs_twin.bag import read_messages
    from mgs_twin.rig.emulator import ACCEL_CHANNELS
    from mgs_twin.wire.conversions import PORTS
    bag = live_recordings["healthy"]
    rec = load_recording(bag, FromBagOptions(noise=False, start_s=1.0))
    assert rec.kind == "twin" and rec.n_frames == 1100            # 11 s after --from 1 s
    assert np.all(np.diff(rec.enc_t) == 1_000_000) and rec.enc_t[0] == 0
    states = {}
    vib = {}
    for m in read_messages(bag, topics=["/mgs/gearbox/state", "/mgs/gearbox/vibration"]):
        port = "drivetrain" if m.topic.endswith("state") else "vibration"
        stamp, v = PORTS[port].decode(m.data)
        (states if port == "drivetrain" else vib)[stamp if port == "drivetrain" else v.t0_ns] = v
    for j in (0, 1, 517, rec.enc_t.size - 1):
        s = states[1_000_000_000 + int(rec.enc_t[j])]
        assert tuple(rec.enc_pos[j]) == (s.pinion_angle, s.gear_angle)
        assert tuple(rec.enc_vel[j]) == (s.pinion_speed, s.gear_speed)
    ch = list(next(iter(vib.values())).channels)
    idx = [ch.index(c) for c in ACCEL_CHANNELS]
    n = int(rec.vib_rate * 1e-3)                                 # samples per exchange step of 1 ms
    for step in (0, 3, 4321):
        v = vib[1_000_000_000 + step * 1_000_000 + 50_000]          # samples of (t_k, t_k+1]
        assert np.array_equal(rec.vib[:, step * n:(step + 1) * n], np.asarray(v.samples)[idx])
    noisy = load_recording(bag, FromBagOptions(noise=True, start_s=1.0, seed=7))
    d = noisy.vib - rec.vib
    assert np.std(d) == pytest.approx(0.02, rel=0.01) and abs(np.mean(d)) < 1e-3
    assert np.std(noisy.cur[:3] - rec.cur[:3]) == pytest.approx(0.01, rel=0.01)
    # i_q: what the drive computes from the noisy phases, their noise's q-axis part (rms
    # sqrt(2/3) x 0.01 A for independent phases; monitoring.q_axis_noise), within 2 % (110k samples)
    assert np.std(noisy.cur[3] - rec.cur[3]) == pytest.approx(0.01 * math.sqrt(2 / 3), rel=0.02)
    again = load_recording(bag, FromBagOptions(noise=True, start_s=1.0, seed=7))
    assert np.array_equal(again.vib, noisy.vib)
    # a loop is cut at a whole number of pinion revolutions (within a frame: 60 deg at 1000 rpm)
    loop = load_recording(bag, FromBagOptions(noise=False, loop=True))
    revs = (loop.enc_pos[-1, 0] - loop.enc_pos[0, 0]) / (2 * math.pi)
    assert abs(revs - round(revs)) < 0.01 and loop.n_frames > rec.n_frames - 50


# ---------------------------------------------------------------- over ROS
def _listen(domain_id, seconds, topics):
    """Subscribe to the rig's topics for ``seconds``; {topic: [(receive wall ns, bytes)]}."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from mgs_twin.bag import message_class
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("rig_listener", context=ctx)
    got = {t: [] for t in topics}
    for t, ty in topics.items():
        node.create_subscription(message_class(ty), t, lambda d, t=t: got[t].append((time.time_ns(), bytes(d))),
                                 QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    from rclpy.experimental import EventsExecutor
    ex = EventsExecutor(context=ctx)                 # ~13 us a delivery: keeps up with 4 kHz
    ex.add_node(node)
    t_end = time.monotonic() + seconds
    try:
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return got


def _from_bag_emulator(domain, bag, *args):
    return subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "rig-emulator", "--domain", str(domain),
                             "--from-bag", str(bag), *map(str, args)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.mark.ros
@pytest.mark.slow
def test_published_with_wall_clock_stamps_looping_without_a_jump(domain_id, live_recordings):
    """At rate 4 the 11 s of the bag loop after ~2.75 s: the encoder's stamps go on 1 ms apart
    and its unwrapped angle without a jump across the seam; stamps are the wall clock
    (offset 0 here: within 0.2 s of the receive time, stretched by the rate);
    DAQ frames of 10 ms (200 accelerometer samples, 100 current samples), 10 encoder
    messages a frame; with --drop-rate 0.1 about a tenth of the frames are lost."""
    from mgs_twin.live.bridge import _FAST
    from mgs_twin.wire.conversions import PORTS
    topics = {"/rig/encoder": "sensor_msgs/msg/JointState", "/rig/accel": "mgs_interfaces/msg/VibrationFrame",
              "/rig/currents": "mgs_interfaces/msg/DriveFrame", "/rig/brake": "geometry_msgs/msg/WrenchStamped",
              "/rig/speed_ref": "std_msgs/msg/Float64"}
    from mgs_twin.rig.from_bag import EmulatorProcess
    emu = EmulatorProcess(live_recordings["healthy"], domain_id, "--loop", "--rate", 4, "--drop-rate", 0.1,
                          "--seed", 3)
    t_start = time.time_ns()
    try:
        got = _listen(domain_id, 6.0, topics)
    finally:
        err = emu.stop()
    assert "looping" in err and "CPU" in err, err
    enc = [_FAST["sensor_msgs/msg/JointState"].decode(d) for _, d in got["/rig/encoder"]]
    assert len(enc) > 4000, (len(enc), err)
    stamps = np.array([e["stamp"] for e in enc])
    angle = np.array([e["position"][0] for e in enc])
    d_t = np.diff(stamps)
    assert np.all(d_t > 0) and np.all(d_t % 1_000_000 == 0)                     # 1 kHz, gaps = drops
    steps = d_t // 1_000_000
    rate = np.diff(angle) / steps                                               # rad per ms
    assert np.all(np.abs(rate - np.median(rate)) < 0.05 * np.median(rate)), np.max(np.abs(rate - np.median(rate)))
    assert stamps[-1] - stamps[0] > 12e9                                       # past the 11 s seam
    lost = np.sum(steps - 1) / 10 / (np.sum(steps) / 10)
    assert 0.05 < lost < 0.15, lost
    # wall-clock stamps: the emulator's clock started at the wall time it began publishing (just
    # before t_start) and its data time runs at 4x the wall clock: stamp ~ t_start + 4 (receive - t_start)
    recv0 = got["/rig/encoder"][0][0]
    assert abs(stamps[0] - (t_start + 4 * (recv0 - t_start))) < 1.5e9, (stamps[0] - t_start, recv0 - t_start)
    vib = [PORTS["vibration"].decode(d)[1] for _, d in got["/rig/accel"]]
    assert {v.samples.shape for v in vib} == {(8, 200)} and vib[0].sample_rate == 20000.0
    cur = [PORTS["drive"].decode(d)[1] for _, d in got["/rig/currents"]]
    assert {c.i_a.size for c in cur} == {100}
    assert len(got["/rig/speed_ref"]) > 10
    assert _FAST["std_msgs/msg/Float64"].decode(got["/rig/speed_ref"][-1][1])["data"] == pytest.approx(1000.0)


@pytest.mark.ros
@pytest.mark.slow
def test_stops_at_the_end_and_reports_its_cpu(domain_id, live_recordings):
    """Without --loop the emulator stops after the bag's last frame (rate 8: 11 s of data in
    ~1.4 s) and says how much of a core it took."""
    t0 = time.monotonic()
    p = _from_bag_emulator(domain_id, live_recordings["cracked"], "--rate", 8)
    try:
        err = p.communicate(timeout=60)[1]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    assert "stopping at the end" in err and "1100 frames" in err, err
    m = re.search(r"CPU [0-9.]+ s = ([0-9.]+) % of a core", err)
    assert m, err
    assert time.monotonic() - t0 < 50
