"""/diagnostics as diagnostic_updater publishes and diagnostic_aggregator expects
(issue 16 item 5): about 1 Hz, reliable + volatile, status names ``node: task``, the
DiagnosticStatus level constants, hardware_id set, "not evaluated" WARN and never STALE.
"""
from __future__ import annotations

import pytest

from mgs_monitor.diagnosis import Diagnosis
from mgs_monitor.monitor import WindowResult

from mgs_twin.diagnosis import monitor_node
from mgs_twin.diagnosis.monitor_node import DiagnosticsPacer, diagnostics_msg

SUBS = ("gear mesh", "motor current", "shafts")


def _window(t0: float, t1: float, levels: dict, reasons=None) -> WindowResult:
    d = Diagnosis(levels=dict(levels), reasons=dict(reasons or {k: f"{v} at {t1:.1f} s" for k, v in levels.items()}),
                  crack_estimate=None)
    return WindowResult(t_start_ns=int(round(t0 * 1e9)), t_end_ns=int(round(t1 * 1e9)), indicators={"vib.rms": 1.0},
                        units={"vib.rms": "m/s^2"}, diagnosis=d, counters={})


def test_pacer_reports_about_once_a_second_and_keeps_the_worst():
    pacer = DiagnosticsPacer(1.0)
    reports = []
    # windows of 0.3 s for 4.8 s: healthy, one ERROR at 1.2-1.5 s between two reports, not evaluated first
    for k in range(16):
        t0, t1 = 0.3 * k, 0.3 * (k + 1)
        lv = {s: "OK" for s in SUBS}
        if k == 0:
            lv = {s: "UNKNOWN" for s in SUBS}
        if k == 4:
            lv["gear mesh"] = "ERROR"
        due = pacer.add(_window(t0, t1, lv))
        if due is not None:
            reports.append((t1, due))
    ends = [round(t, 1) for t, _ in reports]
    assert ends == [0.3, 1.2, 2.1, 3.0, 4.2]            # the first window, then the first at/after each s
    # ~1 Hz: one period apart, give or take a window
    assert all(1.0 - 0.3 - 1e-9 <= b - a <= 1.0 + 0.3 + 1e-9 for a, b in zip(ends[1:], ends[2:]))
    by_t = dict(reports)
    assert by_t[2.1]["gear mesh"].diagnosis.levels["gear mesh"] == "ERROR"     # not lost between reports
    assert by_t[2.1]["shafts"].t_end_ns == 2_100_000_000                    # the latest of equals
    end = pacer.flush()                                                     # 4.5, 4.8 s not reported yet
    assert end is not None and end[0].t_end_ns == 4_800_000_000 and set(end[1]) == set(SUBS)
    assert pacer.flush() is None
    with pytest.raises(ValueError, match="period"):
        DiagnosticsPacer(0.0)


def test_status_names_levels_hardware_id_and_not_evaluated():
    from diagnostic_msgs.msg import DiagnosticStatus
    r = _window(0.0, 0.4, {"gear mesh": "ERROR", "shafts": "UNKNOWN", "motor current": "OK"},
                {"gear mesh": "vib.sb_db_mesh1 6.1 sigma", "shafts": "start-up transient", "motor current": ""})
    arr = diagnostics_msg(r, node_name="monitor")
    st = {s.name: s for s in arr.status}
    assert set(st) == {"monitor: gear mesh", "monitor: shafts", "monitor: motor current"}
    assert st["monitor: gear mesh"].level == DiagnosticStatus.ERROR == b"\x02"
    assert st["monitor: motor current"].level == DiagnosticStatus.OK
    nev = st["monitor: shafts"]
    assert nev.level == DiagnosticStatus.WARN and nev.level != DiagnosticStatus.STALE
    assert nev.message == "not evaluated: start-up transient"
    assert {kv.key: kv.value for kv in nev.values}["evaluated"] == "false"
    assert {kv.key: kv.value for kv in st["monitor: gear mesh"].values}["evaluated"] == "true"
    assert all(s.hardware_id == "mgs_twin" for s in arr.status)
    assert arr.header.stamp.sec == 0 and arr.header.stamp.nanosec == 400_000_000


@pytest.mark.ros
def test_diagnostics_on_the_wire(domain_id, tmp_path, monkeypatch):
    """A 1.6 s cracked run over ROS; a subscriber on /diagnostics (volatile, as the
    aggregator's) checks every array."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from mgs_twin.api import run_twin
    from mgs_twin.scenario import load_scenario

    got, qos = [], []

    class Listened(monitor_node.MonitorNode):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            self.create_subscription(DiagnosticArray, "/diagnostics", got.append, 100)   # reliable, volatile

        def on_stop(self):
            qos.extend(i.qos_profile for i in self.get_publishers_info_by_topic("/diagnostics"))
            super().on_stop()

    monkeypatch.setattr(monitor_node, "MonitorNode", Listened)
    sc = load_scenario("cracked").with_overrides(duration_s=1.6)
    rep = run_twin(sc, bag_dir=tmp_path / "bag", domain_id=domain_id, log=lambda s: None, timeout_s=120)
    assert rep.ok, rep.message
    assert qos and all(q.durability == DurabilityPolicy.VOLATILE and q.reliability == ReliabilityPolicy.RELIABLE
                       for q in qos)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got]
    window = max((r.t_end_ns - r.t_start_ns) * 1e-9 for r in rep.windows)
    # the first window, one per whole second, the rest at the end: ~1 Hz, never per window
    assert 2 <= len(got) <= 3 < len(rep.windows)
    assert stamps == sorted(stamps) and stamps[0] == rep.windows[0].t_end_ns * 1e-9
    assert 1.0 <= stamps[1] < 1.0 + window + 1e-9
    assert stamps[-1] == rep.windows[-1].t_end_ns * 1e-9
    levels = {DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR}
    for m in got:
        assert sorted(s.name for s in m.status) == ["monitor: gear mesh", "monitor: motor current", "monitor: shafts"]
        for s in m.status:
            assert s.hardware_id == "mgs_twin"
            assert s.level in levels                                    # never STALE
            values = {kv.key: kv.value for kv in s.values}
            assert (values["evaluated"] == "false") == s.message.startswith("not evaluated: ")
            if values["evaluated"] == "false":
                assert s.level == DiagnosticStatus.WARN
    first = {s.name: s for s in got[0].status}
    assert rep.windows[0].diagnosis.levels["gear mesh"] == "UNKNOWN"     # the start-up ramp
    assert first["monitor: gear mesh"].message.startswith("not evaluated: ")
    last = {s.name: s for s in got[-1].status}
    assert last["monitor: gear mesh"].level == DiagnosticStatus.ERROR     # the crack, named


@pytest.mark.ros
def test_live_bridge_statuses_follow_the_same_convention(domain_id):
    """``mgs live``'s own statuses (the rig bridge's) are named as the monitor's: ``node: task``
    with the bridge's node name, each with a hardware_id (the rig's), never the old
    ``mgs/realtime``, ``mgs/rig/...``: the rig's diagnosis per subsystem, one per rig signal,
    the rig's clock and the real-time status."""
    import rclpy

    from mgs_twin.live.bridge import BRIDGE_NODE, RigBridgeNode, rig_monitor
    from mgs_twin.rig.config import load_rig_config

    config = load_rig_config()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    try:
        bridge = RigBridgeNode(config, rig_monitor(config), context=ctx)
        published = []
        publish = bridge._publish
        bridge._publish = lambda statuses: (published.extend(statuses), publish(statuses))
        now = bridge.mono0 + 1.0
        bridge._publish([bridge._realtime_status(now), bridge._clock_status()]
                        + [bridge._signal_status(now, s) for s in config.signals])
        bridge._publish_rig_diagnosis(_window(0.0, 0.4, {"gear mesh": "WARN", "shafts": "OK",
                                                          "motor current": "OK"}))
        assert bridge.get_name() == BRIDGE_NODE == "rig_bridge"
        names = [s.name for s in published]
        assert names == (["rig_bridge: realtime", "rig_bridge: rig clock"]
                         + [f"rig_bridge: signal {s}" for s in config.signals]
                         + ["rig_bridge: gear mesh", "rig_bridge: motor current", "rig_bridge: shafts"])
        assert [e[1] for e in bridge.diag_log] == names          # what LiveReport.diagnostics holds
        assert all(s.hardware_id == f"rig:{config.name}" for s in published)
        bridge.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
