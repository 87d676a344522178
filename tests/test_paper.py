"""`mgs paper` (mgs_twin/paper): the paper's study reproduced, its claims and figures (issue 15 item 4),
and the detectability table the diagnosis reads (item 5)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mgs_twin.cli import main
from mgs_twin.paper.cases import line_amplitude
from mgs_twin.paper.claims import VERDICTS
from mgs_twin.paper.detectability_map import threshold_crack
from mgs_twin.paper.detectability_table import smallest_crack

PNGS = ("fig08_tvms.png", "fig13_gear_centre_yp.png", "fig14_dte.png", "fig15_motor_speed.png",
        "fig16_motor_torque.png", "fig17_motor_current.png", "pi_vs_smc_speed.png")
CLAIMS = ("tvms", "primary_lines", "fr_pronounced", "vibration_intensified", "mesh_sidebands",
          "mean_and_amplitude", "dte_impacts", "more_fault_lines", "speed_fluctuation", "torque_mirrors_speed",
          "current_amplitude", "current_sidebands", "smc_vs_pi")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    from mgs_twin.paper.study import run_paper
    out = tmp_path_factory.mktemp("paper")
    return out, run_paper(out, quick=True, log=lambda s: None)


@pytest.mark.slow
def test_quick_paper_run_gives_every_claim_a_verdict_and_writes_every_figure(quick):
    out, res = quick
    assert [c.key for c in res.claims] == list(CLAIMS)
    page = (out / "README.md").read_text()
    for i, c in enumerate(res.claims, 1):
        assert c.verdict in VERDICTS, c
        assert c.measured and c.rule and c.quote
        assert f"| {i} | {c.figure} |" in page and f"**{c.verdict}**" in page
    for name in PNGS:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
        assert f"]({name})" in page
    assert [r.name for r in res.variants] == ["paper point", "ideal gears"]
    assert "| paper point |" in page and "| ideal gears |" in page


@pytest.mark.slow
def test_quick_paper_run_physics(quick):
    """What holds whatever the mesh stiffness' details: the TVMS falls with crack depth (Fig. 8),
    the crack's DTE change repeats once per pinion revolution (Fig. 14, ±5 %), and without
    eccentricity and transmission error the healthy f_r line is smaller and the crack raises it
    more than with them (the assumption that decides claim 3)."""
    _, res = quick
    by = {c.key: c for c in res.claims}
    assert by["tvms"].verdict == "AGREES"
    mins = [res.tvms[d]["min"] for d in sorted(res.tvms)]
    assert all(b < a for a, b in zip(mins, mins[1:]))
    assert by["dte_impacts"].verdict in ("AGREES", "PARTLY")
    base, ideal = res.variants
    assert ideal.fr_acc_rel < 0.5 * base.fr_acc_rel
    assert ideal.d_fr_acc > base.d_fr_acc + 10.0
    # every run reached the reference speed within 0.1 %
    for d, n in res.depth.items():
        assert abs(n["speed_err"]) < 1e-3 * res.point.speed_rpm * 2 * math.pi / 60, (d, n["speed_err"])


def test_line_amplitude_measures_a_sinusoid_between_bins():
    fs, f = 10_000.0, 16.93                      # 0.6 s: f is not on an FFT bin
    t = np.arange(6000) / fs
    x = 0.25 * np.sin(2 * np.pi * f * t + 0.3) + 1.5 * np.sin(2 * np.pi * 50.8 * t) + 2.0
    assert line_amplitude(x, fs, f) == pytest.approx(0.25, rel=2e-3)
    assert line_amplitude(x, fs, 50.8) == pytest.approx(1.5, rel=2e-3)


def test_threshold_crack_interpolates_between_depths():
    cracks = (0.1, 0.25, 0.5, 0.75)
    assert threshold_crack(cracks, (0.0, 0.2, 0.8, 1.0)) == pytest.approx(0.25 + 0.25 * 0.3 / 0.6)
    assert threshold_crack(cracks, (0.6, 0.7, 0.8, 1.0)) == 0.1
    assert threshold_crack(cracks, (0.0, 0.0, 0.1, 0.4)) is None


def test_smallest_crack_reads_the_table_and_is_unknown_outside(tmp_path):
    doc = {"grid": {"cracks": [0.1, 0.25, 0.5, 0.75]},
           "cells": [{"speed_rpm": 1000.0, "load_nm": 1.0, "bandwidth": 25.0, "noise_a": 0.01, "current_min_crack": None},
                     {"speed_rpm": 1000.0, "load_nm": 5.0, "bandwidth": 25.0, "noise_a": 0.01, "current_min_crack": 0.6},
                     {"speed_rpm": 1000.0, "load_nm": 10.0, "bandwidth": 25.0, "noise_a": 0.01, "current_min_crack": 0.3}]}
    path = tmp_path / "t.json"
    path.write_text(json.dumps(doc))
    v, words = smallest_crack(1010.0, 7.5, path=path)
    assert v == pytest.approx(0.45) and "0.45" in words
    v, words = smallest_crack(1000.0, 3.0, path=path)
    assert v == math.inf and "none up to 0.75" in words
    for args, what in (((1500.0, 5.0), "1500 rpm"), ((1000.0, 12.0), "12.00 N*m"), ((1000.0, 0.5), "0.50 N*m")):
        v, words = smallest_crack(*args, path=path)
        assert v is None and words.startswith("UNKNOWN") and what in words
    v, words = smallest_crack(1000.0, 5.0, bandwidth=120.0, path=path)
    assert v is None and "120 rad/s" in words
    v, words = smallest_crack(1000.0, 5.0, path=tmp_path / "missing.json")
    assert v is None and "mgs detectability" in words


def test_mgs_paper_refuses_a_too_short_duration(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--duration", "0.5"]) == 2
    assert "--duration 0.5" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_the_summary_states_the_smallest_crack_the_current_could_detect():
    from types import SimpleNamespace
    from mgs_twin.diagnosis.monitoring import current_detectability
    w = lambda rpm, nm: SimpleNamespace(indicators={"op.speed_ref": rpm * 2 * math.pi / 60,  # noqa: E731
                                                    "op.load_torque": nm})
    words = current_detectability(w(1000.4, 5.0))
    assert words.startswith("smallest detectable crack from the current alone at 1000 rpm, 5.00 N*m"), words
    assert current_detectability(w(1250.0, 5.0)).startswith("UNKNOWN")          # between mapped speeds
    assert current_detectability(w(1000.0, 11.0)).startswith("UNKNOWN")
    assert "UNKNOWN (no measured" in current_detectability(SimpleNamespace(indicators={}))


@pytest.mark.slow
def test_quick_detectability_map_writes_page_plot_and_table(tmp_path):
    """The map on its smallest grid (1000 rpm, 5 N*m, 25 rad/s, 0.01 A; cracks 0.25 and 0.75, 1.8 s runs):
    the page, the plot and a table the diagnosis can read; the ideal bound never falls with depth, the
    vibration monitor detects the 75 % crack in every steady window, no healthy window alarms."""
    from mgs_twin.paper.detectability_map import QUICK_GRID, run_map
    table = tmp_path / "table.json"
    doc = run_map(tmp_path, grid=QUICK_GRID, table=table, log=lambda s: None)
    assert (tmp_path / "detectability.png").read_bytes()[:4] == b"\x89PNG"
    page = (tmp_path / "detectability.md").read_text()
    assert "| 1000 | 5 | 25 | 0.01 |" in page and "Grid: motor speed (1000.0,) rpm" in page
    (cell,) = doc["cells"]
    assert cell["windows"] >= 2
    assert cell["ideal_pd"][0] <= cell["ideal_pd"][1]
    assert cell["vibration_rate"][1] == 1.0 and cell["vibration_min_crack"] is not None
    assert cell["false_current"] == 0.0 and cell["false_vibration"] == 0.0
    assert all(0.0 <= r <= 1.0 for r in cell["current_rate"] + cell["vibration_rate"])
    v, words = smallest_crack(1000.0, 5.0, path=table)
    assert words.startswith("smallest detectable crack from the current alone at 1000 rpm, 5.00 N*m")


@pytest.mark.parametrize("verb", ["paper", "detectability"])
def test_out_that_is_a_file_is_refused(tmp_path, capsys, verb):
    f = tmp_path / "notes.txt"
    f.write_text("kept")
    assert main([verb, "--out", str(f), "--quick"]) == 2
    assert f"--out {f}: exists and is not a folder" in capsys.readouterr().err
    assert f.read_text() == "kept"


def test_summary_line_only_for_the_twins_own_gearbox():
    from types import SimpleNamespace
    from mgs_twin.diagnosis.monitoring import summarize
    d = SimpleNamespace(levels={"gear mesh": "OK", "motor current": "OK"}, reasons={}, crack_estimate=None)
    r = SimpleNamespace(diagnosis=d, t_start_ns=0, t_end_ns=240_000_000, valid=True,
                        indicators={"op.speed_ref": 1000 * 2 * math.pi / 60, "op.load_torque": 5.0})
    assert "smallest detectable crack from the current alone at 1000 rpm" in summarize([r])
    assert "smallest detectable crack" not in summarize([r], current_map=False)      # a rig's (live) bag
