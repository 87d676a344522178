"""The twin at random operating points: false alarms, detection, crack estimate, ROC (issue 12).

:func:`run_study` runs, at each operating point, the batch twin healthy and
with each crack depth (one noise seed per point, as a bag of the twin would
be recorded), diagnoses every run exactly as ``mgs diagnose BAG`` does
(:func:`~.twin_bag.diagnose_twin_windows`: the twin's own healthy
prediction at the measured operating point, or a given table), and
collects per steady window the gear-mesh verdict and its statistic (the
largest one-sided fault score, :func:`mgs_monitor.diagnosis.fault_score`)
for the ROC curves.  ``studies/twin_operating_points.py`` prints it.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from mgs_monitor.baseline import BaselineTable
from mgs_monitor.diagnosis import ERROR, WARN

from mgs_twin.diagnosis.monitoring import MONITOR_PORTS, SensorNoise, twin_monitor_params
from ..scenario import RPM_TO_RAD_S
from .reference import ReferenceSettings, TwinContext, TwinReference, steady
from .twin_bag import GEAR, diagnose_twin_windows, summary

#: The study's twin: the default parameter set with the speed loop allowed to 1800 rpm
#: (SpeedLoopParams.max_speed; the rig's rating is 1500 rpm, the issue studies 300-1800).
STUDY_CONTEXT = TwinContext(parameters={"controller": {"max_speed": 1800.0 * RPM_TO_RAD_S}},
                            source="the default parameter set, controller max_speed 1800 rpm")
GRID_RPM = (500.0, 1000.0, 1500.0)
GRID_NM = (2.0, 5.0, 8.0)


def draw_points(n: int, seed: int, rpm=(300.0, 1800.0), nm=(1.0, 9.0),
                min_grid_rpm: float = 50.0, min_grid_nm: float = 0.5) -> List[Tuple[float, float]]:
    """``n`` operating points (speed [rpm], load [N*m]) uniform over the box, seeded;
    a draw within ``min_grid_rpm`` and ``min_grid_nm`` of a grid point is drawn again."""
    rng = np.random.default_rng(seed)
    out: List[Tuple[float, float]] = []
    while len(out) < n:
        s, l = float(rng.uniform(*rpm)), float(rng.uniform(*nm))
        if any(abs(s - gs) < min_grid_rpm and abs(l - gl) < min_grid_nm for gs in GRID_RPM for gl in GRID_NM):
            continue
        out.append((round(s, 1), round(l, 2)))
    return out


@dataclass
class RunOutcome:
    """One run (operating point, crack depth) diagnosed.

    levels : gear-mesh level per steady window; scores : (z, m) per steady window
    (largest fault score, number of fault indicators); summary : twin_bag.summary.
    """

    rpm: float
    load: float
    crack: float
    levels: List[str]
    scores: List[Tuple[float, int]]
    summary: Dict[str, Any]


@dataclass
class StudyResult:
    runs: List[RunOutcome] = field(default_factory=list)
    references: List[TwinReference] = field(default_factory=list)
    wall_s: float = 0.0
    bag_sim_s: float = 0.0
    costs: List[Tuple[float, float]] = field(default_factory=list)   # (sim s, wall s) per reference, when loaded

    def at(self, crack: float) -> List[RunOutcome]:
        return [r for r in self.runs if r.crack == crack]


def recorded_values(ctx: TwinContext, rpm: float, load: float, crack: float, seed: int, duration_s: float):
    """The monitor ports' values of one batch run, in stamp order (what a bag of the run holds)."""
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import run_batch
    sc = ctx.scenario(rpm, load, crack, duration_s, seed)
    vals: List[Tuple[str, int, Any]] = []

    def sink(port, stamp, value):
        if port in MONITOR_PORTS:
            vals.append((port, stamp, value))

    run_batch(build_models(("controller", "motor", "gearbox"), sc, parameters=ctx.parameters or None), sc,
              sink=sink, keep=())
    return vals, sc.duration_ns * 1e-9


def run_study(points: Sequence[Tuple[float, float]], cracks: Sequence[float] = (0.0, 0.1, 0.25, 0.5, 0.75),
              windows: int = 12, settings: ReferenceSettings = ReferenceSettings(), bag_seed: int = 7,
              table: Optional[BaselineTable] = None, ctx: TwinContext = STUDY_CONTEXT,
              log: Callable[[str], None] = print, save=None) -> StudyResult:
    """Each point × each crack depth: a run of ``settings.settle_s`` + ``windows``
    windows (noise seed ``bag_seed`` + point index), diagnosed against the twin's
    prediction (``table=None``) or ``table``.  References are made once per point."""
    params = twin_monitor_params()
    res = StudyResult()
    t0 = time.monotonic()
    for i, (rpm, load) in enumerate(points):
        window_s = params.revolutions_per_window * 60.0 / rpm
        duration = settings.settle_s + (windows + 1.5) * window_s
        for crack in cracks:
            vals, sim = recorded_values(ctx, rpm, load, crack, bag_seed + i, duration)
            res.bag_sim_s += sim
            out = diagnose_twin_windows(lambda: iter(vals), ctx, SensorNoise(seed=bag_seed + i), baseline=table,
                                        settings=settings, params=params, cache=res.references,
                                        log=lambda m: None)
            settle_ns = int(settings.settle_s * 1e9)
            keep = set(id(r) for r in steady(out["windows"], settle_ns))
            pairs = [(r, zm) for r, zm in zip(out["windows"], out["gear_stat"]) if id(r) in keep]
            st = [r for r, _ in pairs]
            levels = [r.diagnosis.levels.get(GEAR) for r in st]
            scores = [zm for _, zm in pairs]
            summ = summary(st, out["cost"])
            res.runs.append(RunOutcome(rpm, load, crack, levels, scores, summ))
            lv = summ["gear_mesh_levels"]
            est = summ["crack_estimate"]
            log(f"  {rpm:7.1f} rpm {load:5.2f} N*m crack {crack:4.2f}: {len(st):3d} steady windows, gear mesh "
                f"OK {lv['OK']} WARN {lv['WARN']} ERROR {lv['ERROR']} UNKNOWN {lv['UNKNOWN']}, median z "
                f"{np.median([z for z, _ in scores]) if scores else math.nan:.1f}"
                + (f", crack {est:.2f} [{summ['crack_interval'][0]:.2f}, {summ['crack_interval'][1]:.2f}]"
                   if est is not None else "") + f"  ({time.monotonic() - t0:.0f} s)")
        if save is not None:              # after every point: a share interrupted keeps what it did
            res.wall_s = time.monotonic() - t0
            save_result(res, save)
    res.wall_s = time.monotonic() - t0
    return res


def roc(result: StudyResult, crack: float, thresholds: Optional[np.ndarray] = None
        ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(thresholds, false-alarm rate, detection rate) of the rule "largest fault score
    >= t" over the steady windows: healthy runs for the false alarms, runs at ``crack``
    for the detections (windows without a reference count as not alarmed)."""
    h = np.array([z for r in result.at(0.0) for z, _ in r.scores], dtype=float)
    c = np.array([z for r in result.at(crack) for z, _ in r.scores], dtype=float)
    h, c = np.nan_to_num(h, nan=-np.inf), np.nan_to_num(c, nan=-np.inf)
    if thresholds is None:
        fin = np.concatenate([h[np.isfinite(h)], c[np.isfinite(c)]])
        thresholds = np.unique(np.concatenate([fin, [np.inf]]))[::-1] if fin.size else np.array([np.inf])
    fa = np.array([(h >= t).mean() if h.size else math.nan for t in thresholds])
    det = np.array([(c >= t).mean() if c.size else math.nan for t in thresholds])
    return thresholds, fa, det


def verdict_rates(result: StudyResult, crack: float, warn_sigma: float = 3.0) -> Tuple[float, float]:
    """(false-alarm rate, detection rate) per window of the shipped verdict (WARN or
    ERROR) on the healthy runs and the runs at ``crack``."""
    def rate(runs):
        lv = [l for r in runs for l in r.levels]
        return sum(l in (WARN, ERROR) for l in lv) / len(lv) if lv else math.nan
    return rate(result.at(0.0)), rate(result.at(crack))


def save_result(res: StudyResult, path) -> None:
    """The per-window outcome (no references) as JSON, to merge the shares of a study."""
    import json
    doc = {"wall_s": res.wall_s, "bag_sim_s": res.bag_sim_s,
           "costs": [(r.sim_s, r.wall_s) for r in res.references] + list(res.costs),
           "runs": [{"rpm": r.rpm, "load": r.load, "crack": r.crack, "levels": r.levels,
                     "scores": [[None if not math.isfinite(z) else z, m] for z, m in r.scores],
                     "summary": {k: v for k, v in r.summary.items() if k != "reference_cost"}} for r in res.runs]}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(doc, f)


def load_result(path) -> StudyResult:
    import json
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    res = StudyResult(wall_s=doc["wall_s"], bag_sim_s=doc["bag_sim_s"], costs=[tuple(c) for c in doc["costs"]])
    for r in doc["runs"]:
        res.runs.append(RunOutcome(r["rpm"], r["load"], r["crack"], r["levels"],
                                   [(math.nan if z is None else z, m) for z, m in r["scores"]], r["summary"]))
    return res
