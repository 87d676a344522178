"""The monitor in its own process, fed in batches (issue 18 item 3; mgs_twin.diagnosis.monitor_worker).

The batched monitor's WindowResults equal the per-message ones exactly: a 2 s
batch twin at 1500 rpm, 5 N*m with a 50 % crack (start-up transients, then
gear-mesh alarms) is fed once message by message in this process, as the
in-process monitor node did, and once as CDR bytes in batches of 16 steps to
the worker process; every result pickles to the same bytes (every indicator,
unit, verdict, reason, counter, bit for bit).  Over ROS, ``run_twin`` with
the worker gives the same windows as with the in-process monitor.
"""
from __future__ import annotations

import pickle
import time

import pytest

from mgs_twin.diagnosis.baselines import monitored_batch_run, operating_scenario
from mgs_twin.diagnosis.monitor_worker import MonitorWorker
from mgs_twin.diagnosis.monitoring import DEFAULT_NOISE, MONITOR_PORTS, default_monitor
from mgs_twin.wire.conversions import PORTS

pytestmark = pytest.mark.slow


class _Collector:
    def __init__(self):
        self.acks = []
        self.batches = []
        self.errors = []

        self.events = []

    def on_ack(self, seq, upto):
        self.acks.append((seq, upto))
        self.events.append(("ack", seq))

    def on_results(self, seq, results):
        self.batches.append((seq, results))
        self.events.append(("results", seq))

    def on_error(self, text):
        self.errors.append(text)


def _wait(worker, condition, timeout_s):
    """Poll the worker until ``condition()`` holds; False after ``timeout_s``."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        worker.poll()
        if condition():
            return True
        time.sleep(0.005)
    return False


def _batches(messages, step_ns, steps):
    """(upto, items) per ``steps`` exchange steps, as MonitorNode cuts them."""
    out, items, fed = [], [], {p: -1 for p in MONITOR_PORTS}
    ship_at = 0
    for port, stamp, value in messages:
        items.append((port, stamp, PORTS[port].encode(value, stamp)))
        fed[port] = stamp
        m = min(fed.values())
        if m >= ship_at:
            out.append((dict(fed), items))
            items = []
            ship_at = (m // (steps * step_ns) + 1) * steps * step_ns
    if items:
        out.append((dict(fed), items))
    return out


def test_batched_monitor_in_its_process_equals_the_per_message_monitor_exactly():
    sc = operating_scenario(1500, 5.0, 0.5, 2.0, 0)
    noise = DEFAULT_NOISE
    messages = []
    per_message = monitored_batch_run(sc, default_monitor(), noise=noise,
                                      tap=lambda p, s, v: messages.append((p, s, v)) if p in MONITOR_PORTS
                                      else None)
    assert len(per_message) >= 8
    levels = [r.diagnosis.levels["gear mesh"] for r in per_message]
    assert levels[0] == "UNKNOWN" and levels[-1] in ("WARN", "ERROR")   # transients, then the crack

    got = _Collector()
    batches = _batches(messages, sc.step_ns, 16)
    lag_ns = 100_000_000
    end_ns = max(min(upto.values()) for upto, _ in batches)
    worker = MonitorWorker(default_monitor(), noise, got.on_ack, got.on_results, got.on_error,
                           max_lag_s=lag_ns * 1e-9, end_ns=end_ns)
    try:
        assert _wait(worker, worker.ready.is_set, 60), "the worker did not start within 60 s"
        for upto, items in batches:
            worker.submit(upto, items)
        assert _wait(worker, lambda: len(got.acks) == len(batches) or got.errors, 120), \
            f"{len(got.batches)} of {len(batches)} batches evaluated in 120 s"
    finally:
        worker.close()
    assert got.errors == []
    assert [seq for seq, _ in got.batches] == list(range(1, len(batches) + 1))
    assert got.acks == [(i + 1, upto) for i, (upto, _) in enumerate(batches)]
    # behind the lock-step: a batch is acknowledged while the evaluation lags by <= 0.1 s,
    # and the last one (the run's end) only once evaluated
    m = [min(upto.values()) for upto, _ in batches]
    evaluated = 0
    for kind, seq in got.events:
        if kind == "results":
            evaluated = seq
        else:
            assert evaluated >= seq or m[seq - 1] - (m[evaluated - 1] if evaluated else -1) <= lag_ns
            if m[seq - 1] >= end_ns:
                assert evaluated >= seq
    assert got.acks[-1][0] == len(batches)
    batched = [r for _, results in got.batches for r in results]
    assert len(batched) == len(per_message)
    for i, (a, b) in enumerate(zip(per_message, batched)):
        assert pickle.dumps(a) == pickle.dumps(b), f"window {i} ({a.t_end_ns * 1e-9:.4f} s) differs"


def test_a_bad_message_fails_the_worker_naming_the_error():
    got = _Collector()
    worker = MonitorWorker(default_monitor(), DEFAULT_NOISE, got.on_ack, got.on_results, got.on_error)
    try:
        assert _wait(worker, worker.ready.is_set, 60)
        worker.submit({"drive": 0}, [("drive", 0, b"\x00\x01\x00\x00" + b"\x00" * 6)])
        assert _wait(worker, lambda: got.errors, 60)
    finally:
        worker.close()
    assert len(got.errors) == 1 and got.errors[0].startswith("the monitor failed: "), got.errors
    assert got.batches == []


@pytest.mark.ros
def test_run_twin_with_the_worker_gives_the_windows_of_the_in_process_monitor(domain_id, tmp_path, monkeypatch):
    from mgs_twin.api import run_twin
    from mgs_twin.diagnosis import monitor_node
    from mgs_twin.scenario import load_scenario

    made = []

    class Recorded(monitor_node.MonitorNode):
        def __init__(self, *a, worker=False, **kw):
            super().__init__(*a, worker=use_worker, **kw)
            made.append(self._worker is not None)

    monkeypatch.setattr(monitor_node, "MonitorNode", Recorded)
    sc = load_scenario("cracked").with_overrides(duration_s=1.0)
    runs = {}
    for use_worker in (False, True):
        rep = run_twin(sc, record=False, domain_id=domain_id, log=lambda s: None, timeout_s=120)
        assert rep.ok, rep.message
        runs[use_worker] = rep.windows
    assert made == [False, True]
    assert len(runs[True]) == len(runs[False]) >= 3
    for a, b in zip(runs[False], runs[True]):
        # the stream counters count what was pushed before the poll that evaluated the window
        # (mgs_monitor.monitor, "Counters"): the worker polls after a batch, one frame ahead
        # in a CI run; everything else in a window is bit for bit the same
        assert pickle.dumps(_without_stream_counters(a)) == pickle.dumps(_without_stream_counters(b))


def _without_stream_counters(w):
    import dataclasses

    def drop(counters):
        return {k: v for k, v in counters.items() if not k.startswith(("vib_", "cur_", "shaft_"))}
    return dataclasses.replace(w, counters=drop(w.counters),
                               diagnosis=dataclasses.replace(w.diagnosis, counters=drop(w.diagnosis.counters)))
