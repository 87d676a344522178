"""Runs under faults: processes that never orphan, domains never shared, no tracebacks
on signals (issue 14, items 7, 8 and 10's SIGINT; "Must show").

Observed before the fixes: killing the parent of a ``--processes`` run left its
participants running for good (> 110 s), and they stalled the next run on that
domain at t = 0 unnamed; two runs on one domain recorded each other's messages
or failed with "input 'command' stamped 0 ns is older than the participant's
time"; SIGINT printed a KeyboardInterrupt traceback.

The fault matrix sends SIGKILL, SIGTERM and SIGSTOP to the coordinator and to
one participant each (every process of the run gets one; ``MGS_FAULT_MATRIX=full``
runs all 12 pairs) at a seeded random time after the first progress report, and asserts: no process of the run is left, the error is named
within 5 s (a stopped coordinator: its participants leave after the 5 s silence
and name why), and the bag opens, after ``mgs bag recover`` when the writer was
killed.  The figures are printed (``pytest -s``).

The one-process run (``mgs run``'s default) is signalled too: its monitor's worker
process (SIGKILL, SIGSTOP: the run ends naming it, the bag intact with every step up to
the signal) and the whole twin (SIGKILL: ``mgs bag recover`` restores every step to within
the recorder's flush bound of the signal).
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import List, Tuple

import pytest

from mgs_twin import cli
from mgs_twin.guard.domain_lock import DomainInUseError, domain_lock, holder
from mgs_twin.guard.parent import COORDINATOR_SILENCE_S

pytestmark = pytest.mark.ros

NAMED_S = 5.0
PARTICIPANTS = ("controller", "motor", "gearbox")


class Run:
    """``mgs run`` in a child process, its output lines time-stamped as they come."""

    def __init__(self, args: List[str], domain: int):
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen([sys.executable, "-m", "mgs_twin.cli", "run", *args, "--domain", str(domain)],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
        self.lines: List[Tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    @property
    def text(self) -> str:
        return "\n".join(line for _, line in self.lines)

    def wait_for(self, words: str, timeout: float, since: float = 0.0) -> float:
        """Monotonic time of the first line (after ``since``) holding ``words``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if t >= since and words in line:
                    return t
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.05)
        raise AssertionError(f"no line with {words!r} within {timeout:g} s; output:\n{self.text[-3000:]}")

    def participants(self) -> dict:
        """name -> pid of the run's participant processes (children of the coordinator)."""
        out = {}
        for d in Path("/proc").iterdir():
            if not d.name.isdigit():
                continue
            try:
                stat = (d / "stat").read_text()
                cmd = (d / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == self.proc.pid and b"mgs_twin.lockstep.participant_main" in cmd:
                out[cmd[-2].decode() if cmd[-1] == b"" else cmd[-1].decode()] = int(d.name)
        return out

    def finish(self, timeout: float = 30.0) -> int:
        """The exit code; a process still running after ``timeout`` is killed (code -9)."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return -9
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self._reader.join(timeout=5)
            if not self._reader.is_alive():
                self.proc.stdout.close()


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _wait_gone(pids, timeout: float) -> float:
    """Seconds until none of ``pids`` is alive; AssertionError naming the orphans."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if not any(_alive(p) for p in pids):
            return time.monotonic() - t0
        time.sleep(0.05)
    left = [p for p in pids if _alive(p)]
    for p in left:                     # do not leave them to the next test
        os.kill(p, signal.SIGKILL)
    raise AssertionError(f"orphan participant processes {left} still alive after {timeout:g} s")


def _bag_opens(bag: Path, capfd) -> str:
    """'intact' when ``mgs bag info`` opens it, 'recovered' when it does after ``mgs bag recover``."""
    if cli.main(["bag", "info", str(bag)]) == 0:
        capfd.readouterr()
        return "intact"
    assert cli.main(["bag", "recover", str(bag)]) == 0, capfd.readouterr().err
    assert cli.main(["bag", "info", str(bag)]) == 0, capfd.readouterr().err
    capfd.readouterr()
    return "recovered"


def _started_run(tmp_path, domain_id, *extra) -> Tuple[Run, dict]:
    run = Run(["--processes", "--duration", "20", "--bag", str(tmp_path / "bag"), *extra], domain_id)
    run.wait_for("  t = ", timeout=90)            # the first progress report: the run is stepping
    procs = run.participants()
    assert sorted(procs) == sorted(PARTICIPANTS), (procs, run.text)
    return run, procs


SIGNALS = (signal.SIGKILL, signal.SIGTERM, signal.SIGSTOP)


def _matrix():
    """Each signal to the coordinator, and to one participant each (a seeded draw), so that
    every process of the run gets a signal in 6 runs; ``MGS_FAULT_MATRIX=full``: all 12."""
    if os.environ.get("MGS_FAULT_MATRIX") == "full":
        return [(t, s) for s in SIGNALS for t in ("coordinator", *PARTICIPANTS)]
    drawn = random.Random(14).sample(PARTICIPANTS, 3)
    return [*(("coordinator", s) for s in SIGNALS), *zip(drawn, SIGNALS)]


@pytest.mark.slow
@pytest.mark.parametrize("target, sig", _matrix(), ids=lambda v: v.name if isinstance(v, signal.Signals) else v)
def test_fault_matrix_no_orphans_named_error_recoverable_bag(target, sig, tmp_path, domain_id, capfd):
    """SIGKILL of the coordinator is issue 14's item 7: before, its participants ran on
    for good (> 110 s) and the spec file stayed in /tmp; the next run on the domain stalled."""
    import tempfile
    tmp_before = set(Path(tempfile.gettempdir()).glob("tmp*.json"))
    rng = random.Random(f"{target}-{sig.name}")      # seeded: the same times on every run
    run, procs = _started_run(tmp_path, domain_id)
    time.sleep(rng.uniform(0.0, 1.5))
    pid = run.proc.pid if target == "coordinator" else procs[target]
    t_sig = time.monotonic()
    os.kill(pid, sig)
    try:
        if target != "coordinator":
            # the coordinator names the participant, and ends the run with exit code 1
            t = run.wait_for(f"'{target}'", timeout=NAMED_S + 5, since=t_sig)
            named_s = t - t_sig
            assert named_s < NAMED_S, run.text
            assert run.finish(timeout=15) == 1, run.text
            gone_s = _wait_gone(procs.values(), 5.0)
        elif sig == signal.SIGSTOP:
            # its participants hear no grant for 5 s and leave, naming why; continued, it names them
            gone_s = _wait_gone(procs.values(), COORDINATOR_SILENCE_S + 5)
            assert "no grant from the coordinator" in run.text, run.text
            named_s = run.wait_for("no grant from the coordinator", 1, since=t_sig) - t_sig
            t_cont = time.monotonic()
            os.kill(pid, signal.SIGCONT)
            run.wait_for("is gone: its process exited with code 3", timeout=NAMED_S, since=t_cont)
            assert run.finish(timeout=15) == 1, run.text
        elif sig == signal.SIGTERM:
            assert run.finish(timeout=15) == 143, run.text
            named_s = run.wait_for("terminated (SIGTERM)", 1, since=t_sig) - t_sig
            assert "Traceback" not in run.text, run.text
            gone_s = _wait_gone(procs.values(), 5.0)
        else:                                          # SIGKILL: the participants leave by themselves
            gone_s = _wait_gone(procs.values(), NAMED_S)
            named_s = run.wait_for("leaving", 2, since=t_sig) - t_sig
            assert run.finish(timeout=5) == -9
            assert set(Path(tempfile.gettempdir()).glob("tmp*.json")) - tmp_before == set()
            # the next run on the domain is not stalled by anything left behind
            assert cli.main(["run", "--processes", "--duration", "0.05", "--no-bag",
                             "--domain", str(domain_id)]) == 0
        assert "Traceback" not in run.text and "Error occurred at" not in run.text, run.text
        how = _bag_opens(tmp_path / "bag", capfd)
    finally:
        if run.proc.poll() is None:
            os.kill(run.proc.pid, signal.SIGCONT)
        run.finish(timeout=15)
        for p in procs.values():
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    print(f"{sig.name} to {target}: named in {named_s:.2f} s, every participant gone {gone_s:.2f} s "
          f"after, bag {how}")


def test_a_second_run_on_a_domain_is_refused_naming_the_holder(tmp_path, domain_id, capfd):
    """Two concurrent `--processes` runs on one domain: the second is refused before any
    node starts, "ROS domain N is in use by run 'default' (pid ...)"; the first completes."""
    first = Run(["--processes", "--duration", "3", "--no-bag"], domain_id)
    try:
        deadline = time.monotonic() + 60
        while f"pid {first.proc.pid}" not in holder(domain_id) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert f"pid {first.proc.pid}" in holder(domain_id)
        rc = cli.main(["run", "--processes", "--duration", "0.05", "--no-bag", "--domain", str(domain_id)])
        err = capfd.readouterr().err
        assert rc == 2, err
        assert f"ROS domain {domain_id} is in use by run 'default'" in err and f"pid {first.proc.pid}" in err
        assert first.finish(timeout=120) == 0, first.text
    finally:
        first.finish(timeout=5)
    assert holder(domain_id) == ""            # released when its process ended


def test_domain_lock_is_exclusive_and_released(domain_id):
    with domain_lock(domain_id, "run 'a' (pid 1)"):
        assert holder(domain_id) == "run 'a' (pid 1)"
        with pytest.raises(DomainInUseError, match=rf"ROS domain {domain_id} is in use by run 'a' \(pid 1\)"):
            with domain_lock(domain_id, "run 'b'"):
                pass
    assert holder(domain_id) == ""
    with domain_lock(domain_id, "run 'b'"):
        assert holder(domain_id) == "run 'b'"


@pytest.mark.slow
@pytest.mark.parametrize("sig, code, words", [(signal.SIGINT, 130, "interrupted (Ctrl-C)"),
                                              (signal.SIGTERM, 143, "terminated (SIGTERM)")])
def test_interrupted_run_ends_without_a_traceback_and_keeps_its_bag(sig, code, words, tmp_path, domain_id, capfd):
    run = Run(["--duration", "20", "--bag", str(tmp_path / "bag")], domain_id)
    try:
        run.wait_for("  t = ", timeout=90)
        os.kill(run.proc.pid, sig)
        assert run.finish(timeout=20) == code, run.text
    finally:
        run.finish(timeout=5)
    assert words in run.text and "Traceback" not in run.text and "KeyboardInterrupt" not in run.text, run.text
    assert "[FATAL]" not in run.text and "Error occurred at" not in run.text, run.text   # not raised in a callback
    assert "keeps what was recorded" in run.text
    assert _bag_opens(tmp_path / "bag", capfd) == "intact"


# -- the one-process run (`mgs run`'s default): its monitor's worker, and the whole twin ---------------

#: the recorder's promise (mgs_twin.recording.recorder, "Bounded loss"): every message accepted more than
#: 0.75 s of wall time ago is on disk; the margin is for a loaded 2-core machine (the flush timer's
#: thread is the twin's, which may wait that long for a core)
FLUSHED_WITHIN_S = 0.75
FLUSH_MARGIN_S = 0.5
PER_STEP_TOPICS = ("/mgs/controller/command", "/mgs/motor/state", "/mgs/gearbox/state", "/mgs/gearbox/vibration")


class ClockWatch:
    """The twin's /clock (the coordinator's: the least progress of all its participants, the
    recorder's among them, so every per-step message up to it had reached the recorder), seen from
    this process in its own ROS context, with the wall time each arrived."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("clock_watch", context=self.ctx)
        self.seen: List[Tuple[float, int]] = []
        self.node.create_subscription(
            Clock, "/clock", lambda m: self.seen.append((time.monotonic(), m.clock.sec * 10**9 + m.clock.nanosec)),
            100)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def last(self) -> int:
        """The latest simulated time seen [ns] (-1: none)."""
        return self.seen[-1][1] if self.seen else -1

    def rate(self, over_s: float = 2.0) -> float:
        """Simulated seconds per wall second over the last ``over_s`` of wall time."""
        w1, t1 = self.seen[-1]
        w0, t0 = next((w, t) for w, t in self.seen if w >= w1 - over_s)
        return (t1 - t0) * 1e-9 / (w1 - w0) if w1 > w0 else 0.0

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.ex.shutdown()
        self.node.destroy_node()
        import rclpy
        rclpy.shutdown(context=self.ctx)


def _children(pid: int, module: str) -> List[int]:
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if ppid == pid and module.encode() in cmd:
            out.append(int(d.name))
    return out


def _per_step_stamps(bag: Path) -> dict:
    """topic -> its messages' stamps [ns] in the bag (log time = the simulated stamp)."""
    from mgs_twin.bag import read_messages
    out = {t: [] for t in PER_STEP_TOPICS}
    for m in read_messages(bag, topics=list(PER_STEP_TOPICS)):
        out[m.topic].append(m.log_time_ns)
    return out


def _contiguous_from_zero(stamps: dict, step_ns: int = 1_000_000) -> int:
    """Each per-step topic holds every step from t = 0 to its last, none twice; the least last [ns]."""
    for topic, ts in stamps.items():
        assert ts and ts == list(range(0, ts[-1] + 1, step_ns)), \
            f"{topic}: {len(ts)} messages, not every step from 0 to {ts[-1] if ts else None}"
    return min(ts[-1] for ts in stamps.values())


def _started_one_process_run(tmp_path, domain_id) -> Tuple[Run, int, "ClockWatch"]:
    watch = ClockWatch(domain_id)
    run = Run(["--duration", "20", "--bag", str(tmp_path / "bag")], domain_id)
    run.wait_for("  t = ", timeout=90)
    workers = _children(run.proc.pid, "mgs_twin.diagnosis.monitor_worker")
    assert len(workers) == 1, (workers, run.text)
    deadline = time.monotonic() + 10
    while len(watch.seen) < 5 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(watch.seen) >= 5, "no /clock from the twin"
    return run, workers[0], watch


@pytest.mark.slow
@pytest.mark.parametrize("sig, words", [
    (signal.SIGKILL, "the monitor's worker process (pid {pid}) was killed by SIGKILL"),
    (signal.SIGSTOP, "the monitor's worker process (pid {pid}) has "),     # ... for 2 s ...: stopped or hung
], ids=lambda v: v.name if isinstance(v, signal.Signals) else "")
def test_the_monitors_worker_killed_or_stopped_ends_the_run_naming_it_and_the_bag_keeps_every_message(
        sig, words, tmp_path, domain_id, capfd):
    """`mgs run` runs the monitor in a child process (diagnosis/monitor_worker.py).  Killed or
    stopped mid-run, the run ends with exit code 1 within 5 s naming the monitor's worker and
    how it ended ("killed by SIGKILL"; "stopped or hung (process state: stopped)"); no process is
    left; the bag is closed (intact, no recover) and holds every step of every per-step topic from
    t = 0 up to at least the last /clock seen before the signal.  Before, a SIGSTOP hung the run for
    good (> 100 s, nothing printed: its stepping thread blocked writing to the worker's full socket)."""
    run, worker, watch = _started_one_process_run(tmp_path, domain_id)
    try:
        time.sleep(random.Random(f"worker-{sig.name}").uniform(0.0, 1.5))
        m_kill = watch.last()
        t_sig = time.monotonic()
        os.kill(worker, sig)
        t = run.wait_for("participant 'monitor' failed", timeout=NAMED_S + 5, since=t_sig)
        named_s = t - t_sig
        assert run.finish(timeout=20) == 1, run.text
        gone_s = _wait_gone([worker], 5.0)
    finally:
        watch.close()
        if _alive(worker):
            os.kill(worker, signal.SIGKILL)
        run.finish(timeout=5)
    assert named_s < NAMED_S, run.text
    assert words.format(pid=worker) in run.text, run.text
    if sig == signal.SIGSTOP:
        assert "stopped or hung (process state: stopped)" in run.text, run.text
    assert "Traceback" not in run.text and "[FATAL]" not in run.text, run.text
    assert _bag_opens(tmp_path / "bag", capfd) == "intact"
    kept = _contiguous_from_zero(_per_step_stamps(tmp_path / "bag"))
    assert kept >= m_kill, (kept, m_kill)
    print(f"{sig.name} to the monitor's worker at t >= {m_kill * 1e-9:.3f} s: named in {named_s:.2f} s, "
          f"the worker gone {gone_s:.2f} s after, the bag intact with every step up to {kept * 1e-9:.3f} s")


@pytest.mark.slow
def test_sigkill_of_the_twin_leaves_a_bag_recover_restores_to_within_the_flush_bound(tmp_path, domain_id, capfd):
    """SIGKILL of the whole one-process twin: its monitor's worker leaves within 1 s (EOF on its
    pipe), the domain is free, and ``mgs bag recover`` restores every step of every per-step topic
    from t = 0 to within the recorder's flush bound of the last /clock seen before the kill:
    (0.75 s + 0.5 s margin) of wall time at the run's measured rate, + 50 ms of /clock spacing."""
    run, worker, watch = _started_one_process_run(tmp_path, domain_id)
    try:
        time.sleep(random.Random("twin-SIGKILL").uniform(0.0, 1.5))
        m_kill, rate = watch.last(), watch.rate()
        os.kill(run.proc.pid, signal.SIGKILL)
        t_sig = time.monotonic()
        assert run.finish(timeout=5) == -9
        worker_s = _wait_gone([worker], 5.0)
    finally:
        watch.close()
        run.finish(timeout=5)
    assert worker_s < 1.0, f"the monitor's worker outlived the twin by {worker_s:.2f} s"
    assert holder(domain_id) == ""
    assert _bag_opens(tmp_path / "bag", capfd) == "recovered"
    kept = _contiguous_from_zero(_per_step_stamps(tmp_path / "bag"))
    lost_s = (m_kill - kept) * 1e-9
    bound_s = rate * (FLUSHED_WITHIN_S + FLUSH_MARGIN_S) + 0.05
    print(f"SIGKILL to the twin at t >= {m_kill * 1e-9:.3f} s ({rate:.2f} x real time): the worker gone in "
          f"{worker_s:.2f} s, recover keeps every step up to {kept * 1e-9:.3f} s: {max(lost_s, 0.0):.3f} s "
          f"simulated lost (bound {bound_s:.3f} s)")
    assert lost_s <= bound_s, (lost_s, bound_s)
    assert time.monotonic() - t_sig < 60
