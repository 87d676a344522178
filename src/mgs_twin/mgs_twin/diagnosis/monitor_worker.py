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
  seq, upto, items)`` with ``items`` a list of (port, stamp [ns], CDR bytes) or of calls
  (``CALL_PREFIX`` + method, stamp [ns], args: the rig monitor, :mod:`mgs_twin.live.rig_monitor`)
  and ``upto`` port -> the latest stamp in the batch and before it; ``("stop",)``.
* worker -> parent: ``("ready",)``; per batch, in order, ``("ack", seq, upto)``
  (taken in) and ``("results", seq, [WindowResult, ...])`` (evaluated), the
  two interleaved; or ``("error", text)`` (and it exits).

The worker exits at ``stop`` (once it has evaluated what it was sent), at
EOF at once (the parent has gone, nobody reads what it would evaluate: it
outlived a SIGKILL of the twin by 2.1 s evaluating its backlog before) and
after an error.  A worker that dies is named with how it ended ("killed by
SIGKILL", "exit code 1"), and the run ends with that error
(tests/test_runs_under_faults.py).
"""
from __future__ import annotations

import os
import pickle
import queue
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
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
#: A worker that sends nothing for this long [s wall] while batches wait for its acknowledgement, or
#: takes no input for this long, fails the monitor naming it (stopped or hung).  Below the lock-step's
#: 3 s stall timeout, which would end the run too but name no one: the acknowledgements are what the
#: run waits for.  Before, a SIGSTOP of the worker hung `mgs run` for good: its stepping thread blocked
#: in the write of a batch to the full socket (nothing timed out, nothing was named).
WORKER_SILENCE_S = 2.0
#: ... but only a worker the kernel has stopped (SIGSTOP, a tracer) fails at WORKER_SILENCE_S; one
#: that is running or runnable fails only after this long [s wall] of silence (a hung evaluation).
#: On a loaded 2-core machine a working worker can be starved of the CPU for seconds (it runs
#: SCHED_BATCH, and its last batch is acknowledged only once evaluated): failing it at 2 s failed
#: healthy runs (seen in a test fixture at load 7).
WORKER_HUNG_S = 30.0
#: The first message (the monitor's state) may wait for the worker's start-up [s wall].
WORKER_START_S = 60.0

Item = Tuple[str, int, Any]
#: An item whose port starts with this is a call: ("call:push_shaft", stamp, args) calls
#: ``monitor.push_shaft(*args)`` (mgs_twin.live.rig_monitor: the rig's samples, already in SI).
CALL_PREFIX = "call:"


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
        self._acked = 0                       # the last batch acknowledged
        self._heard_at = time.monotonic()     # [s, monotonic] the worker's last message, or the wait's start
        self._inbox = bytearray()             # bytes read, not yet a whole message
        a, b = socket.socketpair()
        try:
            self._proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.diagnosis.monitor_worker",
                                           str(b.fileno())], pass_fds=[b.fileno()], stdin=subprocess.DEVNULL,
                                          env={**os.environ, **WORKER_ENV})
        finally:
            b.close()
        self._conn = Connection(a.detach())
        os.set_blocking(self._conn.fileno(), False)     # no read or write of ours waits unbounded
        self._send(("init", monitor, noise, int(round(max_lag_s * 1e9)), end_ns), WORKER_START_S)

    def _send(self, msg, timeout_s: float = WORKER_SILENCE_S) -> None:
        send_frame(self._conn, pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL), timeout_s,
                   patience=self._may_wait if timeout_s == WORKER_SILENCE_S else None)

    def submit(self, upto: Dict[str, int], items: Sequence[Item]) -> int:
        """Send one batch (messages in arrival order); returns its sequence number."""
        self._seq += 1
        if self._seq == self._acked + 1:
            self._heard_at = time.monotonic()   # the silence is counted from the oldest unacknowledged batch
        try:
            self._send(("batch", self._seq, dict(upto), list(items)))
        except TimeoutError as exc:
            self._fail(f"the monitor's worker process (pid {self._proc.pid}) has taken no input for "
                       f"{exc.args[0]:.3g} s: stopped or hung ({self._state()})")
        except OSError as exc:
            self.poll()          # what it sent before it went (windows evaluated) is not lost
            self._fail(f"the monitor's worker process {self._ended()} ({exc.strerror or exc})")
        return self._seq

    def _state_code(self) -> str:
        """The worker's process state letter (Linux /proc/PID/stat), "" when unknown."""
        try:
            with open(f"/proc/{self._proc.pid}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            return ""

    def _state(self) -> str:
        """The worker's process state (Linux /proc), for an error."""
        names = {"R": "running", "S": "sleeping", "D": "in uninterruptible sleep", "T": "stopped",
                 "t": "stopped by a tracer", "Z": "a zombie"}
        code = self._state_code()
        return f"process state: {names.get(code, code)}" if code else "process state unknown"

    def _may_wait(self, silent_s: float) -> bool:
        """After WORKER_SILENCE_S of silence: wait on while the worker is not stopped and has been
        silent for less than WORKER_HUNG_S (module constants)."""
        return self._state_code() not in ("T", "t") and silent_s < WORKER_HUNG_S

    def _ended(self) -> str:
        """How the worker process ended, for an error (waits up to 0.5 s for its exit status)."""
        proc = self._proc
        if proc is None:
            return "is gone"
        try:
            rc = proc.wait(timeout=0.5)
        except subprocess.TimeoutExpired:
            return f"(pid {proc.pid}) stopped answering"
        if rc < 0:
            try:
                how = f"was killed by {signal.Signals(-rc).name}"
            except ValueError:
                how = f"was killed by signal {-rc}"
        else:
            how = f"exited with code {rc}"
        return f"(pid {proc.pid}) {how}"

    def _messages(self) -> Tuple[List[Any], bool]:
        """The whole messages the worker has sent so far (never waits), and whether it is gone
        (end of file: what it sent before is among the messages)."""
        fd = self._conn.fileno()
        gone = False
        while True:
            try:
                chunk = os.read(fd, 1 << 20)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                gone = True
                break
            if not chunk:
                gone = True
                break
            self._inbox += chunk
        buf = self._inbox
        out: List[Any] = []
        while len(buf) >= 4:
            n, = _LENGTH.unpack_from(buf)
            head = 4
            if n == -1:                          # multiprocessing's header of a message >= 2 GiB
                if len(buf) < 12:
                    break
                n, = struct.unpack_from("!Q", buf, 4)
                head = 12
            if len(buf) < head + n:
                break
            data = bytes(buf[head:head + n])
            del buf[:head + n]
            out.append(pickle.loads(data))
        return out, gone

    def poll(self) -> None:
        """Take every message the worker has sent so far (never waits); a worker gone, or
        silent for ``WORKER_SILENCE_S`` while batches wait for its acknowledgement, fails."""
        if self._conn.closed:
            return
        msgs, gone = self._messages()
        for msg in msgs:
            self._heard_at = time.monotonic()
            kind = msg[0]
            if kind == "ready":
                self.ready.set()
            elif kind == "ack":
                self._acked = msg[1]
                self._on_ack(msg[1], msg[2])
            elif kind == "results":
                self._on_results(msg[1], msg[2])
            elif kind == "error":
                self._fail(f"the monitor failed: {msg[1]}")
                return
        if gone:
            if not self._closing:
                self._fail(f"the monitor's worker process {self._ended()}")
            return
        silent = time.monotonic() - self._heard_at
        if (self._seq > self._acked and not self._closing and silent > WORKER_SILENCE_S
                and not self._may_wait(silent)):
            self._fail(f"the monitor's worker process (pid {self._proc.pid}) has sent nothing for "
                       f"{silent:.3g} s with {self._seq - self._acked} batch(es) unacknowledged: "
                       f"stopped or hung ({self._state()})")

    def _fail(self, text: str) -> None:
        if not self._closing:
            self._closing = True
            self._on_error(text)

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the worker (it evaluates what it was sent first) and wait for it; what it sent
        before it exited is taken (``on_ack``, ``on_results``) before the pipe is closed."""
        if self._proc is None:
            return
        self._closing = True
        try:
            self._send(("stop",))
        except OSError:          # TimeoutError among them: then it is killed below
            pass
        try:
            self._proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self.poll()
        self._conn.close()
        self._proc = None


def send_frame(conn: Connection, data: bytes, timeout_s: Optional[float] = None,
               patience: Optional[Callable[[float], bool]] = None) -> None:
    """``conn.send_bytes(data)`` in one ``write`` (its 4-byte length and the data
    together): ``send_bytes`` writes them apart above 16 KiB, and every write is a
    point where a loaded machine takes the core from the stepping thread.

    On a non-blocking connection, a write the reader leaves no room for waits up to
    ``timeout_s`` [s wall] in all (None: for good), and on while ``patience(waited_s)`` says
    so, then raises ``TimeoutError(waited_s)``; the part already written stays written, so
    the stream is only ever cut between whole frames or ended."""
    if len(data) >= 0x7FFFFFFF:
        head = struct.pack("!iQ", -1, len(data))
    else:
        head = _LENGTH.pack(len(data))
    view = memoryview(head + data)
    fd = conn.fileno()
    start = time.monotonic()
    while view:
        try:
            view = view[os.write(fd, view):]
        except BlockingIOError:
            if timeout_s is None:
                select.select([], [fd], [], None)
                continue
            waited = time.monotonic() - start
            if waited >= timeout_s and not (patience is not None and patience(waited)):
                raise TimeoutError(waited) from None
            select.select([], [fd], [], min(0.5, timeout_s - waited) if waited < timeout_s else 0.5)


_LENGTH = struct.Struct("!i")


def evaluate_batch(monitor, noise, items: Sequence[Item]) -> List[Any]:
    """Feed one batch into ``monitor`` message by message (or call by call, ``CALL_PREFIX``)
    and poll after each (as the in-process node did); the windows it completes, in time order."""
    from mgs_twin.diagnosis.monitoring import feed
    from mgs_twin.wire.conversions import PORTS
    out: List[Any] = []
    for port, _stamp, data in items:
        if port.startswith(CALL_PREFIX):
            getattr(monitor, port[len(CALL_PREFIX):])(*data)
        else:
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
                # the parent is gone (killed: no stop): nobody reads what is left, end now, whatever
                # the evaluating thread is doing
                os._exit(0)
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
