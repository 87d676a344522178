"""The healthy baseline table and the crack calibration, from the twin's own runs.

``mgs sweep`` (this module's :func:`sweep`) runs the batch twin (no ROS, the
same models and schedule as a ROS run) healthy over a grid of motor speed and
brake load, and cracked over a ladder of depths at one operating point; it
feeds the condition monitor exactly as the monitor node does and writes

* ``healthy_baseline.json``: indicator mean and spread per (speed, load)
  (``mgs_monitor.baseline.BaselineTable``), the default reference of the
  diagnosis, so a gearbox cracked from the first second is still diagnosed;
* ``crack_calibration.json``: each indicator's change against the healthy
  mean at the same operating point (dB, or the log ratio) against crack depth
  ratio, on crack ladders at a grid of operating points, for the indicators
  that change monotonically with depth at every one of them
  (``mgs_monitor.baseline.RelativeCrackCalibration``), the crack-severity
  estimate anywhere in the table.

The shipped files live in ``ros2_ws/baselines/``; they were made with
``mgs sweep --duration 3`` (``ros2_ws/studies/baseline.yaml``: 3 s per run,
noise seeds 0, 1, 2) — re-create them after changing the physics, the
indicators or the sensor model (monitoring.SensorNoise).
"""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from mgs_monitor.baseline import (REL_CAL_FORMAT, BaselineTable, CrackCalibration, RelativeCrackCalibration,
                                  load_baseline_table)
from mgs_monitor.monitor import ConditionMonitor, WindowResult

from mgs_twin.diagnosis.monitoring import (DEFAULT_NOISE, MONITOR_PORTS, SensorNoise, feed, steady_windows,
                                           twin_monitor_params)
from mgs_twin.lockstep.participants import build_models
from mgs_twin.scenario import RPM_TO_RAD_S, Scenario, parse_scenario
from mgs_twin.lockstep.schedule import run_batch

BASELINE_FILE = "healthy_baseline.json"
CALIBRATION_FILE = "crack_calibration.json"
#: Seconds dropped at the start of each sweep run: the start-up transient.
SETTLE_S = 0.8
#: Noise seeds of the sweep (monitoring.SensorNoise): each operating point is run once per seed.
SWEEP_SEEDS = (0, 1, 2)
#: A calibrated indicator changes over the crack ladder by more than this many healthy spreads.
CAL_MIN_SIGMA = 3.0
#: The shipped grid (ros2_ws/studies/baseline.yaml): speed references [rpm], geometric (ratio
#: 5^(1/7), even in log speed, the table's interpolation axis) from 300 rpm to the speed loop's
#: 1500 rpm; brake torques [N*m] over 0.5-10 N*m; crack ladders on a 3 x 3 sub-grid.
GRID_RPM = (300.0, 380.0, 475.0, 600.0, 750.0, 950.0, 1200.0, 1500.0)
GRID_NM = (0.5, 1.25, 2.5, 3.75, 5.0, 6.25, 7.5, 8.75, 10.0)
LADDER_RPM = (300.0, 600.0, 1500.0)
LADDER_NM = (1.25, 5.0, 8.75)
DEPTHS = (0.0, 0.25, 0.5, 0.75)


def shipped_dir() -> Path:
    """The folder of the shipped baselines (``ros2_ws/baselines``; package data, :mod:`mgs_twin.shipped`)."""
    from mgs_twin.shipped import shipped_path
    return shipped_path("baselines")


def load_shipped(folder: Optional[Path] = None) -> Tuple[Optional[BaselineTable], List[CrackCalibration]]:
    """The shipped baseline table and calibrations (None / [] when not generated yet).

    A calibration file of the relative format (:func:`write_tables`) gives
    ``RelativeCrackCalibration``s; one of the former absolute format (a ladder at
    one point) ``CrackCalibration``s."""
    folder = shipped_dir() if folder is None else Path(folder)
    table = load_baseline_table(folder / BASELINE_FILE) if (folder / BASELINE_FILE).is_file() else None
    cals: List = []
    path = folder / CALIBRATION_FILE
    if path.is_file():
        doc = json.loads(path.read_text())
        if doc.get("format") == REL_CAL_FORMAT:
            lad = doc["ladder"]
            for c in doc["calibrations"]:
                cals.append(RelativeCrackCalibration.from_json(c, lad["speeds_rad_s"], lad["loads_nm"],
                                                               lad["depths"]))
        else:
            for c in doc["calibrations"]:
                cals.append(CrackCalibration(c["indicator"], c["depths"], c["values"]))
    return table, cals


def operating_scenario(speed_rpm: float, load_nm: float, crack: float, duration_s: float,
                       seed: int = 0) -> Scenario:
    text = (f"name: sweep\nduration_s: {duration_s}\nstep_us: 1000\nseed: {seed}\n"
            f"schedule:\n  - at_s: 0.0\n    speed_rpm: {speed_rpm}\n    load_nm: {load_nm}\n"
            f"    crack: {crack}\n")
    return parse_scenario(text, source="sweep")


def monitored_batch_run(scenario: Scenario, monitor: ConditionMonitor,
                        settle_s: float = 0.0, noise: Optional[SensorNoise] = None,
                        vibration: bool = True, encoder_noise: float = 0.0,
                        parameters: Optional[Dict[str, Dict]] = None,
                        tap=None) -> List[WindowResult]:
    """Run ``scenario`` in the batch runner, feeding ``monitor`` as the monitor node
    does; messages stamped before ``settle_s`` are not fed.

    noise : the sensor model (monitoring.SensorNoise); default: the twin's
        default levels seeded with ``scenario.seed``.
    vibration : False feeds no vibration (current-only monitoring).
    encoder_noise : std of the drive's encoder angle noise [rad]
        (mgs_motor DriveParams.encoder_noise, seeded with ``scenario.seed``);
        0 = the twin's default (off).
    parameters : per-participant parameter overrides (mgs_twin.config), e.g. a bag's.
    tap : called as ``tap(port, stamp_ns, value)`` with every output (e.g. a bag writer).
    """
    models = build_models(("controller", "motor", "gearbox"), scenario, parameters=parameters or None)
    if encoder_noise:
        from mgs_motor.drive import Drive
        models = [Drive(replace(m.params, encoder_noise=float(encoder_noise))) if m.name == "motor" else m
                  for m in models]
    if noise is None:
        noise = replace(DEFAULT_NOISE, seed=scenario.seed)
    settle_ns = int(settle_s * 1e9)
    results: List[WindowResult] = []

    def sink(port, stamp, value):
        if tap is not None:
            tap(port, stamp, value)
        if port in MONITOR_PORTS and stamp >= settle_ns:
            feed(monitor, port, stamp, value, noise, vibration)
            results.extend(monitor.poll())

    run_batch(models, scenario, sink=sink, keep=())
    return results


def sweep(out_dir: Path, speeds_rpm: Sequence[float] = GRID_RPM, loads_nm: Sequence[float] = GRID_NM,
          depths: Sequence[float] = DEPTHS, duration_s: float = 3.0,
          ladder_rpm: Sequence[float] = LADDER_RPM, ladder_nm: Sequence[float] = LADDER_NM,
          seeds: Sequence[int] = SWEEP_SEEDS, log=print) -> Tuple[Path, Path]:
    """Run the sweep serially and write the two files into ``out_dir`` (what
    ``mgs study ros2_ws/studies/baseline.yaml`` computes on Dask, byte for byte).

    Every healthy operating point (``speeds_rpm`` × ``loads_nm``) is run once per noise
    seed (``seeds``: the sensor noise of monitoring.SensorNoise, the twin's default
    levels), so the baseline spread holds the measurement noise and the run-to-run
    scatter; windows before ``SETTLE_S`` and transient windows are left out.  The crack
    ladders run at every point of ``ladder_rpm`` × ``ladder_nm`` with the same seeds, at
    the depths of ``depths`` after the first (0: healthy, whose windows are the healthy
    grid's at that point when it is a grid point, else a run of its own); the calibration
    is :func:`write_tables`'s.
    """
    def windows_at(sp, ld, d):
        res: List[WindowResult] = []
        for seed in seeds:
            mon = ConditionMonitor(twin_monitor_params())
            res += steady_windows(monitored_batch_run(operating_scenario(sp, ld, d, duration_s, seed), mon, SETTLE_S))
        return res

    samples: Dict[Tuple[float, float], List[Dict[str, float]]] = {}
    units: Dict[str, str] = {}
    for sp in speeds_rpm:
        for ld in loads_nm:
            res = windows_at(sp, ld, 0.0)
            log(f"healthy {sp:g} rpm, {ld:g} N*m: {len(res)} steady windows over {len(seeds)} seeds")
            samples[(sp * RPM_TO_RAD_S, ld)] = [r.indicators for r in res]
            for r in res:
                units.update(r.units)
    ladders: Dict[Tuple[float, float], Dict[float, List[Dict[str, float]]]] = {}
    for sp in ladder_rpm:
        for ld in ladder_nm:
            by_depth = ladders.setdefault((sp, ld), {})
            for d in depths:
                if d == 0.0 and (sp * RPM_TO_RAD_S, ld) in samples:
                    continue
                res = windows_at(sp, ld, d)
                log(f"crack {d:g} at {sp:g} rpm, {ld:g} N*m: {len(res)} windows")
                by_depth[d] = [r.indicators for r in res]
    return write_tables(out_dir, samples, units, ladders, seeds, duration_s, log)


def write_tables(out_dir: Path, samples: Dict[Tuple[float, float], List[Dict[str, float]]],
                 units: Dict[str, str],
                 ladders: Dict[Tuple[float, float], Dict[float, List[Dict[str, float]]]],
                 seeds: Sequence[int], duration_s: float, log=print) -> Tuple[Path, Path]:
    """Write the two files from the steady windows' indicators (what :func:`sweep` ran).

    samples : {(speed [rad/s], load [N*m]): [indicator dict per steady healthy window]},
    a full grid; units : indicator -> unit (of the healthy windows); ladders :
    {(speed [rpm], load [N*m]): {crack depth [1]: [indicator dict per steady window]}},
    the ladder points a full grid, each with the same depths in increasing order; depth 0
    may be left out at a point of the healthy grid (its healthy windows are used).
    ``mgs study`` builds the same from its table (mgs_twin.study.baseline).

    The table interpolates in log speed.  The calibration: at each ladder point the
    depth-mean of every indicator, its change against the healthy mean there
    (``RelativeCrackCalibration``: dB for indicators in dB, else the log ratio), and the
    healthy spread in the same unit with the diagnosis' floors (MonitorParams
    spread_floor_db, spread_floor_rel); kept are the indicators whose total change has one
    direction at every ladder point and exceeds ``CAL_MIN_SIGMA`` healthy spreads at one
    of them at least; at a window's operating point an indicator estimates only where its
    interpolated change exceeds ``CAL_MIN_SIGMA`` interpolated spreads
    (``RelativeCrackCalibration.from_ladders``, ``.informative``).

    Raises ValueError naming what is wrong: a missing grid point, ladder points that are
    not a full grid, differing depths, depth 0 missing off the healthy grid.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = BaselineTable.from_samples(samples, units, speed_scale="log")
    p0 = twin_monitor_params()
    table.rig = {"name": "mgs_twin", "gear_stages": [[p0.z_pinion, p0.z_gear]],
                 "source": "the twin's default parameter set (mgs sweep)"}
    table.save(out_dir / BASELINE_FILE)
    l_rpm = sorted({k[0] for k in ladders})
    l_nm = sorted({k[1] for k in ladders})
    full: Dict[Tuple[float, float], Dict[float, List[Dict[str, float]]]] = {}
    depths: Optional[List[float]] = None
    for sp in l_rpm:
        for ld in l_nm:
            if (sp, ld) not in ladders:
                raise ValueError(f"crack ladder at {sp:g} rpm, {ld:g} N*m missing: the ladder points must "
                                 f"form a full grid ({l_rpm} rpm x {l_nm} N*m)")
            by_depth = dict(ladders[(sp, ld)])
            if 0.0 not in by_depth:
                key = (sp * RPM_TO_RAD_S, ld)
                if key not in samples:
                    raise ValueError(f"crack ladder at {sp:g} rpm, {ld:g} N*m: no depth 0 and not a point of "
                                     f"the healthy grid")
                by_depth[0.0] = samples[key]
            ds = sorted(by_depth)
            if depths is None:
                depths = ds
            if ds != depths or ds[0] != 0.0 or len(ds) < 2:
                raise ValueError(f"crack ladder at {sp:g} rpm, {ld:g} N*m: depths {ds}, expected the same "
                                 f"increasing depths from 0 at every point ({depths})")
            full[(sp, ld)] = {d: by_depth[d] for d in ds}
    assert depths is not None
    names = set.intersection(*(set(k for s in v for k in s) for lad in full.values() for v in lad.values()))
    cals = []
    shape = (len(l_rpm), len(l_nm), len(depths))
    for name in sorted(names):
        if name.startswith("op."):
            continue
        kind = "db" if units.get(name, "").startswith("dB") else "log_ratio"
        vals = np.empty(shape)
        sig = np.empty(shape[:2])
        for i, sp in enumerate(l_rpm):
            for j, ld in enumerate(l_nm):
                lad = full[(sp, ld)]
                vals[i, j] = [float(np.mean([s[name] for s in lad[d] if name in s])) for d in depths]
                h = np.array([s[name] for s in lad[0.0] if name in s])
                sd = float(h.std(ddof=1)) if h.size > 1 else 0.0
                mu = vals[i, j, 0]
                sig[i, j] = (max(sd, p0.spread_floor_db) if kind == "db"
                             else max(sd / abs(mu) if mu else math.inf, p0.spread_floor_rel))
        c = RelativeCrackCalibration.from_ladders(name, kind, [sp * RPM_TO_RAD_S for sp in l_rpm], l_nm,
                                                  depths, vals, sig, CAL_MIN_SIGMA)
        if c is not None:
            cals.append(c.to_json())
    path = out_dir / CALIBRATION_FILE
    path.write_text(json.dumps({"format": REL_CAL_FORMAT,
                                "ladder": {"speeds_rpm": l_rpm, "speeds_rad_s": [sp * RPM_TO_RAD_S for sp in l_rpm],
                                           "loads_nm": l_nm, "depths": list(map(float, depths))},
                                "seeds": list(seeds), "duration_s": duration_s,
                                "calibrations": cals}, indent=1))
    log(f"wrote {out_dir / BASELINE_FILE} and {path} ({len(cals)} indicators calibrated: one direction at every ladder point)")
    return out_dir / BASELINE_FILE, path
