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

from _machine import print_reference  # noqa: E402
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


def twin_rtf(duration: float, step_us: int, trigger: str | None):
    """(real-time factor, steps/s, share of wall time waiting for the node)."""
    opts = dict(duration_s=duration, step_us=step_us, ports=("drivetrain",), record=True)
    if trigger is None:
        h = TwinHandle("default", replace={"controller": SameLawInProcess()}, **opts)
    else:
        h = TwinHandle("default", replace={"controller": OrdinaryNode(node="pi", trigger=trigger)}, **opts)
        h.spawn("controller", [sys.executable, str(SCRIPTS[trigger]), "--ros-args", "-p", "use_sim_time:=true",
                               "-p", f"period:={step_us * 1e-6}"])
    try:
        h.start()
        t0 = time.perf_counter()
        h.run_until(duration)
        wall = time.perf_counter() - t0
        wait = h.gateway.wait_s / wall if h.gateway is not None else 0.0
    finally:
        h.discard()
    return duration / wall, duration / (step_us * 1e-6) / wall, wait


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    ap.add_argument("--step-us", type=int, default=1000, help="exchange step [us]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per configuration (median printed)")
    ap.add_argument("--trigger", choices=sorted(SCRIPTS), default="timer")
    a = ap.parse_args(argv)
    print(f"default scenario, {a.duration:g} s simulated per run, exchange step {a.step_us} us, "
          f"median of {a.repeat}; load average {os.getloadavg()[0]:.2f} at start")
    mref = print_reference("before:")
    ref = [batch_rtf(a.duration, a.step_us) for _ in range(a.repeat)]
    print(f"  machine reference: physics without ROS (run_batch)   {statistics.median(ref):6.2f} x real time  "
          f"({' '.join(f'{r:.2f}' for r in ref)})", flush=True)
    inproc = [twin_rtf(a.duration, a.step_us, None) for _ in range(a.repeat)]
    print(f"  twin, the PI law in the twin's process               {statistics.median(r[0] for r in inproc):6.2f} "
          f"x real time  ({' '.join(f'{r[0]:.2f}' for r in inproc)})", flush=True)
    ext = [twin_rtf(a.duration, a.step_us, a.trigger) for _ in range(a.repeat)]
    rtf = statistics.median(r[0] for r in ext)
    print(f"  twin, ordinary {a.trigger}-driven rclpy node on /clock     {rtf:6.2f} x real time  "
          f"({' '.join(f'{r[0]:.2f}' for r in ext)}); {statistics.median(r[1] for r in ext):.0f} steps/s; "
          f"waiting for the node {100 * statistics.median(r[2] for r in ext):.0f} % of wall time", flush=True)
    print(f"  ratio ordinary node / in process: {rtf / statistics.median(r[0] for r in inproc):.2f}; "
          f"issue 13 (>= 1x at 1 ms): {'met' if rtf >= 1.0 else 'NOT met'}; load average "
          f"{os.getloadavg()[0]:.2f} at end")
    print(f"  normalised (a machine whose reference substep takes 1 us): physics without ROS "
          f"{mref.norm_rate(statistics.median(ref)):.2f}x, ordinary node {mref.norm_rate(rtf):.2f}x")
    print_reference("after: ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
