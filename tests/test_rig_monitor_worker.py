"""The rig's condition monitor in its own process (mgs_twin.live.rig_monitor, issue 18 item 4).

The calls a monitor gets are those of a 2.5 s batch twin at 1000 rpm, 5 N*m with a 50 %
crack (start-up transients, then gear-mesh alarms), taken from ``feed`` as the rig bridge
would make them (push_shaft, push_operating_point, push_vibration, push_current, a poll
after each).  Fed to an in-process ConditionMonitor and, in the same order with a poll
every 10 calls (about the bridge's rhythm), to a RigMonitorWorker: every window result
pickles to the same bytes (every indicator, verdict, reason and counter, bit for bit).
With the live twin's reference (``follow_twin``) the worker scores against the twin
windows handed over so far, as LiveTwinReference in process does.  A worker that is
killed is named by the next poll.
"""
from __future__ import annotations

import os
import pickle
import signal
import time

import pytest

from mgs_twin.diagnosis.baselines import monitored_batch_run, operating_scenario
from mgs_twin.diagnosis.live_reference import LiveTwinReference
from mgs_twin.diagnosis.monitoring import default_monitor
from mgs_twin.live.rig_monitor import RigMonitorError, RigMonitorWorker

pytestmark = pytest.mark.slow


class _Taps:
    """A monitor stand-in that records the push calls ``feed`` makes and forwards them."""

    def __init__(self, monitor):
        self.monitor, self.p, self.calls = monitor, monitor.p, []

    def __getattr__(self, name):
        if not name.startswith("push_"):
            raise AttributeError(name)
        fn = getattr(self.monitor, name)

        def call(*args):
            self.calls.append((name, args))
            fn(*args)
        return call

    def poll(self):
        return self.monitor.poll()


@pytest.fixture(scope="module")
def cracked_calls():
    taps = _Taps(default_monitor())
    direct = monitored_batch_run(operating_scenario(1000.0, 5.0, 0.5, 2.5, seed=3), taps)
    assert len(direct) >= 5 and any(r.diagnosis.levels.get("gear mesh") == "ERROR" for r in direct)
    return taps.calls, direct


def _through_worker(calls, twin_windows=None, poll_every=10):
    w = RigMonitorWorker(default_monitor())
    out = []
    try:
        if twin_windows is not None:
            w.follow_twin(lambda: twin_windows)
        for k, (name, args) in enumerate(calls):
            getattr(w, name)(*args)
            if k % poll_every == 0:
                out.extend(w.poll())
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end:
            out.extend(w.poll())
            if len(out) >= _through_worker.expect:
                break
            time.sleep(0.01)
    finally:
        w.close()
    return out


def test_the_rig_monitor_in_its_worker_gives_the_in_process_windows_bit_for_bit(cracked_calls):
    calls, direct = cracked_calls
    _through_worker.expect = len(direct)
    remote = _through_worker(calls)
    assert len(remote) == len(direct)
    for a, b in zip(direct, remote):
        assert pickle.dumps(a) == pickle.dumps(b), (a.t_start_ns, a.diagnosis.levels, b.diagnosis.levels)


def test_the_worker_scores_against_the_live_twins_windows_as_in_process(cracked_calls):
    calls, direct = cracked_calls
    twin = list(direct)            # stands in for the live twin's windows (the same run's)
    mon = default_monitor()
    mon.table = LiveTwinReference(mon.table, lambda: twin, min_windows=2)
    want = []
    for name, args in calls:
        getattr(mon, name)(*args)
        want.extend(mon.poll())
    assert any("live twin's healthy prediction" in r.diagnosis.reference for r in want)
    w = RigMonitorWorker(default_monitor())
    got = []
    try:
        w.follow_twin(lambda: twin, min_windows=2)
        for k, (name, args) in enumerate(calls):
            getattr(w, name)(*args)
            if k % 10 == 0:
                got.extend(w.poll())
        t_end = time.monotonic() + 60
        while len(got) < len(want) and time.monotonic() < t_end:
            got.extend(w.poll())
            time.sleep(0.01)
    finally:
        w.close()
    assert [pickle.dumps(r) for r in got] == [pickle.dumps(r) for r in want]


def test_a_killed_rig_monitor_worker_is_named_by_the_next_poll():
    w = RigMonitorWorker(default_monitor())
    try:
        pid = w._worker._proc.pid
        os.kill(pid, signal.SIGKILL)
        t_end = time.monotonic() + 10
        with pytest.raises(RigMonitorError, match=rf"rig monitor's worker process \(pid {pid}\) was killed by SIGKILL"):
            while time.monotonic() < t_end:
                w.poll()
                time.sleep(0.01)
    finally:
        w.close()
