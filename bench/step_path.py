"""The recorder's and the encoding's share of one exchange step, alone (issue 18 item 3).

    .venv/bin/python bench/step_path.py [--steps-us 1000 200] [--steps 2000] [--repeat 5]

``bench/twin.py --profile`` times the recorder's callbacks and the encoding inside a
whole twin run (timers around each call, ~1 us each, and the load's noise on top).
This bench times the same code paths alone, on the twin's real port values: the
default scenario's models run without ROS (``schedule.run_batch``) for ``--steps``
exchange steps and every port value they publish is kept; then, timed, in the
order a run publishes them:

* **encoding**: every value encoded once (``conversions.PORTS[port].encode``, what
  ``ParticipantNode._publish`` does once a step for the recorder and the monitor);
* **recorder**: every message's CDR bytes handed to a real :class:`RecorderNode`
  (own ``rclpy.Context``, a bag in a temporary folder, no executor spinning) the
  way the LocalBus hands them (``node._receive(port, stamp, data)``), the bag
  closed at the end (its close is timed apart);
* **monitor intake**: the same bytes to a :class:`MonitorNode` with its worker
  (``_receive``: what stays on the stepping thread; the worker's evaluation runs
  in its own process and is not timed), for comparison with moving the recorder
  into that worker.

Printed: CPU us a step (``time.thread_time``) and wall us a step, the median of
``--repeat`` passes, with the machine reference and the load average.  Run with
another checkout's interpreter to compare versions: the bench uses only the
installed packages' public nodes.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))

from _machine import print_reference  # noqa: E402

ALL_PORTS = ("command", "drive", "drivetrain", "vibration")


def port_messages(step_us: int, steps: int):
    """(port, stamp [ns], value) of ``steps`` exchange steps of the default scenario, in
    publish order (initial outputs at stamp 0 first)."""
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import run_batch
    from mgs_twin.scenario import load_scenario

    scenario = load_scenario("default").with_overrides(duration_s=steps * step_us * 1e-6, step_us=step_us)
    models = build_models(("controller", "motor", "gearbox"), scenario, "full")
    out = []
    run_batch(models, scenario, sink=lambda p, t, v: out.append((p, t, v)), keep=())
    return scenario, out


def _timed(fn):
    c0, t0 = time.thread_time(), time.perf_counter()
    fn()
    return time.thread_time() - c0, time.perf_counter() - t0


def bench_encoding(msgs, repeat):
    from mgs_twin.wire.conversions import PORTS
    enc = [(PORTS[p].encode, v, t) for p, t, v in msgs]

    def run():
        for e, v, t in enc:
            e(v, t)
    run()
    return [_timed(run) for _ in range(repeat)]


def bench_recorder(scenario, msgs, repeat, root: Path):
    import rclpy
    from mgs_twin.recording.recorder import RecorderNode
    from mgs_twin.wire.conversions import PORTS
    data = [(p, t, PORTS[p].encode(v, t)) for p, t, v in msgs]
    passes, closes = [], []
    for i in range(repeat + 1):          # the first pass warms up
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        try:
            node = RecorderNode(root / f"rec{i}", ALL_PORTS, metadata={"bench": "step_path"}, context=ctx,
                                dt_ns=scenario.step_ns)
            node.horizon_ns = scenario.duration_ns
            receive = node._receive

            def run():
                for p, t, d in data:
                    receive(p, t, d)
            r = _timed(run)
            c = _timed(node.close)
            if i:
                passes.append(r)
                closes.append(c)
            n = sum(node.writer.counts.values())
            if n != len(data) or node.failed:
                raise SystemExit(f"recorder wrote {n} of {len(data)} messages (failed: {node.failed})")
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
    return passes, closes


def bench_monitor_intake(scenario, msgs, repeat):
    import rclpy
    from mgs_twin.diagnosis.monitor_node import MonitorNode
    from mgs_twin.diagnosis.monitoring import MONITOR_PORTS
    from mgs_twin.wire.conversions import PORTS
    data = [(p, t, PORTS[p].encode(v, t)) for p, t, v in msgs if p in MONITOR_PORTS]
    passes = []
    for i in range(repeat + 1):
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        try:
            node = MonitorNode(context=ctx, dt_ns=scenario.step_ns, worker=True, end_ns=scenario.duration_ns,
                               max_lag_s=1e6)
            node.horizon_ns = scenario.duration_ns
            deadline = time.monotonic() + 60
            while not node._worker.ready.is_set() and time.monotonic() < deadline:
                node._worker.poll()
                time.sleep(0.01)
            receive = node._receive

            def run():
                for p, t, d in data:
                    receive(p, t, d)
            r = _timed(run)
            if i:
                passes.append(r)
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
    return passes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps-us", type=int, nargs="+", default=[1000, 200], help="exchange steps [us]")
    ap.add_argument("--steps", type=int, default=2000, help="exchange steps of port values per pass")
    ap.add_argument("--repeat", type=int, default=5, help="timed passes (median printed)")
    ap.add_argument("--no-monitor", action="store_true", help="skip the monitor-intake row")
    a = ap.parse_args(argv)
    if a.steps < 10 or a.repeat < 1:
        ap.error("--steps must be >= 10 and --repeat >= 1")
    print_reference("before:")
    print(f"{'step':>6}  {'part':<28} {'CPU us/step':>12} {'wall us/step':>13}  passes (CPU us/step)")
    with tempfile.TemporaryDirectory(prefix="mgs_bench_step_") as tmp:
        for s in a.steps_us:
            scenario, msgs = port_messages(s, a.steps)
            n = a.steps

            def row(name, passes):
                cpu = statistics.median(c for c, _ in passes) / n * 1e6
                wall = statistics.median(w for _, w in passes) / n * 1e6
                each = " ".join(f"{c / n * 1e6:.1f}" for c, _ in passes)
                print(f"{s:>4} us  {name:<28} {cpu:12.1f} {wall:13.1f}  {each}", flush=True)

            row("encoding (4 ports)", bench_encoding(msgs, a.repeat))
            passes, closes = bench_recorder(scenario, msgs, a.repeat, Path(tmp) / f"s{s}")
            row("recorder (4 ports)", passes)
            cl = statistics.median(c for c, _ in closes) * 1e3
            print(f"{s:>4} us  {'  recorder close (once)':<28} {cl:9.1f} ms CPU", flush=True)
            if not a.no_monitor:
                row("monitor intake (3 ports)", bench_monitor_intake(scenario, msgs, a.repeat))
    print_reference("after: ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
