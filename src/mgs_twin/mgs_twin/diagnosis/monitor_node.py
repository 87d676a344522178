"""The monitor node: condition indicators and /diagnostics from the twin's messages.

A :class:`~mgs_twin.lockstep.protocol.ListenerNode` (the run never outruns it); it
feeds the pure :class:`mgs_monitor.monitor.ConditionMonitor` exactly as the
offline analysis of a bag does (:mod:`mgs_twin.diagnosis.monitoring`) and publishes,
once per analysis window, ``monitor/indicators``
(mgs_interfaces/ConditionIndicators) and ``/diagnostics``
(diagnostic_msgs/DiagnosticArray), stamped with the window's end in
simulated time.  ``monitor/indicators`` is reliable and transient-local with a
depth of 1000 windows (``MONITOR_QOS``): a dashboard or test that joins
late (DDS discovery can take longer than a short run) still receives every
window's result; volatile subscribers are compatible.

``/diagnostics`` follows what ``diagnostic_updater`` publishes and the
``diagnostic_aggregator`` expects (:func:`diagnostics_msg`, ``DIAGNOSTICS_QOS``):

* about 1 Hz of the node's (simulated) time (``DIAGNOSTIC_PERIOD_S``, the
  updater's default ``period``): the first window ending at or after each whole
  period, and at the end of the run what was not reported yet (the updater's
  ``force_update``); each status carries the most severe window of the period
  (the latest of equals), so a WARN or ERROR between two reports is never lost;
  every window is on ``monitor/indicators``;
* reliable and volatile (the updater's QoS), depth 100;
* status names ``<node name>: <task>`` (``monitor: gear mesh``), ``hardware_id``
  set (``mgs_twin``), levels the ``DiagnosticStatus`` constants (``OK``, ``WARN``,
  ``ERROR`` bytes);
* a subsystem the monitor did not evaluate (start-up transient, no baseline,
  outside the baseline's grid, no data) is WARN ("not evaluated: <why>", value
  ``evaluated: false``), never STALE: STALE is the aggregator's word for a
  status that stopped arriving.
"""
from __future__ import annotations

import math
from typing import Dict, List, Optional, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mgs_interfaces.msg import ConditionIndicators
from mgs_monitor.monitor import ConditionMonitor, WindowResult

from mgs_twin.wire.conversions import time_msg
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from mgs_twin.lockstep.protocol import DEFAULT_WINDOW_STEPS, ListenerNode, steady_clock
from mgs_twin.diagnosis.monitoring import DEFAULT_NOISE, MONITOR_PORTS, SensorNoise, default_monitor, feed

#: QoS of monitor/indicators and /diagnostics (module docstring).
MONITOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: diagnostic_msgs/DiagnosticStatus levels (OK 0, WARN 1, ERROR 2, STALE 3) by the monitor's names.
LEVEL_NUMBERS = {"OK": 0, "WARN": 1, "ERROR": 2, "UNKNOWN": 3}

#: QoS of /diagnostics: diagnostic_updater's (reliable, volatile), module docstring.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
#: Period of /diagnostics [s] of the node's clock (diagnostic_updater's default ``period``).
DIAGNOSTIC_PERIOD_S = 1.0
#: hardware_id of the monitor's statuses.
HARDWARE_ID = "mgs_twin"
#: The monitor's verdicts as DiagnosticStatus levels ("not evaluated" is WARN, not STALE).
DIAGNOSTIC_LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR,
                     "UNKNOWN": DiagnosticStatus.WARN}
#: Severity order of the verdicts within a period (the most severe is reported).
_SEVERITY = {"OK": 0, "UNKNOWN": 1, "WARN": 2, "ERROR": 3}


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


def diagnostics_msg(r: WindowResult, hardware_id: str = HARDWARE_ID, node_name: str = "monitor",
                    per_subsystem: Optional[Dict[str, WindowResult]] = None) -> DiagnosticArray:
    """``/diagnostics`` for the window ``r`` (header stamp: its end), one status per subsystem.

    Parameters
    ----------
    r : WindowResult
        The latest window (the array's stamp).
    hardware_id : str
        ``DiagnosticStatus.hardware_id`` of every status.
    node_name : str
        The publishing node's name: status names are ``"<node_name>: <subsystem>"``
        (diagnostic_updater's naming, which the aggregator's analyzers match).
    per_subsystem : dict, optional
        Subsystem -> the window whose verdict to report (the period's most severe);
        default ``r`` for every subsystem.
    """
    arr = DiagnosticArray()
    arr.header.stamp = time_msg(r.t_end_ns)
    for sub in sorted(r.diagnosis.levels):
        w = (per_subsystem or {}).get(sub, r)
        lvl = w.diagnosis.levels.get(sub, "UNKNOWN")
        why = w.diagnosis.reasons.get(sub, "")
        evaluated = lvl != "UNKNOWN"
        st = DiagnosticStatus(level=DIAGNOSTIC_LEVELS.get(lvl, DiagnosticStatus.WARN), name=f"{node_name}: {sub}",
                              message=f"{lvl}: {why}" if evaluated else f"not evaluated: {why}",
                              hardware_id=hardware_id)
        st.values = [KeyValue(key="evaluated", value="true" if evaluated else "false"),
                     KeyValue(key="window_start_s", value=f"{w.t_start_ns * 1e-9:.6f}"),
                     KeyValue(key="window_end_s", value=f"{w.t_end_ns * 1e-9:.6f}")]
        if w.diagnosis.crack_estimate is not None:
            st.values.append(KeyValue(key="crack_estimate", value=f"{w.diagnosis.crack_estimate:.3f}"))
        arr.status.append(st)
    return arr


class DiagnosticsPacer:
    """Which windows' results go to ``/diagnostics`` at about 1 Hz (module docstring).

    Pure (no ROS): :meth:`add` takes each window in order and answers the
    per-subsystem windows to report, or None when the period is not over.

    Parameters
    ----------
    period_s : float
        Report period [s] of the windows' (simulated) time.
    """

    def __init__(self, period_s: float = DIAGNOSTIC_PERIOD_S):
        if not (period_s > 0 and math.isfinite(period_s)):
            raise ValueError(f"diagnostic period {period_s!r} s must be > 0")
        self.period_ns = int(round(period_s * 1e9))
        self._next_ns: Optional[int] = None       # None: the first window is reported at once
        self._worst: Dict[str, WindowResult] = {}
        self._latest: Optional[WindowResult] = None     # the latest window not reported

    def add(self, r: WindowResult) -> Optional[Dict[str, WindowResult]]:
        self._latest = r
        for sub, lvl in r.diagnosis.levels.items():
            held = self._worst.get(sub)
            if held is None or _SEVERITY.get(lvl, 1) >= _SEVERITY.get(held.diagnosis.levels.get(sub, "UNKNOWN"), 1):
                self._worst[sub] = r
        if self._next_ns is not None and r.t_end_ns < self._next_ns:
            return None
        self._next_ns = (r.t_end_ns // self.period_ns + 1) * self.period_ns
        self._latest = None
        out, self._worst = self._worst, {}
        return out

    def flush(self) -> Optional[Tuple[WindowResult, Dict[str, WindowResult]]]:
        """At the end of a run: the latest window and the per-subsystem windows not
        reported yet (as diagnostic_updater's ``force_update``), or None."""
        if self._latest is None:
            return None
        out = (self._latest, self._worst)
        self._latest, self._worst = None, {}
        return out


class MonitorNode(ListenerNode):
    """The monitor as a lock-step listener (module docstring).

    ``worker=False``: the monitor runs in this node, fed the port values one
    message at a time on the executor's thread.  ``worker=True``: it runs in
    a child process, fed the messages' CDR bytes in batches of
    ``batch_steps`` exchange steps, off the stepping thread
    (:mod:`mgs_twin.diagnosis.monitor_worker`); the node's progress is what
    the worker has taken in, its evaluation at most ``max_lag_s`` of
    simulated time behind (and complete at ``end_ns``, the run's end, when
    given), and the windows, indicators and diagnosis are the same
    (``self.monitor`` is then only the worker's initial copy: it is not fed).
    """

    takes_values = True      # in the twin's process: the models' values, no decode

    def __init__(self, monitor: Optional[ConditionMonitor] = None, *, namespace: str = "mgs",
                 context=None, window_steps: int = DEFAULT_WINDOW_STEPS, dt_ns: int = 1_000_000,
                 noise: SensorNoise = DEFAULT_NOISE, worker: bool = False,
                 batch_steps: Optional[int] = None, max_lag_s: Optional[float] = None,
                 end_ns: Optional[int] = None):
        super().__init__("monitor", MONITOR_PORTS, namespace=namespace, context=context,
                         window_steps=window_steps, dt_ns=dt_ns)
        self.monitor = default_monitor(dt_ns) if monitor is None else monitor
        self.noise = noise
        self.results: List[WindowResult] = []
        self._ind_pub = self.create_publisher(ConditionIndicators, "monitor/indicators", MONITOR_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self._diag_pacer = DiagnosticsPacer(DIAGNOSTIC_PERIOD_S)
        self._worker = None
        if worker:
            from mgs_twin.diagnosis.monitor_worker import DEFAULT_BATCH_STEPS, DEFAULT_MAX_LAG_S, MonitorWorker
            steps = DEFAULT_BATCH_STEPS if batch_steps is None else int(batch_steps)
            if steps < 1:
                raise ValueError(f"MonitorNode batch_steps = {batch_steps!r}: must be >= 1")
            self.takes_values = False          # the bytes the recorder gets too (encoded once)
            self._batch_ns = steps * dt_ns
            self._batch: list = []
            self._fed = {p: -1 for p in self.ports}
            self._ship_at = 0
            self._shipped_m = -1
            self._worker = MonitorWorker(
                self.monitor, noise, self._ack_from_worker, self._results_from_worker, self._error_from_worker,
                max_lag_s=DEFAULT_MAX_LAG_S if max_lag_s is None else max_lag_s, end_ns=end_ns)
            # what the worker sent is taken at every batch sent and every 2 ms (no thread:
            # monitor_worker.MonitorWorker), so an answer the lock-step waits for is not late
            self._poll_timer = self.create_timer(0.002, self._poll_worker, clock=steady_clock())

    # -- in this process ---------------------------------------------------------
    def on_value(self, port: str, stamp_ns: int, value) -> None:
        feed(self.monitor, port, stamp_ns, value, self.noise)
        for r in self.monitor.poll():
            self._publish_result(r)

    def _publish_result(self, r: WindowResult) -> None:
        self.results.append(r)
        self._ind_pub.publish(indicators_msg(r))
        self._publish_diagnostics(r)

    # -- in the worker -------------------------------------------------------------
    def matched(self) -> bool:
        if self._worker is None:
            return super().matched()
        self._worker.poll()
        return super().matched() and self._worker.ready.is_set()

    def _receive(self, port: str, stamp_ns: int, data: bytes) -> None:
        if self._worker is None:
            super()._receive(port, stamp_ns, data)
            return
        if self.failed:
            return
        self._batch.append((port, stamp_ns, bytes(data)))
        self._fed[port] = stamp_ns
        m = min(self._fed.values())
        # every batch_steps, and on reaching the horizon (the lock-step waits there)
        if m >= self._ship_at or (m >= self.horizon_ns and self._shipped_m < self.horizon_ns):
            self._ship(m)

    def _ship(self, m: int) -> None:
        self._worker.submit(self._fed, self._batch)
        self._batch = []
        self._shipped_m = m
        self._ship_at = (m // self._batch_ns + 1) * self._batch_ns
        self._worker.poll()

    def _on_grant(self, msg) -> None:
        super()._on_grant(msg)
        # the participants can reach a horizon before this node hears of it (the LocalBus
        # is ahead of the grant): then they wait there for what is still in the batch
        if self._worker is not None and self._batch and not self.failed:
            m = min(self._fed.values())
            if m >= self.horizon_ns:
                self._ship(m)

    def _poll_worker(self) -> None:
        self._worker.poll()

    def _ack_from_worker(self, seq: int, upto: Dict[str, int]) -> None:
        if self.failed:
            return
        for p, t in upto.items():
            if t > self._latest[p]:
                self._latest[p] = t
        self._update_progress()

    def _results_from_worker(self, seq: int, results: List[WindowResult]) -> None:
        if not self.failed:
            for r in results:
                self._publish_result(r)

    def _error_from_worker(self, text: str) -> None:
        if not self.failed:
            self.fail(text)

    def destroy_node(self):
        if self._worker is not None:
            self._worker.close()
        return super().destroy_node()

    # -- /diagnostics ----------------------------------------------------------------
    def _publish_diagnostics(self, r: WindowResult) -> None:
        """``/diagnostics`` at about 1 Hz (module docstring; :class:`DiagnosticsPacer`)."""
        due = self._diag_pacer.add(r)
        if due is not None:
            self._diag_pub.publish(diagnostics_msg(r, HARDWARE_ID, self.get_name(), due))

    def on_stop(self) -> None:
        """The run ended: what the last period has not reported yet goes out now."""
        pending = self._diag_pacer.flush()
        if pending is not None:
            self._diag_pub.publish(diagnostics_msg(pending[0], HARDWARE_ID, self.get_name(), pending[1]))
