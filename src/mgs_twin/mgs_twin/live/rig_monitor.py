"""``mgs live``: the rig's condition monitor in a process of its own (issue 18 item 4).

The rig bridge converts the rig's messages to SI and hands them to a
:class:`~mgs_monitor.monitor.ConditionMonitor` (``push_shaft``,
``push_operating_point``, ``push_vibration``, ``push_current``; ``poll`` for the
windows it completes).  In the live process that monitor's evaluation (a
window's FFTs, resampling and current-line fits, ~40 ms of CPU every 0.24 s at
1000 rpm) shared the one interpreter lock with the twin's stepping and the
twin's monitor.  :class:`RigMonitorWorker` has the same methods and runs the
monitor in a child process (:mod:`mgs_twin.diagnosis.monitor_worker`, the
twin's monitor worker, fed calls instead of port messages): each ``push_*``
is appended to a batch, ``poll`` sends the batch and returns the windows the
worker has evaluated since (in time order, as the monitor's own ``poll`` does).
The rig's verdicts therefore come one batch later (the bridge polls every 10
shaft messages and after each vibration or current frame: ~10 ms) plus the
evaluation's time, which no longer waits for the interpreter lock.

The live twin's reference (:class:`~mgs_twin.diagnosis.live_reference.LiveTwinReference`,
issue 12) is built in the worker over the monitor's table (:meth:`follow_twin`);
the twin monitor's new windows go to it with every batch, in the order they
appeared, so each rig window is scored against the twin windows that existed
when its data was handed over.

Same windows: the worker calls the same monitor methods with the same values in
the same order (``tests/test_rig_monitor_worker.py`` compares every result,
pickled, with the in-process monitor's).  A worker that fails or dies raises
:class:`RigMonitorError` from ``poll``, naming it (the rig bridge's thread then
ends the live run, "the rig bridge failed: ...").
"""
from __future__ import annotations

from collections import deque
from typing import Callable, List, Optional, Sequence

from mgs_monitor.monitor import ConditionMonitor, WindowResult

from mgs_twin.diagnosis.monitor_worker import CALL_PREFIX, MonitorWorker

#: the evaluation may lag the intake without bound: the bridge never waits for the worker
_NO_LAG_BOUND_S = 1e9


class RigMonitorError(RuntimeError):
    """The rig monitor's worker failed or died (the message says how)."""


class RigMonitorEndpoint:
    """What the worker process holds: the rig's monitor, fed by calls (module docstring)."""

    def __init__(self, monitor: ConditionMonitor) -> None:
        self.monitor = monitor
        self.p = monitor.p
        self.twin_windows: List[WindowResult] = []

    def push_shaft(self, *args) -> None:
        self.monitor.push_shaft(*args)

    def push_operating_point(self, *args) -> None:
        self.monitor.push_operating_point(*args)

    def push_vibration(self, *args) -> None:
        self.monitor.push_vibration(*args)

    def push_current(self, *args) -> None:
        self.monitor.push_current(*args)

    def use_twin_reference(self, options: dict) -> None:
        """Score against the live twin's windows (LiveTwinReference over the table, ``options``
        its keyword arguments)."""
        from mgs_twin.diagnosis.live_reference import LiveTwinReference
        self.monitor.table = LiveTwinReference(self.monitor.table, lambda: self.twin_windows, **options)

    def add_twin_windows(self, results: Sequence[WindowResult]) -> None:
        self.twin_windows.extend(results)

    def poll(self) -> List[WindowResult]:
        return self.monitor.poll()


class RigMonitorWorker:
    """A ConditionMonitor's ``push_*``/``poll`` in a child process (module docstring).

    ``monitor`` is copied into the worker (pickled) and not fed here; ``p`` is its
    parameters (the bridge reads ``gear_order`` and ``vibration_channel``).
    """

    def __init__(self, monitor: ConditionMonitor) -> None:
        self.p = monitor.p
        self._items: List[tuple] = []
        self._results: deque = deque()
        self._error: Optional[str] = None
        self._twin: Optional[Callable[[], Sequence[WindowResult]]] = None
        self._twin_pending: Optional[tuple] = None
        self._twin_sent = 0
        self._last_t = 0
        self._worker = MonitorWorker(RigMonitorEndpoint(monitor), None, on_ack=lambda seq, upto: None,
                                     on_results=lambda seq, results: self._results.extend(results),
                                     on_error=self._fail, max_lag_s=_NO_LAG_BOUND_S)

    def _fail(self, text: str) -> None:
        self._error = text.replace("the monitor's worker", "the rig monitor's worker")

    def _call(self, method: str, t_ns: int, args: tuple) -> None:
        self._last_t = max(self._last_t, int(t_ns))
        self._items.append((CALL_PREFIX + method, self._last_t, args))

    def push_shaft(self, t_ns: int, *args) -> None:
        self._call("push_shaft", t_ns, (t_ns, *args))

    def push_operating_point(self, t_ns: int, *args) -> None:
        self._call("push_operating_point", t_ns, (t_ns, *args))

    def push_vibration(self, t0_ns: int, *args) -> None:
        self._call("push_vibration", t0_ns, (t0_ns, *args))

    def push_current(self, t0_ns: int, *args) -> None:
        self._call("push_current", t0_ns, (t0_ns, *args))

    def follow_twin(self, windows: Callable[[], Sequence[WindowResult]], **options) -> None:
        """From now on score against the live twin's windows (``windows()``: the twin
        monitor's results so far, a list that grows in time order; ``options``: keyword
        arguments of LiveTwinReference).  May be called from another thread than the
        bridge's: the next ``poll`` hands it over."""
        self._twin_pending = (windows, dict(options))

    def poll(self) -> List[WindowResult]:
        """Send what was pushed since the last call; the windows evaluated since, in time order."""
        if self._error is None:
            if self._twin_pending is not None:
                (self._twin, options), self._twin_pending = self._twin_pending, None
                self._call("use_twin_reference", self._last_t, (options,))
            if self._twin is not None:
                w = self._twin()
                n = len(w)
                if n > self._twin_sent:
                    self._call("add_twin_windows", self._last_t, (list(w[self._twin_sent:n]),))
                    self._twin_sent = n
            if self._items:
                items, self._items = self._items, []
                self._worker.submit({"rig": self._last_t}, items)
            self._worker.poll()
        if self._error is not None:
            raise RigMonitorError(self._error)
        out = list(self._results)
        self._results.clear()
        return out

    def close(self, timeout_s: float = 5.0) -> List[WindowResult]:
        """Send what was pushed, stop the worker once it has evaluated everything (within
        ``timeout_s``, else it is killed) and return the windows not yet taken by ``poll``."""
        if self._items and self._error is None:
            items, self._items = self._items, []
            self._worker.submit({"rig": self._last_t}, items)
        self._worker.close(timeout_s)
        out = list(self._results)
        self._results.clear()
        return out
