"""The condition monitor on the real twin (issue 5, "Must show" on the twin).

Batch runs (mgs_twin.diagnosis.baselines.monitored_batch_run: the same models, schedule
and feeding as a ROS run, no ROS) at 1500 rpm, 5 N*m, 2 s simulated (~1 s
wall each), diagnosed against the shipped baseline (ros2_ws/baselines, made
by ``mgs sweep --duration 3``), with the default sensor model
(monitoring.SensorNoise: 0.02 m/s² on the vibration channel, 0.01 A on each
phase current, seeded with the scenario seed).  The start-up ramp ends at
~0.8 s; its windows are transients (UNKNOWN), the rest are compared.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from mgs_monitor.monitor import ConditionMonitor, MonitorParams
from mgs_twin.diagnosis.baselines import load_shipped, monitored_batch_run, operating_scenario
from mgs_twin.diagnosis.detectability import current_signature
from mgs_twin.diagnosis.monitoring import DEFAULT_NOISE, default_monitor
from mgs_twin.scenario import load_scenario

DEPTHS = (0.0, 0.25, 0.5, 0.75)
ALARM = ("WARN", "ERROR")

#: Indicators whose steady-window mean rises strictly at every step 0 -> 25 -> 50 -> 75 %
#: (measured, seed 0): the mesh-sideband family, on the pinion and on the gear angle.
RISING = ("vib.ser_mesh1", "vib.ser_mesh2", "vib.ser_mesh3", "vib.sb_db_mesh2",
          "vib.sb_db_mesh3", "gear.ser_mesh1", "gear.ser_mesh3", "gear.sb_db_mesh1", "gear.sb_db_mesh3")
#: Rise from 25 % on but not between 0 and 25 % (the 25 % crack's change is below a
#: window's scatter): the TSA-difference kurtosis family, dominated by the one cracked tooth,
#: and (since issue 15's stiffer rack-generated tooth root) vib.sb_db_mesh1: -44.308 dB
#: healthy, -44.311 dB at 25 %, -40.15 at 50 %.
RISING_FROM_25 = ("vib.fm4", "vib.m6a", "vib.m8a", "vib.sb_db_mesh1")
#: Do not rise with depth: broadband energy and the mesh line itself (the crack moves
#: energy into the sidebands), and every motor-current indicator (see the current test).
FLAT = ("vib.rms", "vib.tsa_rms", "vib.mesh2_energy", "cur.sb_lower1_db", "iq.fr_db")


def _steady(results):
    return [r for r in results if r.valid and not any(
        v.startswith("transient") for v in r.diagnosis.reasons.values())]


@pytest.fixture(scope="module")
def depth_runs():
    """depth -> results of a 2 s run at 1500 rpm, 5 N*m (shipped baseline, seed 0)."""
    return {d: monitored_batch_run(operating_scenario(1500, 5.0, d, 2.0, 0), default_monitor())
            for d in DEPTHS}


def test_sideband_indicators_rise_monotonically_with_crack_depth(depth_runs):
    means = {}
    for d, res in depth_runs.items():
        st = _steady(res)
        assert len(st) >= 6, f"depth {d}: only {len(st)} steady windows"
        means[d] = {k: float(np.mean([r.indicators[k] for r in st])) for k in st[0].indicators}
    for k in RISING:
        m = [means[d][k] for d in DEPTHS]
        assert np.all(np.diff(m) > 0), f"{k} not rising with depth: {m}"
    for k in RISING_FROM_25:
        m = [means[d][k] for d in DEPTHS]
        assert m[1] < m[2] < m[3] and m[3] > 2 * m[0], f"{k}: {m}"
    for k in FLAT:
        m = np.array([means[d][k] for d in DEPTHS])
        # within 1 % (linear units) or 0.5 dB from healthy to 75 %
        tol = 0.5 if k.endswith("_db") else 0.01 * abs(m[0])
        assert np.all(np.abs(m - m[0]) < tol), f"{k} changes with depth: {m}"
    # the crack estimate (median over the calibrated indicators) tracks the depth within 0.1
    for d in DEPTHS:
        est = [r.diagnosis.crack_estimate for r in _steady(depth_runs[d])]
        assert abs(float(np.median(est)) - d) < 0.1, f"depth {d}: estimates {est}"


def test_startup_ramp_is_a_transient_not_an_alarm(depth_runs):
    res = depth_runs[0.0]
    early = [r for r in res if r.t_end_ns < 0.8e9]
    assert early, "no window during the start-up ramp"
    for r in early:
        assert set(r.diagnosis.levels.values()) == {"UNKNOWN"}
        assert any(v.startswith("transient: speed changed") for v in r.diagnosis.reasons.values())
        assert r.diagnosis.crack_estimate is None
    # after the ramp the speed loop is still settling: those windows are transients by i_q
    transient = [r for r in res if any(v.startswith("transient") for v in r.diagnosis.reasons.values())]
    assert res[-1].counters["windows_transient"] == len(transient)
    assert all(r in transient for r in early)
    for r in transient[len(early):]:
        assert r.diagnosis.reasons["motor current"].startswith("transient: i_q changed")
    # the steady windows are in the table's range: no "outside the table's range" claim
    for r in _steady(res):
        assert "outside" not in r.diagnosis.reasons["gear mesh"]


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_healthy_runs_with_other_noise_seeds_raise_no_warn(seed):
    # seeds not used by the sweep (0, 1, 2); sensor noise and encoder noise (1e-4 rad std,
    # about a 14-bit encoder's quantisation, 2π/2^14/sqrt(12)) both drawn from the seed
    res = monitored_batch_run(operating_scenario(1500, 5.0, 0.0, 2.0, seed), default_monitor(),
                              encoder_noise=1e-4)
    st = _steady(res)
    assert len(st) >= 6
    for r in res:
        bad = {s: r.diagnosis.reasons[s] for s, lv in r.diagnosis.levels.items() if lv in ALARM}
        assert not bad, f"seed {seed}, window ending {r.t_end_ns * 1e-9:.3f} s: {bad}"
    for r in st:
        assert set(r.diagnosis.levels.values()) == {"OK"}


def test_half_depth_crack_alarms_from_vibration_within_two_seconds(depth_runs):
    res = depth_runs[0.5]
    first = next((r for r in res if r.diagnosis.levels["gear mesh"] in ALARM), None)
    assert first is not None and first.t_end_ns <= 2.0e9
    assert first.t_end_ns <= 1.0e9          # the first steady window after the ramp
    assert "vib." in first.diagnosis.reasons["gear mesh"]
    assert 0.4 <= first.diagnosis.crack_estimate <= 0.6


def _current_only_monitor():
    table, cals = load_shipped()
    return ConditionMonitor(MonitorParams(require_vibration=False), baseline=table,
                            calibrations=[c for c in cals if c.indicator.startswith(("cur.", "iq."))])


def test_current_only_monitor_evaluates_the_motor_current():
    # the current-only path works: no vibration fed, motor current diagnosed OK on a healthy run
    res = monitored_batch_run(operating_scenario(1500, 5.0, 0.0, 2.0, 0), _current_only_monitor(),
                              vibration=False)
    st = _steady(res)
    assert len(st) >= 6
    for r in st:
        assert r.diagnosis.levels["motor current"] == "OK"
        assert r.diagnosis.levels["gear mesh"] == "UNKNOWN"
        assert not any(k.startswith(("vib.", "gear.")) for k in r.indicators)


def test_the_current_carries_too_little_of_the_half_crack_for_any_detector():
    """Why the next test fails (issue 5's current-only target), as a bound on every detector.

    mgs_twin.diagnosis.detectability: the noise-free signature of the 50 % crack in the
    phase currents over the steady part of the first 2 s ([0.8, 2] s, after
    the start-up ramp; 1500 rpm, 5 N*m), against the default current sensor
    (monitoring.SensorNoise: 0.01 A white noise per phase).  Even the ideal
    detector, which knows the healthy and the cracked waveform sample by
    sample (the matched filter), reaches only d' ≈ 3.9, P_D ≈ 0.8 at
    P_FA = 1e-3; the monitor's indicators, which know neither, are far below.
    Measured: rms 2.06e-4 A per phase (-88 dB re the 4.9 A phase amplitude;
    1.63e-4 A and d' 3.1 before issue 15's rack-generated root and 30° crack).
    """
    sig = current_signature(operating_scenario(1500, 5.0, 0.0, 2.0, 0), 0.5, t0_s=0.8, t1_s=2.0)
    sigma = DEFAULT_NOISE.current_std
    assert sig.rms == pytest.approx(2.06e-4, rel=0.15)
    assert sig.deflection(sigma) == pytest.approx(3.91, rel=0.15)
    assert sig.detection_probability(sigma, 1e-3) < 0.9
    # the sensor noise at which the ideal detector would meet P_D = 0.9 at P_FA = 1e-3: ~9 mA
    assert 0.005 < sig.largest_noise(1e-3, 0.9) < sigma


@pytest.mark.xfail(strict=True, reason=(
    "issue 5's current-only target is beyond this twin's physics: the 50 % crack's signature in the "
    "phase currents is 2.1e-4 A rms over the steady part of the first 2 s, and against the 0.01 A "
    "sensor even the ideal (matched-filter) detector reaches only P_D 0.8 at P_FA 1e-3 (the test "
    "above); the monitor's line indicators change by < 4e-5 A"))
def test_half_depth_crack_alarms_from_current_alone_within_two_seconds():
    res = monitored_batch_run(operating_scenario(1500, 5.0, 0.5, 2.0, 0), _current_only_monitor(),
                              vibration=False)
    assert any(r.diagnosis.levels["motor current"] in ALARM and r.t_end_ns <= 2.0e9 for r in res)


def test_crack_growth_changes_the_diagnosis_within_two_windows():
    sc = load_scenario("crack_growth")       # healthy, 50 % crack from 1.5 s, 3 s
    t_crack = 1.5e9
    res = monitored_batch_run(sc, default_monitor())
    before = [r for r in _steady(res) if r.t_end_ns <= t_crack]
    after = [r for r in res if r.t_end_ns > t_crack]
    assert len(before) >= 3 and len(after) >= 4
    for r in before:
        assert r.diagnosis.levels["gear mesh"] == "OK", r.diagnosis.reasons["gear mesh"]
    assert any(r.diagnosis.levels["gear mesh"] in ALARM for r in after[:2]), \
        [(r.t_end_ns * 1e-9, r.diagnosis.levels["gear mesh"]) for r in after[:3]]
    # and it stays: every window fully after the change alarms
    for r in after:
        if r.t_start_ns >= t_crack:
            assert r.diagnosis.levels["gear mesh"] in ALARM
    assert math.isclose(np.median([r.diagnosis.crack_estimate for r in after[2:]]), 0.5, abs_tol=0.1)


@pytest.mark.ros
def test_monitor_node_publishes_once_per_window_and_matches_the_offline_bag(domain_id, tmp_path,
                                                                            monkeypatch):
    """run_twin (1 s simulated, 50 % crack) over ROS: monitor/indicators and /diagnostics
    once per window, stamped with the window end; the bag's offline diagnosis is identical.

    The listener subscribes in the twin's own rclpy context (on the monitor node, through
    DDS): a listener in a second context of this process was discovered in only some of
    the runs before the 2 s run ended (Fast DDS, one process, two participants).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from mgs_interfaces.msg import ConditionIndicators

    from mgs_twin.diagnosis import monitor_node
    from mgs_twin.api import diagnose_bag, run_twin

    got = {"ind": [], "diag": []}

    class ListenedMonitorNode(monitor_node.MonitorNode):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            self.create_subscription(ConditionIndicators, "monitor/indicators",
                                     lambda m: got["ind"].append(m), monitor_node.MONITOR_QOS)
            self.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got["diag"].append(m),
                                     monitor_node.DIAGNOSTICS_QOS)

    monkeypatch.setattr(monitor_node, "MonitorNode", ListenedMonitorNode)
    sc = load_scenario("cracked").with_overrides(duration_s=1.0)
    rep = run_twin(sc, bag_dir=tmp_path / "bag", domain_id=domain_id, log=lambda s: None, timeout_s=60)
    assert rep.ok, rep.message
    n = len(rep.windows)
    assert n >= 3
    assert len(got["ind"]) == n
    # /diagnostics at ~1 Hz of simulated time (the windows that close a period; monitor_node)
    # each status: the period's most severe window (a WARN/ERROR between two reports is not lost)
    pacer = monitor_node.DiagnosticsPacer()
    reported = [(r, due) for r in rep.windows if (due := pacer.add(r)) is not None]
    reported += [f for f in [pacer.flush()] if f is not None]          # at the end of the run
    assert len(got["diag"]) == len(reported) >= 1
    for (r, due), md in zip(reported, got["diag"]):
        assert md.header.stamp.sec * 10**9 + md.header.stamp.nanosec == r.t_end_ns
        assert sorted(s.name for s in md.status) == sorted(f"monitor: {k}" for k in r.diagnosis.levels)
        for st in md.status:
            lvl = due[st.name.split(": ", 1)[1]].diagnosis.levels[st.name.split(": ", 1)[1]]
            assert st.level == monitor_node.DIAGNOSTIC_LEVELS[lvl]
    for r, mi in zip(rep.windows, got["ind"]):
        t_end = mi.header.stamp.sec * 10**9 + mi.header.stamp.nanosec
        assert t_end == r.t_end_ns
        assert dict(zip(mi.names, mi.values)) == pytest.approx(r.indicators, rel=0, abs=0, nan_ok=True)
    # the ramp windows are transients (STALE), the last, steady one is a gear-mesh ERROR
    assert rep.windows[0].diagnosis.levels["gear mesh"] == "UNKNOWN"
    assert rep.windows[-1].diagnosis.levels["gear mesh"] == "ERROR"
    last = {s.name: s for s in got["diag"][-1].status}
    assert last["monitor: gear mesh"].level == monitor_node.DiagnosticStatus.ERROR

    report = diagnose_bag(tmp_path / "bag", out_dir=tmp_path / "report", figures=False, log=lambda s: None)
    offline = report["windows"]
    assert len(offline) == n
    for r, o in zip(rep.windows, offline):
        assert o["t_end_s"] == r.t_end_ns * 1e-9
        assert o["indicators"] == r.indicators            # exact, every indicator
        # the offline diagnosis of a twin bag scores against the twin's own prediction at the
        # measured operating point (mgs_twin.diagnosis.twin_bag), the node against the shipped
        # table at the scenario's grid point: the same verdicts (but the first steady window after
        # the start-up transient, which the offline path leaves undiagnosed as "settling"), the
        # severity from the local ladder
        if o["reasons"]["gear mesh"].startswith("settling"):
            continue
        assert o["levels"]["gear mesh"] == r.diagnosis.levels["gear mesh"]
        if o["levels"]["gear mesh"] == "ERROR":
            assert abs(o["crack_estimate"] - 0.5) <= 0.15 and o["crack_interval"][0] <= 0.5 <= o["crack_interval"][1]
