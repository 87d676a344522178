"""Studies on Dask: runs per second with 1 and 2 local workers, and the projected wall time
of the shipped baseline study (ros2_ws/studies/baseline.yaml) on 1, 2 and 16 workers.

    python bench/study.py [--runs 8] [--duration 1.0] [--repeat 3]

Each worker count gets its own LocalCluster (processes, one thread each), warmed
up by one short run per worker (imports, numba's cached kernels), then the same
design of ``--runs`` runs (1500 rpm, loads spread over 2-8 N*m, the monitor on,
no bag) is timed from submission to the last result; 1 and 2 workers alternate
``--repeat`` times (medians printed). Each run also reports the CPU time its
worker spent on it: on a shared machine CPU / wall per run is the share of a
core the worker got, and 2 x CPU(1) / CPU(2) is the ratio two free cores would give. Machine-speed
reference, measured in the same invocation: the batch twin with the monitor in
this process on one core, simulated seconds per wall second (the figure a
study's run costs). The projection takes the measured cost per simulated second
of one worker, the baseline study's 39 runs x 3 s, rounds of equal runs
(ceil(39 / W) runs on the busiest worker) and, for W >= 2, the per-run
slow-down measured with 2 workers ("at this load"); and the same rounds at the
measured CPU time per run ("with W free cores": what a machine with a free
core per worker gives, e.g. 16 workers on 16 cores).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "mgs_twin"))

from mgs_twin.study.api import baseline_study_file  # noqa: E402
from mgs_twin.study.design import load_study, parse_study  # noqa: E402
from mgs_twin.study.execute import connect  # noqa: E402
from mgs_twin.study.runner import execute  # noqa: E402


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


def timed(run):
    """One run on a worker: (its Parquet bytes' length, CPU s of the worker process, wall s)."""
    c0, t0 = time.process_time(), time.perf_counter()
    data = execute(run)
    return len(data), time.process_time() - c0, time.perf_counter() - t0


def rate(workers: int, runs: int, duration: float):
    """(runs per wall second, mean CPU s per run, mean wall s per run) on a warmed-up
    LocalCluster of ``workers`` processes, all runs submitted at once."""
    import distributed
    client, cluster = connect(None, workers, 30.0)
    try:
        warm = design(workers, 0.3, f"warm{workers}")
        client.gather([client.submit(execute, r, None, key=f"warm-{workers}-{r.index}", pure=False,
                                     workers=[w]) for r, w in zip(warm.runs, client.scheduler_info()["workers"])])
        s = design(runs, duration, f"w{workers}")
        t0 = time.perf_counter()
        futures = [client.submit(timed, r, key=f"bench-{workers}-{r.index}-{time.monotonic_ns()}", pure=False)
                   for r in s.runs]
        out = [f.result() for f in distributed.as_completed(futures)]
        wall = time.perf_counter() - t0
        return runs / wall, sum(o[1] for o in out) / runs, sum(o[2] for o in out) / runs
    finally:
        client.close()
        cluster.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=1.0, help="simulated s per run")
    ap.add_argument("--repeat", type=int, default=3, help="alternated 1- and 2-worker measurements")
    a = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    ref = reference(a.duration)
    print(f"machine reference: batch twin + monitor on one core {ref:.2f} sim s per wall s")
    res = {1: [], 2: []}
    for _ in range(a.repeat):                 # alternated, so a change of the machine's load hits both
        for w in (1, 2):
            res[w].append(rate(w, a.runs, a.duration))
            r, cpu, wall = res[w][-1]
            print(f"  {w} worker{'s' if w > 1 else ' '}: {r:.3f} runs/s, per run {cpu:.2f} s CPU in "
                  f"{wall:.2f} s wall (the worker had {cpu / wall:.0%} of a core)", flush=True)
    r1 = sorted(x[0] for x in res[1])[len(res[1]) // 2]
    r2 = sorted(x[0] for x in res[2])[len(res[2]) // 2]
    cpu1 = sorted(x[1] for x in res[1])[len(res[1]) // 2]
    cpu2 = sorted(x[1] for x in res[2])[len(res[2]) // 2]
    print(f"{a.runs} runs of {a.duration:g} s (median of {a.repeat}): 1 worker {r1:.3f} runs/s, 2 workers "
          f"{r2:.3f} runs/s, ratio {r2 / r1:.2f} (target >= 1.7); CPU per run {cpu1:.2f} / {cpu2:.2f} s: "
          f"with two free cores the ratio would be {2 * cpu1 / cpu2:.2f}")
    base = load_study(baseline_study_file())
    n, dur = len(base.runs), base.runs[0].duration_s
    per_sim_s = 1.0 / (r1 * a.duration)               # wall s per simulated s on one worker
    slow = 2.0 * r1 / r2                              # per-run slow-down with 2 workers busy
    for w in (1, 2, 16):
        t = math.ceil(n / w) * dur * per_sim_s * (1.0 if w == 1 else slow)
        free = math.ceil(n / w) * dur * (cpu1 if w == 1 else cpu2) / a.duration
        print(f"baseline study ({n} runs x {dur:g} s) on {w:2d} workers: {t:7.1f} s wall at this load, "
              f"{free:7.1f} s with {w} free cores (projected)")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
