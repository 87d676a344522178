"""Real-time factor of the full twin: motor, controller, gearbox, monitor and recorder over ROS 2.

    .venv/bin/python bench/twin.py [--duration 10] [--steps-us 1000 500 200 100]
                                   [--layouts process processes] [--repeat 1]

Runs the default scenario (1000 rpm, 5 N*m, healthy; the gearbox at its
converged 10 us RK4 substep) for ``--duration`` simulated seconds through
``mgs_twin.api.run_twin`` — exactly what ``mgs run`` does, recording a bag
into a temporary folder and running the monitor — at each exchange step, in
one process and with one process per node, and prints the real-time factor
(simulated seconds per wall second, from the first grant to the end: start-up
and discovery excluded; the median over ``--repeat`` runs).

Issue 7's figures: must >= 1.5 at 1 ms in one process (real time with margin
beside a rig); target >= 1.0 at 200 us; the moonshot is 100 us.  The machine
is shared: compare runs made under the same load (farm-bench pairs them).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))

from mgs_twin.api import run_twin  # noqa: E402
from mgs_twin.lockstep.domain import private_domain  # noqa: E402
from mgs_twin.scenario import load_scenario  # noqa: E402

LAYOUTS = {"process": False, "processes": True}
MUST = {(1000, "process"): 1.5}
TARGET = {(200, "process"): 1.0}


def measure(step_us: int, processes: bool, duration_s: float) -> float:
    """Real-time factor [-] of one run of the default scenario."""
    scenario = load_scenario("default").with_overrides(duration_s=duration_s, step_us=step_us)
    with tempfile.TemporaryDirectory(prefix="mgs_bench_twin_") as tmp, private_domain() as domain:
        rep = run_twin(scenario, bag_dir=Path(tmp) / "bag", processes=processes, domain_id=domain,
                       log=lambda s: None, timeout_s=600)
    if not rep.ok:
        raise SystemExit(f"run failed (step {step_us} us, {'processes' if processes else 'one process'}): "
                         f"{rep.message}")
    return rep.sim_s / rep.wall_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--steps-us", type=int, nargs="+", default=[1000, 500, 200, 100],
                    help="exchange steps [us]")
    ap.add_argument("--layouts", nargs="+", choices=sorted(LAYOUTS), default=["process", "processes"])
    ap.add_argument("--repeat", type=int, default=1, help="runs per configuration (median printed)")
    a = ap.parse_args(argv)
    for s in a.steps_us:
        if s <= 0 or round(a.duration * 1e6) % s:
            ap.error(f"--steps-us {s}: must be > 0 and divide --duration {a.duration} s")
    print(f"full twin, default scenario, {a.duration:g} s simulated per run, median of {a.repeat}")
    print(f"{'step':>8}  {'layout':<24}  {'RTF':>6}  runs")
    for step in a.steps_us:
        for layout in a.layouts:
            rtf = [measure(step, LAYOUTS[layout], a.duration) for _ in range(a.repeat)]
            med = statistics.median(rtf)
            note = ""
            if (step, layout) in MUST:
                note = f"  must >= {MUST[step, layout]}: {'met' if med >= MUST[step, layout] else 'NOT met'}"
            elif (step, layout) in TARGET:
                note = f"  target >= {TARGET[step, layout]}: {'met' if med >= TARGET[step, layout] else 'not met'}"
            name = "one process" if layout == "process" else "one process per node"
            print(f"{step:>6} us  {name:<24}  {med:6.2f}  {' '.join(f'{r:.2f}' for r in rtf)}{note}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
