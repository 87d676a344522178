"""The baseline study (mgs sweep as a study file) writes the files the serial sweep writes, byte for byte;
the table holds one row per run and window with the run's parameters, units and summary figures."""
from __future__ import annotations

import io
import json
import textwrap

import pytest

from mgs_twin.diagnosis.baselines import (BASELINE_FILE, CALIBRATION_FILE, DEPTHS, GRID_NM, GRID_RPM, LADDER_NM,
                                          LADDER_RPM, SETTLE_S, sweep)
from mgs_twin.study.api import baseline_study_file, run_study_file
from mgs_twin.study.api import sweep as study_sweep
from mgs_twin.study.baseline import tables_from_study
from mgs_twin.study.design import load_study, parse_study
from mgs_twin.study.store import read_table

pytestmark = pytest.mark.slow

SMALL = textwrap.dedent(f"""\
    name: baseline_small
    duration_s: 1.6
    settle_s: {SETTLE_S}
    diagnosis: none
    designs:
      - name: healthy
        factors:
          speed_rpm: [1500.0]
          load_nm: [3.0, 6.0]
          crack: [0.0]
          seed: [0, 1]
      - name: crack
        factors:
          speed_rpm: [1500.0]
          load_nm: [5.0]
          crack: [0.0, 0.6]
          seed: [0, 1]
    """)


def test_shipped_baseline_study_is_the_sweeps_design():
    s = load_study(baseline_study_file())
    healthy = [r for r in s.runs if r.design == "healthy"]
    crack = [r for r in s.runs if r.design == "crack"]
    assert [(r.value("speed_rpm"), r.value("load_nm"), r.value("seed")) for r in healthy] == \
        [(sp, ld, seed) for sp in GRID_RPM for ld in GRID_NM for seed in (0, 1, 2)]
    # the ladders' depth 0 is the healthy grid's runs at the ladder point (a grid point)
    assert [(r.value("speed_rpm"), r.value("load_nm"), r.value("crack"), r.value("seed")) for r in crack] == \
        [(sp, ld, d, seed) for sp in LADDER_RPM for ld in LADDER_NM for d in DEPTHS[1:] for seed in (0, 1, 2)]
    assert set(LADDER_RPM) <= set(GRID_RPM) and set(LADDER_NM) <= set(GRID_NM) and DEPTHS[0] == 0.0
    assert {(r.duration_s, r.settle_s, r.diagnosis) for r in s.runs} == {(3.0, SETTLE_S, "none")}


def test_baseline_from_the_study_table_is_byte_identical_to_the_serial_sweep(tmp_path):
    sweep(tmp_path / "sweep", speeds_rpm=(1500.0,), loads_nm=(3.0, 6.0), depths=(0.0, 0.6), duration_s=1.6,
          ladder_rpm=(1500.0,), ladder_nm=(5.0,), seeds=(0, 1), log=lambda s: None)
    f = tmp_path / "small.yaml"
    f.write_text(SMALL.replace("duration_s: 1.6", "duration_s: 9.0"))     # mgs sweep --duration sets it
    study_sweep(tmp_path / "from_study", duration_s=1.6, work=tmp_path / "study", serial=True, study_file=f,
                stream=io.StringIO(), log=lambda s: None)
    for name in (BASELINE_FILE, CALIBRATION_FILE):
        assert (tmp_path / "from_study" / name).read_bytes() == (tmp_path / "sweep" / name).read_bytes(), name
    table = read_table(tmp_path / "study")
    tables_from_study(table, tmp_path / "again", log=lambda s: None)       # mgs study baselines TABLE
    for name in (BASELINE_FILE, CALIBRATION_FILE):
        assert (tmp_path / "again" / name).read_bytes() == (tmp_path / "sweep" / name).read_bytes(), name
    cal = json.loads((tmp_path / "from_study" / CALIBRATION_FILE).read_text())
    assert cal["seeds"] == [0, 1] and cal["duration_s"] == 1.6

    # the table: one row per run and window, sorted, with the run's parameters and summary figures
    rows = table.to_pylist()
    assert [(r["run"], r["window"]) for r in rows] == sorted((r["run"], r["window"]) for r in rows)
    assert {r["run"] for r in rows} == set(range(8))
    for run in range(8):
        mine = [r for r in rows if r["run"] == run]
        assert [r["window"] for r in mine] == list(range(len(mine)))
        assert mine[0]["run.windows"] == len(mine)
        assert mine[0]["run.steady_windows"] == sum(r["steady"] for r in mine)
        assert mine[0]["run.steps"] == 1600
        assert all(r["t_start_s"] >= SETTLE_S - 1e-9 and r["t_end_s"] <= 1.6 + 1e-9 for r in mine)
        assert all(abs(r["op.pinion_speed"] - 1500 * 0.10471975511965977) < 0.02 * 157.08
                   for r in mine if r["steady"])
    assert {(r["design"], r["load_nm"], r["crack"], r["seed"]) for r in rows if r["run"] == 5} == \
        {("crack", 5.0, 0.0, 1)}
    assert table.schema.field("vib.fm4").metadata[b"unit"] == b"1"
    assert table.schema.field("vib.mesh1_energy").metadata[b"unit"].startswith(b"dB")
    assert json.loads(rows[0]["parameters"]) == {}


def test_study_with_a_model_parameter_runs_it(tmp_path):
    """A gearbox parameter of the design reaches the model: the crack's angle at the tooth root
    (its position) changes the cracked tooth's stiffness, and with it the vibration."""
    f = tmp_path / "p.yaml"
    f.write_text(textwrap.dedent("""\
        name: p
        duration_s: 0.8
        settle_s: 0.3
        diagnosis: none
        designs:
          - name: g
            factors:
              speed_rpm: [1500.0]
              crack: [0.5]
              crack_angle: [0.5, 1.2]
        """))
    s = parse_study(f.read_text(), str(f))
    assert [r.parameters() for r in s.runs] == [{"gearbox": {"crack_angle": 0.5}}, {"gearbox": {"crack_angle": 1.2}}]
    store, outcome, table_path = run_study_file(f, tmp_path / "out", serial=True, stream=io.StringIO())
    rows = read_table(table_path).to_pylist()
    assert {json.dumps(json.loads(r["parameters"]), sort_keys=True) for r in rows} == \
        {'{"gearbox": {"crack_angle": 0.5}}', '{"gearbox": {"crack_angle": 1.2}}'}
    assert {r["gearbox.crack_angle"] for r in rows} == {0.5, 1.2}
    a = [r["vib.rms"] for r in rows if r["run"] == 0]
    b = [r["vib.rms"] for r in rows if r["run"] == 1]
    assert len(a) == len(b) >= 1
    assert all(abs(x - y) > 1e-6 * abs(x) for x, y in zip(a, b)), (a, b)
