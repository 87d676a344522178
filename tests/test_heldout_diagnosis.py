"""The shipped diagnosis (what ``mgs run`` diagnoses) off the grid it was built on.

Operating points of seeded Latin hypercubes (mgs_twin.diagnosis.heldout), none a point of
the shipped table or of its crack ladders, noise seeds from 101 (the baseline study uses
0-2), 4 steady windows after 1 s of start-up, fed from t = 0 as ``mgs run``:

* healthy at 3 points over the whole envelope (300-1500 rpm x 0.5-10 N*m): never ERROR;
* 50 % and 75 % cracks at 3 points where the held-out bench measured a 50 % crack
  detectable (``heldout.DETECT_RPM`` x ``DETECT_NM``: 380-1500 rpm, 4-10 N*m; below
  ~3.5 N*m it is not, docs/design.md "The diagnosis off the grid"): gear mesh WARN or
  ERROR, crack estimate within ``TOLERANCE``;
* healthy across the NB4 peak between the 950 and 1200 rpm nodes at 8.74 N*m (a feature the
  nodes do not show, found on the held-out seed 4242): OK, and a 50 % crack there still seen.

``bench/diagnosis_heldout.py`` measures the rates on 24 points.
"""
from __future__ import annotations

import pytest

from mgs_twin.diagnosis.baselines import GRID_NM, GRID_RPM
from mgs_twin.diagnosis.heldout import ALARM, DETECT_NM, DETECT_RPM, draw_heldout, run_heldout

#: The estimate's tolerance [depth ratio]: one rung of the calibration ladder (0.25). The
#: bench's mean |error| is 0.11 (50 %) and 0.09 (75 %); between the ladder speeds a 75 %
#: crack reads up to 0.23 low (the response peaks near the 600 rpm ladder and is
#: interpolated from it), 0.33 at 9.95 N*m (past the top ladder's 8.75 N*m, clamped).
TOLERANCE = 0.25


def _off_grid(pts):
    for rpm, load in pts:
        assert min(abs(rpm - g) for g in GRID_RPM) > 5.0 or min(abs(load - g) for g in GRID_NM) > 0.05
    return pts


@pytest.fixture(scope="module")
def healthy():
    return run_heldout(_off_grid(draw_heldout(3, seed=7)), (0.0,), windows=4, log=lambda s: None)


@pytest.fixture(scope="module")
def cracked():
    pts = _off_grid(draw_heldout(3, seed=8, rpm=DETECT_RPM, nm=DETECT_NM))
    return run_heldout(pts, (0.5, 0.75), windows=4, log=lambda s: None)


def test_healthy_off_the_grid_is_never_error(healthy):
    assert len(healthy) == 3
    for r in healthy:
        assert len(r.levels) >= 3, (r.rpm, r.load, r.levels)
        assert "ERROR" not in r.levels, (r.rpm, r.load, r.levels)


@pytest.mark.parametrize("depth", [0.5, 0.75])
def test_cracks_off_the_grid_are_detected_and_estimated(cracked, depth):
    runs = [r for r in cracked if r.crack == depth]
    assert len(runs) == 3
    for r in runs:
        assert len(r.levels) >= 3 and r.verdict in ALARM, (r.rpm, r.load, r.levels)
        assert r.estimate is not None and abs(r.estimate - depth) <= TOLERANCE, (r.rpm, r.load, r.estimates)


def test_a_runs_verdict_is_the_level_most_steady_windows_hold_ties_to_the_worse():
    from mgs_twin.diagnosis.monitoring import majority_level
    assert majority_level(["OK", "WARN", "WARN", "OK", "WARN"]) == "WARN"
    assert majority_level(["OK", "ERROR"]) == "ERROR"            # a tie goes to the worse
    assert majority_level(["OK", "OK", "ERROR"]) == "OK"          # one window does not decide
    assert majority_level([]) == "UNKNOWN"


def test_mgs_runs_summary_gives_the_run_verdict_and_the_median_estimate_over_steady_windows():
    """A 50 % crack at a held-out point inside the detectable region (800 rpm, 6.2 N*m), as
    ``mgs run`` prints it: the run's verdict counts every steady window once, is WARN or
    ERROR, and the median estimate is given without the not-significant remark."""
    import re

    from mgs_twin.diagnosis.baselines import monitored_batch_run, operating_scenario
    from mgs_twin.diagnosis.monitoring import default_monitor, steady_windows, summarize
    results = monitored_batch_run(operating_scenario(800.0, 6.2, 0.5, 3.0, seed=131), default_monitor())
    text = summarize(results)
    n = len(steady_windows(results))
    assert f"run verdict over {n} steady windows" in text and n >= 5
    line = next(s for s in text.splitlines() if s.strip().startswith("gear mesh") and "(" in s
                and "σ" not in s)
    level, counts = re.match(r"\s+gear mesh\s+(\w+)\s+\((.*)\)", line).groups()
    assert level in ALARM, text
    assert sum(int(c.split()[1]) for c in counts.split(", ")) == n
    est = re.search(r"crack estimate: ([0-9.]+) of the pinion tooth root \(median over the steady windows\)",
                    text)
    assert est is not None and abs(float(est.group(1)) - 0.5) <= TOLERANCE, text


@pytest.fixture(scope="module")
def across_the_nb4_peak():
    # between the 950 and 1200 rpm nodes at 8.74 N*m the healthy NB4 of the mesh band rises
    # from ~2.4 at the nodes to ~3.9 at 1059 rpm (docs/design.md "A feature between two
    # nodes"): the nodes lie on a line there, so only the grid's roughness says how far the
    # indicator can stray between them. Before BaselineTable.roughness, 1059.3 rpm read
    # W E W E E E (seed 107).
    pts = [(1030.0, 8.74), (1059.3, 8.74), (1090.0, 8.74)]
    return run_heldout(_off_grid(pts), (0.0, 0.5), windows=4, log=lambda s: None)


def test_healthy_across_a_peak_between_two_nodes_is_ok_and_a_crack_there_is_still_seen(across_the_nb4_peak):
    for r in across_the_nb4_peak:
        assert len(r.levels) >= 3, (r.rpm, r.crack, r.levels)
        if r.crack == 0.0:
            assert "ERROR" not in r.levels and r.verdict == "OK", (r.rpm, r.levels)
        else:
            assert r.verdict in ALARM, (r.rpm, r.levels)


@pytest.fixture(scope="module")
def where_mesh_aliases_cross_the_current_lines():
    # 1111 rpm, 7.3 N*m: the 3rd mesh harmonic aliased by the 1 kHz speed loop lies 0.016
    # orders from 3 f_r; 1059.3 rpm, 8.74 N*m: the 2nd 0.21 orders from it (mgs_monitor.mcsa,
    # "Mesh harmonics aliased ..."). Before the aliases were fitted, iq.fr3_db read 25-30 dB
    # above the table and the motor current WARN in 7 of 15 and 6 of 6 steady windows.
    return run_heldout(_off_grid([(1111.0, 7.3), (1059.3, 8.74)]), (0.0,), windows=4, log=lambda s: None)


def test_healthy_where_the_speed_loop_aliases_a_mesh_harmonic_onto_a_current_line_is_ok(
        where_mesh_aliases_cross_the_current_lines):
    from mgs_twin.diagnosis.monitoring import majority_level
    for r in where_mesh_aliases_cross_the_current_lines:
        cur = r.subsystems["motor current"]
        assert len(cur) >= 4, (r.rpm, cur)
        # every steady window, the first too (before the i_q of the noisy phases and the i_q
        # transient test on the per-revolution range, the first read WARN at 1111 rpm)
        assert all(lv == "OK" for lv in cur), (r.rpm, r.load, cur)
        assert majority_level(cur) == "OK" and r.verdict == "OK", (r.rpm, r.load, cur, r.levels)
