"""The shipped diagnosis on held-out operating points (mgs_twin.diagnosis.heldout).

    python bench/diagnosis_heldout.py [--points 24] [--seed 2026] [--windows 4]
        [--cracks 0.25 0.5 0.75] [--baselines DIR] [--workers 2]

Draws ``--points`` operating points (seeded Latin hypercube over 300-1500 rpm x
0.5-10 N*m, nothing built or tuned there), runs each healthy and at each crack
depth with the monitor of ``mgs run`` (the shipped baselines, or those in
``--baselines DIR``), and prints the false-alarm rate, the detection rate per
depth and the crack estimate's error (heldout.format_report), then the cost:
simulated s per wall s over the whole set, and the machine-speed reference
(bench/_machine.py) with the load average, measured in the same run.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _machine import print_reference  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=24)
    ap.add_argument("--seed", type=int, default=2026, help="seed of the Latin hypercube")
    ap.add_argument("--windows", type=int, default=4, help="steady windows per run")
    ap.add_argument("--cracks", type=float, nargs="+", default=[0.25, 0.5, 0.75])
    ap.add_argument("--baselines", type=Path, help="folder of healthy_baseline.json and "
                    "crack_calibration.json (default: the shipped ones)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default: 2)")
    a = ap.parse_args(argv)
    from mgs_twin.diagnosis.heldout import draw_heldout, format_report, report, run_heldout
    ref0 = print_reference("start:")
    pts = draw_heldout(a.points, a.seed)
    print(f"{len(pts)} points (Latin hypercube, seed {a.seed}); baselines: "
          f"{a.baselines or 'shipped'}", flush=True)
    t0 = time.perf_counter()
    runs = run_heldout(pts, [0.0] + [c for c in a.cracks if c > 0], a.windows, a.baselines, a.workers,
                       log=lambda s: print(s, flush=True))
    wall = time.perf_counter() - t0
    print(format_report(report(runs)))
    sim = sum(r.sim_s for r in runs)
    print(f"{len(runs)} runs, {sim:.1f} simulated s in {wall:.1f} wall s on {a.workers} workers: "
          f"{sim / wall:.2f} simulated s per wall s")
    print_reference("end:  ")
    del ref0
    return 0


if __name__ == "__main__":
    sys.exit(main())
