"""One participant in its own process: ``python -m mgs_twin.lockstep.participant_main SPEC.json|- NAME``.

Started by :func:`mgs_twin.lockstep.runtime.run_multiprocess`, which writes the twin's
specification (one JSON line) to its stdin (``-``) and holds that pipe open for
the run; the domain comes from ROS_DOMAIN_ID.  The participant never outlives
its coordinator (:mod:`mgs_twin.guard.parent`).  Exit codes: 0 the coordinator
stopped the run, 1 failure, 2 no coordinator within a minute at start, 3 the
coordinator is gone (its process died, or silent for 5 s after the start),
128 + N on signal N (SIGTERM, SIGINT).

Two choices here are about the cost of a cross-process step (docs/design.md,
"The lock-step protocol"):

* Fast DDS's timed-event thread runs under ``SCHED_BATCH``.  Every sample
  sent to a reliable reader in another process restarts a timer (the
  writer's NACK suppression), which wakes that thread; under the default
  policy it preempts the Python thread in the middle of its step, blocks on
  the writer's mutex the Python thread holds and hands the core back: three
  switches for nothing, several times a step.  As a batch thread it waits
  until the Python thread blocks.  (The whole process under SCHED_BATCH was
  faster still on an idle machine, but slower under load: the receive
  thread, on the critical path of every hop, then waits out other
  programs' time slices.)  ``MGS_SCHED_BATCH=0`` keeps the default policy.
* After the first grant the executor spins in one
  ``spin_until_future_complete`` call, not one Python call per event.

``MGS_PROFILE_DIR=DIR`` writes ``DIR/NAME.prof`` (cProfile of the Python
thread's CPU time, from the first grant to the stop) and prints the
process's CPU and wall time over that span.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from mgs_twin.guard import parent as _parent
from mgs_twin.guard.shm import ros_context
from mgs_twin.lockstep.protocol import steady_clock, watch
from mgs_twin.lockstep.runtime import TwinSpec, make_participant_nodes

NO_COORDINATOR_S = 60.0


def batch_timer_threads() -> int:
    """Put this process's Fast DDS timed-event threads (``dds.ev.*``) under
    SCHED_BATCH, so that their wake-ups do not preempt the thread that is
    stepping (Linux; no privilege needed).  Returns how many were changed;
    ``MGS_SCHED_BATCH=0`` leaves them alone."""
    if os.environ.get("MGS_SCHED_BATCH", "1") == "0" or not hasattr(os, "SCHED_BATCH"):
        return 0
    changed = 0
    try:
        tasks = list(Path("/proc/self/task").iterdir())
    except OSError:
        return 0
    for task in tasks:
        try:
            if (task / "comm").read_text().startswith("dds.ev"):
                os.sched_setscheduler(int(task.name), os.SCHED_BATCH, os.sched_param(0))
                changed += 1
        except (OSError, ValueError):
            pass
    return changed


def _say(text: str) -> None:
    print(f"participant {sys.argv[2] if len(sys.argv) > 2 else ''}: {text}", file=sys.stderr, flush=True)


def _read_line(fd: int) -> bytes:
    """The spec line from the descriptor ``fd`` (the coordinator writes nothing after it)."""
    out = bytearray()
    while True:
        b = os.read(fd, 1 << 16)
        if not b:
            return bytes(out)
        out += b
        if out.endswith(b"\n"):
            return bytes(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    _parent.exit_on_signals()
    _parent.set_parent_death_signal()
    if _parent.parent_gone(_parent.expected_parent()):
        _say("the coordinator's process exited before this one started: leaving")
        return _parent.EXIT_COORDINATOR_GONE
    name = argv[1]
    if argv[0] == "-":
        spec = TwinSpec.from_json(_read_line(0).decode())
        _parent.watch_pipe(0)
    else:
        spec = TwinSpec.from_json(Path(argv[0]).read_text())
    rc = _participate(spec, name)
    if _parent.Leave.why:
        _say(_parent.Leave.why)
        return _parent.Leave.code
    return rc


def _participate(spec: TwinSpec, name: str) -> int:
    leave = _parent.Leave
    ctx = ros_context(signal_handler_options=SignalHandlerOptions.NO)   # ours: guard.parent
    node = ex = None
    try:
        (node,) = make_participant_nodes(spec, [name], ctx)
        end = Future()                  # the run is over for this process: stopped, failed or left
        node.done.add_done_callback(lambda _f: end.done() or end.set_result(True))

        def watchdog() -> None:         # in the executor's thread: signals, the pipe, silence
            silent = time.monotonic() - node.last_grant_mono   # every grant (heartbeats too)
            if node._started and not node.done.done() and silent > _parent.COORDINATOR_SILENCE_S:
                leave.request(f"no grant from the coordinator for {silent:.1f} s after the start "
                              f"(its process stopped or hangs): leaving", _parent.EXIT_COORDINATOR_GONE)
            if leave.why and not end.done():
                end.set_result(False)

        node.create_timer(0.2, watchdog, clock=steady_clock())
        ex = EventsExecutor(context=ctx)
        watch(ex, node)
        batch_timer_threads()        # the DDS participant and its threads exist by now
        t0 = time.monotonic()
        while not node._started and not end.done():
            ex.spin_once(timeout_sec=0.1)
            if leave.why:
                return leave.code
            if time.monotonic() - t0 > NO_COORDINATOR_S:
                node.get_logger().error(f"no grant from a coordinator within {NO_COORDINATOR_S:g} s")
                return 2
        prof_dir = os.environ.get("MGS_PROFILE_DIR")
        prof = None
        if prof_dir:
            import cProfile
            prof = cProfile.Profile(time.thread_time)   # CPU of this thread, not wall time
            prof.enable()
        c0, w0 = time.process_time(), time.monotonic()
        while not end.done():           # set from inside a callback (the stop grant, the watchdog)
            ex.spin_until_future_complete(end, timeout_sec=1.0)
        if prof is not None:
            prof.disable()
            prof.dump_stats(os.path.join(prof_dir, f"{name}.prof"))
            print(f"{name}: {time.process_time() - c0:.3f} s CPU in {time.monotonic() - w0:.3f} s wall, "
                  f"{node.core.t_ns // node.core.dt_ns} steps", file=sys.stderr)
        if leave.why:
            return leave.code
        for _ in range(10):
            ex.spin_once(timeout_sec=0.01)
        return 0 if node.done.result() is not None else 1
    finally:
        if ex is not None:
            ex.shutdown()
        if node is not None:
            node.destroy_node()
        if ctx.ok():
            rclpy.shutdown(context=ctx)
        ctx.destroy()                   # the DDS participant goes here, before the exit


if __name__ == "__main__":
    code = main()
    if code == _parent.EXIT_COORDINATOR_GONE:
        # Everything of ours is shut down and destroyed (the ROS context included); skip
        # the C++ libraries' static teardown, which waits ~3 s on a coordinator that is
        # stopped (SIGSTOP), so that the process is gone when it says it leaves.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
