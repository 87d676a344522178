"""The lock-step protocol over ROS 2 (issue 2): determinism across layouts,
equality with the batch runner, failure detection, pacing.

Runs the trivial participants (mgs_twin.lockstep.trivial) so the protocol is tested
without the physics; the same tests run on the full twin in
test_twin_equivalence.py.
"""
from __future__ import annotations

import signal
import subprocess
import time

import pytest
import rclpy

from mgs_twin.wire.conversions import PORTS
from mgs_twin.lockstep.participants import build_models
from mgs_twin.lockstep.probe import PortProbe
from mgs_twin.lockstep.runtime import Twin, TwinSpec, run_in_process, run_multiprocess
from mgs_twin.scenario import load_scenario
from mgs_twin.lockstep.schedule import run_batch

pytestmark = pytest.mark.ros

PORT_NAMES = ("command", "drive", "drivetrain", "vibration")


def _spec(duration_s=0.3, probe=True, **kw):
    scenario = load_scenario("default").with_overrides(duration_s=duration_s)
    listeners = {"probe": PORT_NAMES} if probe else {}
    return TwinSpec(scenario=scenario, physics="trivial", listeners=listeners, **kw)


def _probe_factory(store):
    def make(ctx):
        probe = PortProbe(PORT_NAMES, context=ctx)
        store.append(probe)
        return [probe]
    return make


def _run(spec, domain_id, multiprocess=False, **kw):
    probes = []
    run = run_multiprocess if multiprocess else run_in_process
    result = run(spec, domain_id=domain_id, extra_nodes=_probe_factory(probes), timeout_s=120, **kw)
    return result, {p: sorted(probes[0].received[p]) for p in PORT_NAMES}


def test_one_process_equals_multiprocess_and_batch(domain_id):
    spec = _spec()
    r1, msgs1 = _run(spec, domain_id)
    r2, msgs2 = _run(spec, domain_id, multiprocess=True)
    assert r1.ok and r2.ok, (r1.message, r2.message)
    n = spec.scenario.n_steps
    for p in PORT_NAMES:
        assert len(msgs1[p]) == n + 1, p          # initial outputs + one per step
        assert msgs1[p] == msgs2[p], f"{p}: one-process and multi-process runs differ"
    # The batch runner, encoded with the same encoder: identical bytes, so the
    # values agree exactly (tighter than the 1e-12 the issue asks).
    batch = run_batch(build_models(spec.participants, spec.scenario, "trivial"), spec.scenario)
    for p in PORT_NAMES:
        expected = [(stamp, PORTS[p].encode(v, stamp)) for stamp, v in batch.outputs[p]]
        assert msgs1[p] == sorted(expected), f"{p}: ROS run differs from the batch run"


def test_killed_participant_is_named_within_5_s(domain_id):
    spec = _spec(duration_s=30.0, probe=False)
    killed = {}

    def on_spawn(procs):
        killed["procs"] = procs

    def on_progress(t_ns):
        if t_ns >= 200_000_000 and "at" not in killed:
            killed["procs"]["motor"].send_signal(signal.SIGKILL)
            killed["at"] = time.monotonic()

    result = run_multiprocess(spec, domain_id=domain_id, on_spawn=on_spawn, on_progress=on_progress,
                              timeout_s=120)
    detected = time.monotonic()
    assert not result.ok
    assert "'motor'" in result.message, result.message
    assert detected - killed["at"] < 5.0, f"took {detected - killed['at']:.1f} s to report"


def test_hung_participant_is_named(domain_id):
    """A participant process that stops (SIGSTOP: a step that hangs) is named after the stall timeout."""
    spec = _spec(duration_s=30.0, probe=False)
    state = {}

    def on_progress(t_ns):
        if t_ns >= 100_000_000 and "at" not in state:
            state["procs"]["gearbox"].send_signal(signal.SIGSTOP)
            state["at"] = time.monotonic()

    try:
        result = run_multiprocess(spec, domain_id=domain_id, on_spawn=lambda p: state.update(procs=p),
                                  on_progress=on_progress, stall_timeout_s=2.0, timeout_s=120)
    finally:
        if "procs" in state:
            state["procs"]["gearbox"].send_signal(signal.SIGCONT)
    assert not result.ok
    # the cause is named: the stopped process; a participant that went silent because it waits
    # on the stopped one's data (a fresh-clone CI run saw the motor silent too) is named apart
    cause = result.message.split("; silent behind it")[0]
    assert "'gearbox'" in cause and "stopped responding" in cause, result.message
    assert "its process is stopped" in cause and "'motor'" not in cause, result.message
    assert time.monotonic() - state["at"] < 6.0


def test_model_error_is_reported_with_name_and_time(domain_id):
    spec = _spec(duration_s=1.0)
    with Twin(spec, domain_id=domain_id, extra_nodes=_probe_factory([])) as twin:
        motor = next(n for n in twin.participants if n.core.name == "motor")
        real_step = motor.core.model.step

        def failing_step(state, inputs, t_ns, dt_ns):
            if t_ns >= 50_000_000:
                raise FloatingPointError(f"i_q is NaN at t = {t_ns * 1e-9:.6f} s")
            return real_step(state, inputs, t_ns, dt_ns)

        motor.core.model.step = failing_step
        result = twin.run(timeout_s=60)
    assert not result.ok
    assert "'motor'" in result.message and "i_q is NaN" in result.message, result.message
    assert result.end_ns <= 50_000_000


def test_single_steps_on_request(domain_id):
    spec = _spec(duration_s=1.0)
    with Twin(spec, domain_id=domain_id, pacing="paused", extra_nodes=_probe_factory([])) as twin:
        coord = twin.coordinator
        deadline = time.monotonic() + 30
        while not coord.started and time.monotonic() < deadline:
            twin.executor.spin_once(timeout_sec=0.05)
        assert coord.started
        coord.step(5)
        deadline = time.monotonic() + 10
        while coord.min_progress_ns < 5 * spec.scenario.step_ns and time.monotonic() < deadline:
            twin.executor.spin_once(timeout_sec=0.05)
        for _ in range(20):                      # nothing runs past the horizon
            twin.executor.spin_once(timeout_sec=0.01)
        assert coord.min_progress_ns == 5 * spec.scenario.step_ns
        assert all(n.core.t_ns == 5 * spec.scenario.step_ns for n in twin.participants)


def test_events_apply_at_the_same_step_everywhere(domain_id):
    """A speed change granted at run time takes effect at the horizon it was
    granted at, identically in a ROS run and in a batch run given that event."""
    spec = _spec(duration_s=0.4)
    probes = []
    with Twin(spec, domain_id=domain_id, pacing="paused", extra_nodes=_probe_factory(probes)) as twin:
        coord = twin.coordinator
        while not coord.started:
            twin.executor.spin_once(timeout_sec=0.05)
        coord.step(100)
        event = coord.schedule_event("speed_ref", 50.0)
        coord.step(300)
        result = twin.run(timeout_s=60)
    assert result.ok, result.message
    assert event.effective_ns == 100 * spec.scenario.step_ns
    batch = run_batch(build_models(spec.participants, spec.scenario, "trivial"), spec.scenario,
                      events=[event])
    got = sorted(probes[0].received["command"])
    expected = sorted((s, PORTS["command"].encode(v, s)) for s, v in batch.outputs["command"])
    assert got == expected


def test_realtime_pacing_follows_the_wall_clock(domain_id):
    spec = _spec(duration_s=0.5)
    result, _ = _run(spec, domain_id, pacing="realtime", rate=1.0)
    assert result.ok
    # paced to the wall clock: 0.5 s simulated takes 0.5 s (+ one 10 ms tick, + slack on a busy machine)
    assert 0.45 < result.wall_s < 1.5, result.wall_s


def test_step_service_grants_steps(domain_id):
    """The lockstep/step service (mgs_interfaces/Step) advances a paused twin."""
    from mgs_interfaces.srv import Step
    spec = _spec(duration_s=1.0)
    with Twin(spec, domain_id=domain_id, pacing="paused", extra_nodes=_probe_factory([])) as twin:
        client_node = rclpy.create_node("step_client", namespace="mgs", context=twin.context)
        twin.executor.add_node(client_node)
        client = client_node.create_client(Step, "lockstep/step")
        coord = twin.coordinator
        deadline = time.monotonic() + 30
        while not (coord.started and client.service_is_ready()) and time.monotonic() < deadline:
            twin.executor.spin_once(timeout_sec=0.05)
        future = client.call_async(Step.Request(steps=7))
        while not future.done() and time.monotonic() < deadline:
            twin.executor.spin_once(timeout_sec=0.05)
        assert future.result().horizon_ns == 7 * spec.scenario.step_ns
        while coord.min_progress_ns < 7 * spec.scenario.step_ns and time.monotonic() < deadline:
            twin.executor.spin_once(timeout_sec=0.05)
        assert coord.min_progress_ns == 7 * spec.scenario.step_ns
        client_node.destroy_node()


def test_participant_dying_at_start_up_is_named_at_once(domain_id, monkeypatch):
    """A participant process that exits before the first step (here: a bad spec
    makes it fail while building its model) ends the run at once, naming it,
    instead of waiting out the start-up timeout."""
    import subprocess as sp
    real_popen = sp.Popen

    def popen(args, **kw):
        if args[-1] == "gearbox":      # the gearbox's process dies on start
            args = [args[0], "-c", "import sys; sys.exit(3)"]
        return real_popen(args, **kw)

    monkeypatch.setattr("mgs_twin.lockstep.runtime.subprocess.Popen", popen)
    t0 = time.monotonic()
    result = run_multiprocess(_spec(duration_s=1.0, probe=False), domain_id=domain_id, timeout_s=60)
    assert not result.ok
    assert "'gearbox'" in result.message and "exited with code 3" in result.message, result.message
    assert time.monotonic() - t0 < 15.0


def test_a_stopped_process_is_told_from_a_waiting_one():
    from mgs_twin.lockstep.runtime import process_stopped
    p = subprocess.Popen(["sleep", "30"])
    try:
        assert process_stopped(p.pid) is None                # sleeping: waiting, not stopped
        p.send_signal(signal.SIGSTOP)
        deadline = time.monotonic() + 5
        while process_stopped(p.pid) is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert process_stopped(p.pid) == "its process is stopped (SIGSTOP?)"
        p.send_signal(signal.SIGCONT)
        deadline = time.monotonic() + 5
        while process_stopped(p.pid) is not None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert process_stopped(p.pid) is None
    finally:
        p.kill()
        p.wait()
    assert process_stopped(p.pid) is None                    # gone


def test_a_grant_the_executor_never_delivers_is_taken_from_the_reader(domain_id, monkeypatch):
    # A fresh-clone CI run stalled at t = 0: one participant reported "waits for horizon" for 3 s
    # while the coordinator had granted (and re-granted every 0.5 s) to the others of the process.
    # Here the motor's grant subscription is hidden from the executor when the node is added, so
    # no notification of it ever reaches the executor: the node's DeliveryWatch takes the grants
    # waiting in its reader (protocol.watch).
    from mgs_twin.lockstep import runtime

    events_executor = runtime.EventsExecutor

    class HidingExecutor:
        def __init__(self, *, context):
            self._ex = events_executor(context=context)

        def add_node(self, node):
            if node.get_name() != "motor":
                return self._ex.add_node(node)

            class Seen:          # the motor as the executor sees it: without its grant subscription
                def __getattr__(self, name):
                    return getattr(node, name)

                @property
                def subscriptions(self):
                    return [s for s in node.subscriptions if s is not node._grant_sub]

            self._seen = Seen()
            self._ex.add_node(self._seen)

        def __getattr__(self, name):
            return getattr(self._ex, name)

    monkeypatch.setattr(runtime, "EventsExecutor", HidingExecutor)
    spec = _spec(duration_s=1.0)
    result, msgs = _run(spec, domain_id)
    assert result.ok, result.message
    assert len(msgs["drive"]) == spec.scenario.n_steps + 1      # the motor stepped every step
    # polled every 5 ms once a grant was found late; were it polled only by the 0.25 s sweep,
    # the ~15 grants of 1000 steps would take ~4 s
    assert result.wall_s < 3.0, result.wall_s
