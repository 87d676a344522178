"""What rclpy's default executor does per step for an ordinary node (bench/external_node.py --census).

    python bench/node_census.py OUT.json [--subscriber] --ros-args -p use_sim_time:=true

Runs the example node class unchanged (examples/sim_time_pi_timer.py, or with
``--subscriber`` sim_time_pi_subscriber.py) on rclpy's default executor
(``rclpy.spin``: a SingleThreadedExecutor), and counts, without changing what
it does:

* waits: calls of the wait set's ``wait`` (``rcl_wait``), and the wall time
  spent in it (blocked) and outside it (building the wait set, taking,
  callbacks: the executor's Python work);
* the callbacks it ran, by entity (``/clock``, each input topic, the timer,
  parameter services...), and how many entities each wait set held.

At exit (SIGINT, as TwinHandle's teardown sends first) it writes the counts to
OUT.json: the bench divides them by the steps it ran.  The wait set is
counted through a subclass of rclpy's own ``WaitSet`` put where the executor
module looks it up; nothing else is replaced.
"""
from __future__ import annotations

import json
import sys
import time
from collections import Counter
from pathlib import Path

import rclpy
import rclpy.executors as executors
from rclpy.executors import ExternalShutdownException

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

STATS = {"waits": 0, "wait_s": 0.0, "entities": Counter(), "callbacks": Counter()}


class _CountingRclpy:
    """rclpy's C extension module as the executor module sees it, with a counting WaitSet."""

    def __init__(self, real):
        self._real = real

        class WaitSet(real.WaitSet):
            def __init__(self, subs, guards, timers, clients, services, events, context):
                super().__init__(subs, guards, timers, clients, services, events, context)
                STATS["entities"][f"{subs} subscriptions, {guards} guards, {timers} timers, "
                                  f"{clients} clients, {services} services, {events} events"] += 1

            def wait(self, timeout):
                t0 = time.perf_counter()
                try:
                    return super().wait(timeout)
                finally:
                    STATS["waits"] += 1
                    STATS["wait_s"] += time.perf_counter() - t0

        self.WaitSet = WaitSet

    def __getattr__(self, name):
        return getattr(self._real, name)


def _label(entity) -> str:
    from rclpy.service import Service
    from rclpy.subscription import Subscription
    from rclpy.timer import Timer
    if isinstance(entity, Subscription):
        return f"subscription {entity.topic_name}"
    if isinstance(entity, Timer):
        return "timer"
    if isinstance(entity, Service):
        return f"service {entity.srv_name}"
    return type(entity).__name__


class CensusExecutor(executors.SingleThreadedExecutor):
    """rclpy's SingleThreadedExecutor, its handlers timed by entity."""

    def _make_handler(self, entity, node, take_from_wait_list, *args, **kwargs):
        task = super()._make_handler(entity, node, take_from_wait_list, *args, **kwargs)
        label = _label(entity)
        STATS["callbacks"][label] += 1
        return task


def threads() -> dict:
    """Each thread of this process: name -> [CPU s, voluntary context switches] (/proc, summed by name)."""
    import os
    tick = os.sysconf("SC_CLK_TCK")
    out: dict = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                head, rest = f.read().rsplit(")", 1)
            name = head.split("(", 1)[1]
            fields = rest.split()
            with open(f"/proc/self/task/{tid}/status") as f:
                vol = next(int(line.split()[1]) for line in f if line.startswith("voluntary_ctxt_switches"))
        except (FileNotFoundError, ProcessLookupError):
            continue
        cpu = (int(fields[11]) + int(fields[12])) / tick
        acc = out.setdefault(name, [0.0, 0])
        acc[0] += cpu
        acc[1] += vol
    return out


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    out = Path(argv[1])
    rest = argv[2:]
    if rest and rest[0] == "--subscriber":
        from sim_time_pi_subscriber import SubscriberPISpeedController as NodeClass
        rest = rest[1:]
    else:
        from sim_time_pi_timer import TimerPISpeedController as NodeClass
    executors._rclpy = _CountingRclpy(executors._rclpy)
    rclpy.init(args=[argv[0], *rest])
    node = NodeClass()
    ex = CensusExecutor()
    ex.add_node(node)
    t0 = time.perf_counter()
    c0 = time.process_time()
    try:
        while rclpy.ok():
            ex.spin_once()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        out.write_text(json.dumps({"waits": STATS["waits"], "wait_s": STATS["wait_s"], "wall_s": wall,
                                   "cpu_s": cpu, "entities": dict(STATS["entities"]),
                                   "callbacks": dict(STATS["callbacks"]), "threads": threads()}, indent=1))
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
