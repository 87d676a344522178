"""Issue 12, part B: the twin's bags diagnosed against the twin's own prediction at the
measured operating point; fault evidence, not level drift; UNKNOWN outside a reference."""
import json
import math

import numpy as np
import pytest

from mgs_monitor.baseline import BaselineTable
from mgs_monitor.diagnosis import diagnose, role_of, suspect_of, subsystem_of


# --------------------------------------------------------------- roles and suspects (pure)
@pytest.mark.parametrize("name, role", [
    ("vib.fm4", "fault"), ("vib.na4", "fault"), ("vib.m6a", "fault"), ("vib.m8a", "fault"),
    ("vib.ser_mesh2", "fault"), ("vib.sb_db_mesh1", "fault"), ("gear.ser_mesh3", "fault"),
    ("vib.sbfam_s1_mesh1", "fault"), ("vib.env_s2_o1", "fault"), ("vib.nb4", "fault"), ("vib.er", "fault"),
    ("vib.res_kurtosis", "fault"), ("s2.sbfam_mesh1", "fault"), ("gear.env_o1", "fault"),
    ("vib.mesh1_energy", "level"), ("vib.rms", "level"), ("vib.peak", "level"), ("vib.crest", "level"),
    ("vib.kurtosis", "level"), ("vib.fm0", "level"), ("vib.tsa_rms", "level"), ("gear.fr_energy", "level"),
    ("s1.mesh2_energy", "level"), ("cur.fe_amp", "level"), ("iq.mean", "level"), ("cur.sb_lower1_db", "fault"),
])
def test_role_of_classifies_fault_evidence_by_prefix(name, role):
    assert role_of(name) == role


def test_suspect_and_subsystem_of_rig_names():
    assert suspect_of("vib.fm4") == "pinion (input shaft)"
    assert suspect_of("gear.ser_mesh1") == "gear (output shaft)"
    assert suspect_of("s3.sbfam_mesh1") == "shaft 3"
    assert suspect_of("vib.env_s2_o1") == "shaft 2"
    # indicators.py's families name the mesh ("s1") before the shaft: the shaft decides
    assert suspect_of("vib.env_s1_h3_pinion") == "pinion (input shaft)"
    assert suspect_of("vib.sbfam_s1_h1_gear") == "gear (output shaft)"
    assert suspect_of("vib.sbfam_s1_h2_s3") == "shaft 3"
    assert suspect_of("vib.env_s1_h1_out") == "shaft out"
    assert suspect_of("vib.nb4_s1_h2") == "pinion (input shaft)"
    assert suspect_of("gear.nb4_s1_h2") == "gear (output shaft)"
    assert subsystem_of("s2.sbfam_mesh1") == "gear mesh" and subsystem_of("s2.fr_energy") == "shafts"


def _diag(ind, ref):
    units = {k: ("dB" if "db" in k or "energy" in k else "1") for k in ind}
    return diagnose(ind, units, ref, "test reference", 3.0, 6.0, 0.05, 0.5, {}, None, {})


def test_levels_never_decide_the_gear_mesh_fault_indicators_do_and_name_the_suspect():
    ref = {"vib.fm4": (3.0, 0.1), "gear.ser_mesh1": (0.01, 0.001), "vib.mesh1_energy": (10.0, 0.01)}
    # a mesh-line level 5 dB up (500 σ: a load change) with healthy fault indicators: OK, said so
    d = _diag({"vib.fm4": 3.05, "gear.ser_mesh1": 0.0101, "vib.mesh1_energy": 15.0}, ref)
    assert d.levels["gear mesh"] == "OK"
    assert "not deciding" in d.reasons["gear mesh"] and "vib.mesh1_energy" in d.reasons["gear mesh"]
    # FM4 at +20 σ (floor 5 % of 3 = 0.15): ERROR, the pinion suspected
    d = _diag({"vib.fm4": 6.0, "gear.ser_mesh1": 0.0101, "vib.mesh1_energy": 10.0}, ref)
    assert d.levels["gear mesh"] == "ERROR" and d.suspect["gear mesh"] == "pinion (input shaft)"
    assert "suspect: pinion" in d.reasons["gear mesh"]
    # gear-rate sidebands up: the gear suspected
    d = _diag({"vib.fm4": 3.0, "gear.ser_mesh1": 0.03, "vib.mesh1_energy": 10.0}, ref)
    assert d.levels["gear mesh"] == "ERROR" and d.suspect["gear mesh"] == "gear (output shaft)"
    # a reference holding levels only: UNKNOWN naming why, never a verdict from levels
    d = _diag({"vib.mesh1_energy": 20.0}, {"vib.mesh1_energy": (10.0, 0.01)})
    assert d.levels["gear mesh"] == "UNKNOWN" and "fault indicators" in d.reasons["gear mesh"]


def test_table_spread_holds_its_leave_one_out_interpolation_error_and_outside_is_unknown():
    speeds, loads = [50.0, 100.0, 150.0], [2.0, 5.0, 8.0]
    f = lambda s, l: 0.01 + 1e-6 * (s - 100.0) ** 2 + 0.001 * l        # curved in speed, linear in load
    mean = {"vib.ser_mesh1": [[f(s, l) for l in loads] for s in speeds]}
    std = {"vib.ser_mesh1": [[1e-4] * 3 for _ in speeds]}
    t = BaselineTable(speeds, loads, mean, std)
    # leave-one-out at the middle speed node: 0.01 + 0.0025 predicted vs 0.01 -> e = 0.0025;
    # at the middle of a speed cell the spread is hypot(1e-4, 0.0025); on a node only 1e-4
    ref, note = t.reference(75.0, 5.0)
    assert ref["vib.ser_mesh1"][1] == pytest.approx(math.hypot(1e-4, 0.0025), rel=1e-9)
    assert "leave-one-out" in note
    assert t.reference(100.0, 5.0)[0]["vib.ser_mesh1"][1] == pytest.approx(1e-4, rel=1e-9)
    # linear in load: no interpolation error along it
    assert t.reference(100.0, 3.5)[0]["vib.ser_mesh1"][1] == pytest.approx(1e-4, rel=1e-9)
    ref, note = t.reference(200.0, 5.0)
    assert ref is None and "200 rad/s" in note and "outside" in note


# --------------------------------------------------------------- a twin bag, end to end
def _write_twin_bag(bag_dir, rpm, load, crack, duration_s, seed=3):
    from mgs_twin.api import _params_yaml
    from mgs_twin.bag import BagWriter
    from mgs_twin.wire.conversions import PORTS, type_name
    from mgs_twin.diagnosis.study import STUDY_CONTEXT, recorded_values
    from mgs_twin.diagnosis.monitoring import MONITOR_PORTS
    import yaml
    vals, _ = recorded_values(STUDY_CONTEXT, rpm, load, crack, seed, duration_s)
    sc = STUDY_CONTEXT.scenario(rpm, load, crack, duration_s, seed)
    w = BagWriter(bag_dir)
    for p in MONITOR_PORTS:
        w.add_topic("/mgs/" + PORTS[p].topic, type_name(PORTS[p].msg_type))
    w.write_metadata("mgs_twin", {"scenario": sc.text, "scenario_source": "test",
                                  "parameters": _params_yaml(sc, STUDY_CONTEXT.parameters),
                                  "parameter_overrides": yaml.safe_dump(dict(STUDY_CONTEXT.parameters))})
    for port, stamp, v in vals:
        w.write("/mgs/" + PORTS[port].topic, PORTS[port].encode(v, stamp), stamp)
    w.close()


def test_mgs_diagnose_twin_bag_reference_per_window_from_to_and_a_foreign_baseline(tmp_path, capsys):
    from mgs_twin.cli import main
    bag = tmp_path / "bag"
    _write_twin_bag(bag, 1312.0, 4.4, 0.0, 2.2)          # between the grid points
    assert main(["diagnose", str(bag), "--out", str(tmp_path / "r"), "--no-figures", "--from", "0.9"]) == 0
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    steady = [w for w in rep["windows"] if not any(v.startswith(("transient", "settling"))
                                                   for v in w["reasons"].values())]
    assert len(steady) >= 4 and all(w["t_start_s"] >= 0.9 for w in rep["windows"])
    for w in steady:
        assert w["levels"]["gear mesh"] == "OK", w["reasons"]["gear mesh"]
        assert w["reference"].startswith("twin's healthy prediction at 1312")
        assert w["reference_point"]["speed_rpm"] == pytest.approx(1312.0, rel=1e-3)
        assert w["crack_estimate"] is None
    assert rep["diagnosis"]["gear_mesh_levels"]["ERROR"] == 0
    assert rep["diagnosis"]["reference_cost"]["batch_twin_s"] > 0
    # a reference table made on another gearbox: refused, naming the file and both geometries
    t = BaselineTable([100.0, 200.0], [2.0, 8.0], {"vib.fm4": [[3.0, 3.0], [3.0, 3.0]]},
                      {"vib.fm4": [[0.1, 0.1], [0.1, 0.1]]})
    doc = t.to_json()
    doc["rig"] = {"name": "spectraquest", "gear_stages": [[32, 80]]}
    path = tmp_path / "foreign.json"
    path.write_text(json.dumps(doc))
    assert main(["diagnose", str(bag), "--out", str(tmp_path / "r2"), "--no-figures", "--baseline", str(path)]) == 2
    err = capsys.readouterr().err
    assert "foreign.json" in err and "[[32, 80]]" in err and "[[55, 75]]" in err


def test_reduced_operating_point_study():
    """The study of studies/twin_operating_points.py, reduced: 2 random points (seeded, the
    faster half of the speed range to keep windows short), 5 windows a run, 2 reference
    seeds, a two-step crack ladder (0.35, 0.7: 0.5 is interpolated).  Healthy: no gear-mesh
    WARN/ERROR in any steady window; 50 % crack: a majority of WARN/ERROR windows at every
    point, crack estimate within ±0.15 and inside its interval, the pinion suspected.
    ~25 s of batch twin (about 15 s on an idle 2-core machine)."""
    from mgs_twin.diagnosis.reference import ReferenceSettings
    from mgs_twin.diagnosis.study import draw_points, run_study
    pts = draw_points(2, seed=101, rpm=(1000.0, 1800.0))
    res = run_study(pts, cracks=(0.0, 0.5), windows=5,
                    settings=ReferenceSettings(seeds=(1001, 1002), windows=5, ladder=(0.35, 0.7)), log=print)
    # (UNKNOWN: the first steady window after the start-up transient is "settling", not diagnosed)
    healthy = [lv for r in res.at(0.0) for lv in r.levels if lv != "UNKNOWN"]
    assert len(healthy) >= 5 and set(healthy) == {"OK"}
    for r in res.at(0.5):
        diagnosed = [lv for lv in r.levels if lv != "UNKNOWN"]
        assert sum(lv in ("WARN", "ERROR") for lv in diagnosed) > len(diagnosed) / 2, (r.rpm, r.load, r.levels)
        assert r.summary["crack_estimate"] == pytest.approx(0.5, abs=0.15)
        lo, hi = r.summary["crack_interval"]
        assert lo <= r.summary["crack_estimate"] <= hi
        assert r.summary["suspect"] == "pinion (input shaft)"


def test_a_point_no_reference_covers_is_unknown_naming_it():
    from mgs_monitor.diagnosis import Diagnosis
    from mgs_monitor.monitor import ConditionMonitor, MonitorParams, WindowResult
    from mgs_twin.diagnosis.reference import (ReferenceSet, ReferenceSettings, TwinContext, TwinReference,
                                              build_twin_reference)
    rng = np.random.default_rng(4)
    wins = [WindowResult(0, 1, {"vib.fm4": 3.0 + 0.1 * rng.standard_normal()}, {"vib.fm4": "1"},
                         Diagnosis({}, {}, None), {}) for _ in range(20)]
    w = 1300 * 2 * np.pi / 60
    ref = TwinReference(TwinContext(), w, 4.0, ReferenceSettings(), MonitorParams(), wins, [], 0.0, 0.0)
    refs = ReferenceSet([ref], {(1700 * 2 * np.pi / 60, 9.5): "the twin cannot run it"})
    got, note = refs.reference(w * 1.001, 4.02)                       # inside ±0.2 %, ±0.04 N*m
    assert got["vib.fm4"][0] == pytest.approx(3.0, abs=0.05) and note.startswith("twin's healthy prediction at 1300")
    got, note = refs.reference(w * 1.01, 4.0)                         # 1 % faster: not covered
    assert got is None and "1313.0 rpm, 4.000 N*m is not covered" in note and "1300.0 rpm" in note
    got, note = refs.reference(1700 * 2 * np.pi / 60, 9.5)
    assert got is None and "the twin cannot run it" in note
    with pytest.raises(ValueError, match="2100.0 rpm.*outside what the twin runs"):
        build_twin_reference(TwinContext(), 2100 * 2 * np.pi / 60, 4.0)
    # through the monitor: the gear mesh is UNKNOWN with that reason, never an alarm
    from mgs_monitor.synthetic import GearSignal, feed, generate
    mon = ConditionMonitor(MonitorParams(), baseline=refs)
    mon.push_operating_point(0, 2 * np.pi * 25.0, 5.0)
    res = feed(mon, generate(GearSignal(noise_std=0.05, impulse_amp=1.0, seed=3), 0.6))
    assert res and all(r.diagnosis.levels["gear mesh"] == "UNKNOWN" for r in res)
    assert "1500.0 rpm, 5.000 N*m is not covered by any reference" in res[0].diagnosis.reasons["gear mesh"]
