"""The streaming monitor: chunking invariance, known content, bad input."""
import math

import numpy as np
import pytest

from mgs_monitor import ConditionMonitor, MonitorParams
from mgs_monitor.synthetic import GearSignal, feed, frames, generate


@pytest.fixture(scope="module")
def am_data():
    # 25 Hz pinion, mesh 1375 Hz with AM index 0.2 at f_r, current AM 1 % at f_r, light noise
    return generate(GearSignal(am_index=0.2, noise_std=0.02, current_am_index=0.01, seed=4), 1.4)


def run(data, frame_ns=1_000_000, params=None, **kw):
    mon = ConditionMonitor(params or MonitorParams(), **kw)
    return mon, feed(mon, data, frame_ns)


def test_indicators_do_not_depend_on_chunking(am_data):
    # the same signal in 1 ms and 7 ms frames: bitwise-identical indicators (exact ==),
    # since samples land on the same absolute index grid and windows on the same angles
    _, r1 = run(am_data, 1_000_000)
    _, r7 = run(am_data, 7_000_000)
    assert len(r1) == len(r7) >= 7
    for a, b in zip(r1, r7):
        assert (a.t_start_ns, a.t_end_ns) == (b.t_start_ns, b.t_end_ns)
        assert a.indicators == b.indicators


def test_windows_are_whole_revolutions_with_known_content(am_data):
    mon, res = run(am_data)
    w = res[1]
    # 4 revolutions at 25 rev/s = 160 ms; boundary times exact to 1 ns rounding
    assert w.t_end_ns - w.t_start_ns == pytest.approx(160e6, abs=2)
    assert w.indicators["op.fr_hz"] == pytest.approx(25.0, rel=1e-9)
    # AM index 0.2 -> SER = 0.2; noise 0.02 adds ~6·0.02·√(2/N)/1 ≈ 1e-3 in sideband
    # amplitude; the angle resampling (cubic spline, 0.069 cycles/sample) < 1e-3 -> tol 0.01
    assert w.indicators["vib.ser_mesh1"] == pytest.approx(0.2, abs=0.01)
    assert w.indicators["vib.sb_db_mesh1"] == pytest.approx(10 * math.log10(0.02), abs=0.3)
    # mesh line energy A²/2 = 0.5 (m/s^2)^2 reported as a level: 10 log10(0.5) = -3.01 dB
    assert w.indicators["vib.mesh1_energy"] == pytest.approx(10 * math.log10(0.5), abs=0.05)
    # current: 1 % AM -> sidebands at f_e ± f_r of 0.5 % -> -46.02 dB; i_q line -40 dB
    assert w.indicators["cur.sb_lower1_db"] == pytest.approx(20 * math.log10(0.005), abs=0.01)
    assert w.indicators["cur.sb_upper1_db"] == pytest.approx(20 * math.log10(0.005), abs=0.01)
    assert w.indicators["iq.fr_db"] == pytest.approx(-40.0, abs=0.01)
    assert w.units["cur.sb_lower1_db"] == "dB" and w.units["vib.rms"] == "m/s^2"
    assert w.valid and w.counters["windows_evaluated"] == 2


def test_pure_mesh_tone_fm0_and_kurtosis_through_the_monitor():
    # one mesh tone, no noise: FM0 = 2, kurtosis of the raw window = 1.5 (whole mesh
    # periods: 220 per window), crest √2; resampling error < 1e-3 relative
    data = generate(GearSignal(mesh_amps=(1.0,), seed=2), 0.8)
    _, res = run(data, params=MonitorParams(harmonics=1))
    ind = res[0].indicators
    assert ind["vib.fm0"] == pytest.approx(2.0, rel=2e-3)
    assert ind["vib.kurtosis"] == pytest.approx(1.5, rel=2e-3)
    assert ind["vib.crest"] == pytest.approx(math.sqrt(2), rel=2e-3)
    assert ind["vib.rms"] == pytest.approx(1 / math.sqrt(2), rel=1e-3)


def test_periodic_impulse_raises_fm4_na4_and_fr_energy():
    healthy = generate(GearSignal(noise_std=0.05, seed=5), 1.4)
    cracked = generate(GearSignal(noise_std=0.05, impulse_amp=1.0, seed=5), 1.4)
    _, rh = run(healthy)
    _, rc = run(cracked)
    h, c = rh[-1].indicators, rc[-1].indicators
    assert h["vib.fm4"] == pytest.approx(3.0, abs=0.3)   # Gaussian difference signal: FM4 ≈ 3
    assert c["vib.fm4"] > 2 * h["vib.fm4"]
    assert c["vib.na4"] > 2 * h["vib.na4"]
    # the decaying 3 kHz burst once per revolution puts ~80x the healthy order-1 energy in
    assert c["vib.fr_energy"] > 20 * h["vib.fr_energy"]


def collect(steps, **kw):
    mon = ConditionMonitor(MonitorParams(), **kw)
    return mon, feed(mon, steps)


def test_duplicated_frames_are_counted_and_change_nothing(am_data):
    steps = frames(am_data)
    _, clean = collect(steps)
    dup = [s + [c for c in s if c[0] != "shaft"] if i % 10 == 3 else s for i, s in enumerate(steps)]
    dup[50] = dup[50] + dup[49]                        # late copy of the previous step (shaft too)
    mon, res = collect(dup)
    assert [r.indicators for r in res] == [r.indicators for r in clean]
    c = mon.counters
    assert c["vib_duplicate_frames"] >= 140 and c["cur_duplicate_frames"] >= 140
    assert c["shaft_out_of_order"] == 1


def test_gap_nan_and_out_of_order_windows_are_flagged_not_averaged(am_data):
    steps = frames(am_data)
    _, clean = collect(steps)
    bad = [list(s) for s in steps]
    bad[200] = [c for c in bad[200] if c[0] != "vib"]                      # vibration gap
    k = next(i for i, c in enumerate(bad[500]) if c[0] == "cur")
    cur = bad[500][k]
    bad[500][k] = cur[:3] + (np.where(np.arange(cur[3].size) == 4, np.nan, cur[3]),) + cur[4:]
    bad[800], bad[801] = bad[801], bad[800]                                # out of order
    mon, res = collect(bad)
    assert len(res) == len(clean)
    c = mon.counters
    assert c["vib_gaps"] >= 2 and c["vib_gap_samples"] >= 20
    assert c["cur_nan_samples"] == 1
    assert c["vib_out_of_order_frames"] == 1 and c["cur_out_of_order_frames"] == 1
    assert c["shaft_out_of_order"] == 1
    flagged = [r for r in res if "not evaluated" in r.diagnosis.reasons.get("data", "")]
    # the windows holding t = 0.2 s (vibration gap), 0.5 s (NaN current) and 0.8 s (both
    # streams out of order -> a hole in each) are flagged; the last has nothing left: invalid
    assert len(flagged) == 3
    assert c["windows_flagged"] == 2 and c["windows_invalid"] == 1
    vib_evaluated = 0
    for r, rc in zip(res, clean):
        if r in flagged:
            missing = set(rc.indicators) - set(r.indicators)
            assert missing
            for k, v in r.indicators.items():          # what was evaluated is exact
                if not k.startswith("op.") and k != "vib.na4":
                    assert v == rc.indicators[k]
        else:
            # identical, except NA4 whose running baseline skipped the bad windows
            assert {k: v for k, v in r.indicators.items() if k != "vib.na4"} == \
                {k: v for k, v in rc.indicators.items() if k != "vib.na4"}
        vib_evaluated += "vib.rms" in r.indicators
    assert mon._na4.count == vib_evaluated == len(res) - 2


def test_rate_change_and_short_input_are_counted_never_crash(am_data):
    steps = frames(am_data)
    mon = ConditionMonitor(MonitorParams())
    res = feed(mon, steps[:600])
    # the vibration changes its sample rate at 0.6 s (a rig reconfigured): 40 kHz
    t0 = 600_000_000
    for i in range(100):
        mon.push_shaft(t0 + i * 1_000_000, *steps[600 + i][0][2:])
        mon.push_vibration(t0 + i * 1_000_000, 40000.0, ["bearing1_y_acc"], np.zeros((1, 40)))
        res += mon.poll()
    res += mon.flush()
    c = mon.counters
    assert c["vib_rate_changes"] == 1 and c["vib_resets"] == 1
    # the window spanning the change lost its vibration (and the current, which stopped)
    assert c["windows_invalid"] == 1 and c["windows_flagged"] == 0
    assert not res[-1].valid and res[-1].indicators == {}
    assert set(res[-1].diagnosis.levels.values()) == {"UNKNOWN"}
    assert "vibration data missing" in res[-1].diagnosis.reasons["data"]
    # a run shorter than one revolution (30 ms at 25 rev/s) yields no window, only a count
    short = ConditionMonitor(MonitorParams())
    assert feed(short, steps[:30]) == [] and short.flush() == []
    assert short.counters["windows_shorter_than_one_rev"] == 1


def test_missing_channel_and_nan_shaft_are_counted(am_data):
    mon = ConditionMonitor(MonitorParams())
    mon.push_vibration(0, 20000.0, ["other"], np.zeros((1, 20)))
    mon.push_shaft(0, float("nan"), 1.0, 0.0, 1.0)
    mon.push_current(0, 10000.0, np.zeros(10), np.zeros(10), np.zeros(9), np.zeros(10))
    assert mon.counters["vib_channel_missing"] == 1
    assert mon.counters["shaft_nan"] == 1
    assert mon.counters["cur_bad_frames"] == 1
    assert mon.poll() == []


def test_params_are_validated():
    with pytest.raises(ValueError, match="revolutions_per_window = 0"):
        MonitorParams(revolutions_per_window=0)
    with pytest.raises(ValueError, match="error_sigma"):
        MonitorParams(warn_sigma=5.0, error_sigma=4.0)
    with pytest.raises(ValueError, match="current_channel"):
        MonitorParams(current_channel="q")
    with pytest.raises(ValueError, match="learn_baseline_windows"):
        ConditionMonitor(MonitorParams(), learn_baseline_windows=-1)


def test_speed_ramp_windows_follow_the_angle():
    # 20 -> 30 rev/s in 1.2 s: windows are still 4 whole revolutions (the resampled AM
    # tone keeps SER = m) and each window's mean rate is the ramp's mean over its span
    sig = GearSignal(pinion_speed=2 * np.pi * 20, pinion_accel=2 * np.pi * 10 / 1.2, am_index=0.2,
                     current_am_index=0.01, seed=6)
    data = generate(sig, 1.2)
    _, res = run(data)
    assert len(res) >= 5
    for r in res:
        t_mid = 0.5 * (r.t_start_ns + r.t_end_ns) * 1e-9
        # mean rate over the window = rate at its middle for a linear ramp (1e-6 relative)
        assert r.indicators["op.fr_hz"] == pytest.approx(20 + 10 * t_mid / 1.2, rel=1e-6)
        # the spline on the accelerating record: sideband and mesh amplitudes within 0.5 %
        assert r.indicators["vib.ser_mesh1"] == pytest.approx(0.2, rel=5e-3)
        assert r.indicators["cur.sb_upper1_db"] == pytest.approx(20 * math.log10(0.005), abs=0.05)


def test_tachometer_pulses_give_the_same_windows_as_shaft_state(am_data):
    # once-per-revolution pulses at θ_p = 0.3 + 2π k (the synthetic key) instead of the state
    steps = frames(am_data)
    _, ref = collect(steps)
    mon = ConditionMonitor(MonitorParams(shaft_max_gap_s=0.1))
    omega = GearSignal().pinion_speed
    pulses = [int(round(2 * np.pi * k / omega * 1e9)) for k in range(36)]   # θ_p = 0.3 + 2πk
    res = []
    for i, step in enumerate(steps):
        for call in step:
            if call[0] != "shaft":
                getattr(mon, {"vib": "push_vibration", "cur": "push_current"}[call[0]])(*call[1:])
        while pulses and pulses[0] < (i + 1) * 1_000_000:
            mon.push_tacho(pulses.pop(0))
        res += mon.poll()
    res += mon.flush()
    assert len(res) >= 5
    # the angle origin differs (first pulse = 0 rad), so windows are shifted by 0.3 rad, but
    # the indicators of a stationary signal agree: SER exactly m = 0.2 within 1 %
    for r in res:
        assert r.indicators["op.fr_hz"] == pytest.approx(25.0, rel=1e-9)
        assert r.indicators["vib.ser_mesh1"] == pytest.approx(ref[1].indicators["vib.ser_mesh1"], rel=0.01)
        assert r.indicators["cur.sb_lower1_db"] == pytest.approx(20 * math.log10(0.005), abs=0.01)
    mon.push_tacho(0)
    assert mon.counters["tacho_out_of_order"] == 1


def test_spectra_kept_on_request(am_data):
    _, res = run(am_data, params=MonitorParams(keep_spectra=True))
    orders, amp = res[1].spectra["vib_order"]
    # the AM lines on the order axis: mesh order 55 amplitude 1, sidebands 54 and 56 at m/2 = 0.1
    i = int(np.argmin(np.abs(orders - 55)))
    assert amp[i] == pytest.approx(1.0, rel=1e-3) and amp[i - 4] == pytest.approx(0.1, rel=0.05)
    f, a = res[1].spectra["vib_hz"]
    assert f[np.argmax(a)] == pytest.approx(1375.0, abs=f[1])
    assert run(am_data)[1][1].spectra is None


def test_window_mean_operating_point_selects_the_baseline_and_a_load_step_is_a_transient(am_data):
    from mgs_monitor import BaselineTable
    # a table whose vib.ser_mesh1 (a fault indicator: the gear-mesh verdict rests on those,
    # diagnosis.role_of) depends on load only: 0.2 at 0 N*m, 0.1 at 10 N*m; the signal's
    # SER is m = 0.2 (test_tachometer_pulses_give_the_same_windows_as_shaft_state)
    t = BaselineTable([100.0, 200.0], [0.0, 10.0], {"vib.ser_mesh1": [[0.2, 0.1], [0.2, 0.1]]},
                      {"vib.ser_mesh1": [[0.005, 0.005], [0.005, 0.005]]})
    mon = ConditionMonitor(MonitorParams(), baseline=t)
    mon.push_operating_point(0, 157.0, 0.0)
    mon.push_operating_point(500_000_000, 157.0, 10.0)
    res = feed(mon, am_data)
    assert len(res) >= 7
    kinds = set()
    for r in res:
        if r.t_end_ns <= 500_000_000 or r.t_start_ns >= 500_000_000:
            before = r.t_end_ns <= 500_000_000
            kinds.add(before)
            assert r.indicators["op.load_torque"] == (0.0 if before else 10.0)
            assert ("0 N*m" if before else "10 N*m") in r.diagnosis.reasons["gear mesh"]
            # 0.2 vs 0.2 ± max(0.005, 5 % of 0.2): OK; vs 0.1 ± 0.005: +20 σ -> ERROR
            assert r.diagnosis.levels["gear mesh"] == ("OK" if before else "ERROR")
        else:
            # the window across the 0 -> 10 N*m step: its time-weighted mean load lies between,
            # and it is a transient, not diagnosed
            f = (500_000_000 - r.t_start_ns) / (r.t_end_ns - r.t_start_ns)
            assert r.indicators["op.load_torque"] == pytest.approx(10.0 * (1 - f), rel=1e-6)
            assert set(r.diagnosis.levels.values()) == {"UNKNOWN"}
            assert r.diagnosis.reasons["gear mesh"].startswith("transient: load changed +")
            assert r.diagnosis.crack_estimate is None
    assert kinds == {True, False}
    assert mon.counters["windows_transient"] == 1


def test_numpy_scalar_rates_and_signal_params_validated():
    mon = ConditionMonitor(MonitorParams())
    mon.push_vibration(np.int64(0), np.float32(20000.0), ("bearing1_y_acc",), np.zeros((1, 20)))
    assert mon.counters["vib_frames"] == 1 and mon.counters["vib_bad_frames"] == 0
    mon.push_vibration(1_000_000, "fast", ("bearing1_y_acc",), np.zeros((1, 20)))
    assert mon.counters["vib_bad_frames"] == 1
    with pytest.raises(ValueError, match="am_index = 2"):
        GearSignal(am_index=2.0)


def test_vibration_only_rig_is_not_flagged_every_window(am_data):
    steps = [[c for c in s if c[0] != "cur"] for s in frames(am_data)]
    mon = ConditionMonitor(MonitorParams(require_current=False))
    res = feed(mon, steps)
    assert len(res) >= 7 and all(r.valid for r in res)
    assert mon.counters["windows_flagged"] == 0
    assert {r.diagnosis.levels["motor current"] for r in res} == {"UNKNOWN"}
    assert "no current data" in res[0].diagnosis.reasons["motor current"]
    # with current required (default) the windows wait, then go without it after
    # max_pending_windows: no result is lost
    mon2 = ConditionMonitor(MonitorParams(max_pending_windows=2))
    res2 = feed(mon2, steps) + mon2.flush()
    assert [r.indicators for r in res2] == [r.indicators for r in res]
