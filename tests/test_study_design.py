"""Study files (mgs_twin.study.design): designs expand as documented; bad input is refused before any run."""
from __future__ import annotations

import textwrap

import numpy as np
import pytest

from mgs_twin.cli import main
from mgs_twin.study.design import StudyError, parse_study, unit_sample

HEAD = "name: t\nduration_s: 0.5\nsettle_s: 0.1\ndiagnosis: none\n"


def study(body: str):
    return parse_study(HEAD + textwrap.dedent(body), source="t.yaml")


def test_grid_is_every_combination_first_factor_outermost():
    s = study("""
        designs:
          - name: g
            factors:
              speed_rpm: [500, 1500]
              load_nm: [2, 5, 8]
              seed: [0, 1]
        """)
    assert len(s.runs) == 12
    assert [(r.value("speed_rpm"), r.value("load_nm"), r.value("seed")) for r in s.runs[:3]] == \
        [(500.0, 2.0, 0), (500.0, 2.0, 1), (500.0, 5.0, 0)]
    assert [r.index for r in s.runs] == list(range(12))
    assert len({r.key for r in s.runs}) == 12          # every run its own key


def test_lhs_has_one_point_per_stratum_and_is_seeded():
    body = """
        designs:
          - name: h
            kind: lhs
            n: 10
            seed: 3
            factors:
              speed_rpm: {min: 500, max: 1500}
              load_nm: {min: 1, max: 9}
              controller: [pi, smc]
        """
    a, b = study(body), study(body)
    assert a.design_hash == b.design_hash
    speeds = sorted(r.value("speed_rpm") for r in a.runs)
    # Latin hypercube: exactly one speed in each of the 10 strata of [500, 1500]
    assert [int((s - 500) // 100) for s in speeds] == list(range(10))
    assert {r.value("controller") for r in a.runs} == {"pi", "smc"}
    c = study(body.replace("seed: 3", "seed: 4"))
    assert c.design_hash != a.design_hash
    u = unit_sample("lhs", 50, 3, 0)
    assert u.shape == (50, 3) and np.all((u >= 0) & (u < 1))
    for axis in range(3):
        assert sorted(np.floor(u[:, axis] * 50).astype(int)) == list(range(50))


def test_random_design_and_model_parameters_become_overrides():
    s = study("""
        fixed:
          controller.max_speed: 190.0
        designs:
          - name: r
            kind: random
            n: 4
            seed: 1
            factors:
              gearbox.mesh.half_backlash: {min: 5.0e-5, max: 1.0e-4}
              crack_angle: [0.5, 0.7]
        """)
    assert len(s.runs) == 4
    r = s.runs[0]
    p = r.parameters()
    assert p["controller"] == {"max_speed": 190.0}
    assert 5e-5 <= p["gearbox"]["mesh"]["half_backlash"] <= 1e-4
    assert p["gearbox"]["crack_angle"] in (0.5, 0.7)
    assert "gearbox.crack_angle" in s.columns


@pytest.mark.parametrize("body, words", [
    ("designs:\n  - factors: {speed_rpm: [500, 2500]}\n", ["speed_rpm", "2500", "0-1800"]),
    ("designs:\n  - factors: {gearbox.mesh.no_such_field: [1.0]}\n", ["no_such_field", "unknown field"]),
    ("designs:\n  - factors: {gearbox.mesh.half_backlash: [-1.0]}\n", ["half_backlash", "-1.0"]),
    ("designs:\n  - factors: {monitor.revolutions_per_window: [0]}\n", ["revolutions_per_window", "range"]),
    ("designs:\n  - factors: {rpm: [500]}\n", ["unknown factor", "'rpm'"]),
    ("designs:\n  - factors: {crack: [1.2]}\n", ["crack", "1.2"]),
    ("designs:\n  - factors: {crack_angle: [3.0]}\n", ["crack_angle", "3.0"]),
    ("designs:\n  - factors: {controller: [pid]}\n", ["controller", "pid"]),
    ("designs:\n  - kind: lhs\n    factors: {load_nm: {min: 1, max: 9}}\n", ["needs n"]),
    ("designs:\n  - kind: lhs\n    n: 3\n    factors: {load_nm: {min: 9, max: 1}}\n", ["min", "max"]),
    ("designs:\n  - kind: lhs\n    n: 3\n    factors: {load_nm: {min: 1, max: 12}}\n", ["load_nm", "12"]),
    ("designs:\n  - kind: sobol\n    factors: {load_nm: [1]}\n", ["kind", "sobol"]),
    ("designs: []\n", ["designs"]),
    ("desings: []\n", ["unknown key", "desings"]),
])
def test_bad_study_named_before_anything_runs(body, words):
    with pytest.raises(StudyError) as e:
        study(body)
    for w in words:
        assert w in str(e.value), str(e.value)
    assert "t.yaml" in str(e.value)


def test_cli_refuses_bad_input_with_exit_2_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(HEAD + "designs:\n  - factors: {load_nm: [2, 11]}\n")
    out = tmp_path / "out"
    assert main(["study", str(bad), "--out", str(out), "--serial"]) == 2
    err = capsys.readouterr().err
    assert "load_nm" in err and "11" in err and "Traceback" not in err
    assert not out.exists()
    big = tmp_path / "big.yaml"
    big.write_text(HEAD + "designs:\n  - factors: {load_nm: [1, 2, 3, 4], seed: [0, 1, 2]}\n")
    assert main(["study", str(big), "--out", str(out), "--serial", "--max-runs", "10"]) == 2
    err = capsys.readouterr().err
    assert "12 runs" in err and "--yes" in err
    assert not out.exists()
    from mgs_twin.study.api import check_size
    check_size(parse_study(big.read_text(), str(big)), max_runs=10, yes=True)     # --yes lets it run
    assert main(["study", str(tmp_path / "missing.yaml"), "--serial"]) == 2
    assert "missing.yaml" in capsys.readouterr().err


def test_unreachable_scheduler_is_refused_within_the_timeout(tmp_path, capsys):
    import socket
    import time
    f = tmp_path / "s.yaml"
    f.write_text(HEAD + "designs:\n  - factors: {load_nm: [2]}\n")
    with socket.socket() as s:          # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    t0 = time.monotonic()
    rc = main(["study", str(f), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}",
               "--connect-timeout", "2"])
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 2, err
    assert f"127.0.0.1:{port}" in err and "cannot reach" in err and "nothing was run" in err
    assert took < 15, took
    assert not out.exists()


def test_every_row_has_the_full_operating_point_and_shipped_studies_are_valid():
    from pathlib import Path
    from mgs_twin.study.design import load_study
    s = study("designs:\n  - factors: {load_nm: [2, 3]}\n")
    assert s.columns[:5] == ("speed_rpm", "load_nm", "crack", "controller", "seed")
    assert dict(s.runs[1].values) == {"speed_rpm": 1000.0, "load_nm": 3.0, "crack": 0.0, "controller": "pi",
                                      "seed": 0}
    shipped = sorted((Path(__file__).resolve().parents[1] / "ros2_ws" / "studies").glob("*.yaml"))
    assert {p.stem for p in shipped} >= {"baseline", "crack_over_speed"}
    for p in shipped:
        assert load_study(p).runs


def test_a_failing_run_is_named_kept_apart_and_retried_alone(tmp_path, capsys, monkeypatch):
    """A run that fails (here: the gearbox's divergence guard at 1 um lateral travel) is named
    with its parameters, its error kept; the runs that finished are kept and not run again."""
    f = tmp_path / "fail.yaml"
    f.write_text("name: fail\nduration_s: 0.3\ndiagnosis: none\ndesigns:\n  - factors:\n"
                 "      gearbox.integrator.max_lateral: [0.01, 1.0e-6]\n")
    log = tmp_path / "runs.log"
    monkeypatch.setenv("MGS_STUDY_RUN_LOG", str(log))
    out = tmp_path / "out"
    assert main(["study", str(f), "--out", str(out), "--serial"]) == 1
    err = capsys.readouterr().err
    assert "run 1 (" in err and "max_lateral=1e-06" in err and "diverged" in err and "Traceback" not in err
    assert len(list((out / "parts").iterdir())) == 1 and not (out / "table.parquet").exists()
    assert "diverged" in next((out / "errors").iterdir()).read_text()
    assert main(["study", str(f), "--out", str(out), "--serial"]) == 1
    assert [line.split()[1] for line in log.read_text().splitlines()] == ["0", "1", "1"]
