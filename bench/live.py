"""``mgs live`` beside the from-bag rig emulator: the issue 18 live must, measured.

    .venv/bin/python bench/live.py [--duration 600] [--kind healthy cracked]
                                   [--bag-healthy BAG] [--bag-cracked BAG] [--record-s 20]

For each kind, a twin bag (given, or recorded here first with ``mgs run``'s api:
1000 rpm, 5 N*m, ``--record-s`` simulated seconds, crack 0 / 0.5) is published
by ``mgs rig-emulator --from-bag BAG --loop`` in its own process, and
``mgs live`` (``run_live``, the emulator's rig config, no bag) runs beside it
for ``--duration`` wall seconds on a private ROS domain.  Printed:

* machine-speed reference, measured in this run: ``bench/_machine.py``'s frozen
  kernel at the start and the end, and the twin's physics stepped without ROS
  (``schedule.run_batch``, 2 s of the default scenario after a 50 ms warm-up that
  compiles or loads the kernels), simulated s per wall s; the load average at the
  start and the end of each run;
* real time: kept or not, the real-time factor, lag p50 / p99 / max;
* the verdict timeline: for each rig subsystem the first WARN/ERROR (wall s
  since ``run_live`` started, discovery and start-up included) and, per
  tenth of the run, the worst confirmed level and the rig windows evaluated;
* CPU: the emulator's (its own report: CPU time / wall time while publishing,
  % of one core) and this process's (the live twin and the rig bridge);
* the issue's must: healthy: real time kept, lag p99 < 0.25 s, no confirmed
  alarm; cracked: gear-mesh WARN (or ERROR) within 5 s.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))

from _machine import print_reference  # noqa: E402
from mgs_twin.lockstep.domain import private_domain  # noqa: E402
from mgs_twin.rig.from_bag import EmulatorProcess  # noqa: E402
from mgs_twin.scenario import load_scenario  # noqa: E402

SUBSYSTEMS = ("gear mesh", "shafts", "motor current")   # as mgs_twin.live.bridge.SUBSYSTEMS
TOPICS = ["/mgs/gearbox/state", "/mgs/gearbox/vibration", "/mgs/motor/state"]
LEVEL = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def machine_reference(duration_s: float = 2.0) -> float:
    """The twin's physics without ROS, simulated s per wall s (run_batch, default scenario)."""
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import run_batch
    sc = load_scenario("default").with_overrides(duration_s=duration_s)
    warm = sc.with_overrides(duration_s=0.05)         # compile or load the kernels from the cache first
    run_batch(build_models(["controller", "motor", "gearbox"], warm), warm, keep=())
    models = build_models(["controller", "motor", "gearbox"], sc)
    t0 = time.perf_counter()
    run_batch(models, sc, keep=())
    return duration_s / (time.perf_counter() - t0)


def record_bag(out: Path, crack: float, seconds: float) -> Path:
    from mgs_twin.api import run_twin
    sc = load_scenario("default").with_overrides(speed_rpm=1000.0, load_nm=5.0, crack=crack, duration_s=seconds)
    with private_domain() as d:
        rep = run_twin(sc, bag_dir=out, domain_id=d, log=lambda s: None, timeout_s=3600, topics=TOPICS)
    if not rep.ok:
        raise SystemExit(f"recording the twin bag failed: {rep.message}")
    return out


def run_kind(kind: str, bag: Path, duration_s: float, rig_thread: bool = True,
             monitor_processes: bool = True) -> bool:
    from mgs_twin.live.bridge import ERROR, RIG_DIAGNOSIS, STALE, WARN, run_live
    from mgs_twin.rig.config import load_rig_config
    load0 = os.getloadavg()[0]
    with private_domain() as domain:
        emu = EmulatorProcess(bag, domain, "--loop")     # a rig already publishing when mgs live starts
        cpu0, t0, emu_cpu0 = time.process_time(), time.monotonic(), emu.cpu_s()
        kids0 = os.times()
        try:
            rep = run_live(load_rig_config(), record=False, duration_s=duration_s, domain_id=domain, wait_s=30,
                           log=lambda s: None, rig_thread=rig_thread, monitor_processes=monitor_processes)
        finally:
            cpu, wall = time.process_time() - cpu0, time.monotonic() - t0
            kids1 = os.times()       # the monitors' workers, reaped by run_live (the emulator is not yet)
            workers = (kids1.children_user + kids1.children_system - kids0.children_user - kids0.children_system)
            emu_share = (emu.cpu_s() - emu_cpu0) / wall              # measured from outside (/proc)
            err = emu.stop()
    load1 = os.getloadavg()[0]
    m = re.search(r"CPU ([0-9.]+) s = ([0-9.]+) % of a core", err)
    emu_cpu = (f"{100 * emu_share:.1f} % of a core (/proc, over the live run)"
               + (f"; its own report {m.group(2)} %" if m else "; no report of its own at its end"))
    print(f"\n{kind}: {bag.name}, {duration_s:g} s wall, the rig bridge "
          f"{'in its own thread' if rig_thread else 'in the twin thread (before issue 18)'}, the monitors "
          f"{'in processes of their own' if monitor_processes else 'in this process'}; load average "
          f"{load0:.2f} at start, {load1:.2f} at end")
    print(f"  run: {'ok' if rep.ok else 'FAILED'} ({rep.message}); {rep.sim_s:.1f} s simulated in "
          f"{rep.wall_s:.1f} s wall (start-up {rep.startup_s:.1f} s)")
    print(f"  real time: {'kept' if rep.realtime_kept else 'NOT KEPT'}; RTF {rep.realtime_factor:.3f}; lag p50 "
          f"{rep.lag_p50_s * 1e3:.1f} ms, p99 {rep.lag_p99_s * 1e3:.1f} ms, max {rep.lag_max_s * 1e3:.1f} ms")
    print(f"  CPU: emulator {emu_cpu}; live process {100 * cpu / wall:.0f} % of a core; the monitors' "
          f"worker processes {100 * workers / wall:.0f} %")
    print(f"  rig windows evaluated: {len(rep.rig_windows)}")
    firsts = {}
    for sub in SUBSYSTEMS:
        firsts[sub] = rep.first(f"rig_bridge: {sub}", (WARN, ERROR))
        print(f"  rig_bridge: {sub:13s} first WARN/ERROR: "
              + ("never" if firsts[sub] is None else f"{firsts[sub]:.2f} s"))
    n_buckets = 10
    edges = [rep.startup_s + (rep.wall_s - rep.startup_s) * k / n_buckets for k in range(n_buckets + 1)]
    print(f"  timeline (wall s since start; worst confirmed level per subsystem, rig windows):")
    for a, b in zip(edges[:-1], edges[1:]):
        worst = {}
        for t, name, lv, _m in rep.diagnostics:
            if a <= t < b and name in RIG_DIAGNOSIS and lv != STALE:
                sub = SUBSYSTEMS[RIG_DIAGNOSIS.index(name)]
                worst[sub] = max(worst.get(sub, 0), lv)
        nw = sum(1 for t, _r in rep.rig_windows if a <= t < b)
        lags = ", ".join(f"{s}: {LEVEL[worst.get(s, STALE)] if s in worst else '-'}" for s in SUBSYSTEMS)
        print(f"    {a:7.1f}-{b:7.1f}  {lags}  ({nw} windows)")
    if kind == "healthy":
        alarms = [(t, n) for t, n, lv, _m in rep.diagnostics
                  if n in RIG_DIAGNOSIS and lv in (WARN, ERROR)]
        ok = rep.ok and rep.realtime_kept and rep.lag_p99_s < 0.25 and not alarms
        print(f"  must (real time kept, lag p99 < 0.25 s, no confirmed alarm): {'met' if ok else 'NOT met'}"
              + (f"; alarms: {alarms[:3]}" if alarms else ""))
    else:
        ok = rep.ok and firsts["gear mesh"] is not None and firsts["gear mesh"] <= 5.0
        print(f"  must (gear-mesh WARN within 5 s): {'met' if ok else 'NOT met'}; real time "
              f"{'kept' if rep.realtime_kept else 'NOT KEPT'}, lag p99 {rep.lag_p99_s * 1e3:.0f} ms")
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="wall seconds of each live run")
    ap.add_argument("--kind", nargs="+", choices=["healthy", "cracked"], default=["healthy", "cracked"])
    ap.add_argument("--bag-healthy", type=Path, metavar="BAG", help="a healthy twin bag (default: record one)")
    ap.add_argument("--bag-cracked", type=Path, metavar="BAG", help="a cracked twin bag (default: record one)")
    ap.add_argument("--record-s", type=float, default=20.0, help="simulated seconds of a recorded bag")
    ap.add_argument("--compare", action="store_true",
                    help="also run each kind with the rig bridge in the twin's thread (as before issue 18), in turn")
    ap.add_argument("--compare-monitors", action="store_true",
                    help="also run each kind with the rig's and the twin's monitors in this process (as before), in turn")
    a = ap.parse_args(argv)
    print(f"mgs live beside mgs rig-emulator --from-bag --loop, {a.duration:g} s each; load average "
          f"{os.getloadavg()[0]:.2f} at start")
    print_reference("  start:")
    ref = machine_reference()
    print(f"  the twin's physics without ROS (run_batch, 1 ms exchange) {ref:.2f} x real time", flush=True)
    ok = True
    with tempfile.TemporaryDirectory(prefix="mgs_bench_live_") as tmp:
        for kind in a.kind:
            bag = a.bag_healthy if kind == "healthy" else a.bag_cracked
            if bag is None:
                bag = record_bag(Path(tmp) / kind, 0.0 if kind == "healthy" else 0.5, a.record_s)
            ok &= run_kind(kind, bag, a.duration)
            if a.compare:
                run_kind(kind, bag, a.duration, rig_thread=False)
            if a.compare_monitors:
                run_kind(kind, bag, a.duration, monitor_processes=False)
    print()
    print_reference("end:")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
