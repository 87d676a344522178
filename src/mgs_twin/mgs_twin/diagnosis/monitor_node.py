"""The monitor node: condition indicators and /diagnostics from the twin's messages.

A :class:`~mgs_twin.lockstep.protocol.ListenerNode` (the run never outruns it); it
feeds the pure :class:`mgs_monitor.monitor.ConditionMonitor` exactly as the
offline analysis of a bag does (:mod:`mgs_twin.diagnosis.monitoring`) and publishes,
once per analysis window, ``monitor/indicators``
(mgs_interfaces/ConditionIndicators) and ``/diagnostics``
(diagnostic_msgs/DiagnosticArray), stamped with the window's end in
simulated time.  Both publishers are reliable and transient-local with a
depth of 1000 windows (``MONITOR_QOS``): a dashboard or test that joins
late (DDS discovery can take longer than a short run) still receives every
window's result; volatile subscribers are compatible.
"""
from __future__ import annotations

import math
from typing import List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mgs_interfaces.msg import ConditionIndicators
from mgs_monitor.monitor import ConditionMonitor, WindowResult

from mgs_twin.wire.conversions import time_msg
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mgs_twin.lockstep.protocol import DEFAULT_WINDOW_STEPS, ListenerNode
from mgs_twin.diagnosis.monitoring import DEFAULT_NOISE, MONITOR_PORTS, SensorNoise, default_monitor, feed

#: QoS of monitor/indicators and /diagnostics (module docstring).
MONITOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: diagnostic_msgs/DiagnosticStatus levels (OK 0, WARN 1, ERROR 2, STALE 3) by the monitor's names.
LEVEL_NUMBERS = {"OK": 0, "WARN": 1, "ERROR": 2, "UNKNOWN": 3}


def indicators_msg(r: WindowResult) -> ConditionIndicators:
    m = ConditionIndicators()
    m.header.stamp = time_msg(r.t_end_ns)
    m.window_start = time_msg(r.t_start_ns)
    m.pinion_speed = float(r.indicators.get("op.pinion_speed", math.nan))
    m.load_torque = float(r.indicators.get("op.load_torque", math.nan))
    names = sorted(r.indicators)
    m.names = names
    m.values = [float(r.indicators[n]) for n in names]
    m.units = [r.units.get(n, "") for n in names]
    subs = sorted(r.diagnosis.levels)
    m.subsystems = subs
    m.levels = [LEVEL_NUMBERS.get(r.diagnosis.levels[s], 3) for s in subs]
    est = r.diagnosis.crack_estimate
    m.crack_estimate = float("nan") if est is None else float(est)
    return m


def diagnostics_msg(r: WindowResult, hardware_id: str = "mgs_twin") -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.header.stamp = time_msg(r.t_end_ns)
    for sub in sorted(r.diagnosis.levels):
        lvl = r.diagnosis.levels[sub]
        st = DiagnosticStatus(level=bytes([LEVEL_NUMBERS.get(lvl, 3)]), name=f"mgs/{sub}",
                              message=f"{lvl}: {r.diagnosis.reasons.get(sub, '')}",
                              hardware_id=hardware_id)
        st.values = [KeyValue(key="window_start_s", value=f"{r.t_start_ns * 1e-9:.6f}"),
                     KeyValue(key="window_end_s", value=f"{r.t_end_ns * 1e-9:.6f}")]
        if r.diagnosis.crack_estimate is not None:
            st.values.append(KeyValue(key="crack_estimate", value=f"{r.diagnosis.crack_estimate:.3f}"))
        arr.status.append(st)
    return arr


class MonitorNode(ListenerNode):
    takes_values = True      # in the twin's process: the models' values, no decode

    def __init__(self, monitor: Optional[ConditionMonitor] = None, *, namespace: str = "mgs",
                 context=None, window_steps: int = DEFAULT_WINDOW_STEPS, dt_ns: int = 1_000_000,
                 noise: SensorNoise = DEFAULT_NOISE):
        super().__init__("monitor", MONITOR_PORTS, namespace=namespace, context=context,
                         window_steps=window_steps, dt_ns=dt_ns)
        self.monitor = default_monitor() if monitor is None else monitor
        self.noise = noise
        self.results: List[WindowResult] = []
        self._ind_pub = self.create_publisher(ConditionIndicators, "monitor/indicators", MONITOR_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", MONITOR_QOS)

    def on_value(self, port: str, stamp_ns: int, value) -> None:
        feed(self.monitor, port, stamp_ns, value, self.noise)
        for r in self.monitor.poll():
            self.results.append(r)
            self._ind_pub.publish(indicators_msg(r))
            self._diag_pub.publish(diagnostics_msg(r))
