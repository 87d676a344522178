"""The condition monitor in its own process, fed in batches (issue 18 item 3).

In one process the monitor's analysis (noise, buffering, the windows' FFTs
and resampling: ~260 us of CPU a 1 ms step, docs/design.md) ran on the
stepping thread, inside each delivery.  Here it runs in a child process
(``python -m mgs_twin.diagnosis.monitor_worker FD``) on the other core:
the node only appends each message's CDR bytes (those the recorder gets
too: encoded once per step, :meth:`ParticipantNode._publish`) to a batch,
sends the batch every ``batch_steps`` exchange steps (and when it reaches
the granted horizon, where the lock-step waits for it), and reports as its
lock-step progress what the worker has acknowledged.  The coordinator never
grants more than a window beyond that (``ListenerNode``), so the run never
outruns the monitor, as before.

Same windows, same indicators, same diagnosis: the worker decodes the bytes
with the codec the bag's offline analysis uses (:mod:`mgs_twin.wire.conversions`,
which round-trips exactly) and calls :func:`mgs_twin.diagnosis.monitoring.feed`
and ``ConditionMonitor.poll`` once per message, in arrival order, exactly as
the in-process node did (``tests/test_monitor_worker.py`` asserts the
results equal bit for bit).

Wire between the two (a ``multiprocessing.connection.Connection`` over a
socket pair; pickled tuples):

* parent -> worker: ``("init", monitor, noise)``, then ``("batch", seq,
  upto, items)`` with ``items`` a list of (port, stamp [ns], CDR bytes) and
  ``upto`` port -> the latest stamp in the batch and before it; ``("stop",)``.
* worker -> parent: ``("ready",)``, ``("results", seq, upto, [WindowResult,
  ...])`` per batch, or ``("error", text)`` (and it exits).

The worker exits at ``stop``, at EOF (the parent has gone: it never
outlives it) and after an error.
"""
from __future__ import annotations

import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
from multiprocessing.connection import Connection
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

#: Exchange steps per batch by default (an eighth of the lock-step's 128-step window).
DEFAULT_BATCH_STEPS = 16
#: The worker's BLAS is single-threaded.  OpenBLAS's default (a thread per core) made a
#: window's two current-line fits (``mgs_monitor.signals.fit_lines``: a 4800 x 40 normal
#: matrix) take 590 ms of wall and 225 ms of CPU instead of 29 and 13 on the 2-core
#: machine at load 10 (its threads spin for the core the twin steps on); the same bits.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

Item = Tuple[str, int, bytes]


class MonitorWorker:
    """A :class:`~mgs_monitor.monitor.ConditionMonitor` in a child process.

    Pure of ROS (a pipe and a thread): :meth:`submit` sends a batch,
    ``on_results(seq, upto, results)`` is called from a reader thread for
    each batch the worker has evaluated (in order), ``on_error(text)`` once
    if the worker fails or dies.

    Parameters
    ----------
    monitor : ConditionMonitor
        Its state is copied into the worker (pickled); this object is not fed.
    noise : SensorNoise
        The sensor model at the monitor's input (:mod:`mgs_twin.diagnosis.monitoring`).
    on_results, on_error : callables
        Called from the reader thread (keep them short: hand over to the
        executor's thread).
    """

    def __init__(self, monitor, noise, on_results: Callable[[int, Dict[str, int], List[Any]], None],
                 on_error: Callable[[str], None]):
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
        self._send_lock = threading.Lock()
        self._send(("init", monitor, noise))
        self._reader = threading.Thread(target=self._read, name="monitor-worker-reader", daemon=True)
        self._reader.start()

    def _send(self, msg) -> None:
        with self._send_lock:
            self._conn.send_bytes(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))

    def submit(self, upto: Dict[str, int], items: Sequence[Item]) -> int:
        """Send one batch (messages in arrival order); returns its sequence number."""
        self._seq += 1
        try:
            self._send(("batch", self._seq, dict(upto), list(items)))
        except OSError as exc:
            self._fail(f"the monitor's worker process is gone ({exc})")
        return self._seq

    def _read(self) -> None:
        while True:
            try:
                msg = pickle.loads(self._conn.recv_bytes())
            except (EOFError, OSError):
                if not self._closing:
                    rc = self._proc.poll()
                    self._fail("the monitor's worker process ended unexpectedly"
                               + (f" (exit code {rc})" if rc is not None else ""))
                return
            kind = msg[0]
            if kind == "ready":
                self.ready.set()
            elif kind == "results":
                self._on_results(msg[1], msg[2], msg[3])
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
        self._reader.join(timeout=timeout_s)
        self._conn.close()
        self._proc = None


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
    def send(msg) -> None:
        conn.send_bytes(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))

    try:
        kind, monitor, noise = pickle.loads(conn.recv_bytes())
    except (EOFError, OSError):
        return 0
    send(("ready",))
    while True:
        try:
            msg = pickle.loads(conn.recv_bytes())
        except (EOFError, OSError):
            return 0                          # the parent is gone
        if msg[0] == "stop":
            return 0
        _, seq, upto, items = msg
        try:
            results = evaluate_batch(monitor, noise, items)
        except Exception as exc:  # noqa: BLE001 - reported to the node by name
            send(("error", f"{type(exc).__name__}: {exc}"))
            return 1
        send(("results", seq, upto, results))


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
