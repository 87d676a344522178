"""The twin's own healthy prediction at a measured operating point, as the diagnosis's reference.

Why (DESIGN.md, "Diagnosis: the reference comes from the machine"): the twin
is deterministic, so its healthy indicators at one operating point scatter
only by the sensor noise (±0.01 dB on a mesh-line energy), while they move
by decibels between the baseline grid's points (mesh harmonics crossing the
structural resonances).  Interpolating the grid reads that movement as a
fault.  The twin runs faster than real time, so the reference at a bag's
measured operating point is computed where it is needed: the batch twin
(:func:`mgs_twin.lockstep.schedule.run_batch`, the same models and schedule as a ROS
run) healthy at that speed and load, fed through the same sensor model into
the same monitor as the bag.

What the spread holds (per indicator, :class:`TwinReference`)
------------------------------------------------------------
s² = s_w² (1 + 1/n) + Δ_s² + Δ_l²

* s_w — the sample standard deviation over all steady windows of all noise
  seeds (window-to-window and seed-to-seed scatter together: the seeds are
  the only thing that differs between the runs of a deterministic twin);
  ``(1 + 1/n)`` makes it a prediction spread for one new window (the mean
  of n windows is itself uncertain by s_w/√n);
* Δ_s, Δ_l — how much the mean moves across the reference's coverage: one
  more run at speed (1 + tol_s)·ω and one at load l + tol_l, each mean
  minus the reference mean (this includes their own sampling scatter, so it
  never underestimates).  A window is covered when its measured operating
  point lies within (tol_s, tol_l) of the reference's; elsewhere the
  reference answers None and the verdict is UNKNOWN naming the point.
* the diagnosis's floors (``MonitorParams.spread_floor_rel``, 5 % of the
  mean, ``spread_floor_db``, 0.5 dB) stay as the model's numerical
  reproducibility floor (a batch run and a ROS run agree to the bit, but an
  indicator is only as repeatable as its definition: line levels within a
  bin, moment ratios of a few thousand samples).

Cost: the physics does not depend on the noise seed (the noise is the sensor
model at the monitor's input), so the healthy run is made once and one
monitor per seed is fed from it; with the two coverage-edge runs that is 3
runs of ``settle_s`` + ``windows`` windows (:attr:`TwinReference.sim_s`,
:attr:`TwinReference.wall_s`), and, only when a window raised an alarm, the
crack ladder (:meth:`TwinReference.calibration`), 3 more.

The crack calibration at the point (the twin's own gearbox only)
----------------------------------------------------------------
The ladder runs the twin at the reference's operating point with crack
depths ``ladder`` (default 0.3, 0.6, 0.9; healthy = the reference itself),
one noise seed, over the same span as the healthy runs.  A fault indicator is calibrated when its depth means are
strictly monotone with every step at least 5 % of the total change, and the
total change exceeds ``CAL_MIN_SIGMA`` healthy spreads.  A window's
estimate is the median over the calibrated indicators of the monotone
(PCHIP) inverse of each curve; its interval is the median of the inverses
of x ± 2 s(d) (s the window-to-window spread at the nearest ladder depth,
with the floors): the depths that are consistent with the window's value
within two spreads.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from mgs_monitor.baseline import CrackCalibration
from mgs_monitor.diagnosis import FAULT, role_of, subsystem_of
from mgs_monitor.monitor import ConditionMonitor, MonitorParams, WindowResult

from ..scenario import RPM_TO_RAD_S, Scenario, parse_scenario

#: Noise seeds of a reference's healthy runs (apart from the seeds the twin's bags use by default).
REFERENCE_SEEDS = (1001, 1002, 1003)
#: The longest healthy reference run, in windows after the settling time (build_twin_reference).
MAX_SPAN_WINDOWS = 60
#: A calibrated indicator changes over the ladder by more than this many healthy spreads.
CAL_MIN_SIGMA = 3.0


@dataclass(frozen=True)
class TwinContext:
    """What the twin that recorded a bag was: what its reference must be run with.

    step_us : exchange step [us]; controller : speed loop ("pi" | "smc");
    parameters : per-participant parameter overrides (mgs_twin.config), {} for
    the default parameter set; geometry : tooth counts of the gearbox (z_pinion,
    z_gear) [1]; source : words naming where this came from.
    """

    step_us: int = 1000
    controller: str = "pi"
    parameters: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    geometry: Mapping[str, int] = field(default_factory=lambda: {"z_pinion": 55, "z_gear": 75})
    source: str = "the twin's default parameter set"

    def scenario(self, speed_rpm: float, load_nm: float, crack: float, duration_s: float,
                 seed: int) -> Scenario:
        """A constant-operating-point scenario (the start-up ramp of the speed loop included)."""
        step_s = self.step_us * 1e-6
        duration_s = math.ceil(duration_s / step_s - 1e-9) * step_s
        text = (f"name: reference\nduration_s: {duration_s:.6f}\nstep_us: {self.step_us}\nseed: {seed}\n"
                f"controller: {self.controller}\nschedule:\n  - at_s: 0.0\n    speed_rpm: {speed_rpm:.6f}\n"
                f"    load_nm: {load_nm:.6f}\n    crack: {crack}\n")
        return parse_scenario(text, source="twin reference")


@dataclass(frozen=True)
class ReferenceSettings:
    """How a twin reference is made (module docstring).

    seeds : noise seeds of the healthy runs; windows : steady windows per run;
    settle_s : seconds after the start whose windows are left out [s] (the
    start-up transient; transient windows are left out anyway);
    speed_tol_rel [1], load_tol_rel [1], load_tol_abs [N*m] : the coverage;
    ladder : crack depths of the calibration [1]; sensitivity : run the two
    coverage-edge runs (False: s_w only, e.g. for a study of their effect);
    average_windows : the gear-mesh verdict of a steady window is made on the mean of
    its fault indicators over it and up to this many - 1 steady windows before it
    at the same reference (mgs_twin.diagnosis.twin_bag, "moving average").
    """

    seeds: Tuple[int, ...] = REFERENCE_SEEDS
    windows: int = 10
    settle_s: float = 0.8
    speed_tol_rel: float = 0.002
    load_tol_rel: float = 0.01
    load_tol_abs: float = 0.03
    ladder: Tuple[float, ...] = (0.3, 0.6, 0.9)
    sensitivity: bool = True
    average_windows: int = 4

    def __post_init__(self) -> None:
        if not self.seeds or self.windows < 2 or self.settle_s < 0:
            raise ValueError(f"ReferenceSettings: seeds = {self.seeds}, windows = {self.windows}, "
                             f"settle_s = {self.settle_s}: need >= 1 seed, >= 2 windows, settle >= 0")
        if any(not 0 < d < 1 for d in self.ladder) or list(self.ladder) != sorted(set(self.ladder)):
            raise ValueError(f"ReferenceSettings.ladder = {self.ladder}: increasing depths in (0, 1)")

    def load_tol(self, load: float) -> float:
        return max(self.load_tol_rel * abs(load), self.load_tol_abs)


def steady(results: Sequence[WindowResult], settle_ns: int = 0) -> List[WindowResult]:
    """Valid, steady windows (not transient) that start at or after ``settle_ns``."""
    return [r for r in results if r.valid and r.t_start_ns >= settle_ns and not any(
        v.startswith("transient") for v in r.diagnosis.reasons.values())]


#: Limits of what the twin runs (scenario.py): motor speed [rpm], brake torque [N*m].
def _twin_range() -> Tuple[float, float]:
    from ..scenario import MAX_BRAKE_NM, MAX_SPEED_RPM
    return MAX_SPEED_RPM, MAX_BRAKE_NM


def run_windows(ctx: TwinContext, speed: float, load: float, crack: float, seed, settings: ReferenceSettings,
                params: MonitorParams, until_s: float = 0.0):
    """The steady windows of one batch-twin run at (speed [rad/s], load [N*m], crack [1]),
    fed from t = 0 as a bag is, and its simulated duration [s].

    ``seed`` an int: that noise seed's windows; a tuple of seeds: {seed: windows}.  The
    physics is the same whatever the seed (the noise is the sensor model at the
    monitor's input, monitoring.SensorNoise), so the twin runs once and one monitor
    per seed is fed from it.
    """
    from mgs_twin.diagnosis.monitoring import MONITOR_PORTS, SensorNoise, feed
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import run_batch
    seeds = tuple(seed) if isinstance(seed, (tuple, list)) else (seed,)
    window_s = params.revolutions_per_window * 2 * math.pi / max(speed, 1e-9)
    duration = max(settings.settle_s + (settings.windows + 1.5) * window_s, until_s + 1.5 * window_s)
    sc = ctx.scenario(speed / RPM_TO_RAD_S, load, crack, duration, seeds[0])
    mons = [(ConditionMonitor(params), SensorNoise(seed=s), []) for s in seeds]

    def sink(port, stamp, value):
        if port in MONITOR_PORTS:
            for mon, noise, out in mons:
                feed(mon, port, stamp, value, noise)
                out.extend(mon.poll())

    run_batch(build_models(("controller", "motor", "gearbox"), sc, parameters=ctx.parameters or None), sc,
              sink=sink, keep=())
    settle_ns = int(settings.settle_s * 1e9)
    got = {s: steady(out, settle_ns) for (_, _, out), s in zip(mons, seeds)}
    return (got if isinstance(seed, (tuple, list)) else got[seeds[0]]), sc.duration_ns * 1e-9


def _stats(windows: Sequence[WindowResult]) -> Tuple[Dict[str, float], Dict[str, float], Dict[str, int]]:
    cols: Dict[str, List[float]] = {}
    for r in windows:
        for k, v in r.indicators.items():
            if not k.startswith("op.") and math.isfinite(v):
                cols.setdefault(k, []).append(float(v))
    mean = {k: float(np.mean(v)) for k, v in cols.items()}
    std = {k: float(np.std(v, ddof=1)) if len(v) > 1 else 0.0 for k, v in cols.items()}
    return mean, std, {k: len(v) for k, v in cols.items()}


class TwinReference:
    """The twin's healthy prediction at one operating point (module docstring).

    Attributes
    ----------
    speed [rad/s], load [N*m] : the operating point (as the monitor measures it).
    mean, spread : indicator -> value [indicator unit] (spread: the module
        docstring's s); within : the window-to-window s_w; n : windows per indicator.
    units : indicator -> unit.  sim_s, wall_s : batch-twin seconds simulated and
        wall seconds spent on it (ladder included once built).
    """

    def __init__(self, ctx: TwinContext, speed: float, load: float, settings: ReferenceSettings,
                 params: MonitorParams, windows: Sequence[WindowResult], edges: Sequence[Sequence[WindowResult]],
                 sim_s: float, wall_s: float) -> None:
        self.ctx, self.speed, self.load, self.settings, self.params = ctx, speed, load, settings, params
        self.windows = list(windows)
        self.mean, self.within, self.n = _stats(self.windows)
        self.units: Dict[str, str] = {}
        for r in self.windows:
            self.units.update(r.units)
        self.edge_shift: Dict[str, float] = {k: 0.0 for k in self.mean}
        for e in edges:
            m, _, _ = _stats(e)
            for k in self.mean:
                if k in m:
                    self.edge_shift[k] = math.hypot(self.edge_shift[k], m[k] - self.mean[k])
        self.spread = {k: math.sqrt(self.within[k] ** 2 * (1 + 1 / max(self.n[k], 1)) + self.edge_shift[k] ** 2)
                       for k in self.mean}
        self.sim_s, self.wall_s = sim_s, wall_s
        self.until_s = 0.0          # the healthy runs' span (build_twin_reference)
        self._calibration: Optional[List[Tuple[CrackCalibration, Dict[float, float]]]] = None

    # ------------------------------------------------------------------ coverage
    def distance(self, speed: float, load: float) -> float:
        """max(|Δω|/tol_s, |Δl|/tol_l) [1]: <= 1 inside the coverage."""
        st = self.settings
        return max(abs(speed - self.speed) / (st.speed_tol_rel * self.speed),
                   abs(load - self.load) / st.load_tol(self.load))

    def covers(self, speed: float, load: float) -> bool:
        return self.distance(speed, load) <= 1.0

    def describe(self) -> str:
        st = self.settings
        return (f"twin's healthy prediction at {self.speed / RPM_TO_RAD_S:.1f} rpm, {self.load:.3f} N*m "
                f"({len(st.seeds)} noise seeds, {len(self.windows)} windows; covers ±{100 * st.speed_tol_rel:g} % "
                f"speed, ±{st.load_tol(self.load):.3g} N*m)")

    def averaged(self, k: int) -> Dict[str, Tuple[float, float]]:
        """(mean, spread) for the mean of ``k`` windows: s² = s_w² (1/k + 1/n) + Δ_s² + Δ_l²."""
        return {q: (self.mean[q], math.sqrt(self.within[q] ** 2 * (1 / k + 1 / max(self.n[q], 1))
                                            + self.edge_shift[q] ** 2)) for q in self.mean}

    def reference(self, speed: float, load: float):
        """(name -> (mean, spread), note) at (speed, load), or (None, why) outside the coverage."""
        if not self.covers(speed, load):
            return None, (f"operating point {speed / RPM_TO_RAD_S:.1f} rpm, {load:.3f} N*m not covered by "
                          f"the {self.describe()}")
        return {k: (self.mean[k], self.spread[k]) for k in self.mean}, self.describe()

    # ------------------------------------------------------------------ severity
    def calibration(self, log=None) -> List[Tuple[CrackCalibration, Dict[float, float]]]:
        """The crack ladder at this operating point (built on first use): [(curve,
        {depth: window-to-window spread})] for each calibrated fault indicator."""
        if self._calibration is not None:
            return self._calibration
        st, p = self.settings, self.params
        t0 = time.monotonic()
        by_depth: Dict[float, Tuple[Dict[str, float], Dict[str, float]]] = {0.0: (self.mean, self.within)}
        # over the same span as the healthy runs: the indicators still evolve over seconds at
        # light load (build_twin_reference); measured (study seed 12, 584 rpm, 2.43 N*m): a ladder
        # of half the windows, over a shorter span, estimated a 50 % crack at 0.19 (0.00-0.80),
        # the full one at 0.54 (0.33-0.63)
        for d in st.ladder:
            w, sim = run_windows(self.ctx, self.speed, self.load, d, st.seeds[0], st, p, self.until_s)
            self.sim_s += sim
            m, s, _ = _stats(w)
            by_depth[d] = (m, s)
        self.wall_s += time.monotonic() - t0
        depths = sorted(by_depth)
        out = []
        for k in sorted(self.mean):
            if role_of(k) != FAULT or subsystem_of(k) != "gear mesh" or not all(k in by_depth[d][0] for d in depths):
                continue
            means = np.array([by_depth[d][0][k] for d in depths])
            diffs = np.diff(means)
            total = abs(means[-1] - means[0])
            floor = p.spread_floor_db if self.units.get(k, "").startswith("dB") else 0.0
            sig = {d: max(by_depth[d][1][k], p.spread_floor_rel * abs(by_depth[d][0][k]), floor) for d in depths}
            step_min = 0.05 * total / len(diffs)
            if (np.all(diffs > step_min) or np.all(diffs < -step_min)) and total > CAL_MIN_SIGMA * sig[0.0]:
                out.append((CrackCalibration(k, depths, means), sig))
        if log is not None:
            log(f"crack ladder at {self.speed / RPM_TO_RAD_S:.1f} rpm, {self.load:.3f} N*m (depths "
                f"{', '.join(f'{d:g}' for d in st.ladder)}): {len(out)} calibrated fault indicators, "
                f"{time.monotonic() - t0:.1f} s")
        self._calibration = out
        return out


def estimate_crack(indicators: Mapping[str, float],
                   calibration: Sequence[Tuple[CrackCalibration, Mapping[float, float]]]
                   ) -> Tuple[Optional[float], Optional[Tuple[float, float]], List[str]]:
    """(estimate, (low, high), indicators used) of the crack depth [1] (module docstring)."""
    est, lo, hi, used = [], [], [], []
    for cal, sig in calibration:
        x = indicators.get(cal.indicator)
        if x is None or not math.isfinite(x):
            continue
        e = cal.estimate(x)
        depths = np.array(sorted(sig))
        s = sig[float(depths[np.argmin(np.abs(depths - e))])]
        a, b = cal.estimate(x - 2 * s), cal.estimate(x + 2 * s)
        est.append(e)
        lo.append(min(a, b))
        hi.append(max(a, b))
        used.append(cal.indicator)
    if not est:
        return None, None, []
    return float(np.median(est)), (float(np.median(lo)), float(np.median(hi))), used


def build_twin_reference(ctx: TwinContext, speed: float, load: float,
                         settings: ReferenceSettings = ReferenceSettings(),
                         params: Optional[MonitorParams] = None, log=None, until_s: float = 0.0) -> TwinReference:
    """Run the batch twin healthy at (speed [rad/s], load [N*m]) over ``settings.seeds``
    (and at the two coverage edges) and return the reference.

    until_s : the healthy runs last at least this long [s] (capped at ``settle_s`` +
    ``MAX_SPAN_WINDOWS`` windows): the windows of a recording that starts at this
    operating point are then compared with windows over the same span of the twin's
    run.  Measured (study seed 12, 1305.7 rpm, 1.92 N*m: light load): a healthy
    recording's window at 2.81-3.00 s had gear.ser_mesh3 2.5 x the reference's mean,
    whose runs ended at 2.9 s; the twin's "steady" state at light load still evolves
    over seconds.

    Raises ValueError when the point is outside what the twin runs (named).
    """
    from mgs_twin.diagnosis.monitoring import twin_monitor_params
    params = params or twin_monitor_params()
    max_rpm, max_load = _twin_range()
    rpm = speed / RPM_TO_RAD_S
    if not (0 < rpm <= max_rpm and 0 <= load <= max_load):
        raise ValueError(f"operating point {rpm:.1f} rpm, {load:.3f} N*m is outside what the twin runs "
                         f"(0-{max_rpm:g} rpm, 0-{max_load:g} N*m)")
    t0 = time.monotonic()
    windows: List[WindowResult] = []
    sim = 0.0
    window_s = params.revolutions_per_window * 2 * math.pi / speed
    until = min(until_s, settings.settle_s + MAX_SPAN_WINDOWS * window_s)
    by_seed, sim = run_windows(ctx, speed, load, 0.0, tuple(settings.seeds), settings, params, until)
    for seed in settings.seeds:
        windows += by_seed[seed]
    edges = []
    if settings.sensitivity:
        ds = settings.speed_tol_rel * speed
        s_edge = speed + ds if rpm + ds / RPM_TO_RAD_S <= max_rpm else speed - ds
        dl = settings.load_tol(load)
        l_edge = load + dl if load + dl <= max_load else load - dl
        for sp, ld in ((s_edge, load), (speed, l_edge)):
            w, s = run_windows(ctx, sp, ld, 0.0, settings.seeds[0], settings, params)
            edges.append(w)
            sim += s
    if len(windows) < 2:
        raise ValueError(f"the twin at {rpm:.1f} rpm, {load:.3f} N*m gave {len(windows)} steady windows: "
                         f"no reference")
    ref = TwinReference(ctx, speed, load, settings, params, windows, edges, sim, time.monotonic() - t0)
    ref.until_s = until
    if log is not None:
        log(f"reference: {ref.describe()}: {sim:.1f} s of batch twin in {ref.wall_s:.1f} s wall")
    return ref


class ReferenceSet:
    """The monitor's reference source (``ConditionMonitor(baseline=...)``): the twin
    references of a recording; a window takes the nearest one that covers its
    operating point, else None with the reason (UNKNOWN, never an alarm)."""

    def __init__(self, references: Sequence[TwinReference] = (), uncovered: Mapping[Tuple[float, float], str] = ()):
        self.references = list(references)
        self.uncovered = dict(uncovered)

    def find(self, speed: float, load: float) -> Optional[TwinReference]:
        inside = [r for r in self.references if r.covers(speed, load)]
        return min(inside, key=lambda r: r.distance(speed, load)) if inside else None

    def reference(self, speed: float, load: float):
        r = self.find(speed, load)
        if r is not None:
            return r.reference(speed, load)
        why = next((w for (s, l), w in self.uncovered.items()
                    if abs(s - speed) <= 0.002 * s and abs(l - load) <= max(0.01 * abs(l), 0.03)), "")
        have = "; ".join(r.describe() for r in self.references) or "none"
        return None, (f"operating point {speed / RPM_TO_RAD_S:.1f} rpm, {load:.3f} N*m is not covered by "
                      f"any reference{': ' + why if why else ''} (references: {have})")
