"""The table's log-speed interpolation and local leave-one-out error; the crack calibration
relative to the healthy reference at the operating point (baseline.RelativeCrackCalibration)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mgs_monitor import BaselineTable
from mgs_monitor.baseline import RelativeCrackCalibration, load_baseline_table


def _table(f, speeds, loads, speed_scale="log", sd=1e-4):
    mean = {"vib.ser_mesh1": [[f(s, l) for l in loads] for s in speeds]}
    std = {"vib.ser_mesh1": [[sd] * len(loads) for _ in speeds]}
    return BaselineTable(speeds, loads, mean, std, speed_scale=speed_scale)


def test_log_speed_table_is_exact_for_a_curve_linear_in_log_speed_and_round_trips(tmp_path):
    speeds, loads = [30.0, 60.0, 120.0, 240.0], [1.0, 5.0, 9.0]
    f = lambda s, l: 0.02 + 0.01 * math.log(s) + 0.001 * l        # linear in log speed and in load
    t = _table(f, speeds, loads)
    for s, l in ((42.0, 2.2), (100.0, 7.7), (200.0, 5.0)):
        ref, note = t.reference(s, l)
        assert ref["vib.ser_mesh1"][0] == pytest.approx(f(s, l), rel=1e-12)
        # nothing curved: no interpolation error on either axis, the spread is the healthy one
        assert ref["vib.ser_mesh1"][1] == pytest.approx(1e-4, rel=1e-9)
        assert "(log)" in note
    # linear-speed interpolation of the same table misses (the curve is concave in speed)
    lin = _table(f, speeds, loads, "linear")
    assert lin.lookup(42.0, 5.0)[0]["vib.ser_mesh1"][0] < f(42.0, 5.0) - 1e-4
    t.save(tmp_path / "t.json")
    back = load_baseline_table(tmp_path / "t.json")
    assert back.speed_scale == "log"
    assert back.lookup(42.0, 2.2) == t.lookup(42.0, 2.2)
    with pytest.raises(ValueError, match="speed_scale"):
        _table(f, speeds, loads, "cubic")
    with pytest.raises(ValueError, match="> 0"):
        _table(lambda s, l: 0.01, [0.0, 60.0], loads)


def test_local_leave_one_out_error_follows_the_curvature_and_still_holds_the_miss():
    # curved only at the high-speed end (a resonance): the spread there holds the real
    # interpolation miss (the local scale, the largest miss at the cell's nodes); at the
    # low-speed end, where the curve is straight, the error scale is the grid's RMS miss
    # (BaselineTable.roughness), not the high end's largest one
    speeds = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0]
    loads = [2.0, 5.0, 8.0]
    f = lambda s, l: 0.01 + (2e-6 * (s - 400.0) ** 2 if s > 400.0 else 0.0)
    t = _table(f, speeds, loads, "linear")
    for s in np.linspace(400.0, 600.0, 21):
        mu, sd = t.reference(float(s), 5.0)[0]["vib.ser_mesh1"]
        assert abs(mu - f(s, 5.0)) <= sd, (s, mu, f(s, 5.0), sd)
    # leave-one-out misses at the interior nodes 200..500: 0, 0, -0.01, -0.02 on every load line
    rms = math.sqrt((0.01 ** 2 + 0.02 ** 2) / 4)
    assert t.roughness()["vib.ser_mesh1"] == pytest.approx((rms, 0.0), rel=1e-9, abs=1e-15)
    lo = t.reference(150.0, 5.0)[0]["vib.ser_mesh1"][1]        # mid-cell: 4 w (1 - w) = 1
    assert lo == pytest.approx(math.hypot(1e-4, rms), rel=1e-9)
    assert t.reference(200.0, 5.0)[0]["vib.ser_mesh1"][1] == pytest.approx(1e-4, rel=1e-9)  # a node
    hi = t.reference(550.0, 5.0)[0]["vib.ser_mesh1"][1]
    assert hi == pytest.approx(math.hypot(1e-4, 0.02), rel=1e-9)   # the local miss at 500 rpm


def test_a_rough_indicator_widens_a_cell_whose_nodes_lie_on_a_line():
    # NB4-like: the indicator jumps between the speed nodes of the low half of the grid and is
    # flat on the high half; a peak between two flat nodes is not seen there, so the high
    # half's mid-cell spread carries the grid's RMS miss, and a node's spread stays healthy
    speeds = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0]
    loads = [2.0, 5.0, 8.0]
    jumps = {100.0: 2.0, 200.0: 4.0, 300.0: 2.0}
    f = lambda s, l: jumps.get(s, 2.5)
    t = _table(f, speeds, loads, "linear")
    rs, rl = t.roughness()["vib.ser_mesh1"]
    # misses: 200 -> +2.0, 300 -> -1.25, 400 -> +0.25, 500 -> 0, on every load line
    assert rs == pytest.approx(math.sqrt((2.0 ** 2 + 1.25 ** 2 + 0.25 ** 2) / 4), rel=1e-9)
    assert rl == 0.0
    mid = t.reference(550.0, 5.0)[0]["vib.ser_mesh1"][1]
    assert mid == pytest.approx(math.hypot(1e-4, rs), rel=1e-9)
    assert t.reference(500.0, 5.0)[0]["vib.ser_mesh1"][1] == pytest.approx(1e-4, rel=1e-9)


def _cal(kind="log_ratio"):
    speeds, loads, depths = [30.0, 150.0], [2.0, 8.0], [0.0, 0.25, 0.5, 0.75]
    # the change grows with depth; twice as much at high speed, 1.5 x at high load
    base = np.array([0.0, 0.1, 0.3, 0.6])
    ch = np.array([[base * 1.0, base * 1.5], [base * 2.0, base * 3.0]])
    return RelativeCrackCalibration("vib.ser_mesh1", kind, speeds, loads, depths, ch), base


def test_relative_calibration_interpolates_the_ladder_curves_and_inverts_them():
    cal, base = _cal()
    mu = 0.02
    # at a ladder point: the change of that point's curve at 0.5 gives 0.5
    assert cal.estimate_at(mu * math.exp(0.3 * 2.0), mu, 150.0, 2.0) == pytest.approx(0.5, abs=1e-12)
    assert cal.estimate_at(mu * math.exp(0.3), mu, 30.0, 2.0) == pytest.approx(0.5, abs=1e-12)
    # the same value means a shallower crack where the response is stronger
    x = mu * math.exp(0.3)
    assert cal.estimate_at(x, mu, 150.0, 8.0) < cal.estimate_at(x, mu, 30.0, 2.0)
    # between the ladder points: the curve is the bilinear (log speed, load) blend
    s = math.sqrt(30.0 * 150.0)              # the middle in log speed
    c = cal.curve(s, 5.0)
    assert c == pytest.approx(base * (1.0 + 1.5 + 2.0 + 3.0) / 4.0, rel=1e-12)
    # clamped: healthy (or quieter) -> 0, beyond the deepest change -> 0.75; outside -> edge curves
    assert cal.estimate_at(mu * 0.9, mu, 60.0, 4.0) == 0.0
    assert cal.estimate_at(mu * 10.0, mu, 60.0, 4.0) == pytest.approx(0.75)
    assert np.array_equal(cal.curve(10.0, 0.0), cal.changes[0, 0])
    assert math.isnan(cal.estimate_at(-1.0, mu, 60.0, 4.0))
    db = RelativeCrackCalibration("vib.sb_db_mesh1", "db", [30.0], [5.0], [0.0, 0.5], [[[0.0, 6.0]]])
    assert db.estimate_at(-37.0, -40.0, 99.0, 1.0) == pytest.approx(0.25, abs=0.02)


def test_relative_calibration_from_ladders_fits_monotone_and_keeps_one_direction():
    speeds, loads, depths = [30.0, 150.0], [2.0, 8.0], [0.0, 0.25, 0.5, 0.75]
    v = np.array([[[1.0, 1.2, 1.5, 2.0]] * 2] * 2)
    sig = np.full((2, 2), 0.05)
    c = RelativeCrackCalibration.from_ladders("x", "log_ratio", speeds, loads, depths, v, sig)
    assert c is not None and c.changes[0, 0] == pytest.approx(np.log(v[0, 0] / v[0, 0, 0]), abs=1e-5)
    bumpy = v.copy()
    bumpy[1, 1] = [1.0, 1.3, 1.25, 2.0]        # not monotone at one ladder point: pooled there
    c = RelativeCrackCalibration.from_ladders("x", "log_ratio", speeds, loads, depths, bumpy, sig)
    pooled = 0.5 * (np.log(1.3) + np.log(1.25))
    assert c.changes[1, 1, 1] == pytest.approx(pooled, abs=1e-5) and c.changes[1, 1, 2] > c.changes[1, 1, 1]
    flip = v.copy()
    flip[0, 1] = [1.0, 0.9, 0.8, 0.7]          # the other direction at one point: not calibrated
    assert RelativeCrackCalibration.from_ladders("x", "log_ratio", speeds, loads, depths, flip, sig) is None
    # within 3 healthy spreads at every point: not calibrated; at one point only: no estimate there
    assert RelativeCrackCalibration.from_ladders("x", "log_ratio", speeds, loads, depths, v,
                                                 np.full((2, 2), 0.3)) is None
    noisy = sig.copy()
    noisy[0, 0] = 0.3
    c = RelativeCrackCalibration.from_ladders("x", "log_ratio", speeds, loads, depths, v, noisy)
    assert not c.informative(30.0, 2.0) and c.informative(150.0, 8.0)
    assert math.isnan(c.estimate_at(1.5, 1.0, 30.0, 2.0))
    assert c.estimate_at(1.5, 1.0, 150.0, 8.0) == pytest.approx(0.5, abs=1e-4)
    with pytest.raises(ValueError, match="monotone"):
        RelativeCrackCalibration("x", "db", [30.0], [5.0], [0.0, 0.5, 0.75], [[[0.0, 1.0, 0.5]]])
    with pytest.raises(ValueError, match="kind"):
        RelativeCrackCalibration("x", "ratio", [30.0], [5.0], [0.0, 0.5], [[[0.0, 1.0]]])


def test_joint_estimate_uses_every_informative_indicator_for_what_it_tells():
    from mgs_monitor.baseline import estimate_relative
    speeds, loads, depths = [30.0, 150.0], [2.0, 8.0], [0.0, 0.25, 0.5, 0.75]
    sig = np.full((2, 2), 0.05)
    # "a": rises from 0 on; "b": flat to 25 % (the residual-kurtosis kind), steep after
    a = RelativeCrackCalibration("a", "log_ratio", speeds, loads, depths,
                                 np.broadcast_to([0.0, 0.2, 0.4, 0.6], (2, 2, 4)), sig)
    b = RelativeCrackCalibration("b", "log_ratio", speeds, loads, depths,
                                 np.broadcast_to([0.0, 1e-4, 0.5, 1.5], (2, 2, 4)), sig)
    ref = {"a": (1.0, 0.05), "b": (1.0, 0.05)}
    from scipy.interpolate import PchipInterpolator
    fa, fb = PchipInterpolator(depths, a.changes[0, 0]), PchipInterpolator(depths, b.changes[0, 0])
    at = lambda da, db_: {"a": math.exp(float(fa(da))), "b": math.exp(float(fb(db_)))}   # noqa: E731
    # a 25 % crack: "a" says 0.25, "b" is flat there and says nothing against it
    assert estimate_relative([a, b], at(0.25, 0.25), ref, 60.0, 4.0) == pytest.approx(0.25, abs=0.02)
    # agreeing indicators: the depth; disagreeing ones: between them
    assert estimate_relative([a, b], at(0.6, 0.6), ref, 60.0, 4.0) == pytest.approx(0.6, abs=0.01)
    e = estimate_relative([a, b], at(0.4, 0.6), ref, 60.0, 4.0)
    assert 0.4 - 1e-9 <= e <= 0.6 + 1e-9
    # no reference (outside the table) or no informative indicator: no estimate
    assert estimate_relative([a, b], at(0.5, 0.5), None, 60.0, 4.0) is None
    quiet = RelativeCrackCalibration("a", "log_ratio", speeds, loads, depths,
                                     np.broadcast_to([0.0, 0.01, 0.02, 0.03], (2, 2, 4)), sig)
    assert estimate_relative([quiet], at(0.5, 0.5), ref, 60.0, 4.0) is None
