"""The healthy baseline table and the crack calibration, from the twin's own runs.

``mgs sweep`` (this module's :func:`sweep`) runs the batch twin (no ROS, the
same models and schedule as a ROS run) healthy over a grid of motor speed and
brake load, and cracked over a ladder of depths at one operating point; it
feeds the condition monitor exactly as the monitor node does and writes

* ``healthy_baseline.json``: indicator mean and spread per (speed, load)
  (``mgs_monitor.baseline.BaselineTable``), the default reference of the
  diagnosis, so a gearbox cracked from the first second is still diagnosed;
* ``crack_calibration.json``: indicator value against crack depth ratio for
  the indicators that grow monotonically with depth
  (``mgs_monitor.baseline.CrackCalibration``), the crack-severity estimate.

The shipped files live in ``ros2_ws/baselines/``; they were made with
``mgs sweep --duration 3`` (3 s per run, noise seeds 0, 1, 2: 12-39 steady
windows per operating point; ~2.5 min wall) — re-create them after changing
the physics, the indicators or the sensor model (monitoring.SensorNoise).
"""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from mgs_monitor.baseline import BaselineTable, CrackCalibration, load_baseline_table
from mgs_monitor.monitor import ConditionMonitor, MonitorParams, WindowResult

from mgs_twin.diagnosis.monitoring import DEFAULT_NOISE, MONITOR_PORTS, SensorNoise, feed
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


def shipped_dir() -> Path:
    """The folder of the shipped baselines (``ros2_ws/baselines``; package data, :mod:`mgs_twin.shipped`)."""
    from mgs_twin.shipped import shipped_path
    return shipped_path("baselines")


def load_shipped(folder: Optional[Path] = None) -> Tuple[Optional[BaselineTable], List[CrackCalibration]]:
    """The shipped baseline table and calibrations (None / [] when not generated yet)."""
    folder = shipped_dir() if folder is None else Path(folder)
    table = load_baseline_table(folder / BASELINE_FILE) if (folder / BASELINE_FILE).is_file() else None
    cals: List[CrackCalibration] = []
    path = folder / CALIBRATION_FILE
    if path.is_file():
        for c in json.loads(path.read_text())["calibrations"]:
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


def _steady(results: List[WindowResult]) -> List[WindowResult]:
    """Valid windows at a steady operating point (the transient ones are not baseline material)."""
    return [r for r in results if r.valid and not any(
        v.startswith("transient") for v in r.diagnosis.reasons.values())]


def sweep(out_dir: Path, speeds_rpm: Sequence[float] = (500.0, 1000.0, 1500.0),
          loads_nm: Sequence[float] = (2.0, 5.0, 8.0), depths: Sequence[float] = (0.0, 0.25, 0.5, 0.75),
          duration_s: float = 3.0, calibration_point: Tuple[float, float] = (1500.0, 5.0),
          seeds: Sequence[int] = SWEEP_SEEDS, log=print) -> Tuple[Path, Path]:
    """Run the sweep and write the two files into ``out_dir``.

    Every healthy operating point is run once per noise seed (``seeds``: the
    sensor noise of monitoring.SensorNoise, the twin's default levels), so
    the baseline spread holds the measurement noise and the run-to-run
    scatter; windows before ``SETTLE_S`` and transient windows are left out.
    The crack ladder runs at ``calibration_point`` with the same seeds; an
    indicator is calibrated when its depth means are strictly monotone with
    each step at least 5 % of the total change, and the total change exceeds
    ``CAL_MIN_SIGMA`` healthy spreads (the diagnosis' spread floors
    included): a curve through changes buried in the noise would only add
    noise to the crack estimate (the median over the calibrated indicators).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    samples: Dict[Tuple[float, float], List[Dict[str, float]]] = {}
    units: Dict[str, str] = {}
    for sp in speeds_rpm:
        for ld in loads_nm:
            res: List[WindowResult] = []
            for seed in seeds:
                mon = ConditionMonitor(MonitorParams())
                res += _steady(monitored_batch_run(operating_scenario(sp, ld, 0.0, duration_s, seed), mon,
                                                   SETTLE_S))
            log(f"healthy {sp:g} rpm, {ld:g} N*m: {len(res)} steady windows over {len(seeds)} seeds")
            samples[(sp * RPM_TO_RAD_S, ld)] = [r.indicators for r in res]
            for r in res:
                units.update(r.units)
    by_depth: Dict[float, List[Dict[str, float]]] = {}
    for d in depths:
        res = []
        for seed in seeds:
            mon = ConditionMonitor(MonitorParams())
            res += _steady(monitored_batch_run(operating_scenario(*calibration_point, d, duration_s, seed),
                                               mon, SETTLE_S))
        log(f"crack {d:g} at {calibration_point[0]:g} rpm, {calibration_point[1]:g} N*m: {len(res)} windows")
        by_depth[d] = [r.indicators for r in res]
    return write_tables(out_dir, samples, units, by_depth, calibration_point, seeds, duration_s, log)


def write_tables(out_dir: Path, samples: Dict[Tuple[float, float], List[Dict[str, float]]],
                 units: Dict[str, str], by_depth: Dict[float, List[Dict[str, float]]],
                 calibration_point: Tuple[float, float], seeds: Sequence[int], duration_s: float,
                 log=print) -> Tuple[Path, Path]:
    """Write the two files from the steady windows' indicators (what :func:`sweep` ran).

    samples : {(speed [rad/s], load [N*m]): [indicator dict per steady healthy window]};
    units : indicator -> unit (of the healthy windows); by_depth : {crack depth [1]:
    [indicator dict per steady window at ``calibration_point`` (rpm, N*m)]}, depths in
    increasing order, the first healthy. ``mgs study`` builds the same from its table
    (mgs_twin.study.baseline).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    depths = list(by_depth)
    table = BaselineTable.from_samples(samples, units)
    p0 = MonitorParams()
    table.rig = {"name": "mgs_twin", "gear_stages": [[p0.z_pinion, p0.z_gear]],
                 "source": "the twin's default parameter set (mgs sweep)"}
    table.save(out_dir / BASELINE_FILE)
    cals = []
    p = MonitorParams()
    names = set.intersection(*(set(k for s in v for k in s) for v in by_depth.values()))
    for name in sorted(names):
        if name.startswith("op."):
            continue
        means = [float(np.mean([s[name] for s in by_depth[d] if name in s])) for d in depths]
        diffs = np.diff(means)
        spread = max(abs(means[-1] - means[0]), 1e-300)
        h = np.array([s[name] for s in by_depth[depths[0]] if name in s])
        floor = p.spread_floor_db if units.get(name, "").startswith("dB") else 0.0
        sigma = max(float(h.std(ddof=1)) if h.size > 1 else 0.0, p.spread_floor_rel * abs(means[0]), floor)
        # keep indicators that grow strictly with depth, by at least 5 % of their range per step,
        # and by more than CAL_MIN_SIGMA healthy spreads in all
        monotone = (np.all(diffs > 0.05 * spread / len(diffs)) or np.all(diffs < -0.05 * spread / len(diffs)))
        if monotone and spread > CAL_MIN_SIGMA * sigma:
            cals.append({"indicator": name, "depths": list(map(float, depths)), "values": means,
                         "healthy_sigma": sigma})
    path = out_dir / CALIBRATION_FILE
    path.write_text(json.dumps({"operating_point": {"speed_rpm": calibration_point[0],
                                                    "load_nm": calibration_point[1]},
                                "seeds": list(seeds), "duration_s": duration_s,
                                "calibrations": cals}, indent=1))
    log(f"wrote {out_dir / BASELINE_FILE} and {path} ({len(cals)} monotone indicators)")
    return out_dir / BASELINE_FILE, path
