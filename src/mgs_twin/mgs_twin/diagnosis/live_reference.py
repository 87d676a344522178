"""``mgs live``: the rig's windows scored against the twin running beside it.

The live twin *is* the healthy prediction at the rig's operating point: it
follows the rig's speed and brake torque (live.py, "Following the rig") and
its monitor computes the same indicators on its healthy signals.  So the
rig monitor's reference (:class:`LiveTwinReference`, the
``ConditionMonitor(baseline=...)`` source) is the statistics of the twin
monitor's recent steady windows at the rig window's operating point:

* coverage: the twin follows a change beyond max(1 %, 0.5 rad/s) in speed or
  max(5 %, 0.1 N*m) in load, so its windows within those of the rig
  window's operating point are the prediction there;
* spread: s_w √(1 + 1/n) over the last ≤ ``max_windows`` covering windows
  (window-to-window scatter of the twin's sensor model, one noise seed), the
  diagnosis's floors on top; no coverage-edge term (that would take batch
  runs beside a real-time twin on a loaded machine: the follow thresholds
  bound the mismatch instead);
* until ``min_windows`` (20: the spread of fewer windows is itself too
  uncertain for a 3.8 σ limit: with n = 8 a t-distribution's tail beyond it
  is several times the normal one's) such windows exist (start-up, after the twin followed
  a change) the fallback (the shipped table with its leave-one-out spread,
  UNKNOWN outside it) is used and the note says so.
"""
from __future__ import annotations

import math
from typing import Callable, Dict, List, Sequence

import numpy as np
from mgs_monitor.monitor import WindowResult

from ..scenario import RPM_TO_RAD_S


class LiveTwinReference:
    """Reference source of the rig monitor beside a live twin (module docstring).

    fallback : a source with ``reference(speed, load)`` (e.g. the shipped table) or None;
    windows : a callable returning the twin monitor's results so far (list, time order).
    """

    def __init__(self, fallback, windows: Callable[[], Sequence[WindowResult]], min_windows: int = 20,
                 max_windows: int = 60, speed_tol_rel: float = 0.01, speed_tol_abs: float = 0.5,
                 load_tol_rel: float = 0.05, load_tol_abs: float = 0.1) -> None:
        self.fallback, self.windows = fallback, windows
        self.min_windows, self.max_windows = min_windows, max_windows
        self.tol = (speed_tol_rel, speed_tol_abs, load_tol_rel, load_tol_abs)

    def _covering(self, speed: float, load: float) -> List[WindowResult]:
        sr, sa, lr, la = self.tol
        out = []
        for r in reversed(list(self.windows())[-4 * self.max_windows:]):
            if not r.valid or any(v.startswith("transient") for v in r.diagnosis.reasons.values()):
                continue
            s, l = r.indicators.get("op.speed_ref", math.nan), r.indicators.get("op.load_torque", math.nan)
            if abs(s - speed) <= max(sr * abs(speed), sa) and abs(l - load) <= max(lr * abs(load), la):
                out.append(r)
                if len(out) >= self.max_windows:
                    break
        return out

    def reference(self, speed: float, load: float):
        win = self._covering(speed, load)
        if len(win) >= self.min_windows:
            cols: Dict[str, List[float]] = {}
            for r in win:
                for k, v in r.indicators.items():
                    if not k.startswith("op.") and math.isfinite(v):
                        cols.setdefault(k, []).append(v)
            ref = {k: (float(np.mean(v)), float(np.std(v, ddof=1)) * math.sqrt(1 + 1 / len(v)))
                   for k, v in cols.items() if len(v) > 1}
            return ref, (f"the live twin's healthy prediction at {speed / RPM_TO_RAD_S:.1f} rpm, {load:.3f} N*m "
                         f"({len(win)} of its windows)")
        why = (f"the live twin has {len(win)}/{self.min_windows} steady windows at "
               f"{speed / RPM_TO_RAD_S:.1f} rpm, {load:.3f} N*m")
        if self.fallback is None:
            return None, why
        ref, note = self.fallback.reference(speed, load)
        return ref, f"{note} ({why})"
