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

Issue 18's figures: must >= 2.0 at 1 ms in one process (issue 7's was 1.5)
and >= 1.0 with one process per node; target >= 1.0 at 200 us; the moonshot
is 100 us.  The machine
is shared: compare runs made under the same load (farm-bench pairs them).
Every row also prints the machine reference (bench/_machine.py) measured just
before its runs and the median normalised by it (scaled to a machine whose
reference substep takes 1 us), and, in one process, the CPU real-time factor
(simulated time over the process's CPU time, see ``measure``) normalised by
the reference's CPU time: on a loaded machine the figure that travels.

``--profile`` runs each exchange step once in one process with timers
around the parts of a step instead (the gearbox's, the drive's and the
controller's ``step``, the monitor's and the recorder's callbacks, the
encoding of the port values) and prints the wall time per step of each and
of the rest (the protocol: grants, progress reports, deliveries, executor).
The timers cost ~1 us each, so the profiled run is a little slower.
The monitor's analysis runs in its own process (``mgs_twin.diagnosis.monitor_worker``):
"monitor callbacks" is what it leaves on the stepping thread (batching its
messages, publishing its results), and neither the CPU figures nor the CPU
real-time factor count the worker process's CPU time.

``--substep-us`` overrides the gearbox's RK4 substep (default 10 us) through
the run's parameter overrides (it changes the outputs: see docs/design.md).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))

from _machine import print_reference  # noqa: E402
from mgs_twin.api import run_twin  # noqa: E402
from mgs_twin.lockstep.domain import private_domain  # noqa: E402
from mgs_twin.scenario import load_scenario  # noqa: E402

LAYOUTS = {"process": False, "processes": True}
MUST = {(1000, "process"): 2.0, (1000, "processes"): 1.0}   # issue 18
TARGET = {(200, "process"): 1.0}


def measure(step_us: int, processes: bool, duration_s: float, parameters=None):
    """(real-time factor, CPU real-time factor) [-] of one run of the default scenario.

    The CPU real-time factor is simulated time over the process's CPU time (every
    thread) from the end of the first gearbox step to the last: what the run would give with
    the machine to itself if it were CPU-bound; on a shared machine it moves far
    less with the load than the wall figure.  None with one process per node (the
    children's CPU time is not this process's).
    """
    from mgs_gearbox.drivetrain import Drivetrain
    span = {}
    orig = Drivetrain.__dict__["step"]

    def step(self, *args, **kw):
        try:
            return orig(self, *args, **kw)
        finally:                 # from the end of the first step (compile, cache loads) on
            now = time.process_time()
            span.setdefault("first", now)
            span["last"] = now
            span["n"] = span.get("n", 0) + 1

    Drivetrain.step = step
    try:
        rep = _run(step_us, processes, duration_s, parameters)
    finally:
        Drivetrain.step = orig
    cpu_rtf = None
    if not processes and span.get("n", 0) > 1:
        cpu_rtf = (span["n"] - 1) * step_us * 1e-6 / (span["last"] - span["first"])
    return rep.sim_s / rep.wall_s, cpu_rtf


def _run(step_us: int, processes: bool, duration_s: float, parameters=None):
    scenario = load_scenario("default").with_overrides(duration_s=duration_s, step_us=step_us)
    with tempfile.TemporaryDirectory(prefix="mgs_bench_twin_") as tmp, private_domain() as domain:
        rep = run_twin(scenario, bag_dir=Path(tmp) / "bag", processes=processes, domain_id=domain,
                       log=lambda s: None, timeout_s=600, parameters=parameters)
    if not rep.ok:
        raise SystemExit(f"run failed (step {step_us} us, {'processes' if processes else 'one process'}): "
                         f"{rep.message}")
    return rep


def profile(step_us: int, duration_s: float, parameters=None) -> None:
    """One one-process run with timers around the parts of a step; print us per step.

    A short unprofiled run first loads the compiled kernels (numba caches), so the
    figures are those of a warm process.  Each part is timed in wall time and in its
    thread's CPU time (``time.thread_time``); the run's total CPU time is the
    process's (``time.process_time``: every thread, Fast DDS's included) from the
    first gearbox step to the last (start-up and shut-down excluded).  On a
    loaded machine the CPU figures are the ones that compare between runs.
    """
    from mgs_controller.speed_loop import SpeedController
    from mgs_gearbox.drivetrain import Drivetrain
    from mgs_motor.drive import Drive
    from mgs_twin.diagnosis.monitor_node import MonitorNode
    from mgs_twin.recording.recorder import RecorderNode
    from mgs_twin.wire import conversions

    _run(step_us, False, 0.1, parameters)            # warm-up: compile / cache loads
    wall = defaultdict(float)
    cpu = defaultdict(float)

    span = {}           # process CPU time at the first and the last gearbox step

    def timed(fn, key):
        def wrapper(*args, **kw):
            if key == "gearbox step":
                span.setdefault("first", time.process_time())
            c0 = time.thread_time()
            t0 = time.perf_counter()
            try:
                return fn(*args, **kw)
            finally:
                wall[key] += time.perf_counter() - t0
                cpu[key] += time.thread_time() - c0
                if key == "gearbox step":
                    span["last"] = time.process_time()
        return wrapper

    patched = [(Drivetrain, "step", "gearbox step"), (Drive, "step", "drive step"),
               (SpeedController, "step", "controller step"),
               # the monitor runs in its own process (diagnosis/monitor_worker.py): on the
               # stepping thread are the batching of its messages and the publishing of results
               (MonitorNode, "_receive", "monitor callbacks"),
               (MonitorNode, "_poll_worker", "monitor callbacks"),
               # the recorder takes a port message in one call (_receive: writing and its
               # lock-step progress); an older checkout's on_message (the progress then in "rest")
               (RecorderNode, "_receive" if "_receive" in RecorderNode.__dict__ else "on_message",
                "recorder callbacks")]
    saved = [(cls, name, cls.__dict__[name]) for cls, name, _ in patched]
    ports = dict(conversions.PORTS)
    try:
        for cls, name, key in patched:
            setattr(cls, name, timed(cls.__dict__[name], key))
        for k, spec in ports.items():
            conversions.PORTS[k] = dataclasses.replace(spec, encode=timed(spec.encode, "encoding"))
        rep = _run(step_us, False, duration_s, parameters)
        cpu_total = span["last"] - span["first"]
    finally:
        for cls, name, fn in saved:
            setattr(cls, name, fn)
        conversions.PORTS.update(ports)
    n = round(duration_s * 1e6 / step_us)
    total = rep.wall_s / n * 1e6
    ctotal = cpu_total / n * 1e6
    print(f"{step_us:>6} us  one process, profiled: {total:7.1f} us wall per step (RTF "
          f"{rep.sim_s / rep.wall_s:.2f}), {ctotal:7.1f} us CPU per step (all threads, first to last step)")
    print(f"          {'part':<20} {'wall us':>8} {'CPU us':>8} {'CPU %':>6}")
    for k in ("gearbox step", "drive step", "controller step", "monitor callbacks",
              "recorder callbacks", "encoding"):
        print(f"          {k:<20} {wall[k] / n * 1e6:8.1f} {cpu[k] / n * 1e6:8.1f} "
              f"{100 * cpu[k] / cpu_total:6.1f}")
    rest_w = total - sum(wall.values()) / n * 1e6
    rest_c = ctotal - sum(cpu.values()) / n * 1e6
    print(f"          {'rest (protocol etc.)':<20} {rest_w:8.1f} {rest_c:8.1f} "
          f"{100 * rest_c / ctotal:6.1f}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--steps-us", type=int, nargs="+", default=[1000, 500, 200, 100],
                    help="exchange steps [us]")
    ap.add_argument("--layouts", nargs="+", choices=sorted(LAYOUTS), default=["process", "processes"])
    ap.add_argument("--repeat", type=int, default=1, help="runs per configuration (median printed)")
    ap.add_argument("--profile", action="store_true",
                    help="one profiled one-process run per exchange step instead (see above)")
    ap.add_argument("--substep-us", type=float, default=None,
                    help="gearbox RK4 substep override [us] (default: the parameter default, 10)")
    a = ap.parse_args(argv)
    parameters = None
    if a.substep_us is not None:
        parameters = {"gearbox": {"integrator": {"substep": a.substep_us * 1e-6}}}
    for s in a.steps_us:
        if s <= 0 or round(a.duration * 1e6) % s:
            ap.error(f"--steps-us {s}: must be > 0 and divide --duration {a.duration} s")
    if a.profile:
        print(f"full twin, default scenario, {a.duration:g} s simulated, one profiled run per step"
              + (f", gearbox substep {a.substep_us:g} us" if a.substep_us else ""))
        for step in a.steps_us:
            print_reference()
            profile(step, a.duration, parameters)
        print_reference()
        return 0
    print(f"full twin, default scenario, {a.duration:g} s simulated per run, median of {a.repeat}"
          + (f", gearbox substep {a.substep_us:g} us" if a.substep_us else ""))
    print(f"{'step':>8}  {'layout':<24}  {'RTF':>6}  {'norm.':>6}  runs   |  CPU RTF  norm.  runs")
    for step in a.steps_us:
        for layout in a.layouts:
            ref = print_reference()
            runs = [measure(step, LAYOUTS[layout], a.duration, parameters) for _ in range(a.repeat)]
            rtf = [r[0] for r in runs]
            med = statistics.median(rtf)
            cpu = [r[1] for r in runs if r[1] is not None]
            cpu_note = ""
            if cpu:
                cmed = statistics.median(cpu)
                cpu_note = (f"  |  {cmed:6.2f}  {cmed * ref.cpu_us:6.3f}  "
                            f"{' '.join(f'{r:.2f}' for r in cpu)}")
            note = ""
            if (step, layout) in MUST:
                note = f"  must >= {MUST[step, layout]}: {'met' if med >= MUST[step, layout] else 'NOT met'}"
            elif (step, layout) in TARGET:
                note = f"  target >= {TARGET[step, layout]}: {'met' if med >= TARGET[step, layout] else 'not met'}"
            name = "one process" if layout == "process" else "one process per node"
            print(f"{step:>6} us  {name:<24}  {med:6.2f}  {ref.norm_rate(med):6.3f}  "
                  f"{' '.join(f'{r:.2f}' for r in rtf)}{note}{cpu_note}", flush=True)
    print_reference()
    return 0


if __name__ == "__main__":
    sys.exit(main())
