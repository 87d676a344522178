"""Issue 6: every run of the twin is recorded, completely, readably, crash-safely.

A short run of the full twin (``api.run_twin``, 0.5 s simulated at 1500 rpm
so that one analysis window completes) is recorded once per module and read
back with independent readers: ``rosbags`` (AnyReader), ``mcap``
(make_reader, indexed) with mcap-ros2-support's DecoderFactory.  Crash
safety and "a bag that cannot be written stops the run" run the twin in a
child process (``python -m mgs_twin.cli run``): SIGKILL mid-run, and a real
write failure from RLIMIT_FSIZE (EFBIG; as root, permission bits would not
stop a write).
"""
from __future__ import annotations

import os
import re
import resource
import signal
import subprocess
import sys
import time
import warnings

import pytest
import yaml

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)   # lark's sre_parse, via rosidl
    import rosidl_generator_py  # noqa: F401

from mgs_twin import cli
from mgs_twin.bag import info, read_messages
from mgs_twin.wire.conversions import PORTS
from mgs_twin.lockstep.domain import private_domain
from mgs_twin.scenario import load_scenario, parse_scenario


def diagnostic_reports(windows) -> int:
    """How many /diagnostics arrays the monitor publishes for these windows (~1 Hz)."""
    from mgs_twin.diagnosis.monitor_node import DiagnosticsPacer
    pacer = DiagnosticsPacer()
    return sum(pacer.add(r) is not None for r in windows) + (pacer.flush() is not None)

pytestmark = pytest.mark.ros

STEP_TOPICS = {f"/mgs/{PORTS[p].topic}": p for p in ("command", "drive", "drivetrain", "vibration")}


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """One recorded run: (RunReport, scenario, bag folder)."""
    from mgs_twin.api import run_twin

    scenario = load_scenario("default").with_overrides(duration_s=0.5, speed_rpm=1500)
    bag_dir = tmp_path_factory.mktemp("rec") / "default_run"
    with private_domain() as d:
        rep = run_twin(scenario, bag_dir=bag_dir, domain_id=d, log=lambda s: None, timeout_s=60)
    assert rep.ok, rep.message
    return rep, scenario, bag_dir


def test_rosbags_reads_every_message_and_counts_equal_published(live):
    from rosbags.highlevel import AnyReader

    rep, scenario, bag_dir = live
    n = scenario.n_steps + 1                       # initial outputs at t = 0, then one per step
    stamps = {}
    with AnyReader([bag_dir]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)       # every message decodes
            stamp = msg.clock if conn.topic == "/clock" else msg.header.stamp
            assert stamp.sec * 10**9 + stamp.nanosec == t     # log time = simulated stamp
            stamps.setdefault(conn.topic, []).append(t)
    for topic in STEP_TOPICS:
        assert counts[topic] == n, topic
        assert stamps[topic] == [k * scenario.step_ns for k in range(n)], topic   # gap-free, in order
    # every topic: what the recorder was handed == what the bag holds
    assert counts == rep.counts
    # the non-lock-step topics: the monitor published one indicator + one diagnostics per window
    assert len(rep.windows) >= 1
    assert counts["/mgs/monitor/indicators"] == len(rep.windows)
    assert counts["/diagnostics"] == diagnostic_reports(rep.windows)     # ~1 Hz (monitor_node)
    assert counts["/clock"] >= 1
    assert stamps["/clock"] == sorted(stamps["/clock"]) and stamps["/clock"][-1] == scenario.duration_ns


def test_mcap_reader_and_ros2_decoder(live):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rep, scenario, bag_dir = live
    (path,) = sorted(bag_dir.glob("*.mcap"))
    per_topic = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            per_topic[channel.topic] = per_topic.get(channel.topic, 0) + 1
            if channel.topic == "/mgs/gearbox/state":
                assert decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec == message.log_time
            if channel.topic == "/mgs/gearbox/vibration":
                assert len(decoded.samples) == decoded.samples_per_channel * len(decoded.channel_names)
    assert {t: c for t, c in per_topic.items()} == {t: c for t, c in rep.counts.items() if c}


def test_metadata_stores_scenario_parameters_version(live, capsys):
    from mgs_twin.api import software_version

    rep, scenario, bag_dir = live
    meta = info(bag_dir).mgs_twin
    stored = parse_scenario(meta["scenario"], "stored")
    assert (stored.duration_ns, stored.step_ns, stored.schedule) == (
        scenario.duration_ns, scenario.step_ns, scenario.schedule)
    params = yaml.safe_load(meta["parameters"])
    assert set(params) >= {"controller", "motor", "gearbox"}
    assert all("ros__parameters" in v for v in params.values())
    assert meta["software_version"] == software_version()
    md = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert md["version"] == 9 and md["storage_identifier"] == "mcap"
    assert cli.main(["bag", "info", str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert f"Software version:  {meta['software_version']}" in out
    assert "speed_rpm: 1500" in out and "duration_s: 0.5" in out


def test_rerun_of_the_live_bag_is_identical(live, capsys):
    rep, scenario, bag_dir = live
    assert cli.main(["rerun", str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert "result: IDENTICAL" in out
    for topic in STEP_TOPICS:
        assert f"{topic}: identical over {scenario.n_steps + 1} messages" in out


def test_rerun_quantifies_differences(live, tmp_path):
    """A copy of the bag with one field perturbed from 0.2 s on: the re-run reports
    exactly that topic, field, size and first stamp."""
    from mgs_twin.bag import BagWriter
    from mgs_twin.wire.conversions import PORTS
    from mgs_twin.recording.rerun import rerun_bag

    rep, scenario, bag_dir = live
    bi = info(bag_dir)
    out = tmp_path / "perturbed"
    w = BagWriter(out)
    for t in bi.topics.values():
        w.add_topic(t.name, t.type, t.qos)
    w.write_metadata("mgs_twin", bi.mgs_twin)
    delta, t_from, changed = 1e-3, 200_000_000, 0
    for m in read_messages(bag_dir):
        data = m.data
        if m.topic == "/mgs/gearbox/state" and m.log_time_ns >= t_from:
            stamp, v = PORTS["drivetrain"].decode(data)
            v = type(v)(**{**v.__dict__, "pinion_speed": v.pinion_speed + delta})
            data = PORTS["drivetrain"].encode(v, stamp)
            changed += 1
        w.write(m.topic, data, m.log_time_ns, m.publish_time_ns)
    w.close()
    r = rerun_bag(out, log=lambda s: None)
    assert not r.identical and not r.agrees
    td = r.topics["/mgs/gearbox/state"]
    assert td.differing == changed == scenario.n_steps + 1 - t_from // scenario.step_ns
    assert td.first_stamp_ns == t_from
    assert set(td.fields) == {"pinion_speed"}
    fd = td.fields["pinion_speed"]
    assert fd.max_abs == pytest.approx(delta, rel=1e-9)
    assert fd.first_stamp_ns == t_from
    assert 0 < fd.max_rel < 1e-3          # relative to ~157 rad/s
    for topic in STEP_TOPICS:
        if topic != "/mgs/gearbox/state":
            assert r.topics[topic].identical, topic


def _child_env():
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.setdefault("ROS_LOG_DIR", os.environ.get("ROS_LOG_DIR", "build/ros_log"))
    return env


@pytest.mark.slow
def test_sigkill_mid_run_then_recover_holds_everything_flushed(tmp_path, domain_id, capsys):
    """SIGKILL the recording process well after a flush; after ``mgs bag recover``
    the readers open the bag and every per-step topic is a gap-free prefix reaching
    at least the time the coordinator had reported (which the recorder had reached:
    it is a lock-step participant) one flush interval (0.5 s wall) before the kill."""
    from rosbags.highlevel import AnyReader

    bag_dir = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mgs_twin.cli", "run", "--duration", "6", "--bag", str(bag_dir),
         "--domain", str(domain_id)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        env=_child_env())
    t_seen = None
    try:
        deadline = time.monotonic() + 60
        for line in proc.stdout:
            m = re.search(r"t =\s+([0-9.]+) /", line)
            if m and float(m.group(1)) >= 1.0:
                t_seen = float(m.group(1))
                break
            assert time.monotonic() < deadline, "the child run did not progress"
        assert t_seen is not None, "the child ended before 1 s simulated"
        time.sleep(0.8)                   # > flush interval: the flush after t_seen happened
        assert proc.poll() is None, "the run ended before the kill: make it longer"
        size = sum(p.stat().st_size for p in bag_dir.glob("*.mcap"))
        assert size > 1_000_000
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    assert cli.main(["bag", "info", str(bag_dir)]) == 2      # indexed read refuses: no summary
    assert "recover" in capsys.readouterr().err
    assert cli.main(["bag", "recover", str(bag_dir)]) == 0
    bi = info(bag_dir)
    assert (bag_dir / "metadata.yaml").is_file()
    with AnyReader([bag_dir]) as reader:
        stamps = {}
        for conn, t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            stamps.setdefault(conn.topic, []).append(t)
    for topic in STEP_TOPICS:
        got = stamps[topic]
        assert got == [k * 1_000_000 for k in range(len(got))], topic       # gap-free prefix
        assert got[-1] >= round(t_seen * 1e9), (topic, got[-1], t_seen)
        assert bi.counts[topic] == len(got)
    assert bi.mgs_twin["scenario"]          # the bag still says how to re-run it
    from mcap.reader import make_reader
    for path in bag_dir.glob("*.mcap"):
        with open(path, "rb") as f:
            assert make_reader(f).get_summary().statistics.message_count > 0


def _fsize_limit(limit_bytes):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)      # write() then fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return pre


@pytest.mark.slow
def test_unwritable_bag_stops_the_run_naming_the_recorder(tmp_path, domain_id):
    """A real write failure (file size limit, EFBIG) mid-run: the run ends with an
    error naming the recorder and the file, long before the scenario's end; what was
    flushed before is recoverable."""
    bag_dir = tmp_path / "limited"
    p = subprocess.run([sys.executable, "-m", "mgs_twin.cli", "run", "--duration", "5", "--bag",
                        str(bag_dir), "--domain", str(domain_id)], capture_output=True, text=True,
                       timeout=120, preexec_fn=_fsize_limit(1_500_000), env=_child_env())
    assert p.returncode == 1, p.stdout + p.stderr
    # one message whichever write meets the limit (a port's, /clock's, the timed flush)
    m = re.search(r"run FAILED: ([0-9.]+) s simulated.*participant 'recorder' failed: cannot record "
                  r"(/\S+|the buffered messages) to \S+: BagWriteError: (\S+): write failed: "
                  r"\[Errno 27\] File too large", p.stdout)
    assert m, p.stdout
    assert float(m.group(1)) < 2.0                           # stopped, did not run on unrecorded
    assert m.group(3).endswith("limited_0.mcap")
    # the run says what is on disk, not what it accepted (issue 14: 1,756 printed, 874 there)
    d = re.search(r"NOT closed: (\d+) messages on disk of (\d+) accepted", p.stdout)
    assert d, p.stdout
    assert cli.main(["bag", "recover", str(bag_dir)]) == 0
    counts = info(bag_dir).counts
    assert all(counts[t] > 100 for t in STEP_TOPICS)
    assert sum(counts.values()) == int(d.group(1)) <= int(d.group(2))


def test_bag_path_that_is_a_file_is_refused(tmp_path, domain_id, capsys):
    target = tmp_path / "not_a_folder"
    target.write_text("x")
    rc = cli.main(["run", "--duration", "0.01", "--bag", str(target), "--domain", str(domain_id)])
    assert rc == 2
    err = capsys.readouterr().err
    assert str(target) in err and "not a folder" in err
    assert target.read_text() == "x"                          # nothing overwritten


def test_named_extra_topic_is_recorded(tmp_path, domain_id):
    """``RecorderNode(record_topics=...)``: a topic outside the twin, recorded beside it,
    stamped with the simulated time the recorder has reached."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import String

    from mgs_twin.recording.recorder import RecorderNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        rec = RecorderNode(tmp_path / "bag", ("drivetrain",), metadata={"k": "v"}, context=ctx,
                           record_topics={"/rig/note": "std_msgs/msg/String"})
        node = rclpy.create_node("talker", context=ctx)
        pub = node.create_publisher(String, "/rig/note", 100)
        ex = EventsExecutor(context=ctx)
        ex.add_node(rec)
        ex.add_node(node)
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        rec._sim_now = 7_000_000          # as if the twin had reached 7 ms
        for i in range(5):
            pub.publish(String(data=f"note {i}"))
        while rec.writer.counts["/rig/note"] < 5 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        bag = rec.close()
        ex.shutdown()
        rec.destroy_node()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert bag.counts["/rig/note"] == 5
    msgs = list(read_messages(tmp_path / "bag", topics=["/rig/note"]))
    assert [m.log_time_ns for m in msgs] == [7_000_000] * 5
    from mgs_twin.bag import deserialize
    assert [deserialize(m.type, m.data).data for m in msgs] == [f"note {i}" for i in range(5)]


def test_exclude_vibration_records_the_rest_completely(tmp_path, capfd):
    """``mgs run --exclude-topics /mgs/gearbox/vibration``: no vibration in the bag (nor in
    its metadata), every other topic counts what was published; the monitor still
    diagnoses (it does not read the bag); ``mgs diagnose`` of the bag names what is missing.
    (capfd, not capsys: the EventsExecutor enables faulthandler on the real stderr.)"""
    from mgs_twin.api import run_twin

    scenario = load_scenario("default").with_overrides(duration_s=0.5, speed_rpm=1500)
    bag_dir = tmp_path / "no_vib"
    with private_domain() as d:
        rep = run_twin(scenario, bag_dir=bag_dir, domain_id=d, log=lambda s: None, timeout_s=60,
                       exclude_topics=["/mgs/gearbox/vibration"])
    assert rep.ok, rep.message
    bi = info(bag_dir)
    assert "/mgs/gearbox/vibration" not in bi.topics
    assert set(bi.topics) == {*STEP_TOPICS, "/clock", "/mgs/monitor/indicators", "/diagnostics"} \
        - {"/mgs/gearbox/vibration"}
    assert not [m for m in read_messages(bag_dir) if m.topic == "/mgs/gearbox/vibration"]
    n = scenario.n_steps + 1
    counts = {}
    for m in read_messages(bag_dir):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts == bi.counts == rep.counts
    for topic in STEP_TOPICS:
        if topic != "/mgs/gearbox/vibration":
            assert counts[topic] == n, topic
    assert len(rep.windows) >= 1                                   # the monitor kept working
    assert counts["/mgs/monitor/indicators"] == len(rep.windows)
    assert counts["/diagnostics"] == diagnostic_reports(rep.windows)
    assert set(yaml.safe_load(bi.mgs_twin["recorded_topics"])) == set(counts)   # the choice, stored
    assert cli.main(["bag", "info", str(bag_dir)]) == 0
    assert "/mgs/gearbox/vibration" not in capfd.readouterr().out
    assert cli.main(["diagnose", str(bag_dir), "--no-figures"]) == 2
    err = capfd.readouterr().err
    assert "cannot diagnose" in err and "/mgs/gearbox/vibration" in err and str(bag_dir) in err
    assert not (bag_dir / "report.json").exists()


def test_record_only_chosen_topics_and_unknown_names(tmp_path, domain_id, capfd):
    bag_dir = tmp_path / "only"
    rc = cli.main(["run", "--duration", "0.05", "--bag", str(bag_dir), "--domain", str(domain_id),
                   "--topics", "/mgs/gearbox/state", "/clock"])
    assert rc == 0
    capfd.readouterr()
    bi = info(bag_dir)
    assert set(bi.topics) == {"/mgs/gearbox/state", "/clock"}
    assert bi.counts["/mgs/gearbox/state"] == 51 and bi.counts["/clock"] >= 1
    # only non-lock-step topics: the recorder still paces the run, writes just those
    bag2 = tmp_path / "diag_only"
    assert cli.main(["run", "--duration", "0.05", "--bag", str(bag2), "--domain", str(domain_id),
                     "--topics", "/diagnostics", "/clock"]) == 0
    capfd.readouterr()
    assert set(info(bag2).topics) == {"/diagnostics", "/clock"}
    # unknown names: refused before any node starts, naming them and the choices; no bag folder;
    # and before the domain is taken: another run holding it does not hide the bad name
    from mgs_twin.guard.domain_lock import describe_run, domain_lock
    with domain_lock(domain_id, describe_run("run 'other' (a test holding the domain)")):
        for argv, bad in ((["--topics", "/mgs/gearbox/state", "/mgs/nope"], "/mgs/nope"),
                          (["--exclude", "gearbox/vibration"], "gearbox/vibration")):
            target = tmp_path / "never"
            assert cli.main(["run", "--duration", "0.05", "--bag", str(target), "--domain", str(domain_id),
                             *argv]) == 2
            err = capfd.readouterr().err
            assert f"no topic {bad}" in err and "choices: /mgs/controller/command" in err, err
            assert not target.exists()
        # a bag folder in the way (ros2 bag record's rule: a new or empty folder) likewise, and
        # what is there is left as it was
        full = tmp_path / "full"
        full.mkdir()
        (full / "keep.txt").write_text("earlier work")
        plain = tmp_path / "plain"
        plain.write_text("a file")
        for target, words in ((full, "exists and is not empty"), (plain, "exists and is not a folder")):
            assert cli.main(["run", "--duration", "0.05", "--bag", str(target), "--domain", str(domain_id)]) == 2
            err = capfd.readouterr().err
            assert f"bag folder {target} {words}: choose another --bag" in err and "in use" not in err, err
        assert (full / "keep.txt").read_text() == "earlier work" and plain.read_text() == "a file"
    assert cli.main(["run", "--duration", "0.05", "--no-bag", "--exclude", "/clock"]) == 2
    assert "--no-bag" in capfd.readouterr().err
    assert cli.main(["run", "--duration", "0.05", "--bag", str(tmp_path / "x"), "--topics", "/clock",
                     "--exclude", "/clock"]) == 2
    assert "nothing to record" in capfd.readouterr().err
