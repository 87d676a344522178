"""Issue 16 item 2: ``mgs run``'s recording options in ``ros2 bag record``'s names and
defaults: ``-o``, ``-s mcap``, ``-b/--max-bag-size``, ``-d/--max-bag-duration`` (split
files, all listed in metadata.yaml), ``-e/--regex``, ``-x/--exclude-regex``,
``--exclude-topics``, ``--compression-mode file|message --compression-format zstd``.

Each bag is read back by the project's reader and by ``rosbags`` (independent, and
the one that undoes rosbag2's compression on its own): the same messages.
"""
from __future__ import annotations

import pytest
import yaml

from mgs_twin import cli
from mgs_twin.bag import deserialize, info, read_messages

pytestmark = pytest.mark.ros

ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"


def _rosbags_rows(bag):
    from rosbags.rosbag2 import Reader

    with Reader(bag) as r:
        return [(c.topic, t, bytes(d)) for c, t, d in r.messages()]


def _meta(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_split_by_duration_regex_and_message_compression(tmp_path, domain_id, capfd):
    bag = tmp_path / "split"
    rc = cli.main(["run", "--duration", "0.3", "-o", str(bag), "-d", "0.1", "-e", "gearbox|motor",
                   "-x", "vibration", "--exclude-topics", "/mgs/motor/state",
                   "--compression-mode", "message", "--compression-format", "zstd", "--domain", str(domain_id)])
    assert rc == 0, capfd.readouterr().err
    meta = _meta(bag)
    files = sorted(p.name for p in bag.glob("*.mcap"))
    assert len(files) >= 3                                         # 0.3 s of log time in 0.1 s files
    assert sorted(meta["relative_file_paths"]) == files
    assert (meta["compression_mode"], meta["compression_format"]) == ("MESSAGE", "zstd")
    bi = info(bag)
    assert set(bi.topics) == {"/mgs/gearbox/state"}                # -e, minus -x and --exclude-topics
    for f in bi.files:
        assert f.end_ns - f.start_ns < 100_000_000
    ours = [(m.topic, m.log_time_ns, m.data) for m in read_messages(bag)]
    assert len(ours) == bi.message_count == 301
    assert ours == _rosbags_rows(bag)                              # rosbags undoes the compression too
    st = deserialize("mgs_interfaces/msg/DrivetrainState", ours[-1][2])
    assert st.header.stamp.sec * 10**9 + st.header.stamp.nanosec == ours[-1][1]
    from mcap.reader import make_reader
    with open(bag / files[0], "rb") as f:                         # stored compressed
        _, _, raw = next(make_reader(f).iter_messages())
    assert raw.data.startswith(ZSTD_MAGIC)


def test_split_by_size_and_file_compression(tmp_path, domain_id, capfd):
    bag = tmp_path / "files"
    rc = cli.main(["run", "--duration", "0.3", "--bag", str(bag), "-b", "60000",
                   "--topics", "/mgs/gearbox/state", "/mgs/motor/state",
                   "--compression-mode", "file", "--compression-format", "zstd", "--domain", str(domain_id)])
    assert rc == 0, capfd.readouterr().err
    meta = _meta(bag)
    assert not list(bag.glob("*.mcap"))                            # each closed file compressed
    files = sorted(p.name for p in bag.glob("*.mcap.zstd"))
    assert len(files) >= 2 and sorted(meta["relative_file_paths"]) == files
    assert (meta["compression_mode"], meta["compression_format"]) == ("FILE", "zstd")
    bi = info(bag)
    assert bi.counts == {"/mgs/gearbox/state": 301, "/mgs/motor/state": 301}
    rows = [(m.topic, m.log_time_ns, m.data) for m in read_messages(bag)]
    assert sorted(rows) == sorted(_rosbags_rows(bag)) and len(rows) == 602
    st = deserialize("mgs_interfaces/msg/DrivetrainState",
                     next(d for t, _, d in rows if t == "/mgs/gearbox/state"))
    assert st.header.stamp.sec == 0
    assert cli.main(["bag", "info", str(bag)]) == 0
    out = capfd.readouterr().out
    assert "Messages:          602" in out
    assert "(rosbag2 compression: FILE zstd)" in out


@pytest.mark.parametrize("args, words", [
    (["--compression-format", "zstd"], "without a --compression-mode"),
    (["--compression-mode", "file"], "needs --compression-format zstd"),
    (["-b", "100"], "-b/--max-bag-size 100 is too small"),
    (["-b", "-5"], "-b/--max-bag-size must be >= 0"),
    (["-d", "-1"], "-d/--max-bag-duration must be >= 0"),
    (["-e", "("], "--regex '(' is not a valid regular expression"),
    (["-e", "nothing_like_this"], "leaves nothing to record"),
    (["-s", "sqlite3"], "invalid choice: 'sqlite3'"),
    (["-x", "gearbox", "--no-bag"], "not with --no-bag"),
])
def test_bad_record_options_are_named(args, words, tmp_path, capfd):
    rc = cli.main(["run", "--duration", "0.1", "-o", str(tmp_path / "b"), *args])
    assert rc == 2
    assert words in capfd.readouterr().err
    assert not (tmp_path / "b").exists()                           # refused before anything ran
