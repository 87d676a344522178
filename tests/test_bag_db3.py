"""Issue 16 items 2-3: sqlite3 (``.db3``) bags read by ``bag info``, ``replay`` and
``diagnose``; ``mgs bag info`` reports where ``metadata.yaml`` disagrees with the files.

The .db3 bag is written by ``rosbags``' own writer (an independent implementation of
rosbag2's sqlite3 storage) from the twin's MCAP bag of a 0.7 s run: the messages read
back from it must be those of the MCAP bag, byte for byte.
"""
from __future__ import annotations

import json
import shutil
import sqlite3
import threading
import time

import pytest
import yaml

from mgs_twin import cli
from mgs_twin.bag import CorruptBagError, NotABagError, check_metadata, format_info, info, read_messages
from mgs_twin.bag.db3 import custom_data_of, is_sqlite3_bag
from mgs_twin.lockstep.domain import private_domain
from mgs_twin.scenario import load_scenario


def _to_db3(mcap_dir, out_dir):
    """Write ``mcap_dir``'s messages into a sqlite3 bag with rosbags' writer (the twin's
    metadata record into custom_data, mgs_twin.<key>)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    bi = info(mcap_dir)
    with Writer(out_dir, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {t.name: w.add_connection(t.name, t.type, msgdef=t.schema_text, rihs01=t.type_hash)
                 for t in bi.topics.values()}
        for key, value in custom_data_of({"mgs_twin": bi.mgs_twin}).items():
            w.set_custom_data(key, value)
        for m in read_messages(mcap_dir):
            w.write(conns[m.topic], m.log_time_ns, m.data)
    return out_dir


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    pytest.importorskip("rclpy")
    from mgs_twin.api import run_twin

    root = tmp_path_factory.mktemp("db3")
    scenario = load_scenario("default").with_overrides(duration_s=0.7, speed_rpm=1500)
    with private_domain() as d:
        rep = run_twin(scenario, bag_dir=root / "mcap", domain_id=d, log=lambda s: None, timeout_s=90)
    assert rep.ok, rep.message
    return root / "mcap", _to_db3(root / "mcap", root / "db3")


def _rows(bag):
    return [(m.topic, m.type, m.data, m.log_time_ns) for m in read_messages(bag)]


def test_db3_holds_the_same_messages(bags):
    mcap, db3 = bags
    assert is_sqlite3_bag(db3) and not is_sqlite3_bag(mcap)
    assert list(db3.glob("*.db3")) and not list(db3.glob("*.mcap"))
    a, b = info(mcap), info(db3)
    assert b.message_count == a.message_count > 1000
    assert b.counts == a.counts
    assert {n: t.type for n, t in b.topics.items()} == {n: t.type for n, t in a.topics.items()}
    assert (b.start_ns, b.end_ns) == (a.start_ns, a.end_ns)
    assert b.mgs_twin == a.mgs_twin                 # the stored scenario, via custom_data
    # same messages, same order within each topic (ties across topics may order differently)
    ra, rb = _rows(mcap), _rows(db3)
    assert sorted(ra, key=lambda r: (r[3], r[0])) == sorted(rb, key=lambda r: (r[3], r[0]))
    for topic in a.topics:
        assert [r for r in ra if r[0] == topic] == [r for r in rb if r[0] == topic]
    assert [m.log_time_ns for m in read_messages(db3, start_ns=a.start_ns + 200_000_000)] == \
        [m.log_time_ns for m in read_messages(mcap, start_ns=a.start_ns + 200_000_000)]
    assert check_metadata(b) == []
    assert "Storage id:        sqlite3" in format_info(b)


def test_bag_info_cli_reports_metadata_disagreement(bags, tmp_path, capsys):
    """``mgs bag info`` says whether metadata.yaml agrees with the files (MCAP and
    sqlite3); a tampered count and a tampered topic are each named with both values."""
    mcap, db3 = bags
    for bag in (mcap, db3):
        assert cli.main(["bag", "info", str(bag)]) == 0
        out = capsys.readouterr().out
        assert "metadata.yaml:     agrees with the files" in out
        assert "/mgs/gearbox/state" in out
    n = info(mcap).message_count
    for bag in (mcap, db3):
        copy = tmp_path / bag.name
        shutil.copytree(bag, copy)
        path = copy / "metadata.yaml"
        doc = yaml.safe_load(path.read_text())
        meta = doc["rosbag2_bagfile_information"]
        meta["message_count"] = n + 5
        meta["topics_with_message_count"][0]["message_count"] += 5
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        if bag is db3:
            # the files hold what they hold: the counts come from the .db3 itself
            con = sqlite3.connect(next(copy.glob("*.db3")))
            con.execute("DELETE FROM messages WHERE id IN (SELECT id FROM messages LIMIT 3)")
            con.commit()
            con.close()
        assert cli.main(["bag", "info", str(copy)]) == 0
        out = capsys.readouterr().out
        actual = n - (3 if bag is db3 else 0)
        assert "metadata.yaml:     DISAGREES with the files" in out
        assert f"message_count: metadata.yaml says {n + 5}, files hold {actual}" in out
        assert "topics (type, count)" in out
        assert f"Messages:          {actual}" in out


def test_diagnose_db3_as_mcap(bags, tmp_path):
    """``mgs diagnose`` of the .db3 bag gives the MCAP bag's report (same windows)."""
    mcap, db3 = bags
    assert cli.main(["diagnose", str(mcap), "--out", str(tmp_path / "a"), "--no-figures"]) == 0
    assert cli.main(["diagnose", str(db3), "--out", str(tmp_path / "b"), "--no-figures"]) == 0
    ra = json.loads((tmp_path / "a" / "report.json").read_text())
    rb = json.loads((tmp_path / "b" / "report.json").read_text())
    assert len(ra["windows"]) >= 1
    for key in ("bag", "diagnosis", "summary"):
        ra.pop(key, None), rb.pop(key, None)
    wa = [{k: v for k, v in w.items() if "wall" not in k and "cost" not in k} for w in ra.pop("windows")]
    wb = [{k: v for k, v in w.items() if "wall" not in k and "cost" not in k} for w in rb.pop("windows")]
    assert wa == wb


@pytest.mark.ros
def test_replay_db3(bags, domain_id):
    """``mgs replay`` of the .db3 bag publishes the MCAP bag's bytes, in order."""
    import rclpy
    from mgs_interfaces.msg import DrivetrainState
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile

    from mgs_twin.recording.replay import PlayOptions, replay_bag

    mcap, db3 = bags
    topic = "/mgs/gearbox/state"
    want = [m.data for m in read_messages(mcap, topics=[topic])]
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("db3_sink", context=ctx)
    got = []
    node.create_subscription(DrivetrainState, topic, lambda d: got.append(bytes(d)), QoSProfile(depth=5000),
                             raw=True)
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    out = {}
    th = threading.Thread(target=lambda: out.update(rep=replay_bag(
        db3, PlayOptions(rate=5.0, topics=[topic], wait_for_subscribers_s=10.0), domain_id=domain_id,
        log=lambda s: None)), daemon=True)
    th.start()
    try:
        deadline = time.monotonic() + 30
        while (len(got) < len(want) or th.is_alive()) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.02)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    assert out["rep"].published[topic] == len(want)
    assert got == want


def test_bad_db3_is_named(tmp_path, bags, capsys):
    mcap, db3 = bags
    broken = tmp_path / "broken"
    shutil.copytree(db3, broken)
    f = next(broken.glob("*.db3"))
    f.write_bytes(b"not a database" * 100)
    with pytest.raises(CorruptBagError, match=f.name):
        info(broken)
    assert cli.main(["bag", "info", str(broken)]) == 2
    assert f.name in capsys.readouterr().err
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(next(db3.glob("*.db3")), bare)
    with pytest.raises(NotABagError, match="no metadata.yaml"):
        info(bare)
