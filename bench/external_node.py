"""Real-time factor of the twin with one ordinary ROS node in the loop (issue 13).

    .venv/bin/python bench/external_node.py [--duration 4] [--step-us 1000] [--repeat 3]
                                            [--trigger timer|message]

The twin (drive and gearbox physics, the recorder, the test probe: the
``mgs_twin`` fixture's twin) steps the default scenario with its speed
controller replaced by ``examples/sim_time_pi_timer.py`` (or the
subscription-driven ``sim_time_pi_subscriber.py``), an unmodified rclpy node
in its own process on ``/clock`` (docs/external-nodes.md).  Printed, each the
median of ``--repeat`` runs, all measured in this run:

* machine-speed reference: the same physics stepped without ROS
  (``schedule.run_batch``), simulated s per wall s;
* the same twin with the same PI law in the twin's process (no external node);
* the twin with the ordinary node: real-time factor (simulated s per wall s
  from the first step to the end, start-up excluded), steps/s, and the share
  of wall time the twin waited for the node.

Issue 13: >= 1x real time at the 1 ms exchange with one external node.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))

from mgs_twin.lockstep.participants import build_models  # noqa: E402
from mgs_twin.scenario import load_scenario  # noqa: E402
from mgs_twin.lockstep.schedule import run_batch  # noqa: E402
from mgs_twin.simtime import OrdinaryNode  # noqa: E402
from mgs_twin.testing import TwinHandle  # noqa: E402
from test_sim_time_pi import SameLawInProcess  # noqa: E402

SCRIPTS = {"timer": ROOT / "examples" / "sim_time_pi_timer.py",
           "message": ROOT / "examples" / "sim_time_pi_subscriber.py"}


def batch_rtf(duration: float, step_us: int) -> float:
    sc = load_scenario("default").with_overrides(duration_s=duration, step_us=step_us)
    models = [SameLawInProcess(), *build_models(["motor", "gearbox"], sc)]
    t0 = time.perf_counter()
    run_batch(models, sc, keep=())
    return duration / (time.perf_counter() - t0)


def _proc_cpu(pid: int) -> tuple:
    """(CPU seconds of process ``pid``, voluntary context switches of its main thread)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    with open(f"/proc/{pid}/task/{pid}/status") as f:
        vol = next(int(line.split()[1]) for line in f if line.startswith("voluntary_ctxt_switches"))
    return cpu, vol


def twin_rtf(duration: float, step_us: int, trigger: str | None):
    """(real-time factor, steps/s, share of wall time waiting for the node, share of wall time
    the twin's thread computes, node process CPU / wall, node main-thread wake-ups per step)."""
    opts = dict(duration_s=duration, step_us=step_us, ports=("drivetrain",), record=True)
    if trigger is None:
        h = TwinHandle("default", replace={"controller": SameLawInProcess()}, **opts)
    else:
        h = TwinHandle("default", replace={"controller": OrdinaryNode(node="pi", trigger=trigger)}, **opts)
        h.spawn("controller", [sys.executable, str(SCRIPTS[trigger]), "--ros-args", "-p", "use_sim_time:=true",
                               "-p", f"period:={step_us * 1e-6}"])
    try:
        h.start()
        proc = h._procs.get("controller")
        n0 = _proc_cpu(proc.pid) if proc is not None else (0.0, 0)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        h.run_until(duration)
        wall = time.perf_counter() - t0
        busy = (time.thread_time() - c0) / wall
        n1 = _proc_cpu(proc.pid) if proc is not None else (0.0, 0)
        wait = h.gateway.wait_s / wall if h.gateway is not None else 0.0
        steps = duration / (step_us * 1e-6)
    finally:
        h.discard()
    return duration / wall, steps / wall, wait, busy, (n1[0] - n0[0]) / wall, (n1[1] - n0[1]) / steps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    ap.add_argument("--step-us", type=int, default=1000, help="exchange step [us]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per configuration (median printed)")
    ap.add_argument("--trigger", choices=sorted(SCRIPTS), default="timer")
    a = ap.parse_args(argv)
    print(f"default scenario, {a.duration:g} s simulated per run, exchange step {a.step_us} us, "
          f"median of {a.repeat}; load average {os.getloadavg()[0]:.2f} at start")
    batch_rtf(0.05, a.step_us)                     # warm-up: numba's cached kernels load
    ref = [batch_rtf(a.duration, a.step_us) for _ in range(a.repeat)]
    print(f"  machine reference: physics without ROS (run_batch)   {statistics.median(ref):6.2f} x real time  "
          f"({' '.join(f'{r:.2f}' for r in ref)})", flush=True)
    inproc = [twin_rtf(a.duration, a.step_us, None) for _ in range(a.repeat)]
    print(f"  twin, the PI law in the twin's process               {statistics.median(r[0] for r in inproc):6.2f} "
          f"x real time  ({' '.join(f'{r[0]:.2f}' for r in inproc)})", flush=True)
    ext = [twin_rtf(a.duration, a.step_us, a.trigger) for _ in range(a.repeat)]
    rtf = statistics.median(r[0] for r in ext)
    med = lambda i, rows=ext: statistics.median(r[i] for r in rows)  # noqa: E731
    print(f"  twin, ordinary {a.trigger}-driven rclpy node on /clock     {rtf:6.2f} x real time  "
          f"({' '.join(f'{r[0]:.2f}' for r in ext)}); {med(1):.0f} steps/s; "
          f"from release to answer {100 * med(2):.0f} % of wall time", flush=True)
    per_step = lambda share, rows: 1e6 * share / med(1, rows)  # noqa: E731 - share of wall -> us a step
    print(f"    where the time goes: the twin's thread computes {per_step(med(3), ext):.0f} us a step "
          f"({100 * med(3):.0f} % of wall time; in process {per_step(med(3, inproc), inproc):.0f} us), "
          f"the node's process {per_step(med(4), ext):.0f} us of CPU a step, its main thread sleeps "
          f"{med(5):.2f} times a step", flush=True)
    print(f"  ratio ordinary node / in process: {rtf / statistics.median(r[0] for r in inproc):.2f}; "
          f"issue 13 (>= 1x at 1 ms): {'met' if rtf >= 1.0 else 'NOT met'}; load average "
          f"{os.getloadavg()[0]:.2f} at end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
