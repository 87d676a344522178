"""Condition-monitor throughput: simulated seconds analysed per wall second.

Input as the live node sees it, one frame per 1 ms exchange step: shaft
state at 1 kHz, 6 vibration channels at 20 kHz, 3 phase currents + i_q at
10 kHz.  The signal is gear-like (mgs_monitor.synthetic): mesh harmonics at
1375 Hz (z_p = 55 at 25 rev/s) amplitude-modulated at the 25 Hz pinion rate,
a once-per-revolution impulse, noise; current with 1 % modulation at f_r.
Building the frames is not timed; pushing, polling (windowing, resampling,
TSA, indicators, MCSA, diagnosis) is.  Target: >= 20x.

    python bench/monitor.py [--duration 10] [--frame-ms 1] [--repeat 3]
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Optional, Sequence

from _machine import print_reference
from mgs_monitor import BaselineTable, ConditionMonitor, MonitorParams
from mgs_monitor.synthetic import GearSignal, frames, generate, push

SIGNAL = GearSignal(am_index=0.1, impulse_amp=0.3, noise_std=0.1, current_am_index=0.01,
                    current_noise_std=0.002, seed=1)


def run(duration_s: float, frame_ms: int, table: Optional[BaselineTable]) -> tuple:
    """Analyse ``duration_s`` simulated seconds; return (wall time [s], windows)."""
    data = generate(SIGNAL, duration_s, fs_vib=20000.0, fs_cur=10000.0, fs_shaft=1000.0,
                    n_vib_channels=6)
    steps = frames(data, frame_ms * 1_000_000)
    mon = ConditionMonitor(MonitorParams(), baseline=table)
    mon.push_operating_point(0, SIGNAL.pinion_speed, 5.0)
    n = 0
    t0 = time.perf_counter()
    for step in steps:
        for call in step:
            push(mon, call)
        n += len(mon.poll())
    n += len(mon.flush())
    return time.perf_counter() - t0, n


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--frame-ms", type=int, default=1, help="frame length [ms]")
    ap.add_argument("--repeat", type=int, default=3, help="runs; the best is reported")
    args = ap.parse_args(argv)
    ref0 = print_reference("before:")
    # a baseline table so the diagnosis path is timed too (from a short healthy run)
    mon = ConditionMonitor(MonitorParams())
    mon.push_operating_point(0, SIGNAL.pinion_speed, 5.0)
    healthy = generate(GearSignal(am_index=0.1, noise_std=0.1, seed=2), 1.0)
    samples = []
    for step in frames(healthy):
        for call in step:
            push(mon, call)
        samples += [{k: v for k, v in r.indicators.items() if not k.startswith("op.")}
                    for r in mon.poll()]
    table = BaselineTable.from_samples({(SIGNAL.pinion_speed, 5.0): samples})
    best, windows = float("inf"), 0
    for _ in range(args.repeat):
        wall, windows = run(args.duration, args.frame_ms, table)
        best = min(best, wall)
    ratio = args.duration / best
    print(f"monitor: {args.duration:g} s simulated in {best:.3f} s wall (best of {args.repeat}), "
          f"{windows} windows of 4 revolutions, {args.frame_ms} ms frames: "
          f"{ratio:.1f}x real time (target >= 20x)")
    ref1 = print_reference("after: ")
    print(f"normalised (a machine whose reference substep takes 1 us): "
          f"{ratio * 0.5 * (ref0.us + ref1.us):.2f}x real time")
    return 0 if ratio >= 20.0 else 1


if __name__ == "__main__":
    sys.exit(main())
