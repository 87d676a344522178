"""Studies on Dask: runs per second with 1 and 2 local workers, and the projected wall time
of the shipped baseline study (ros2_ws/studies/baseline.yaml) on 1, 2 and 16 workers.

    python bench/study.py [--runs 8] [--duration 1.0] [--repeat 1]

Each worker count gets its own LocalCluster (processes, one thread each), warmed
up by one short run per worker (imports, numba's cached kernels), then the same
design of ``--runs`` runs (1500 rpm, loads spread over 2-8 N*m, the monitor on,
no bag) is timed from submission to the last part written. Machine-speed
reference, measured in the same invocation: the batch twin with the monitor in
this process on one core, simulated seconds per wall second (the figure a
study's run costs). The projection takes the measured cost per simulated second
of one worker, the baseline study's 39 runs x 3 s, rounds of equal runs
(ceil(39 / W) runs on the busiest worker) and, for W >= 2, the per-run
slow-down measured with 2 workers; 16 workers assumes 16 free cores.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "mgs_twin"))

from mgs_twin.study.api import baseline_study_file  # noqa: E402
from mgs_twin.study.design import load_study, parse_study  # noqa: E402
from mgs_twin.study.execute import Outcome, Progress, connect, run_dask  # noqa: E402
from mgs_twin.study.runner import execute  # noqa: E402
from mgs_twin.study.store import StudyStore  # noqa: E402


def design(runs: int, duration: float, tag: str):
    loads = [round(2.0 + 6.0 * i / max(runs - 1, 1), 3) for i in range(runs)]
    text = (f"name: bench_{tag}\nduration_s: {duration}\nsettle_s: 0.2\ndiagnosis: none\n"
            f"designs:\n  - name: g\n    factors:\n      speed_rpm: [1500.0]\n      load_nm: {loads}\n")
    return parse_study(text, source=f"bench_{tag}")


def reference(duration: float) -> float:
    """Batch twin + monitor in this process: simulated s per wall s (one core)."""
    s = design(1, duration, "ref")
    execute(s.runs[0])                      # warm: imports and compiled kernels
    t0 = time.perf_counter()
    execute(s.runs[0])
    return duration / (time.perf_counter() - t0)


def rate(workers: int, runs: int, duration: float, tmp: Path) -> float:
    """Runs per wall second on a LocalCluster of ``workers`` processes (warmed up)."""
    client, cluster = connect(None, workers, 30.0)
    try:
        warm = design(workers, 0.3, f"warm{workers}")
        client.gather([client.submit(execute, r, None, key=f"warm-{workers}-{r.index}", pure=False,
                                     workers=[w]) for r, w in zip(warm.runs, client.scheduler_info()["workers"])])
        s = design(runs, duration, f"w{workers}")
        store = StudyStore(tmp / f"w{workers}_{time.monotonic_ns()}", s)
        store.open()
        progress = Progress(len(s.runs), 0, stream=open(os.devnull, "w"))
        t0 = time.perf_counter()
        run_dask(client, store, s.runs, progress, Outcome())
        return runs / (time.perf_counter() - t0)
    finally:
        client.close()
        cluster.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated s per run")
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    ref = reference(a.duration)
    print(f"machine reference: batch twin + monitor on one core {ref:.2f} sim s per wall s")
    with tempfile.TemporaryDirectory() as d:
        r1 = max(rate(1, a.runs, a.duration, Path(d)) for _ in range(a.repeat))
        r2 = max(rate(2, a.runs, a.duration, Path(d)) for _ in range(a.repeat))
    print(f"{a.runs} runs of {a.duration:g} s: 1 worker {r1:.3f} runs/s, 2 workers {r2:.3f} runs/s, "
          f"ratio {r2 / r1:.2f} (target >= 1.7)")
    base = load_study(baseline_study_file())
    n, dur = len(base.runs), base.runs[0].duration_s
    per_sim_s = 1.0 / (r1 * a.duration)               # wall s per simulated s on one worker
    slow = 2.0 * r1 / r2                              # per-run slow-down with 2 workers busy
    for w in (1, 2, 16):
        t = math.ceil(n / w) * dur * per_sim_s * (1.0 if w == 1 else slow)
        print(f"baseline study ({n} runs x {dur:g} s) on {w:2d} workers: {t:7.1f} s wall (projected)")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
