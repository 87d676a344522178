"""Real-time factor of the twin with one ordinary ROS node in the loop (issue 13).

    .venv/bin/python bench/external_node.py [--duration 4] [--step-us 1000] [--repeat 3]
                                            [--nodes timer message timer-events] [--pin]

The twin (drive and gearbox physics, the recorder, the test probe: the
``mgs_twin`` fixture's twin) steps the default scenario with its speed
controller replaced by an unmodified rclpy node in its own process on
``/clock`` (docs/external-nodes.md): ``examples/sim_time_pi_timer.py``
(timer-driven), ``examples/sim_time_pi_subscriber.py`` (subscription-driven),
both on rclpy's default SingleThreadedExecutor, and, as an extra row, the
timer node's class on the EventsExecutor (``bench/events_executor_node.py``).
Printed, each the median of ``--repeat`` runs, each beside the machine-speed
reference measured just before it:

* machine-speed reference: the same physics stepped without ROS
  (``schedule.run_batch``), simulated s per wall s;
* the same twin with the same PI law in the twin's process (no external node);
* the twin with each ordinary node: real-time factor (simulated s per wall s
  from the end of the first step to the end: start-up, discovery and the
  first release, which waits for the node's acknowledgements, excluded),
  steps/s; where the time goes: CPU of the twin's thread and of the node's
  process per step, how often the node's main thread sleeps per step, the
  median wall time of a step and the share of wall time spent in steps
  longer than three medians (on a loaded machine: the processes waiting for
  a CPU).

``--pin`` adds, for each node, a row with the twin's process pinned to CPU 0
and the node's to CPU 1: left to itself, Linux's scheduler wakes each side
on the CPU of the side that woke it (wake-affine), so the two processes run
one after the other on one CPU instead of side by side.

``--census`` adds, for the timer and the subscription example, what rclpy's
default executor does a step (``bench/node_census.py``: the same node class,
its wait set counted): waits, the callbacks by entity, the entities in each
wait set, the node's wall time blocked in the wait and its CPU a step.

Issue 13: >= 1x real time at the 1 ms exchange with one external node.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from dataclasses import dataclass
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

#: node -> (script, trigger): the two examples (rclpy's default executor) and the timer one on the
#: EventsExecutor (an extra row, bench/events_executor_node.py)
NODES = {"timer": (ROOT / "examples" / "sim_time_pi_timer.py", "timer"),
         "message": (ROOT / "examples" / "sim_time_pi_subscriber.py", "message"),
         "timer-events": (ROOT / "bench" / "events_executor_node.py", "timer")}
LABELS = {"timer": "twin + ordinary timer-driven node",
          "message": "twin + ordinary subscription-driven node",
          "timer-events": "twin + timer node on the EventsExecutor"}


def batch_rtf(duration: float, step_us: int, cpu: list | None = None) -> float:
    """Simulated s per wall s of the physics without ROS; appends its CPU per step [us] to ``cpu``."""
    sc = load_scenario("default").with_overrides(duration_s=duration, step_us=step_us)
    models = [SameLawInProcess(), *build_models(["motor", "gearbox"], sc)]
    c0 = time.thread_time()
    t0 = time.perf_counter()
    run_batch(models, sc, keep=())
    wall = time.perf_counter() - t0
    if cpu is not None:
        cpu.append(1e6 * (time.thread_time() - c0) / (duration / (step_us * 1e-6)))
    return duration / wall


def _proc_cpu(pid: int) -> tuple:
    """(CPU seconds of process ``pid``, voluntary context switches of its main thread)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    with open(f"/proc/{pid}/task/{pid}/status") as f:
        vol = next(int(line.split()[1]) for line in f if line.startswith("voluntary_ctxt_switches"))
    return cpu, vol


@dataclass
class Run:
    """One timed run (start-up and the first step excluded)."""

    rtf: float               # simulated s per wall s
    steps_per_s: float
    twin_cpu_us: float       # CPU of the twin's thread per step [us]
    node_cpu_us: float       # CPU of the node's process per step [us] (0 without a node)
    node_sleeps: float       # voluntary context switches of the node's main thread per step
    period_us: float         # median wall time between two releases [us] (0 without a node)
    stall_share: float       # share of wall time in steps longer than 3 median periods


def pin_threads(pid: int, cpus: set) -> None:
    """Every thread of process ``pid`` onto ``cpus`` (``sched_setaffinity`` is per thread on Linux;
    threads made later inherit it from their creator)."""
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            os.sched_setaffinity(int(tid), cpus)
        except ProcessLookupError:            # a thread that has just ended
            pass


def twin_run(duration: float, step_us: int, node: str | None, pin: bool = False) -> Run:
    """The twin with the PI law in process (``node=None``) or the node ``node`` (a key of NODES);
    ``pin``: the twin's process on CPU 0, the node's on CPU 1 (both have all CPUs otherwise)."""
    opts = dict(duration_s=duration, step_us=step_us, ports=("drivetrain",), record=True)
    if node is None:
        h = TwinHandle("default", replace={"controller": SameLawInProcess()}, **opts)
    else:
        script, trigger = NODES[node]
        h = TwinHandle("default", replace={"controller": OrdinaryNode(node="pi", trigger=trigger)}, **opts)
        h.spawn("controller", [sys.executable, str(script), "--ros-args", "-p", "use_sim_time:=true",
                               "-p", f"period:={step_us * 1e-6}"])
    try:
        h.step(1)              # start-up: discovery, the first release (it waits for the node's acks)
        if h.gateway is not None:
            h.gateway.trace = []
        proc = h._procs.get("controller")
        if pin:
            pin_threads(os.getpid(), {0})
            if proc is not None:
                pin_threads(proc.pid, {1})
        n0 = _proc_cpu(proc.pid) if proc is not None else (0.0, 0)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        h.run_until(duration)
        wall = time.perf_counter() - t0
        cpu = time.thread_time() - c0
        n1 = _proc_cpu(proc.pid) if proc is not None else (0.0, 0)
        steps = round(duration / (step_us * 1e-6)) - 1
        period = stall = 0.0
        if h.gateway is not None and len(h.gateway.trace) > 2:
            gaps = [b - a for a, b in zip(h.gateway.trace, h.gateway.trace[1:])]
            period = statistics.median(gaps)
            stall = sum(g for g in gaps if g > 3 * period) / wall
    finally:
        h.discard()
        if pin:
            pin_threads(os.getpid(), set(range(os.cpu_count())))
    return Run(rtf=steps * step_us * 1e-6 / wall, steps_per_s=steps / wall, twin_cpu_us=1e6 * cpu / steps,
               node_cpu_us=1e6 * (n1[0] - n0[0]) / steps, node_sleeps=(n1[1] - n0[1]) / steps,
               period_us=1e6 * period, stall_share=stall)


def census(duration: float, step_us: int, trigger: str, workdir: Path) -> None:
    """Print what the default executor of the example node (``trigger``: "timer" or
    "message") does a step, counted by bench/node_census.py over a run of ``duration``."""
    out = workdir / f"census_{trigger}.json"
    h = TwinHandle("default", replace={"controller": OrdinaryNode(node="pi", trigger=trigger)},
                   duration_s=duration, step_us=step_us, ports=("drivetrain",), record=True)
    h.spawn("controller", [sys.executable, str(ROOT / "bench" / "node_census.py"), str(out),
                           *(["--subscriber"] if trigger == "message" else []),
                           "--ros-args", "-p", "use_sim_time:=true", "-p", f"period:={step_us * 1e-6}"])
    try:
        h.step(1)
        t0 = time.perf_counter()
        h.run_until(duration)
        wall = time.perf_counter() - t0
    finally:
        h.discard()                       # SIGINT first: the node writes its counts
    d = json.loads(out.read_text())
    steps = round(duration / (step_us * 1e-6)) - 1
    print(f"  census, {trigger}-driven example on rclpy's default executor ({duration / wall:.2f} x real time, "
          f"load {os.getloadavg()[0]:.1f}; start-up included): {d['waits'] / steps:.2f} waits a step, "
          f"{1e6 * d['wait_s'] / steps:.0f} us of {1e6 * d['wall_s'] / steps:.0f} us wall blocked in them, "
          f"process CPU {1e6 * d['cpu_s'] / steps:.0f} us a step", flush=True)
    for what, n in sorted(d["callbacks"].items(), key=lambda kv: -kv[1]):
        print(f"      {n / steps:6.3f} a step  {what}")
    for what, n in d["entities"].items():
        print(f"      wait set of {what} ({n} waits)")
    for name, (cpu, vol) in sorted(d.get("threads", {}).items(), key=lambda kv: -kv[1][0]):
        print(f"      thread {name!r}: {1e6 * cpu / steps:5.0f} us CPU, {vol / steps:5.2f} sleeps a step")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds per run")
    ap.add_argument("--step-us", type=int, default=1000, help="exchange step [us]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per configuration (median printed)")
    ap.add_argument("--nodes", nargs="+", choices=sorted(NODES), default=["timer", "message", "timer-events"],
                    help="ordinary nodes to measure (default: all)")
    ap.add_argument("--pin", action="store_true",
                    help="also measure each node with the twin's process pinned to CPU 0 and the node's to CPU 1")
    ap.add_argument("--census", action="store_true",
                    help="also count what rclpy's default executor does a step (bench/node_census.py)")
    a = ap.parse_args(argv)
    print(f"default scenario, {a.duration:g} s simulated per run, exchange step {a.step_us} us, "
          f"median of {a.repeat}; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    batch_rtf(0.05, a.step_us)                     # warm-up: numba's cached kernels load
    mref = print_reference("before:")

    def ref() -> float:
        return statistics.median(batch_rtf(a.duration, a.step_us) for _ in range(a.repeat))

    def row(label: str, runs, r: float) -> None:
        med = lambda f: statistics.median(getattr(x, f) for x in runs)  # noqa: E731
        print(f"  {label:44s} {med('rtf'):5.2f} x real time ({' '.join(f'{x.rtf:.2f}' for x in runs)}), "
              f"{med('steps_per_s'):5.0f} steps/s; reference {r:.2f} x (ratio {med('rtf') / r:.2f}); "
              f"load {os.getloadavg()[0]:.1f}", flush=True)
        line = f"      twin's thread {med('twin_cpu_us'):4.0f} us CPU a step"
        if runs[0].period_us:
            line += (f"; node's process {med('node_cpu_us'):4.0f} us CPU a step, its main thread sleeps "
                     f"{med('node_sleeps'):.2f} times a step; median step {med('period_us'):4.0f} us "
                     f"({a.step_us / med('period_us'):.2f} x real time), steps > 3 medians "
                     f"{100 * med('stall_share'):.0f} % of wall time")
        print(line, flush=True)

    cpu: list = []
    r0 = statistics.median(batch_rtf(a.duration, a.step_us, cpu) for _ in range(a.repeat))
    print(f"  {'machine reference: physics without ROS':44s} {r0:5.2f} x real time (run_batch), "
          f"{statistics.median(cpu):.0f} us CPU a step", flush=True)
    results = {}
    inproc = [twin_run(a.duration, a.step_us, None) for _ in range(a.repeat)]
    row("twin, the PI law in the twin's process", inproc, ref())
    for n in a.nodes:
        results[n] = [twin_run(a.duration, a.step_us, n) for _ in range(a.repeat)]
        row(LABELS[n], results[n], ref())
        if a.pin and (os.cpu_count() or 1) >= 2:
            results[n + " pinned"] = [twin_run(a.duration, a.step_us, n, pin=True) for _ in range(a.repeat)]
            row(LABELS[n] + ", pinned", results[n + " pinned"], ref())
    if a.census:
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            for trigger in ("timer", "message"):
                census(a.duration, a.step_us, trigger, Path(tmp))
    for n in results:
        rtf = statistics.median(x.rtf for x in results[n])
        print(f"  issue 13 (>= 1x at 1 ms, one ordinary node), {n}: {'met' if rtf >= 1.0 else 'NOT met'} "
              f"({rtf:.2f} x)")
        print(f"  normalised (a machine whose reference substep takes 1 us), {n}: {mref.norm_rate(rtf):.2f} x")
    print(f"  load average {os.getloadavg()[0]:.2f} at end")
    print_reference("after: ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
