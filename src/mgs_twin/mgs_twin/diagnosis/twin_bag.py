"""``mgs diagnose BAG`` for a bag the twin recorded: each window against the twin's
own healthy prediction at the operating point the monitor measured.

Steps (:func:`diagnose_twin_windows` does 2-5 on any stream of port values):

1. what the twin was (:func:`context_from_bag`: the stored scenario's step,
   controller and noise seed, the parameter overrides, the tooth counts);
2. a first pass of the monitor over the recording, without a reference: the
   windows, their measured operating points (window-mean motor speed and
   output coupling torque, ``op.speed_ref`` / ``op.load_torque``) and which are
   steady;
3. the steady windows grouped into operating points (a window joins the first
   group whose median lies within the reference coverage, else starts one);
4. a :class:`~.reference.TwinReference` at each group's median operating
   point (the batch twin, healthy, over a few noise seeds);
5. a second pass scoring every window against the reference that covers its
   operating point (UNKNOWN naming the point where none does), and for the
   windows with a gear-mesh WARN or ERROR the crack depth from the ladder at
   that point, with its interval.

Moving average: the gear-mesh verdict of a steady window is made on the mean
of its indicators over it and the up to ``average_windows`` − 1 steady
windows before it at the same reference (a moving-average control chart,
Montgomery, *Introduction to Statistical Quality Control*, 2009, §9.2), with
the spread of a mean of k windows, s_w² (1/k + 1/n) + Δ_s² + Δ_l²
(reference.TwinReference.averaged); the floors stay.  The windows' noise is
independent, so the mean's window-to-window scatter is s_w/√k; measured on
the tuning points (seed 11): at 1202 rpm, 1.23 N*m a 50 % crack reached only
z ≈ 4 (limit 3.76) in single windows.  A transient, a gap or a change of
reference restarts the average.

With ``--baseline FILE`` (a :class:`~mgs_monitor.baseline.BaselineTable`)
that table is the reference instead (its spread includes its leave-one-out
interpolation error; outside its grid UNKNOWN); a table that records another
gearbox's tooth counts (``"rig": {"gear_stages": [[z_in, z_out], ...]}``) is
refused, naming both; the severity is then not calibrated.

The cost is stated in the report: seconds of batch twin per second of bag
(``reference_cost``).
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np
import yaml
from mgs_monitor.baseline import BaselineTable, load_baseline_table
from mgs_monitor.diagnosis import ERROR, UNKNOWN, WARN, diagnose, fault_score
from mgs_monitor.monitor import ConditionMonitor, MonitorParams, WindowResult

from mgs_twin.diagnosis.monitoring import SensorNoise, feed, is_steady, steady_windows, twin_monitor_params
from ..scenario import RPM_TO_RAD_S, ScenarioError, parse_scenario
from .reference import (ReferenceSet, ReferenceSettings, TwinContext, TwinReference, build_twin_reference,
                        estimate_crack)

GEAR = "gear mesh"
NOT_CALIBRATED = "severity not calibrated: {why}"


class BaselineMismatch(ValueError):
    """A reference made on another rig or gearbox than the recording's (names both)."""


def _find(d: Any, key: str):
    if isinstance(d, dict):
        if key in d:
            return d[key]
        for v in d.values():
            r = _find(v, key)
            if r is not None:
                return r
    return None


def context_from_bag(meta: Optional[Dict[str, str]], name: str) -> Tuple[TwinContext, int]:
    """(the twin that recorded the bag, its noise seed) from the bag's ``mgs_twin`` metadata.

    Raises ValueError naming the bag and the field when the stored record does not parse.
    """
    sc = parse_scenario(meta["scenario"], source=f"{name}: stored scenario")
    try:
        overrides = yaml.safe_load(meta.get("parameter_overrides", "") or "{}") or {}
        params = yaml.safe_load(meta.get("parameters", "") or "{}") or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"{name}: the stored parameter set does not parse: {exc}") from None
    if not isinstance(overrides, dict):
        raise ValueError(f"{name}: stored parameter_overrides is {type(overrides).__name__}, not a mapping")
    zp, zg = _find(params, "z_pinion"), _find(params, "z_gear")
    geometry = {"z_pinion": int(zp) if zp is not None else 55, "z_gear": int(zg) if zg is not None else 75}
    step_us = int(round(sc.step_ns / 1000))
    return TwinContext(step_us=step_us, controller=sc.controller, parameters=overrides, geometry=geometry,
                       source=f"{name}: stored scenario and parameters"), sc.seed


def check_geometry(table: BaselineTable, path: Any, ctx: TwinContext) -> None:
    """Refuse a reference table recorded on another gearbox (BaselineMismatch naming both)."""
    rig = getattr(table, "rig", None) or {}
    stages = rig.get("gear_stages")
    if stages is None:
        return
    mine = [[ctx.geometry["z_pinion"], ctx.geometry["z_gear"]]]
    if [list(map(int, s)) for s in stages] != mine:
        raise BaselineMismatch(
            f"{path}: the reference was made on rig {rig.get('name', '?')!r} with gear stages {stages} "
            f"(teeth in, out); the recording's gearbox has {mine} ({ctx.source}): refused, a reference "
            f"from another rig or geometry does not apply")


def settled(results: Sequence[WindowResult]) -> List[WindowResult]:
    """The steady windows whose previous window (in the recording) was steady too.

    Measured (study seed 12, 1305.7 rpm, 1.92 N*m): the window at 0.61 s, steady by the
    monitor's rule (speed within 0.5 %, i_q within 1 %) between two transient ones, was
    still in the start-up overshoot (1312.8 rpm) and scored gear mesh ERROR (+7.5 σ on
    vib.ser_mesh3) against the twin run at that speed.
    """
    def ok(r):
        return r.valid and not any(v.startswith("transient") for v in r.diagnosis.reasons.values())
    return [r for prev, r in zip(results, results[1:]) if ok(prev) and ok(r)]


def _group(points: Sequence[Tuple[float, float]], settings: ReferenceSettings) -> List[List[int]]:
    """Indices of ``points`` (speed [rad/s], load [N*m]) grouped: a point joins the first
    group whose median is within the reference coverage of it, else starts a group."""
    groups: List[List[int]] = []
    centres: List[Tuple[float, float]] = []
    for i, (s, l) in enumerate(points):
        for k, (cs, cl) in enumerate(centres):
            if abs(s - cs) <= settings.speed_tol_rel * cs and abs(l - cl) <= settings.load_tol(cl):
                groups[k].append(i)
                centres[k] = (float(np.median([points[j][0] for j in groups[k]])),
                              float(np.median([points[j][1] for j in groups[k]])))
                break
        else:
            groups.append([i])
            centres.append((s, l))
    return groups


def _monitor_pass(values: Callable[[], Iterable[Tuple[str, int, Any]]], params: MonitorParams,
                  source, noise: SensorNoise, t_from_ns: Optional[int], t_to_ns: Optional[int],
                  feeder: Optional[Callable[[ConditionMonitor], Callable[[str, int, Any], None]]] = None
                  ) -> List[WindowResult]:
    mon = ConditionMonitor(params, baseline=source)
    push = feeder(mon) if feeder is not None else (lambda port, stamp, value: feed(mon, port, stamp, value, noise))
    out: List[WindowResult] = []
    for port, stamp, value in values():
        push(port, stamp, value)
        out.extend(mon.poll())
    return [r for r in out if (t_from_ns is None or r.t_start_ns >= t_from_ns)
            and (t_to_ns is None or r.t_end_ns <= t_to_ns)]


def diagnose_twin_windows(values: Callable[[], Iterable[Tuple[str, int, Any]]], ctx: TwinContext,
                          noise: SensorNoise, *, baseline: Optional[BaselineTable] = None,
                          settings: ReferenceSettings = ReferenceSettings(),
                          params: Optional[MonitorParams] = None, t_from_s: Optional[float] = None,
                          t_to_s: Optional[float] = None, cache: Optional[List[TwinReference]] = None,
                          log: Callable[[str], None] = print,
                          feeder: Optional[Callable[[ConditionMonitor], Callable[[str, int, Any], None]]] = None
                          ) -> Dict[str, Any]:
    """The module docstring's steps 2-5 over ``values()`` (a callable returning the
    recording's (port, stamp [ns], value) in stamp order; called twice).

    cache : references made before (reused when they cover a group; new ones are
        appended), e.g. over the bags of one study.
    feeder : given each pass's monitor, the function pushing one (port, stamp, value)
        into it; default :func:`~mgs_twin.diagnosis.monitoring.feed` through ``noise``
        (a live bag's rig messages: mgs_twin.diagnosis.live_bag).
    Returns {"windows": [WindowResult], "references": [TwinReference | None per
    window], "cost": {...}, "uncovered": {...}}.
    """
    params = params or twin_monitor_params(ctx.step_us * 1000, z_pinion=ctx.geometry["z_pinion"],
                                           z_gear=ctx.geometry["z_gear"])
    f_ns = None if t_from_s is None else int(t_from_s * 1e9)
    t_ns = None if t_to_s is None else int(t_to_s * 1e9)
    t0 = time.monotonic()
    refs: List[TwinReference] = []
    uncovered: Dict[Tuple[float, float], str] = {}
    source: Any = baseline
    if baseline is None:
        first = _monitor_pass(values, params, None, noise, None, None, feeder)
        st = [r for r in settled(first) if (f_ns is None or r.t_start_ns >= f_ns)
              and (t_ns is None or r.t_end_ns <= t_ns)]
        points = [(r.indicators["op.speed_ref"], r.indicators["op.load_torque"]) for r in st]
        cache = cache if cache is not None else []
        for g in _group(points, settings):
            sp = float(np.median([points[i][0] for i in g]))
            ld = float(np.median([points[i][1] for i in g]))
            until = max(st[i].t_end_ns for i in g) * 1e-9
            hit = next((r for r in cache if r.covers(sp, ld) and r.ctx == ctx), None)
            if hit is None:
                try:
                    hit = build_twin_reference(ctx, sp, ld, settings, params, log=log, until_s=until)
                except (ValueError, ScenarioError) as exc:
                    uncovered[(sp, ld)] = str(exc)
                    log(f"no reference at {sp / RPM_TO_RAD_S:.1f} rpm, {ld:.3f} N*m: {exc}")
                    continue
                cache.append(hit)
            refs.append(hit)
        source = ReferenceSet(refs, uncovered)
    results = _monitor_pass(values, params, source, noise, None, None, feeder)
    calm = set(id(r) for r in settled(results))
    for i, r in enumerate(results):
        d = r.diagnosis
        if r.valid and id(r) not in calm and not any(v.startswith("transient") for v in d.reasons.values()):
            why = ("settling: the first steady window after a transient (or the recording's start) is not "
                   "diagnosed (the start-up overshoot still decays in it)")
            results[i] = dataclasses.replace(r, diagnosis=dataclasses.replace(
                d, levels={k: UNKNOWN for k in d.levels}, reasons={**{k: why for k in d.levels},
                                                                   **({"data": d.reasons["data"]} if "data" in d.reasons else {})},
                crack_estimate=None))
    used: List[Optional[TwinReference]] = []
    out: List[WindowResult] = []
    stats: List[Tuple[float, int]] = []
    run: List[WindowResult] = []
    for r in results:
        ref = None
        if isinstance(source, ReferenceSet) and r.valid and "op.speed_ref" in r.indicators:
            ref = source.find(r.indicators["op.speed_ref"], r.indicators["op.load_torque"])
        d = r.diagnosis
        if ref is None or not is_steady(r) or d.levels.get(GEAR) == UNKNOWN:
            run = []
        else:
            if run and used[-1] is not ref:
                run = []
            run = (run + [r])[-settings.average_windows:]
        if ref is not None and run:
            # the moving average of the run's fault indicators against the reference's spread
            # for a mean of k windows (module docstring)
            k = len(run)
            names = [q for q in r.indicators if all(q in w.indicators for w in run)]
            avg = {q: float(np.mean([w.indicators[q] for w in run])) for q in names}
            refk = ref.averaged(k)
            note = ref.describe() + (f"; mean of the last {k} steady windows" if k > 1 else "")
            dk = diagnose(avg, r.units, refk, note, params.warn_sigma, params.error_sigma, params.spread_floor_rel,
                          params.spread_floor_db, {}, None, {}, "", params.two_sided)
            d = dataclasses.replace(d, levels={**d.levels, GEAR: dk.levels[GEAR]},
                                    reasons={**d.reasons, GEAR: dk.reasons[GEAR]},
                                    suspect={**d.suspect, **({GEAR: dk.suspect[GEAR]} if GEAR in dk.suspect else {})})
            z, m, _ = fault_score(avg, r.units, refk, params.spread_floor_rel, params.spread_floor_db)
            stats.append((z, m))
        else:
            stats.append((math.nan, 0))
        lvl = d.levels.get(GEAR)
        if lvl in (WARN, ERROR):
            if ref is None:
                d = dataclasses.replace(d, severity=NOT_CALIBRATED.format(
                    why="the reference is a table, not the twin's prediction at this point"
                    if baseline is not None else "no twin reference at this point"))
            else:
                cal = ref.calibration(log=log)
                est, iv, names = estimate_crack(r.indicators, cal)
                if est is None:
                    d = dataclasses.replace(d, severity=NOT_CALIBRATED.format(
                        why=f"no fault indicator changes monotonically with depth at "
                            f"{ref.speed / RPM_TO_RAD_S:.1f} rpm, {ref.load:.3f} N*m"))
                else:
                    d = dataclasses.replace(d, crack_estimate=est, crack_interval=iv, severity=(
                        f"crack depth {est:.2f} ({iv[0]:.2f}-{iv[1]:.2f}) from the twin's crack ladder at "
                        f"{ref.speed / RPM_TO_RAD_S:.1f} rpm, {ref.load:.3f} N*m (median over "
                        f"{len(names)} calibrated fault indicators: {', '.join(names)})"))
        else:
            d = dataclasses.replace(d, crack_estimate=None)
        out.append(dataclasses.replace(r, diagnosis=d))
        used.append(ref)
    inside = [i for i, r in enumerate(out) if (f_ns is None or r.t_start_ns >= f_ns)
              and (t_ns is None or r.t_end_ns <= t_ns)]
    out, used, stats = [out[i] for i in inside], [used[i] for i in inside], [stats[i] for i in inside]
    wall = time.monotonic() - t0
    span = (out[-1].t_end_ns - out[0].t_start_ns) * 1e-9 if out else 0.0
    sim = sum(r.sim_s for r in refs)
    cost = {"batch_twin_s": sim, "reference_wall_s": sum(r.wall_s for r in refs), "diagnosis_wall_s": wall,
            "bag_s": span, "batch_twin_s_per_bag_s": sim / span if span else math.nan}
    return {"windows": out, "references": used, "cost": cost, "uncovered": uncovered, "source": source,
            "gear_stat": stats}


def window_dict(r: WindowResult, ref: Optional[TwinReference]) -> Dict[str, Any]:
    """One window of the report: the monitor's view plus the reference used, the suspect
    and the severity."""
    from mgs_twin.diagnosis.monitoring import result_to_dict
    d = result_to_dict(r)
    if ref is not None:
        d["reference_point"] = {"speed_rpm": ref.speed / RPM_TO_RAD_S, "load_nm": ref.load}
    return d


def summary(windows: Sequence[WindowResult], cost: Dict[str, float]) -> Dict[str, Any]:
    """Counts per gear-mesh level over the steady windows, the suspect and the crack estimate."""
    st = steady_windows(windows)
    counts = {lv: sum(r.diagnosis.levels.get(GEAR) == lv for r in st) for lv in ("OK", WARN, ERROR, UNKNOWN)}
    alarmed = [r for r in st if r.diagnosis.levels.get(GEAR) in (WARN, ERROR)]
    est = [r.diagnosis.crack_estimate for r in alarmed if r.diagnosis.crack_estimate is not None]
    lo = [r.diagnosis.crack_interval[0] for r in alarmed if r.diagnosis.crack_interval]
    hi = [r.diagnosis.crack_interval[1] for r in alarmed if r.diagnosis.crack_interval]
    suspects: Dict[str, int] = {}
    for r in alarmed:
        s = r.diagnosis.suspect.get(GEAR)
        if s:
            suspects[s] = suspects.get(s, 0) + 1
    return {"steady_windows": len(st), "gear_mesh_levels": counts,
            "suspect": max(suspects, key=suspects.get) if suspects else None,
            "crack_estimate": float(np.median(est)) if est else None,
            "crack_interval": [float(np.median(lo)), float(np.median(hi))] if est else None,
            "severity": (alarmed[-1].diagnosis.severity if alarmed else "no fault indicated"),
            "reference_cost": cost}


def diagnose_twin_bag(bag_dir: Path, meta: Dict[str, str], ports: Dict[str, str], *,
                      baseline_path: Optional[Path] = None, t_from_s: Optional[float] = None,
                      t_to_s: Optional[float] = None, settings: ReferenceSettings = ReferenceSettings(),
                      log: Callable[[str], None] = print) -> Dict[str, Any]:
    """Steps 1-5 of the module docstring for the bag ``bag_dir`` (its ``mgs_twin``
    metadata ``meta``, topic -> monitor port ``ports``)."""
    from ..bag import read_messages
    from mgs_twin.wire.conversions import PORTS
    bag_dir = Path(bag_dir)
    ctx, seed = context_from_bag(meta, bag_dir.name)
    table = None
    if baseline_path is not None:
        try:
            table = load_baseline_table(baseline_path)
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"--baseline {baseline_path}: not a baseline table: {exc}") from None
        check_geometry(table, baseline_path, ctx)
    # fed from the recording's start whatever --from says (windows outside [from, to] are
    # dropped afterwards): NA4's denominator is the running mean of the residual variance
    # over the record's windows (indicators.NA4Baseline), so it depends on what came before,
    # and the reference is fed from its run's start the same way
    hi_ns = None if t_to_s is None else int((t_to_s + 0.05) * 1e9)

    def values():
        for msg in read_messages(bag_dir, topics=list(ports)):
            stamp, value = PORTS[ports[msg.topic]].decode(msg.data)
            if hi_ns is not None and stamp > hi_ns:
                continue
            yield ports[msg.topic], stamp, value

    res = diagnose_twin_windows(values, ctx, SensorNoise(seed=seed), baseline=table, settings=settings,
                                t_from_s=t_from_s, t_to_s=t_to_s, log=log)
    res["context"] = ctx
    return res
