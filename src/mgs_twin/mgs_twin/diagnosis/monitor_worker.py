"""The condition monitor in its own process, fed in batches (issue 18 item 3).

In one process the monitor's analysis (noise, buffering, the windows' FFTs
and resampling: ~260 us of CPU a 1 ms step, docs/design.md) ran on the
stepping thread, inside each delivery.  Here it runs in a child process
(``python -m mgs_twin.diagnosis.monitor_worker FD``) on the other core:
the node only appends each message's CDR bytes (those the recorder gets
too: encoded once per step, :meth:`ParticipantNode._publish`) to a batch and
sends the batch every ``batch_steps`` exchange steps (and when it reaches
the granted horizon, where the lock-step waits for it).

Behind the lock-step: the worker acknowledges a batch when it has taken it
in, and evaluates it after; the node reports what was acknowledged as its
lock-step progress, so the coordinator never grants more than a window
beyond the worker's intake, and the evaluation may lag the intake by at
most ``max_lag_s`` of simulated time (then the acknowledgements wait for
it, and with them the run).  A window's evaluation (its FFTs, resampling
and current-line fits: ~40 ms of CPU every 4 pinion revolutions) then never
stalls the stepping, which the lock-step's 64-step slack would (64 ms of
simulated time at 1 ms).  The last batch of a run (stamped ``end_ns``) is
acknowledged only once evaluated, so every window is published before the
run completes.

Same windows, same indicators, same diagnosis: the worker decodes the bytes
with the codec the bag's offline analysis uses (:mod:`mgs_twin.wire.conversions`,
which round-trips exactly) and calls :func:`mgs_twin.diagnosis.monitoring.feed`
and ``ConditionMonitor.poll`` once per message, in arrival order, exactly as
the in-process node did (``tests/test_monitor_worker.py`` asserts the
results equal bit for bit).

Wire between the two (a ``multiprocessing.connection.Connection`` over a
socket pair; pickled tuples):

* parent -> worker: ``("init", monitor, noise, max_lag_ns)``, then ``("batch",
  seq, upto, items)`` with ``items`` a list of (port, stamp [ns], CDR bytes)
  and ``upto`` port -> the latest stamp in the batch and before it; ``("stop",)``.
* worker -> parent: ``("ready",)``; per batch, in order, ``("ack", seq, upto)``
  (taken in) and ``("results", seq, [WindowResult, ...])`` (evaluated), the
  two interleaved; or ``("error", text)`` (and it exits).

The worker exits at ``stop``, at EOF (the parent has gone: it never
outlives it) and after an error.
"""
from __future__ import annotations

import os
import pickle
import queue
import signal
import socket
import struct
import subprocess
import sys
import threading
from collections import deque
from multiprocessing.connection import Connection
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

#: Exchange steps per batch by default (an eighth of the lock-step's 128-step window).
DEFAULT_BATCH_STEPS = 16
#: The worker's BLAS is single-threaded.  OpenBLAS's default (a thread per core) made a
#: window's two current-line fits (``mgs_monitor.signals.fit_lines``: a 4800 x 40 normal
#: matrix) take 590 ms of wall and 225 ms of CPU instead of 29 and 13 on the 2-core
#: machine at load 10 (its threads spin for the core the twin steps on); the same bits.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: How far the evaluation may lag the intake [s of simulated time] by default (module docstring).
DEFAULT_MAX_LAG_S = 1.0

Item = Tuple[str, int, bytes]


class MonitorWorker:
    """A :class:`~mgs_monitor.monitor.ConditionMonitor` in a child process.

    Pure of ROS (a pipe, no thread): :meth:`submit` sends a batch; :meth:`poll`
    takes what the worker has sent, without waiting, and calls, in the caller's
    thread, ``on_ack(seq, upto)`` when the worker has taken batch ``seq`` in,
    ``on_results(seq, results)`` when it has evaluated it (both in order of
    ``seq``), ``on_error(text)`` once if it fails or dies.  No reader thread in
    the twin's process: one cost the stepping thread 1.6 ms a send in cProfile
    (load 11: the woken reader took the GIL and was preempted holding it).

    Parameters
    ----------
    monitor : ConditionMonitor
        Its state is copied into the worker (pickled); this object is not fed.
    noise : SensorNoise
        The sensor model at the monitor's input (:mod:`mgs_twin.diagnosis.monitoring`).
    on_ack, on_results, on_error : callables
        Called from :meth:`poll` (and :meth:`submit`, on a send that fails).
    max_lag_s : float
        How far the evaluation may lag the intake [s of simulated time]; 0
        acknowledges a batch only once evaluated.
    end_ns : int, optional
        The run's end [ns]: a batch reaching it is acknowledged only once evaluated.
    """

    def __init__(self, monitor, noise, on_ack: Callable[[int, Dict[str, int]], None],
                 on_results: Callable[[int, List[Any]], None], on_error: Callable[[str], None],
                 max_lag_s: float = DEFAULT_MAX_LAG_S, end_ns: Optional[int] = None):
        if not max_lag_s >= 0:
            raise ValueError(f"MonitorWorker max_lag_s = {max_lag_s!r}: must be >= 0")
        self._on_ack = on_ack
        self._on_results = on_results
        self._on_error = on_error
        self.ready = threading.Event()
        self._closing = False
        self._seq = 0
        a, b = socket.socketpair()
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.diagnosis.monitor_worker",
                                           str(b.fileno())], pass_fds=[b.fileno()], stdin=subprocess.DEVNULL,
                                          env={**os.environ, **WORKER_ENV})
        finally:
            b.close()
        self._conn = Connection(a.detach())
        self._send(("init", monitor, noise, int(round(max_lag_s * 1e9)), end_ns))

    def _send(self, msg) -> None:
        send_frame(self._conn, pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))

    def submit(self, upto: Dict[str, int], items: Sequence[Item]) -> int:
        """Send one batch (messages in arrival order); returns its sequence number."""
        self._seq += 1
        try:
            self._send(("batch", self._seq, dict(upto), list(items)))
        except OSError as exc:
            self._fail(f"the monitor's worker process is gone ({exc})")
        return self._seq

    def poll(self) -> None:
        """Take every message the worker has sent so far (never waits)."""
        conn = self._conn
        while True:
            try:
                if conn.closed or not conn.poll(0):
                    return
                msg = pickle.loads(conn.recv_bytes())
            except (EOFError, OSError):
                if not self._closing:
                    rc = self._proc.poll() if self._proc is not None else None
                    self._fail("the monitor's worker process ended unexpectedly"
                               + (f" (exit code {rc})" if rc is not None else ""))
                return
            kind = msg[0]
            if kind == "ready":
                self.ready.set()
            elif kind == "ack":
                self._on_ack(msg[1], msg[2])
            elif kind == "results":
                self._on_results(msg[1], msg[2])
            elif kind == "error":
                self._fail(f"the monitor failed: {msg[1]}")
                return

    def _fail(self, text: str) -> None:
        if not self._closing:
            self._closing = True
            self._on_error(text)

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the worker (it evaluates what it was sent first) and wait for it."""
        if self._proc is None:
            return
        self._closing = True
        try:
            self._send(("stop",))
        except OSError:
            pass
        try:
            self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._conn.close()
        self._proc = None


def send_frame(conn: Connection, data: bytes) -> None:
    """``conn.send_bytes(data)`` in one ``write`` (its 4-byte length and the data
    together): ``send_bytes`` writes them apart above 16 KiB, and every write is a
    point where a loaded machine takes the core from the stepping thread."""
    if len(data) >= 0x7FFFFFFF:
        conn.send_bytes(data)
        return
    view = memoryview(_LENGTH.pack(len(data)) + data)
    fd = conn.fileno()
    while view:
        view = view[os.write(fd, view):]


_LENGTH = struct.Struct("!i")


def evaluate_batch(monitor, noise, items: Sequence[Item]) -> List[Any]:
    """Feed one batch into ``monitor`` message by message and poll after each (as the
    in-process node did); the windows it completes, in time order."""
    from mgs_twin.diagnosis.monitoring import feed
    from mgs_twin.wire.conversions import PORTS
    out: List[Any] = []
    for port, _stamp, data in items:
        stamp, value = PORTS[port].decode(data)
        feed(monitor, port, stamp, value, noise)
        out.extend(monitor.poll())
    return out


def _serve(conn: Connection) -> int:
    """The worker: a reader thread takes batches in (and acknowledges them while the
    evaluation lags by at most max_lag_ns), this thread evaluates them in order."""
    send_lock = threading.Lock()

    def send(msg) -> None:
        data = pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL)
        with send_lock:
            conn.send_bytes(data)

    try:
        _, monitor, noise, max_lag_ns, end_ns = pickle.loads(conn.recv_bytes())
    except (EOFError, OSError):
        return 0
    intake: "queue.Queue" = queue.Queue()
    lock = threading.Lock()
    unacked: deque = deque()          # (seq, upto, m) taken in, not acknowledged
    evaluated = {"seq": 0, "m": -1}

    def acknowledge() -> None:
        with lock:
            while unacked:
                seq, upto, m = unacked[0]
                done = evaluated["seq"] >= seq
                if not done and (m - evaluated["m"] > max_lag_ns or (end_ns is not None and m >= end_ns)):
                    return
                unacked.popleft()
                send(("ack", seq, upto))

    def read() -> None:
        while True:
            try:
                msg = pickle.loads(conn.recv_bytes())
            except (EOFError, OSError):
                msg = ("stop",)               # the parent is gone: evaluate what came, then end
            if msg[0] == "stop":
                intake.put(None)
                return
            _, seq, upto, items = msg
            m = min(upto.values())
            with lock:
                unacked.append((seq, upto, m))
            intake.put((seq, m, items))
            try:
                acknowledge()
            except OSError:
                intake.put(None)
                return

    send(("ready",))
    threading.Thread(target=read, name="monitor-worker-intake", daemon=True).start()
    while True:
        job = intake.get()
        if job is None:
            return 0
        seq, m, items = job
        try:
            results = evaluate_batch(monitor, noise, items)
        except Exception as exc:  # noqa: BLE001 - reported to the node by name
            send(("error", f"{type(exc).__name__}: {exc}"))
            return 1
        try:
            send(("results", seq, results))
            with lock:
                evaluated["seq"], evaluated["m"] = seq, m
            acknowledge()
        except OSError:
            return 0


def batch_policy() -> bool:
    """Run this process under SCHED_BATCH (Linux; no privilege needed): a batch sent by
    the stepping thread wakes the worker without preempting the sender (wake-up
    preemption is off for batch tasks), as for Fast DDS's timer threads
    (:func:`mgs_twin.lockstep.participant_main.batch_timer_threads`).  Without it a send
    cost 3.4 ms of wall time on the 2-core machine at load 9 (cProfile: ``posix.write``).
    ``MGS_SCHED_BATCH=0`` keeps the default policy.  True if changed."""
    if os.environ.get("MGS_SCHED_BATCH", "1") == "0" or not hasattr(os, "SCHED_BATCH"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    except OSError:
        return False
    return True


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if len(argv) != 1 or not argv[0].isdigit():
        print("usage: python -m mgs_twin.diagnosis.monitor_worker FD (started by MonitorWorker)",
              file=sys.stderr)
        return 2
    # Ctrl-C reaches the whole process group: the parent ends the run and closes the pipe
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    batch_policy()
    conn = Connection(int(argv[0]))
    try:
        return _serve(conn)
    finally:
        conn.close()


if __name__ == "__main__":
    sys.exit(main())
