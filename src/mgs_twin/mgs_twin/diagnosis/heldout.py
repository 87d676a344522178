"""The shipped diagnosis on held-out operating points: false alarms, detection, crack estimate.

What ``mgs run`` diagnoses (the monitor node's monitor: the shipped healthy
table and crack calibration, :func:`mgs_twin.diagnosis.monitoring.default_monitor`)
measured where nothing was built or tuned: a seeded Latin hypercube
(McKay, Beckman & Conover, Technometrics 21 (1979) 239-245; ``scipy.stats.qmc``)
over the twin's operating envelope, speed reference 300-1500 rpm (the speed
loop's maximum) × brake torque 0.5-10 N*m, each point run healthy and with
each crack depth (default 0.25, 0.5, 0.75) in the batch twin
(:func:`~.baselines.monitored_batch_run`, the monitor node's models, schedule
and sensor model), from t = 0 as ``mgs run`` does, with a noise seed per
point that the baseline study does not use (``HELDOUT_SEED0`` + point index).

Figures (:func:`report`), over the steady windows (valid, not transient):

* false alarms: the share of healthy windows whose gear-mesh level is WARN or
  ERROR (and ERROR alone);
* detection per depth: the share of cracked windows at WARN or ERROR, and of
  runs whose majority of steady windows is (a run's *verdict*: the gear-mesh
  level held by most of its steady windows, ties to the worse);
* crack estimate: per run the median of its windows' estimates; per depth the
  median and the largest absolute error against the true depth, and how many
  runs have no estimate (UNKNOWN: the point outside the reference);
* the other subsystems (motor current, shafts): the share of healthy windows at
  WARN or ERROR (and ERROR), the healthy runs whose verdict alarms, the share of
  cracked windows at WARN or ERROR (a crack is not what they look for: in this
  twin the current carries too little of it, docs/design.md "What the motor
  current can tell", so there this share is their false alarms under a crack).

``bench/diagnosis_heldout.py`` prints them (before/after figures in
``docs/design.md``, "The diagnosis off the grid"); ``tests/test_heldout_diagnosis.py``
asserts them on a few points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from .monitoring import majority_level, steady_windows

#: The envelope: speed reference [rpm] (300 up to the speed loop's max_speed, 1500 rpm) and
#: brake torque [N*m] (the brake's range up to 10 N*m, from 0.5: an unloaded mesh rattles in
#: its backlash, a regime the monitor's indicators are not made for).
ENVELOPE_RPM = (300.0, 1500.0)
ENVELOPE_NM = (0.5, 10.0)
#: Where a 50 % crack is detected (measured, not assumed: ``bench/diagnosis_heldout.py``,
#: 24 points seed 2026, docs/design.md "The diagnosis off the grid"): brake torque from
#: 4 N*m and speed from 380 rpm, 13 of 14 held-out points there; below ~3.5 N*m the crack's
#: sideband and residual changes stay within the healthy table's spread (1 of 8 points),
#: below ~360 rpm too (two 4-revolution windows per 3 s run: a wide healthy spread).
DETECT_RPM = (380.0, 1500.0)
DETECT_NM = (4.0, 10.0)
#: First noise seed of the held-out runs (the baseline study uses 0, 1, 2).
HELDOUT_SEED0 = 101
GEAR = "gear mesh"
ALARM = ("WARN", "ERROR")


def draw_heldout(n: int, seed: int, rpm: Tuple[float, float] = ENVELOPE_RPM,
                 nm: Tuple[float, float] = ENVELOPE_NM) -> List[Tuple[float, float]]:
    """``n`` operating points (speed [rpm], load [N*m]) of a seeded Latin hypercube over the box.

    Speed is stratified in log speed (the reference's speed axis, a factor 5 over
    the envelope), load linearly; values rounded to 0.1 rpm and 0.01 N*m.
    """
    from scipy.stats import qmc
    u = qmc.LatinHypercube(d=2, rng=np.random.default_rng(seed)).random(n)
    lo, hi = math.log(rpm[0]), math.log(rpm[1])
    return [(round(math.exp(lo + float(a) * (hi - lo)), 1), round(nm[0] + float(b) * (nm[1] - nm[0]), 2))
            for a, b in u]


def run_duration(rpm: float, windows: int, settle_s: float = 1.0) -> float:
    """Simulated seconds [s] for ``windows`` steady windows after ``settle_s`` of start-up at ``rpm``
    (a window is MonitorParams.revolutions_per_window pinion revolutions), whole milliseconds."""
    from mgs_monitor.monitor import MonitorParams
    w = MonitorParams().revolutions_per_window * 60.0 / rpm
    return math.ceil((settle_s + (windows + 0.5) * w) * 1000.0) / 1000.0


@dataclass
class HeldoutRun:
    """One held-out run: its gear-mesh level and crack estimate per steady window."""

    rpm: float
    load: float
    crack: float
    seed: int
    levels: List[str]
    estimates: List[Optional[float]]
    sim_s: float = 0.0
    #: every subsystem's level per steady window (``levels`` is its gear mesh)
    subsystems: Dict[str, List[str]] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        """The gear-mesh level most steady windows hold (monitoring.majority_level)."""
        return majority_level(self.levels)

    @property
    def estimate(self) -> Optional[float]:
        """Median crack estimate [1] over the steady windows that have one, or None."""
        e = [x for x in self.estimates if x is not None]
        return float(np.median(e)) if e else None


def run_one(rpm: float, load: float, crack: float, seed: int, windows: int = 4,
            baselines: Optional[str] = None) -> HeldoutRun:
    """One run of the batch twin with the monitor of ``mgs run`` (the shipped reference, or the
    one in folder ``baselines``), its steady windows' gear-mesh levels and crack estimates."""
    from mgs_monitor.monitor import ConditionMonitor
    from .baselines import load_shipped, monitored_batch_run, operating_scenario
    from .monitoring import twin_monitor_params
    table, cals = load_shipped(None if baselines is None else Path(baselines))
    mon = ConditionMonitor(twin_monitor_params(), baseline=table, calibrations=cals)
    dur = run_duration(rpm, windows)
    st = steady_windows(monitored_batch_run(operating_scenario(rpm, load, crack, dur, seed), mon))
    subs = sorted({k for r in st for k in r.diagnosis.levels})
    return HeldoutRun(rpm, load, crack, seed, [r.diagnosis.levels.get(GEAR, "UNKNOWN") for r in st],
                      [r.diagnosis.crack_estimate for r in st], dur,
                      {k: [r.diagnosis.levels.get(k, "UNKNOWN") for r in st] for k in subs})


def _run_args(a):
    return run_one(*a)


def run_heldout(points: Sequence[Tuple[float, float]], cracks: Sequence[float] = (0.0, 0.25, 0.5, 0.75),
                windows: int = 4, baselines: Optional[str] = None, workers: int = 1,
                log: Callable[[str], None] = print) -> List[HeldoutRun]:
    """Every point × every crack depth (noise seed ``HELDOUT_SEED0`` + point index), on
    ``workers`` processes (1: in this process); results in point, then depth order."""
    jobs = [(rpm, load, c, HELDOUT_SEED0 + i, windows, None if baselines is None else str(baselines))
            for i, (rpm, load) in enumerate(points) for c in cracks]
    out: List[HeldoutRun] = []
    if workers <= 1:
        it = map(_run_args, jobs)
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
        it = pool.map(_run_args, jobs)
    try:
        for r in it:
            out.append(r)
            est = r.estimate
            others = "".join(f"; {k} {' '.join(lv[0] for lv in v)}" for k, v in r.subsystems.items()
                             if k != GEAR and any(lv in ALARM for lv in v))
            log(f"  {r.rpm:7.1f} rpm {r.load:5.2f} N*m crack {r.crack:4.2f}: {len(r.levels)} steady windows "
                f"{' '.join(lv[0] for lv in r.levels)} -> {r.verdict}"
                + (f", estimate {est:.2f}" if est is not None else ", no estimate") + others)
    finally:
        if workers > 1:
            pool.shutdown()
    return out


@dataclass
class HeldoutFigures:
    """The figures of :func:`report` (rates in [0, 1]; NaN where there is nothing to count)."""

    points: int
    healthy_windows: int
    false_alarm: float                 # healthy windows at WARN or ERROR
    false_error: float                 # healthy windows at ERROR
    healthy_runs_alarmed: int          # healthy runs whose verdict is WARN or ERROR
    unknown_windows: float             # all windows at UNKNOWN (no reference there)
    detection: Dict[float, float] = field(default_factory=dict)       # depth -> windows at WARN/ERROR
    run_detection: Dict[float, float] = field(default_factory=dict)   # depth -> runs with verdict WARN/ERROR
    est_median: Dict[float, float] = field(default_factory=dict)      # depth -> median run estimate
    est_mae: Dict[float, float] = field(default_factory=dict)         # depth -> mean |estimate - depth|
    est_max_err: Dict[float, float] = field(default_factory=dict)     # depth -> largest |estimate - depth|
    est_missing: Dict[float, int] = field(default_factory=dict)       # depth -> runs without an estimate
    #: per subsystem other than the gear mesh (motor current, shafts): healthy windows at
    #: WARN or ERROR, at ERROR, healthy runs whose verdict alarms, and per depth the
    #: cracked windows at WARN or ERROR
    other_false_alarm: Dict[str, float] = field(default_factory=dict)
    other_false_error: Dict[str, float] = field(default_factory=dict)
    other_runs_alarmed: Dict[str, int] = field(default_factory=dict)
    other_detection: Dict[str, Dict[float, float]] = field(default_factory=dict)


def report(runs: Sequence[HeldoutRun]) -> HeldoutFigures:
    """The false-alarm rate, detection rates and crack-estimate errors of ``runs`` (module docstring)."""
    def share(levels, what):
        return sum(lv in what for lv in levels) / len(levels) if levels else math.nan
    healthy = [r for r in runs if r.crack == 0.0]
    hl = [lv for r in healthy for lv in r.levels]
    allv = [lv for r in runs for lv in r.levels]
    f = HeldoutFigures(points=len({(r.rpm, r.load) for r in runs}), healthy_windows=len(hl),
                       false_alarm=share(hl, ALARM), false_error=share(hl, ("ERROR",)),
                       healthy_runs_alarmed=sum(r.verdict in ALARM for r in healthy),
                       unknown_windows=share(allv, ("UNKNOWN",)))
    for k in sorted({k for r in runs for k in r.subsystems} - {GEAR}):
        hk = [lv for r in healthy for lv in r.subsystems.get(k, [])]
        f.other_false_alarm[k], f.other_false_error[k] = share(hk, ALARM), share(hk, ("ERROR",))
        f.other_runs_alarmed[k] = sum(majority_level(r.subsystems.get(k, [])) in ALARM for r in healthy)
        f.other_detection[k] = {d: share([lv for r in runs if r.crack == d for lv in r.subsystems.get(k, [])], ALARM)
                                for d in sorted({r.crack for r in runs}) if d > 0}
    for d in sorted({r.crack for r in runs}):
        rs = [r for r in runs if r.crack == d]
        if d > 0:
            f.detection[d] = share([lv for r in rs for lv in r.levels], ALARM)
            f.run_detection[d] = sum(r.verdict in ALARM for r in rs) / len(rs)
        est = [r.estimate for r in rs if r.estimate is not None]
        f.est_missing[d] = len(rs) - len(est)
        if est:
            err = np.abs(np.array(est) - d)
            f.est_median[d], f.est_mae[d], f.est_max_err[d] = float(np.median(est)), float(err.mean()), float(err.max())
    return f


def format_report(f: HeldoutFigures) -> str:
    """The figures as lines for a person."""
    pct = lambda x: "n/a" if not math.isfinite(x) else f"{100 * x:.1f} %"   # noqa: E731
    lines = [f"{f.points} held-out operating points; healthy: {f.healthy_windows} steady windows, "
             f"gear mesh WARN/ERROR {pct(f.false_alarm)} (ERROR {pct(f.false_error)}), "
             f"{f.healthy_runs_alarmed} healthy runs alarmed; UNKNOWN windows {pct(f.unknown_windows)}"]
    for d in sorted(f.est_missing):
        det = (f"detected: windows {pct(f.detection[d])}, runs {pct(f.run_detection[d])}; " if d > 0 else "")
        est = (f"estimate median {f.est_median[d]:.2f}, mean |error| {f.est_mae[d]:.2f}, "
               f"max |error| {f.est_max_err[d]:.2f}" if d in f.est_median else "no estimate")
        lines.append(f"  crack {d:4.2f}: {det}{est} ({f.est_missing[d]} runs without one)")
    for k in f.other_false_alarm:
        det = "".join(f", crack {d:4.2f} windows WARN/ERROR {pct(x)}" for d, x in f.other_detection[k].items())
        lines.append(f"  {k}: healthy windows WARN/ERROR {pct(f.other_false_alarm[k])} "
                     f"(ERROR {pct(f.other_false_error[k])}), {f.other_runs_alarmed[k]} healthy runs alarmed{det}")
    return "\n".join(lines)
