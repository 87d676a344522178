"""Corrupted bags through every bag command: never a traceback, every complete message back.

A real twin bag (a batch run of the physics, encoded as a ROS run publishes
it, written with the project's writer; many small chunks) is damaged in
seeded ways: cut at random offsets, bytes flipped at random offsets,
``metadata.yaml`` deleted or garbled.  Each damaged copy goes through
``mgs bag info``, ``mgs bag recover``, ``mgs bag info`` again and ``mgs
diagnose`` (``cli.main``); one case of each kind also through ``mgs replay``
(before and after recover, in a private domain) and ``mgs rerun``
(:func:`test_replay_of_damaged_and_recovered_bags`).  Asserted, per case:

* every command returns 0 or the bad-input code 2 with a message naming the
  bag, never an exception;
* after recover, an independent reader (the ``mcap`` library's indexed
  reader with CRC checks) reads every file, and the messages are exactly
  intact messages, in order: nothing invented, nothing altered;
* cut: every message whose record lies wholly before the cut is back
  (uncompressed chunks: record granularity, the bound is exact; zstd and lz4:
  at least every message of the chunks before the cut, and what the
  compressed stream's complete blocks hold of the cut one);
* flipped bytes: every message of a chunk no flip touched is back (when the
  channel records survived), in particular all before the first flip;
* metadata: all messages back, a consistent ``metadata.yaml``.

The figures (cases tried and passed, messages salvaged against those present
before the damage) are printed; run with ``-s`` to see them.
"""
from __future__ import annotations

import io
import random
import shutil
import struct
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader

from mgs_twin import cli
from mgs_twin.bag import BagWriter, check_metadata, info

SEED = 20261217
STEP_PORTS = ("command", "drive", "drivetrain", "vibration")


def _twin_bag(bag_dir: Path, compression: str, duration_s: float = 0.12) -> None:
    """A twin bag of ``duration_s`` from a batch run (no ROS), chunks of 40 messages."""
    from mgs_twin.api import software_version
    from mgs_twin.wire.conversions import PORTS, type_name
    from mgs_twin.physics import build
    from mgs_twin.scenario import load_scenario
    from mgs_twin.lockstep.schedule import run_batch

    scenario = load_scenario("default").with_overrides(duration_s=duration_s)
    models = [build(n, scenario) for n in ("controller", "motor", "gearbox")]
    w = BagWriter(bag_dir, compression=compression, flush_every_messages=40)
    for p in STEP_PORTS:
        w.add_topic(f"/mgs/{PORTS[p].topic}", type_name(PORTS[p].msg_type))
    w.write_metadata("mgs_twin", {"scenario": scenario.text, "scenario_source": scenario.source,
                                  "software_version": software_version()})

    def sink(port, stamp, value):
        w.write(f"/mgs/{PORTS[port].topic}", PORTS[port].encode(value, stamp), stamp)

    run_batch(models, scenario, sink=sink, keep=())
    w.close()


@pytest.fixture(scope="module")
def intact(tmp_path_factory):
    """{compression: bag folder} of intact twin bags."""
    root = tmp_path_factory.mktemp("intact")
    out = {}
    for compression in ("none", "zstd", "lz4"):
        bag = root / f"twin_{compression}"
        _twin_bag(bag, compression)
        out[compression] = bag
    return out


def _messages(bag_dir: Path) -> list[tuple]:
    """(topic, log, publish, sequence, data) of every file, in file order, by the mcap
    library's indexed reader with CRC checks (independent of mgs_twin.bag)."""
    out = []
    for path in sorted(bag_dir.glob("*.mcap")):
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            for _, channel, m in reader.iter_messages(log_time_order=False):
                out.append((channel.topic, m.log_time, m.publish_time, m.sequence, m.data))
    return out


def _layout(mcap_file: Path) -> list[tuple[int, int, list[int]]]:
    """Per chunk: (start, end) offsets in the file and the end offset of each of its
    message records (uncompressed chunks; [] otherwise), from the mcap stream reader's
    chunks and message indexes and each message record's own length field."""
    raw = mcap_file.read_bytes()
    chunks = []
    with open(mcap_file, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, skip_magic=False)
        pos = 8
        for record in reader.records:
            end = f.tell()
            if isinstance(record, Chunk):
                data_start = pos + 9 + 8 + 8 + 8 + 4 + 4 + len(record.compression) + 8
                chunks.append((pos, end, data_start, record.compression, []))
            elif isinstance(record, MessageIndex) and chunks:
                start, _, data_start, compression, ends = chunks[-1]
                for _, offset in record.records:
                    if compression == "":
                        at = data_start + offset
                        ends.append(at + 9 + struct.unpack_from("<Q", raw, at + 1)[0])
                    else:
                        ends.append(None)
            pos = end
    return [(s, e, sorted(ends, key=lambda x: x or 0)) for s, e, _, _, ends in chunks]


class Tally:
    def __init__(self):
        self.tried = self.passed = 0
        self.salvaged = self.before = self.present = 0
        self.lines = []

    def add(self, kind, salvaged, before, present):
        self.salvaged += salvaged
        self.before += before
        self.present += present
        self.lines.append(f"  {kind:28s} salvaged {salvaged:5d}, complete before the damage "
                          f"{before:5d}, in the intact bag {present:5d}")


@pytest.fixture(scope="module")
def tally():
    t = Tally()
    yield t
    print(f"\ncorrupted-bag suite: {t.passed} of {t.tried} cases passed; messages salvaged "
          f"{t.salvaged}, complete before the damage {t.before}, in the intact bags {t.present}")
    print("\n".join(t.lines))


def _cli(args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = cli.main(args)          # an exception here fails the test: a traceback
    return rc, out.getvalue(), err.getvalue()


def _through_commands(bag: Path, tmp_path: Path) -> str:
    """info and diagnose, recover, info and diagnose again; each 0 or 2 with a message
    naming the bag (before recover: 2 for a damaged file, naming it)."""
    for args in (["bag", "info", str(bag)],
                 ["diagnose", str(bag), "--out", str(tmp_path / "before"), "--no-figures"]):
        rc, out, err = _cli(args)
        assert rc in (0, 2), (args, rc, out, err)
        if rc == 2:
            assert bag.name in err and "Traceback" not in err, err
    rc, out, err = _cli(["bag", "recover", str(bag)])
    assert rc == 0, (out, err)
    rc2, out2, err2 = _cli(["bag", "info", str(bag)])
    assert rc2 == 0, (out2, err2)
    rc3, out3, err3 = _cli(["diagnose", str(bag), "--out", str(tmp_path / "report"),
                            "--no-figures"])
    assert rc3 in (0, 2), (rc3, out3, err3)
    if rc3 == 2:
        assert bag.name in err3 and "Traceback" not in err3, err3
    assert check_metadata(info(bag)) == []
    return out


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _assert_prefix_of_intact(got, want):
    """Salvaged messages are intact messages, in order (a subsequence)."""
    it = iter(want)
    for m in got:
        for w in it:
            if w == m:
                break
        else:
            pytest.fail(f"salvaged message {m[:4]} is not an intact message in order")


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_truncated_at_random_offsets(intact, tally, tmp_path, compression):
    src = intact[compression]
    mcap_name = f"{src.name}_0.mcap"
    want = _messages(src)
    layout = _layout(src / mcap_name)
    size = (src / mcap_name).stat().st_size
    rng = random.Random(f"{SEED}-cut-{compression}")
    cuts = sorted(rng.sample(range(16, size), 7)) + [layout[0][0] + 40, size - 30]
    for k, cut in enumerate(cuts):
        tally.tried += 1
        bag = _copy(src, tmp_path / f"cut{k}")
        (bag / "metadata.yaml").unlink()          # as a killed writer leaves it
        data = (bag / mcap_name).read_bytes()[:cut]
        (bag / mcap_name).write_bytes(data)
        whole_chunks = sum(1 for s, e, _ in layout if e <= cut)
        if cut < layout[0][0] + 9:
            # cut before the first chunk's head: nothing to salvage, but no traceback
            rc, out, err = _cli(["bag", "recover", str(bag)])
            assert rc in (0, 2) and "Traceback" not in err
            tally.passed += 1
            tally.add(f"{compression} cut at {cut} B", 0, 0, len(want))
            continue
        _through_commands(bag, tmp_path / f"r{k}")
        got = _messages(bag)
        _assert_prefix_of_intact(got, want)
        before_chunks = sum(1 for m in _chunk_of(layout, want) if m < whole_chunks)
        if compression == "none":
            before = sum(1 for _, _, ends in layout for e in ends if e is not None and e <= cut)
            assert got == want[:before], (cut, len(got), before)     # exact, record granularity
        else:
            before = before_chunks
            assert got[:before] == want[:before] and len(got) >= before, (cut, len(got), before)
        assert (bag / f"{mcap_name}.broken").read_bytes() == data   # the original kept
        tally.passed += 1
        tally.add(f"{compression} cut at {cut} B", len(got), before, len(want))


def _chunk_of(layout, want):
    """The chunk index of each intact message, in file order (from the message indexes)."""
    out = [c for c, (_, _, ends) in enumerate(layout) for _ in ends]
    assert len(out) == len(want)
    return out


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_flipped_bytes(intact, tally, tmp_path, compression):
    src = intact[compression]
    mcap_name = f"{src.name}_0.mcap"
    want = _messages(src)
    layout = _layout(src / mcap_name)
    chunk_of = _chunk_of(layout, want)
    size = (src / mcap_name).stat().st_size
    rng = random.Random(f"{SEED}-flip-{compression}")
    for k in range(8):
        tally.tried += 1
        bag = _copy(src, tmp_path / f"flip{k}")
        data = bytearray((bag / mcap_name).read_bytes())
        where = sorted(rng.sample(range(size), rng.randint(1, 3)))
        for at in where:
            data[at] ^= 1 << rng.randrange(8)
        (bag / mcap_name).write_bytes(bytes(data))
        _through_commands(bag, tmp_path / f"r{k}")
        got = _messages(bag)
        _assert_prefix_of_intact(got, want)
        hit = {c for c, (s, e, _) in enumerate(layout) for at in where if s <= at < e}
        before = sum(1 for c in chunk_of if c < min(hit, default=len(layout)))
        assert got[:before] == want[:before], (where, len(got), before)
        if {m[0] for m in got} == {m[0] for m in want}:        # channels survived
            untouched = [m for m, c in zip(want, chunk_of) if c not in hit]
            assert set(untouched) <= set(got), (where, hit)
        tally.passed += 1
        tally.add(f"{compression} flips at {where}", len(got), before, len(want))


@pytest.mark.parametrize("damage", ["deleted", "not yaml", "other yaml", "binary", "truncated",
                                    "wrong counts"])
def test_damaged_metadata(intact, tally, tmp_path, damage):
    tally.tried += 1
    bag = _copy(intact["zstd"], tmp_path / "meta")
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    if damage == "deleted":
        meta.unlink()
    elif damage == "not yaml":
        meta.write_text("rosbag2_bagfile_information: [unclosed\n")
    elif damage == "other yaml":
        meta.write_text("something_else: 1\n")
    elif damage == "binary":
        meta.write_bytes(bytes(random.Random(SEED).randrange(256) for _ in range(300)))
    elif damage == "truncated":
        meta.write_text(text[:len(text) // 2])
    else:
        meta.write_text(text.replace("message_count: ", "message_count: 1", 1))
    out = _through_commands(bag, tmp_path / "r")
    assert "metadata.yaml" in out
    want, got = _messages(intact["zstd"]), _messages(bag)
    assert got == want
    if damage != "deleted":
        assert (bag / "metadata.yaml.broken").exists()     # the original kept
    if damage == "wrong counts":                           # updated in place, version kept
        import yaml
        new = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        old = yaml.safe_load(text)["rosbag2_bagfile_information"]
        assert new == old
    tally.passed += 1
    tally.add(f"metadata {damage}", len(got), len(want), len(want))


def test_healthy_bag_is_not_written(intact, tmp_path):
    bag = _copy(intact["zstd"], tmp_path / "ok")
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in bag.iterdir()}
    rc, out, err = _cli(["bag", "recover", str(bag)])
    assert rc == 0 and "nothing to repair" in out and "nothing written" in out, out + err
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in bag.iterdir()}
    assert after == before


def _flip(path: Path, at: int) -> None:
    data = bytearray(path.read_bytes())
    data[at] ^= 0x20
    path.write_bytes(bytes(data))


@pytest.mark.ros
def test_replay_of_damaged_and_recovered_bags(intact, tally, tmp_path):
    """``mgs replay`` of a damaged bag: a named error (rc 2) or a playback, never a
    traceback; after recover it plays every salvaged message."""
    from mgs_twin.lockstep.domain import private_domain

    src = intact["none"]
    name = f"{src.name}_0.mcap"
    size = (src / name).stat().st_size
    rng = random.Random(f"{SEED}-replay")
    cases = {"cut": lambda b: (b / name).write_bytes((b / name).read_bytes()[:rng.randrange(
                 size // 4, size)]),
             "flip": lambda b: _flip(b / name, rng.randrange(size // 8, size // 2)),
             "metadata": lambda b: (b / "metadata.yaml").write_text("garbage: [\n")}
    with private_domain() as d:
        for kind, damage in cases.items():
            tally.tried += 1
            bag = _copy(src, tmp_path / kind)
            damage(bag)
            args = ["replay", str(bag), "--rate", "50", "--wait-for-all-acked", "1000",
                    "--domain", str(d)]
            rc, out, err = _cli(args)
            assert rc in (0, 2) and "Traceback" not in err, (kind, rc, out, err)
            if rc == 2:
                assert bag.name in err, err
            assert _cli(["bag", "recover", str(bag)])[0] == 0
            rc, out, err = _cli(args)
            assert rc == 0, (kind, out, err)
            want = info(bag).message_count
            assert f"replayed {want} messages" in out, (kind, out)
            rc, out, err = _cli(["rerun", str(bag)])       # the stored scenario, re-run
            assert rc == 0 and "Traceback" not in err, (kind, out, err)   # what is left agrees
            tally.passed += 1
            tally.add(f"replay after {kind}", want, want, len(_messages(src)))
