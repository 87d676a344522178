"""Run the twin with the timer-driven PI example in the loop and print a digest of the run.

    python tests/nodes/netns_twin.py --domain N [--node-netns NAME] [--duration S]

The twin (the ``mgs_twin`` fixture's :class:`~mgs_twin.testing.TwinHandle`)
runs in this process; the controller is ``examples/sim_time_pi_timer.py``,
an ordinary rclpy node, started in the network namespace ``--node-netns``
(``ip netns exec``) when given, else beside this process.  Printed on the
last line, as JSON: the SHA-256 of the command and drivetrain topics (stamps
and CDR bytes, as ``examples/test_sim_time_pi.py`` hashes them), the number
of messages of each and the steps the gateway released.  Used by
tests/test_netns.py: the same run on one host and across a veth pair must
print the same digest.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--domain", type=int, required=True, help="ROS_DOMAIN_ID of the run")
    ap.add_argument("--node-netns", default=None, help="network namespace of the controller node")
    ap.add_argument("--duration", type=float, default=0.3, help="simulated seconds")
    ap.add_argument("--startup-timeout", type=float, default=30.0, help="wall seconds for discovery")
    a = ap.parse_args(argv)

    from mgs_twin.simtime import OrdinaryNode
    from mgs_twin.testing import TwinHandle

    script = ROOT / "examples" / "sim_time_pi_timer.py"
    cmd = [sys.executable, str(script), "--ros-args", "-p", "use_sim_time:=true"]
    if a.node_netns:
        cmd = ["ip", "netns", "exec", a.node_netns, *cmd]
    with TwinHandle("default", replace={"controller": OrdinaryNode(node="pi_speed_controller")},
                    ports=("drivetrain", "command"), record=False, duration_s=a.duration,
                    domain_id=a.domain, startup_timeout_s=a.startup_timeout) as twin:
        twin.spawn("controller", cmd)
        twin.run_until(a.duration / 2)
        twin.set_speed(1200.0)                   # a run-time change, at the same step every run
        twin.run_until(a.duration)
        h = hashlib.sha256()
        counts = {}
        for port in ("command", "drivetrain"):
            got = sorted(twin.probe.received[port])
            counts[port] = len(got)
            for stamp, data in got:
                h.update(stamp.to_bytes(8, "little"))
                h.update(data)
        released = twin.gateway.steps_released
    print(json.dumps({"digest": h.hexdigest(), "counts": counts, "released": released}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
