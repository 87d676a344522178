"""What the motor current (and the vibration) can tell: the detectability map (issue 15, item 5).

Over a grid of crack depth × brake load × speed-loop bandwidth × current-sensor
noise (× motor speed), at each cell:

* **the ideal-detector bound** (:mod:`mgs_twin.diagnosis.detectability`): the
  crack's exact, noise-free signature Δi in the three phase currents (two
  batch runs, healthy and cracked, subtracted sample by sample) cut into the
  monitor's windows (``MonitorParams.revolutions_per_window`` pinion
  revolutions); per window the matched filter's deflection d' = ||Δi_w|| / σ
  and P_D = Q(Q⁻¹(P_FA) - d') at P_FA = 1e-3 (Kay 1998, Eq. 4.14), averaged
  over the steady windows.  No current-only detector does better.
* **the monitor's actual detection rate**: the condition monitor
  (``mgs_monitor.ConditionMonitor``, the monitor node's code) fed exactly as
  the node is (:func:`mgs_twin.diagnosis.monitoring.feed`, the sensor model
  at its input with the cell's current noise), against a one-point healthy
  reference made at the same cell (same speed, load, tuning and sensor noise:
  ``REF_SEEDS`` noise seeds of the healthy run), and tested with another seed
  (``TEST_SEED``): the fraction of steady windows whose "motor current"
  verdict (the current-only verdict: that subsystem reads only the cur./iq.
  indicators, ``mgs_monitor.diagnosis.subsystem_of``, so one monitor fed
  with vibration gives both) or "gear mesh" verdict is WARN or ERROR.  The healthy run's rate is the false-alarm rate.

The physics does not depend on the noise seed (the noise is the sensor
model), so each (speed, load, bandwidth, crack) runs once and feeds every
monitor.  :func:`run_map` writes ``detectability.md`` and
``detectability.png`` into ``out`` and, for the full grid, the package-data
table ``ros2_ws/baselines/current_detectability.json`` that the diagnosis reads
(:mod:`.detectability_table`).
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from statistics import NormalDist
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from mgs_twin.diagnosis.monitoring import MONITOR_PORTS, SensorNoise, feed
from mgs_twin.lockstep.participants import build_models
from mgs_twin.lockstep.schedule import run_batch

from .cases import CaseSpec, scenario_for
from .detectability_table import TABLE_PATH, smallest_crack

ALARM = ("WARN", "ERROR")
P_FA = 1e-3
#: Detection means: the rate of alarmed steady windows reaches this (monitor), or the
#: ideal detector's window-mean P_D reaches it (bound).
RATE = 0.5
REF_SEEDS = (1001, 1002, 1003)
TEST_SEED = 2001


@dataclass(frozen=True)
class MapGrid:
    """The grid: motor speeds [rpm], brake loads [N*m], PI speed-loop crossovers [rad/s],
    current-sensor noise rms per phase [A], crack depth ratios [1]; duration_s and settle_s [s]
    of each run (windows starting before settle_s are left out)."""

    speeds_rpm: Tuple[float, ...] = (1000.0, 1500.0)
    loads_nm: Tuple[float, ...] = (1.0, 5.0, 10.0)
    bandwidths: Tuple[float, ...] = (25.0, 120.0)
    noises_a: Tuple[float, ...] = (0.01, 0.001)
    cracks: Tuple[float, ...] = (0.1, 0.25, 0.5, 0.75)
    duration_s: float = 2.4
    settle_s: float = 0.8


FULL_GRID = MapGrid()
QUICK_GRID = MapGrid(speeds_rpm=(1000.0,), loads_nm=(5.0,), bandwidths=(25.0,), noises_a=(0.01,),
                     cracks=(0.25, 0.75), duration_s=1.8, settle_s=0.8)


@dataclass
class Cell:
    """One (speed, load, bandwidth, noise) cell: per crack depth the rates [1]."""

    speed_rpm: float
    load_nm: float
    bandwidth: float
    noise_a: float
    ideal_pd: Dict[float, float]
    current_rate: Dict[float, float]
    vibration_rate: Dict[float, float]
    false_current: float
    false_vibration: float
    windows: int
    signature_rms: Dict[float, float]


def _collect(spec: CaseSpec, bandwidth: float):
    """One batch run: the monitor ports' values in publication order."""
    params = {"controller": {"bandwidth": float(bandwidth)}}
    sc = scenario_for(spec)
    msgs: List[Tuple[str, int, object]] = []

    def sink(port, stamp, value):
        if port in MONITOR_PORTS:
            msgs.append((port, stamp, value))

    run_batch(build_models(("controller", "motor", "gearbox"), sc, parameters=params), sc, sink=sink, keep=())
    return msgs


def _currents(msgs):
    fr = [v for p, s, v in msgs if p == "drive" and s > 0]
    t = np.concatenate([(f.t0_ns + f.sample_period_ns * np.arange(f.i_a.size)) * 1e-9 for f in fr])
    return t, np.vstack([np.concatenate([getattr(f, x) for f in fr]) for x in ("i_a", "i_b", "i_c")])


def _windows(msgs, monitor, noise, vibration=True):
    out = []
    for port, stamp, value in msgs:
        feed(monitor, port, stamp, value, noise, vibration)
        out.extend(monitor.poll())
    return out


def _steady(results, settle_ns):
    """The steady windows (diagnosis.monitoring.is_steady) that start after ``settle_ns``."""
    from mgs_twin.diagnosis.monitoring import is_steady
    return [r for r in results if r.t_start_ns >= settle_ns and is_steady(r)]


def _ideal_pd(t, delta, windows, sigma) -> float:
    """Mean over the monitor's steady windows of the ideal detector's P_D (module docstring)."""
    z = NormalDist().inv_cdf(1.0 - P_FA)
    pds = []
    for r in windows:
        sel = (t > r.t_start_ns * 1e-9) & (t <= r.t_end_ns * 1e-9)
        d = math.sqrt(float(np.sum(delta[:, sel] ** 2))) / sigma
        pds.append(1.0 - NormalDist().cdf(z - d))
    return float(np.mean(pds)) if pds else float("nan")


def run_cell_group(speed: float, load: float, bw: float, grid: MapGrid, log) -> List[Cell]:
    """Every noise level of one (speed, load, bandwidth): the physics runs once per crack."""
    from mgs_monitor.baseline import Baseline, BaselineTable
    from mgs_monitor.monitor import ConditionMonitor
    from mgs_twin.diagnosis.monitoring import twin_monitor_params
    base = CaseSpec(speed_rpm=speed, load_nm=load, duration_s=grid.duration_s, settle_s=grid.settle_s)
    t1 = time.monotonic()
    runs = {d: _collect(CaseSpec(**{**asdict(base), "crack": d}), bw) for d in (0.0,) + tuple(grid.cracks)}
    th, ih = _currents(runs[0.0])
    deltas = {}
    for d in grid.cracks:
        tc, ic = _currents(runs[d])
        deltas[d] = ic - ih
    settle_ns = int(grid.settle_s * 1e9)
    cells = []
    for sigma in grid.noises_a:
        samples, units = [], {}
        for seed in REF_SEEDS:
            for r in _steady(_windows(runs[0.0], ConditionMonitor(twin_monitor_params()),
                                      SensorNoise(current_std=sigma, seed=seed)), settle_ns):
                samples.append(r.indicators)
                units.update(r.units)
        rpm_rad = speed * 2 * math.pi / 60.0
        table = BaselineTable.single(Baseline.from_samples(samples, rpm_rad, load), units)
        noise = SensorNoise(current_std=sigma, seed=TEST_SEED)
        cur, vib, ideal = {}, {}, {}
        nwin = 0
        for d in (0.0,) + tuple(grid.cracks):
            # one monitor, vibration fed: its "motor current" verdict reads the cur./iq. indicators only
            # (mgs_monitor.diagnosis.subsystem_of), i.e. it is the current-only verdict
            wv = _steady(_windows(runs[d], ConditionMonitor(twin_monitor_params(), baseline=table), noise), settle_ns)
            wc = wv
            vib[d] = float(np.mean([r.diagnosis.levels["gear mesh"] in ALARM for r in wv])) if wv else float("nan")
            cur[d] = float(np.mean([r.diagnosis.levels["motor current"] in ALARM for r in wc])) if wc else float("nan")
            if d > 0:
                ideal[d] = _ideal_pd(th, deltas[d], wc, sigma)
            nwin = max(nwin, len(wc))
        cells.append(Cell(speed, load, bw, sigma, ideal, {d: cur[d] for d in grid.cracks},
                          {d: vib[d] for d in grid.cracks}, cur[0.0], vib[0.0], nwin,
                          {d: float(np.sqrt(np.mean(deltas[d][:, th >= grid.settle_s] ** 2))) for d in grid.cracks}))
    log(f"  {speed:g} rpm, {load:g} N*m, speed loop {bw:g} rad/s: {len(runs)} runs + "
        f"{len(grid.noises_a) * (len(REF_SEEDS) + len(runs))} monitor passes in {time.monotonic() - t1:.1f} s")
    return cells


def threshold_crack(cracks: Sequence[float], rates: Sequence[float], level: float = RATE) -> Optional[float]:
    """The smallest depth at which ``rates`` (per depth, increasing depths) reaches ``level``,
    linearly interpolated between grid depths; ``cracks[0]`` if the first already does;
    None if none does."""
    for i, (d, r) in enumerate(zip(cracks, rates)):
        if r >= level:
            if i == 0:
                return float(d)
            d0, r0 = cracks[i - 1], rates[i - 1]
            return float(d0 + (d - d0) * (level - r0) / (r - r0))
    return None


def run_map(out: Path, quick: bool = False, table: Optional[Path] = None,
            log: Callable[[str], None] = print, grid: Optional[MapGrid] = None) -> Dict:
    """Run the map on ``grid`` (default: the full grid, or the quick one), write the page and
    plot into ``out``, and the package-data table (to ``table``, or the shipped path for the
    full grid; a quick run writes none unless ``table`` is given).  Returns the table dict."""
    g = grid or (QUICK_GRID if quick else FULL_GRID)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    log(f"mgs detectability: {len(g.speeds_rpm)} speeds x {len(g.loads_nm)} loads x {len(g.bandwidths)} "
        f"bandwidths x {len(g.noises_a)} noise levels x {len(g.cracks)} depths, {g.duration_s:g} s runs")
    cells: List[Cell] = []
    for s in g.speeds_rpm:
        for l in g.loads_nm:
            for b in g.bandwidths:
                cells += run_cell_group(s, l, b, g, log)
    wall = time.monotonic() - t0
    doc = {"format": "mgs-current-detectability/1",
           "generated_by": "mgs detectability (mgs_twin/paper/detectability_map.py)",
           "grid": asdict(g), "rate": RATE, "p_false_alarm": P_FA,
           "reference_seeds": list(REF_SEEDS), "test_seed": TEST_SEED,
           "cells": [{"speed_rpm": c.speed_rpm, "load_nm": c.load_nm, "bandwidth": c.bandwidth,
                      "noise_a": c.noise_a,
                      "current_min_crack": threshold_crack(g.cracks, [c.current_rate[d] for d in g.cracks]),
                      "vibration_min_crack": threshold_crack(g.cracks, [c.vibration_rate[d] for d in g.cracks]),
                      "ideal_min_crack": threshold_crack(g.cracks, [c.ideal_pd[d] for d in g.cracks]),
                      "current_rate": [c.current_rate[d] for d in g.cracks],
                      "vibration_rate": [c.vibration_rate[d] for d in g.cracks],
                      "ideal_pd": [c.ideal_pd[d] for d in g.cracks],
                      "signature_rms_a": [c.signature_rms[d] for d in g.cracks],
                      "false_current": c.false_current, "false_vibration": c.false_vibration,
                      "windows": c.windows} for c in cells]}
    dest = table if table is not None else (None if quick or grid is not None else TABLE_PATH)
    if dest is not None:
        Path(dest).parent.mkdir(parents=True, exist_ok=True)
        Path(dest).write_text(json.dumps(doc, indent=1) + "\n")
    _plot(doc, out / "detectability.png")
    (out / "detectability.md").write_text(_page(doc, wall, quick or grid is not None, dest))
    log(f"mgs detectability: {len(cells)} cells in {wall:.0f} s wall; wrote {out / 'detectability.md'}, "
        f"{out / 'detectability.png'}" + (f", {dest}" if dest else ""))
    return doc


def _fmt(x: Optional[float], top: float) -> str:
    return f"> {top:g}" if x is None else f"{x:.2f}"


def _page(doc: Dict, wall: float, partial: bool, dest) -> str:
    g = doc["grid"]
    top = g["cracks"][-1]
    L = ["# What the motor current can tell: the detectability map\n",
         "Generated by `mgs detectability --out docs` (`mgs_twin/paper/detectability_map.py`); rerun it after a "
         "change of the physics, the monitor or the sensor model.\n"]
    if partial:
        L.append("**Quick run (small grid, short runs): not the shipped map.**\n")
    L.append(f"Grid: motor speed {g['speeds_rpm']} rpm × brake load {g['loads_nm']} N·m × PI speed-loop crossover "
             f"{g['bandwidths']} rad/s × current-sensor noise {g['noises_a']} A rms per phase × crack depth "
             f"{g['cracks']}; each run {g['duration_s']:g} s from rest (1 ms exchange), windows starting after "
             f"{g['settle_s']:g} s; healthy reference from noise seeds {doc['reference_seeds']} at the same cell, "
             f"tested with seed {doc['test_seed']}; vibration sensor 0.02 m/s² (the default). "
             f"{len(doc['cells'])} cells in {wall:.0f} s wall (load average {os.getloadavg()[0]:.1f} at the end, 2 cores).\n")
    L.append(f"Smallest crack detected: the depth at which the monitor alarms (WARN/ERROR) in ≥ {doc['rate']:.0%} of "
             f"the steady windows (linear between grid depths; `> {top:g}`: not within the map), or at which the "
             f"ideal detector's window-mean P_D at P_FA = {doc['p_false_alarm']:g} reaches {doc['rate']:.0%}. "
             f"False-alarm rates are the healthy run's alarmed windows.\n")
    L.append("| speed [rpm] | load [N·m] | speed loop [rad/s] | noise [A] | ideal bound | current-only monitor | "
             "vibration monitor | false alarms cur / vib | signature rms at 50 % [A] | windows |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    for c in doc["cells"]:
        i50 = g["cracks"].index(0.5) if 0.5 in g["cracks"] else len(g["cracks"]) - 1
        L.append(f"| {c['speed_rpm']:g} | {c['load_nm']:g} | {c['bandwidth']:g} | {c['noise_a']:g} | "
                 f"{_fmt(c['ideal_min_crack'], top)} | {_fmt(c['current_min_crack'], top)} | "
                 f"{_fmt(c['vibration_min_crack'], top)} | {c['false_current']:.2f} / {c['false_vibration']:.2f} | "
                 f"{c['signature_rms_a'][i50]:.2e} | {c['windows']} |")
    L.append("\nDetection rates per depth " + ", ".join(f"{d:g}" for d in g["cracks"]) + " (current-only / vibration / "
             "ideal P_D):\n")
    for c in doc["cells"]:
        L.append(f"- {c['speed_rpm']:g} rpm, {c['load_nm']:g} N·m, {c['bandwidth']:g} rad/s, {c['noise_a']:g} A: "
                 + "; ".join(f"{a:.2f} / {b:.2f} / {p:.2f}" for a, b, p in
                             zip(c["current_rate"], c["vibration_rate"], c["ideal_pd"])))
    L.append("\n![detectability](detectability.png)\n")
    if dest is not None:
        L.append("The diagnosis's motor-current verdict reads the current-only column of this map at the measured "
                 "operating point (`mgs_twin/paper/detectability_table.py`, the default 25 rad/s speed loop and "
                 "0.01 A sensor, interpolated in load, nearest mapped speed within ±5 %; UNKNOWN outside).\n")
    return "\n".join(L) + "\n"


def _plot(doc: Dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    g = doc["grid"]
    combos = sorted({(c["speed_rpm"], c["bandwidth"], c["noise_a"]) for c in doc["cells"]})
    n = len(combos)
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.2 * rows), squeeze=False)
    for ax, (s, b, nz) in zip(axes.flat, combos):
        loads = sorted({c["load_nm"] for c in doc["cells"]})
        for c in [c for c in doc["cells"] if (c["speed_rpm"], c["bandwidth"], c["noise_a"]) == (s, b, nz)]:
            col = plt.cm.viridis(loads.index(c["load_nm"]) / max(len(loads) - 1, 1) * 0.85)
            ax.plot(g["cracks"], c["ideal_pd"], ":", color=col, marker="o", ms=3, label=f"ideal, {c['load_nm']:g} N·m")
            ax.plot(g["cracks"], c["current_rate"], "-", color=col, marker="s", ms=3,
                    label=f"current monitor, {c['load_nm']:g} N·m")
            ax.plot(g["cracks"], c["vibration_rate"], "--", color=col, marker="^", ms=3,
                    label=f"vibration monitor, {c['load_nm']:g} N·m")
        ax.set(title=f"{s:g} rpm, {b:g} rad/s, {nz:g} A", xlabel="crack depth ratio", ylabel="detection rate / P_D",
               ylim=(-0.05, 1.05))
        ax.axhline(doc["rate"], color="0.7", lw=0.6)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


__all__ = ["MapGrid", "FULL_GRID", "QUICK_GRID", "run_map", "threshold_crack", "smallest_crack"]
