"""A rig that is not the twin: its description, import, references and bad input (mgs_twin.rig)."""
import json
import math
import textwrap

import numpy as np
import pytest

from mgs_twin.cli import main
from mgs_twin.rig.analysis import AnalysisParams, analyse
from mgs_twin.rig.importer import ImportError_, import_files
from mgs_twin.rig.recording import RecordingError, read_rig_bag
from mgs_twin.rig.reference import RigReference, ReferenceError, diagnose_windows, learn_reference
from mgs_twin.rig.config import RigConfigError, load_rig_config, parse_rig_config

TWO_PI = 2 * math.pi

RIG = textwrap.dedent("""\
    name: bench
    gearbox:
      reference_shaft: in
      shafts: [in, mid, out]
      stages:
        - {name: s1, driver: in, driven: mid, driver_teeth: 20, driven_teeth: 40}
        - {name: s2, driver: mid, driven: out, driver_teeth: 15, driven_teeth: null}
      bearings:
        - {name: b1, shaft: in, rollers: 9, roller_diameter_mm: 7.94, pitch_diameter_mm: 39.0}
    speed: {source: vibration, shaft: in, track_stage: s1}
    vibration_channels:
      - {name: acc, column: acc, position: housing top, unit: g}
      - {name: acc2, column: 2, position: housing side, unit: unknown}
    motor: {pole_pairs: 2}
    recording: {sample_rate: 10000, load_unit: "N*m", frame_samples: 500}
    """)


def _signal(n, spr, z, seed, fault=0.0):
    """Mesh harmonics of z teeth at ~spr samples/rev with a slow speed wobble, noise and
    (fault > 0) a once-per-revolution modulation of the mesh: a damaged tooth on the shaft."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    theta = TWO_PI * k / spr + 0.05 * np.sin(TWO_PI * k / (37.3 * spr))
    mod = 1 + fault * np.exp(-((np.mod(theta, TWO_PI) - 1.0) ** 2) / 0.02)
    x = mod * (np.sin(z * theta) + 0.5 * np.sin(2 * z * theta + 0.4) + 0.2 * np.sin(3 * z * theta))
    return x + 0.4 * rng.standard_normal(n)


def _csv(path, cols):
    names = list(cols)
    data = np.column_stack([cols[c] for c in names])
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.6g")
    return path


def test_the_twin_is_the_default_rig_and_its_monitor_params_follow_the_description():
    twin = load_rig_config()
    assert twin.gearbox.mesh_orders() == {"s1": 55.0}
    assert twin.gearbox.shaft_orders() == pytest.approx({"pinion": 1.0, "gear": 55 / 75})
    p = twin.monitor_params()
    assert (p.z_pinion, p.z_gear, p.pole_pairs, p.vibration_channel) == (55, 75, 3, "bearing1_y_acc")
    rig = parse_rig_config(RIG, "bench.yaml")
    # two stages: the second's mesh is 15 teeth on the mid shaft at half the input rate
    assert rig.gearbox.shaft_orders() == {"in": 1.0, "mid": 0.5}
    assert rig.gearbox.mesh_orders() == {"s1": 20.0, "s2": 7.5}
    assert rig.gearbox.unknown() == ["shaft out: order unknown (tooth counts)"]
    p = rig.monitor_params()
    assert (p.z_pinion, p.z_gear, p.pole_pairs, p.vibration_unit) == (20, 40, 2, "g")
    assert p.mesh_orders == (("s1", 20.0), ("s2", 7.5))
    assert rig.gearbox.bearings[0].orders()["bpfo"] == pytest.approx(4.5 * (1 - 7.94 / 39.0))
    sq = load_rig_config("spectraquest")
    assert sq.gearbox.mesh_orders() == {"s1": 32.0} and sq.speed.source == "vibration"
    assert [c.unit for c in sq.vibration_channels] == ["unknown"] * 4


@pytest.mark.parametrize("edit, match", [
    (("unit: g}", "}"), r"vibration_channels\[0\].*'acc'.*'unit' is required.*unknown"),
    (("unit: g}", "unit: furlong}"), "not a acceleration unit"),
    (("driver_teeth: 20, ", ""), r"stages\[0\].*'driver_teeth' is required.*null"),
    (("driver_teeth: 20", "driver_teeth: 0"), r"driver_teeth.*integer >= 1"),
    (("driver: mid, driven: out", "driver: mid, driven: shaft9"), "shaft 'shaft9' is not one of"),
    (("track_stage: s1", "track_stage: s3"), "track_stage 's3'.*known mesh order"),
    (("source: vibration", "source: psychic"), "'source' must be one of"),
])
def test_a_bad_description_is_refused_naming_the_field(edit, match):
    with pytest.raises(RigConfigError, match=match):
        parse_rig_config(RIG.replace(*edit), "bad.yaml")


def _rig(tmp_path, text=RIG):
    p = tmp_path / "bench.yaml"
    p.write_text(text)
    return load_rig_config(p)


def test_csv_wav_and_mat_import_to_the_same_bag_of_rig_topics(tmp_path):
    import scipy.io
    import scipy.io.wavfile
    rig = _rig(tmp_path)
    x = _signal(20_000, 300.0, 20, seed=1)
    y = _signal(20_000, 300.0, 20, seed=2)
    _csv(tmp_path / "run.csv", {"t": np.arange(x.size) / 1e4, "acc": x, "other": y, "acc2": y})
    scipy.io.wavfile.write(tmp_path / "run.wav", 8000, np.column_stack([x, y, y]).astype(np.float32))
    scipy.io.savemat(tmp_path / "run.mat", {"acc": x, "2": y, "fs": 10000.0})
    mat_rig = _rig(tmp_path, RIG.replace("column: 2,", "column: '2',"))
    rep = import_files([tmp_path / "run.csv"], rig, tmp_path / "csv", load=5.0, log=lambda s: None)
    assert (rep.sample_rate, rep.sample_rate_source) == (10000.0, "bench.yaml (recording.sample_rate)")
    import_files([tmp_path / "run.wav"], _rig(tmp_path, RIG.replace("column: acc,", "column: 0,")),
                 tmp_path / "wav", log=lambda s: None)
    import_files([tmp_path / "run.mat"], mat_rig, tmp_path / "mat", log=lambda s: None)
    a, w, m = (read_rig_bag(tmp_path / n) for n in ("csv", "wav", "mat"))
    assert a.fs == 10000.0 and w.fs == 8000.0 and m.fs == 10000.0       # the file's own rate wins
    assert a.channels == ("acc", "acc2") and a.units == ("g", "unknown")
    assert a.load == 5.0 and a.load_unit == "N*m" and w.load is None
    np.testing.assert_allclose(a.samples[0], x, rtol=1e-5, atol=1e-5)   # %.6g in the CSV
    np.testing.assert_allclose(w.samples[0], x.astype(np.float32))
    np.testing.assert_array_equal(m.samples[1], y)
    # the frames keep the DAQ's time base: 500-sample frames at k * 50 ms
    from mgs_twin.bag import info
    assert info(tmp_path / "csv").topics["/rig/vibration"].message_count == 40


def test_import_refuses_what_it_cannot_read_naming_file_and_column(tmp_path):
    rig = _rig(tmp_path)
    x = _signal(5000, 300.0, 20, seed=3)
    _csv(tmp_path / "few.csv", {"acc": x, "b": x})
    with pytest.raises(ImportError_, match=r"few.csv: channel 'acc2' reads column 2 .*does not have"):
        import_files([tmp_path / "few.csv"], rig, tmp_path / "o1", log=lambda s: None)
    import scipy.io.wavfile
    scipy.io.wavfile.write(tmp_path / "r.wav", 8000, np.column_stack([x, x, x]).astype(np.float32))
    wrig = _rig(tmp_path, RIG.replace("column: acc,", "column: 0,"))
    with pytest.raises(ImportError_, match="r.wav: the file says 8000 Hz, --sample-rate says 9000 Hz"):
        import_files([tmp_path / "r.wav"], wrig, tmp_path / "o2", sample_rate=9000.0, log=lambda s: None)
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()   # nothing half-written
    with pytest.raises(ImportError_, match="unknown format"):
        import_files([tmp_path / "bench.yaml"], rig, tmp_path / "o3", log=lambda s: None)


def test_a_broken_csv_is_refused_naming_its_line_and_a_cut_gzip_as_such(tmp_path):
    import gzip
    rig = _rig(tmp_path)
    (tmp_path / "cell.csv").write_text("acc,b\n1,2\n3,x\n")
    (tmp_path / "row.csv").write_text("acc,b\n1,2\n3,4\n5\n")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "header.csv").write_text("acc,b\n")
    whole = gzip.compress(("acc,b\n" + "1,2\n" * 20000).encode())
    (tmp_path / "cut.csv.gz").write_bytes(whole[: len(whole) // 2])
    for name, pattern in [("cell.csv", r"cell.csv: .*line 3, column 2: 'x' is not a number"),
                          ("row.csv", r"row.csv: .*line 4 has 1 columns, the rows before it 2"),
                          ("empty.csv", r"empty.csv: the file is empty"),
                          ("header.csv", r"header.csv: no data rows after the header row 'acc,b'"),
                          ("cut.csv.gz", r"cut.csv.gz: the gzip file is cut short .*nothing imported")]:
        with pytest.raises(ImportError_, match=pattern):
            import_files([tmp_path / name], rig, tmp_path / "out", log=lambda s: None)
        assert not (tmp_path / "out").exists()


def test_a_recording_whose_sample_rate_contradicts_its_stamps_is_refused(tmp_path):
    from mgs_gearbox.ports import VibrationFrame
    from mgs_twin.bag import BagWriter
    from mgs_twin.wire.conversions import encode_vibration
    w = BagWriter(tmp_path / "bad")
    w.add_topic("/rig/vibration", "mgs_interfaces/msg/VibrationFrame")
    x = np.zeros((1, 1000))
    for k in range(3):
        # the frames claim 10 kHz, but their stamps are 0.2 s apart: 5 kHz
        t0 = k * 200_000_000
        w.write("/rig/vibration", encode_vibration(VibrationFrame(t0, 1e4, ("acc",), ("g",), x), t0 + 10**8),
                t0 + 10**8)
    w.close()
    with pytest.raises(RecordingError, match=r"frame 1: the sample rate contradicts the stamps: .*1000 samples "
                                             r"at 10000 Hz last 100 ms, its stamps are 200 ms apart \(5000 Hz"):
        read_rig_bag(tmp_path / "bad")


def _bag(tmp_path, rig, name, seed, fault=0.0, load=5.0, spr=300.0, n=60_000):
    x = _signal(n, spr, 20, seed, fault)
    y = _signal(n, spr, 20, seed + 100)
    _csv(tmp_path / f"{name}.csv", {"acc": x, "spare": y, "acc2": y})
    import_files([tmp_path / f"{name}.csv"], rig, tmp_path / name, load=load, log=lambda s: None)
    return tmp_path / name


def test_a_reference_learned_here_flags_a_damaged_tooth_names_the_shaft_and_refuses_other_rigs(tmp_path):
    rig = _rig(tmp_path)
    ref_file = tmp_path / "ref.json"
    h = [_bag(tmp_path, rig, f"h{i}", seed=10 + i) for i in range(2)]
    assert main(["baseline", "learn", *map(str, h), "--rig", str(tmp_path / "bench.yaml"), "-o", str(ref_file)]) == 0
    doc = json.loads(ref_file.read_text())
    assert doc["geometry"]["stages"][0] == ["s1", "in", "mid", 20, 40]
    pt = doc["points"][0]
    assert pt["runs"] == ["h0", "h1"] and pt["load"] == 5.0
    assert all(v["std_run"] > 0 and v["std_window"] > 0 for v in pt["indicators"].values())
    healthy = _bag(tmp_path, rig, "h9", seed=30)
    broken = _bag(tmp_path, rig, "b", seed=31, fault=0.8)
    out = tmp_path / "rep"
    # without --rig: the description stored in the bag at import
    assert main(["diagnose", str(healthy), "--baseline", str(ref_file), "--out", str(out / "h"), "--no-figures"]) == 0
    assert main(["diagnose", str(broken), "--rig", str(tmp_path / "bench.yaml"), "--baseline", str(ref_file),
                 "--out", str(out / "b")]) == 0
    rh = json.loads((out / "h" / "report.json").read_text())
    rb = json.loads((out / "b" / "report.json").read_text())
    n_h = len(rh["windows"])
    assert n_h >= 40 and rh["counts"]["WARN"] + rh["counts"]["ERROR"] <= 0.05 * n_h
    flagged = [w for w in rb["windows"] if w["level"] in ("WARN", "ERROR")]
    assert len(flagged) >= 0.9 * len(rb["windows"])
    assert all(w["top"].split("/")[-1].startswith(("vib.sbfam_", "vib.env_", "vib.nb4", "vib.er", "vib.res_"))
               for w in flagged)
    assert all(w["top"].startswith("acc/") for w in flagged)     # the channel with the damaged tooth
    assert "suspect: a gear on shaft in" in flagged[0]["reason"] or "suspect: the gear mesh" in flagged[0]["reason"]
    assert "severity not calibrated" in flagged[0]["reason"]
    assert (out / "b" / "report.png").stat().st_size > 10_000
    # another rig (other tooth counts) is refused, naming what differs
    other = tmp_path / "other.yaml"
    other.write_text(RIG.replace("driven_teeth: 40", "driven_teeth: 41"))
    with pytest.raises(ReferenceError, match=r"learned on rig 'bench'.*stages"):
        RigReference.load(ref_file).check_rig(load_rig_config(other), "acc", AnalysisParams())


def test_outside_the_reference_coverage_the_verdict_is_unknown_with_the_reason(tmp_path):
    rig = _rig(tmp_path)
    h = _bag(tmp_path, rig, "h", seed=40, load=5.0)
    ws, _, _ = analyse(read_rig_bag(h), rig)
    ref = learn_reference([("h", ws)], rig, "acc", load_unit="N*m")
    far = _bag(tmp_path, rig, "far", seed=41, load=9.0)
    fast = _bag(tmp_path, rig, "fast", seed=42, load=5.0, spr=240.0)
    v_load = diagnose_windows(analyse(read_rig_bag(far), rig)[0], ref, rig)
    v_speed = diagnose_windows(analyse(read_rig_bag(fast), rig)[0], ref, rig)
    assert {v.level for v in v_load} == {"UNKNOWN"} and {v.level for v in v_speed} == {"UNKNOWN"}
    assert "load 9 N*m is outside the reference's coverage 5..5 N*m" in v_load[0].reason
    assert "speed" in v_speed[0].reason and "outside the reference's coverage" in v_speed[0].reason


def test_the_cli_says_what_is_wrong_and_exits_2(tmp_path, capsys):
    rig = _rig(tmp_path)
    h = _bag(tmp_path, rig, "h", seed=50, n=30_000)
    assert main(["diagnose", str(h)]) == 2
    assert "give --baseline FILE" in capsys.readouterr().err
    assert main(["bag", "import", str(tmp_path / "h.csv"), "--rig", "nosuchrig", "-o", str(tmp_path / "x")]) == 2
    assert "rig configuration nosuchrig not found" in capsys.readouterr().err
    assert main(["diagnose", str(h), "--rig", str(tmp_path / "bench.yaml"), "--baseline", str(tmp_path / "h.csv")]) == 2
    assert "not a readable reference file" in capsys.readouterr().err
    ref = tmp_path / "ref.json"
    assert main(["baseline", "learn", str(h), "-o", str(ref), "--channel", "acc"]) == 0
    capsys.readouterr()
    assert main(["diagnose", str(h), "--baseline", str(ref), "--channel", "nope"]) == 2
    assert "no vibration channel 'nope'; the rig configures ['acc', 'acc2']" in capsys.readouterr().err
    assert main(["diagnose", str(h), "--baseline", str(ref), "--channel", "acc2"]) == 2
    assert "the reference is of channel 'acc', not 'acc2'" in capsys.readouterr().err


@pytest.mark.parametrize("source", ["tacho", "encoder", "none"])
def test_a_tacho_or_encoder_column_or_nothing_gives_the_same_revolutions(tmp_path, source):
    spr, z, n = 300.0, 20, 40_000
    k = np.arange(n)
    theta = TWO_PI * k / spr + 0.05 * np.sin(TWO_PI * k / (37.3 * spr))
    x = _signal(n, spr, z, seed=60)                      # the same angle law as _signal
    tacho = (np.mod(theta, TWO_PI) < 0.3).astype(float) * 5.0   # a 5 V pulse once per revolution
    _csv(tmp_path / "r.csv", {"acc": x, "spare": x, "acc2": x, "tacho": tacho, "enc": np.mod(theta, TWO_PI)})
    speed = {"tacho": "{source: tacho, column: tacho}", "encoder": "{source: encoder, column: enc}",
             "none": "{source: none, track_stage: s1}"}[source]
    rig = _rig(tmp_path, RIG.replace("speed: {source: vibration, shaft: in, track_stage: s1}", f"speed: {speed}"))
    import_files([tmp_path / "r.csv"], rig, tmp_path / "bag", load=5.0, log=lambda s: None)
    rec = read_rig_bag(tmp_path / "bag")
    assert rec.channels == (("acc", "acc2") + (("tacho",) if source == "tacho" else ("encoder",)
                                                if source == "encoder" else ()))
    ws, tr, _ = analyse(rec, rig)
    assert tr.method == {"tacho": "tacho", "encoder": "encoder", "none": "vibration"}[source]
    # the angle at every sample against the true one (origin removed)
    err = (tr.theta - theta)[tr.valid]
    if source == "tacho":                 # pulses at the rising edge: angle 0 there
        err = np.mod(err + np.pi, TWO_PI) - np.pi
    assert np.max(np.abs(err - np.median(err))) < 0.02
    assert len(ws) >= 25


def test_a_time_column_gives_the_rate_and_a_contradicting_one_is_refused(tmp_path):
    x = _signal(20_000, 300.0, 20, seed=70)
    t = np.arange(x.size) / 8000.0
    _csv(tmp_path / "t.csv", {"t": t, "acc": x, "acc2": x})
    no_rate = RIG.replace("recording: {sample_rate: 10000,", "recording: {time_column: t,")
    rep = import_files([tmp_path / "t.csv"], _rig(tmp_path, no_rate), tmp_path / "ok", log=lambda s: None)
    assert rep.sample_rate == pytest.approx(8000.0, rel=1e-6) and rep.sample_rate_source == "the file"
    # the config says 10 kHz, the stamps 8 kHz: refused, naming both
    both = RIG.replace("recording: {sample_rate: 10000,", "recording: {time_column: t, sample_rate: 10000,")
    with pytest.raises(ImportError_, match=r"time column \('t'\) says 8000 Hz, bench.yaml says recording.sample_rate "
                                           r"10000 Hz: the sample rate contradicts the stamps"):
        import_files([tmp_path / "t.csv"], _rig(tmp_path, both), tmp_path / "bad", log=lambda s: None)
    t2 = t.copy()
    t2[5000:] += 0.01                                   # a 10 ms gap in the stamps
    _csv(tmp_path / "gap.csv", {"t": t2, "acc": x, "acc2": x})
    with pytest.raises(ImportError_, match=r"gap.csv: time column 't' departs from a uniform [0-9.]+ Hz grid by .* s at row \d+ \(more than half a sample\)"):
        import_files([tmp_path / "gap.csv"], _rig(tmp_path, no_rate), tmp_path / "bad2", log=lambda s: None)


def test_between_learned_loads_the_spread_carries_the_interpolation_error(tmp_path):
    from mgs_twin.rig.analysis import RigWindow
    rig = _rig(tmp_path)
    rng = np.random.default_rng(80)

    def run(load, mean):          # 20 windows of one indicator, window-to-window sd 0.1
        return [RigWindow(0.0, 1.0, 100.0, load, {"vib.er": float(v)}, {"vib.er": "1"})
                for v in mean + 0.1 * rng.standard_normal(20)]
    # the indicator bends with load: 1, 2, 5 at loads 0, 5, 10
    ref = learn_reference([("a", run(0.0, 1.0)), ("b", run(5.0, 2.0)), ("c", run(10.0, 5.0))], rig, "acc",
                          load_unit="N*m")
    pts = {p["load"]: p["indicators"]["vib.er"] for p in ref.points}
    assert pts[5.0]["std_op"] == pytest.approx(abs(pts[5.0]["mean"] - 0.5 * (pts[0.0]["mean"] + pts[10.0]["mean"])))
    at_node, _ = ref.at(100.0, 5.0)
    mid, note = ref.at(100.0, 7.5)
    assert at_node["vib.er"][1] == pytest.approx(math.hypot(pts[5.0]["std_window"], pts[5.0]["std_run"]))
    assert mid["vib.er"][0] == pytest.approx(0.5 * (pts[5.0]["mean"] + pts[10.0]["mean"]))
    assert mid["vib.er"][1] > 5 * at_node["vib.er"][1]          # the bend (~1) dominates the 0.1 scatter
    assert "interpolated between loads 5 and 10 N*m" in note


def test_the_twin_path_points_a_rig_bag_to_the_rig_path(tmp_path):
    from mgs_twin.api import diagnose_bag
    h = _bag(tmp_path, _rig(tmp_path), "h", seed=90, n=20_000)
    with pytest.raises(ValueError, match=r"a rig's recording \(mgs bag import\): .*--baseline FILE"):
        diagnose_bag(h, log=lambda s: None)
