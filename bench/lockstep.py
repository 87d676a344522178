"""Steps per second of the bare lock-step protocol (trivial physics), in one
process and one process per participant, and the real-time factor that
implies at exchange steps of 1 ms and 100 us.

    .venv/bin/python bench/lockstep.py [--duration S] [--repeat N]

The participants are mgs_twin.lockstep.trivial (real port types and message sizes,
trivial dynamics), so the figure is the protocol's cost: the stepping rule,
the coordinator's horizon grants and progress reports, and the deliveries —
between participants of one process on the LocalBus, across processes over
rclpy/Fast DDS.  The second line adds a listener on every port (what a
recorder or monitor adds: every output encoded and published on its topic).  It is
the floor under everything else: the full twin adds its physics, recorder and
monitor on top (see bench/gearbox.py, bench/record.py, bench/monitor.py).
Start-up (discovery, process start) is excluded: the rate is measured from the
first grant to the end of the run.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))

from _machine import print_reference  # noqa: E402
from mgs_twin.lockstep.domain import private_domain  # noqa: E402
from mgs_twin.lockstep.probe import PortProbe  # noqa: E402
from mgs_twin.lockstep.runtime import TwinSpec, run_in_process, run_multiprocess  # noqa: E402
from mgs_twin.scenario import load_scenario  # noqa: E402


PORTS = ("command", "drive", "drivetrain", "vibration")


def measure(multiprocess: bool, duration_s: float, step_us: float, listener: bool = False) -> float:
    scenario = load_scenario("default").with_overrides(duration_s=duration_s, step_us=step_us)
    spec = TwinSpec(scenario=scenario, physics="trivial",
                    listeners={"probe": PORTS} if listener else {})
    extra = (lambda ctx: [PortProbe(PORTS, context=ctx)]) if listener else (lambda ctx: ())
    with private_domain() as domain:
        run = run_multiprocess if multiprocess else run_in_process
        result = run(spec, domain_id=domain, timeout_s=600, extra_nodes=extra)
    if not result.ok:
        raise SystemExit(f"run failed: {result.message}")
    return result.steps / result.wall_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds at 1 ms steps")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    ref = print_reference("before:")
    print(f"bare lock-step protocol, trivial physics, {a.duration:g} s simulated at 1 ms "
          f"({int(a.duration * 1000)} steps), {a.repeat} runs each")
    for label, mp, listener in (("one process (EventsExecutor)", False, False),
                                ("one process + a listener on every port", False, True),
                                ("one process per participant", True, False)):
        rates = [measure(mp, a.duration, 1000, listener) for _ in range(a.repeat)]
        med = statistics.median(rates)
        print(f"  {label:40s} steps/s: min {min(rates):7.0f}  median {med:7.0f}  max {max(rates):7.0f}"
              f"  -> real-time factor {med * 1e-3:5.2f}x at 1 ms, {med * 1e-4:5.2f}x at 100 us"
              f"  (normalised median {ref.norm_rate(med):6.0f} steps/s)", flush=True)
    print_reference("after: ")
    print("targets (issue 2): >= 12,000 steps/s in one process, >= 4,000 across processes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
