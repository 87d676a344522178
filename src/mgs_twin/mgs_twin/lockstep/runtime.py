"""Bring a twin up over ROS 2: every participant in one process, or one process each.

Both layouts run the same nodes with the same protocol (``mgs_twin.lockstep.protocol``)
and give the same stamped messages.  In one process all nodes share one
``rclpy.experimental.EventsExecutor`` (about 13 us a delivery; the
SingleThreadedExecutor costs ~140 us and MultiThreadedExecutor stalls the
lock-step: notes/ros-wheels.md).  Each run gets its own ``rclpy.Context``
so runs in one process never share state.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

import rclpy
from rclpy.experimental import EventsExecutor

from mgs_twin.lockstep.protocol import (DEFAULT_WINDOW_STEPS, CoordinatorNode, ListenerNode, LocalBus, ParticipantNode,
                       RunResult, watch)
from mgs_twin.guard import interrupt
from mgs_twin.guard.shm import ros_context
from mgs_twin.guard.parent import PARENT_ENV
from mgs_twin.lockstep.participants import build_models
from mgs_twin.scenario import Scenario, parse_scenario
from mgs_twin.lockstep.schedule import OperatingSchedule, ParticipantCore, Wiring, wire


@dataclass(frozen=True)
class TwinSpec:
    """Everything a process needs to build its share of a twin.

    ``listeners`` maps the name of a non-stepping consumer (a recorder, a
    monitor, a test's probe) to the ports it subscribes to, so producers wait
    for it before the first step.
    """

    scenario: Scenario
    physics: str = "full"
    namespace: str = "mgs"
    participants: Sequence[str] = ("controller", "motor", "gearbox")
    listeners: Mapping[str, Sequence[str]] = field(default_factory=dict)
    window_steps: int = DEFAULT_WINDOW_STEPS
    parameters: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps({"scenario_text": self.scenario.text, "scenario_source": self.scenario.source,
                           "physics": self.physics, "namespace": self.namespace,
                           "participants": list(self.participants),
                           "listeners": {k: list(v) for k, v in self.listeners.items()},
                           "window_steps": self.window_steps, "parameters": self.parameters})

    @staticmethod
    def from_json(text: str) -> "TwinSpec":
        d = json.loads(text)
        return TwinSpec(scenario=parse_scenario(d["scenario_text"], d["scenario_source"]),
                        physics=d["physics"], namespace=d["namespace"],
                        participants=tuple(d["participants"]),
                        listeners={k: tuple(v) for k, v in d["listeners"].items()},
                        window_steps=d["window_steps"], parameters=d.get("parameters", {}))


def _expected_subscribers(wiring: Wiring, model, local: Sequence[str]) -> Dict[str, int]:
    """Topic subscribers each output waits for: its consumers outside this process's
    ``local`` participants (those get it on the LocalBus) and every listener."""
    return {port: sum(1 for c in wiring.consumers.get(port, ()) if c not in local)
            for port in model.outputs}


def make_participant_nodes(spec: TwinSpec, names: Sequence[str], context,
                           bus: Optional[LocalBus] = None) -> List[ParticipantNode]:
    """The participant nodes ``names`` of the twin ``spec`` (all of its wiring is built
    so that each node knows how many subscribers to wait for)."""
    if not names:                 # e.g. the coordinator's process of a multi-process run
        return []
    models = build_models(spec.participants, spec.scenario, spec.physics, spec.parameters)
    wiring = wire(models, spec.listeners)
    scenario = spec.scenario
    nodes = []
    bus = LocalBus() if bus is None else bus
    local = [m.name for m in models if m.name in names]
    for m in models:
        if m.name not in names:
            continue
        core = ParticipantCore(m, wiring.message_inputs(m), OperatingSchedule(scenario),
                               scenario.step_ns, scenario.duration_ns)
        local_inputs = [p for p in core.message_inputs if wiring.producers[p] in local]
        nodes.append(ParticipantNode(core, _expected_subscribers(wiring, m, local),
                                     namespace=spec.namespace, context=context,
                                     window_steps=spec.window_steps, bus=bus,
                                     local_inputs=local_inputs))
    return nodes


class Twin:
    """A twin's ROS graph in this process: participants (some or none) and the coordinator.

    Use :meth:`run` for the whole run, or :meth:`start` + :meth:`spin_until`
    to drive it step by step (test harness).
    """

    def __init__(self, spec: TwinSpec, *, domain_id: Optional[int] = None, pacing: str = "asap",
                 rate: float = 1.0, local: Optional[Sequence[str]] = None,
                 stall_timeout_s: float = 3.0, startup_timeout_s: float = 60.0,
                 on_progress: Optional[Callable[[int], None]] = None,
                 is_alive: Optional[Callable[[str], Optional[str]]] = None,
                 extra_nodes: Callable[[Any], Sequence[Any]] = lambda ctx: (),
                 coordinator_options: Optional[Mapping[str, Any]] = None,
                 rcl_args: Optional[Sequence[str]] = None):
        self.spec = spec
        # rcl_args, e.g. ["mgs", "--ros-args", "-r", "/clock:=/x"]: remaps for every node here
        self.context = ros_context(domain_id=domain_id, args=list(rcl_args) if rcl_args else None)
        try:
            self.executor = EventsExecutor(context=self.context)
            self._wire(spec.participants if local is None else local, extra_nodes, pacing=pacing, rate=rate,
                       stall_timeout_s=stall_timeout_s, startup_timeout_s=startup_timeout_s,
                       on_progress=on_progress, is_alive=is_alive, **dict(coordinator_options or {}))
        except BaseException:
            self.shutdown()
            raise

    def _wire(self, names: Sequence[str], extra_nodes: Callable[[Any], Sequence[Any]], **coordinator) -> None:
        """Participants ``names`` of this process on one LocalBus, the extra nodes (its
        listeners take the local ports off the bus), the coordinator, all added to
        ``self.executor`` in ``self.context``."""
        spec = self.spec
        self.bus = LocalBus()
        self.participants = make_participant_nodes(spec, names, self.context, self.bus)
        self.extra = list(extra_nodes(self.context))
        produced = {p for n in self.participants for p in n.core.model.outputs}
        for n in self.extra:        # listeners of this process take local ports off the bus
            if isinstance(n, ListenerNode):
                n.attach(self.bus, [p for p in n.ports if p in produced])
        listeners = [n.participant_name for n in self.extra if isinstance(n, ListenerNode)]
        self.coordinator = CoordinatorNode(
            [*spec.participants, *listeners], spec.scenario.step_ns, spec.scenario.duration_ns,
            namespace=spec.namespace, context=self.context, window_steps=spec.window_steps, **coordinator)
        for n in [*self.participants, self.coordinator, *self.extra]:
            watch(self.executor, n)

    def run(self, timeout_s: Optional[float] = None) -> RunResult:
        """Spin until the coordinator ends the run (completed or failed)."""
        done = self.coordinator.done
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not done.done():
            self.executor.spin_once(timeout_sec=0.1)
            if deadline is not None and time.monotonic() > deadline and not done.done():
                self.coordinator.stop(f"run did not end within {timeout_s:g} s of wall time", ok=False)
            if interrupt.requested() and not done.done():      # Ctrl-C / SIGTERM (guard.interrupt)
                self.coordinator.stop(f"interrupted ({interrupt.requested()})", ok=False)
        self.drain()
        return done.result()

    def drain(self, seconds: float = 0.25) -> None:
        """Spin out what is still in flight after the run ended: the stop grant, the
        final /clock and diagnostics (the recorder closes after this)."""
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.executor.spin_once(timeout_sec=0.02)

    def shutdown(self) -> None:
        try:
            if getattr(self, "executor", None) is not None:
                self.executor.shutdown()
            for n in [*getattr(self, "participants", []), *([self.coordinator] if hasattr(self, "coordinator") else []),
                      *getattr(self, "extra", [])]:
                n.destroy_node()
        finally:
            if self.context.ok():
                rclpy.shutdown(context=self.context)

    def __enter__(self) -> "Twin":
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()


def run_in_process(spec: TwinSpec, **kwargs) -> RunResult:
    """Run the whole twin in this process; returns the coordinator's result."""
    timeout_s = kwargs.pop("timeout_s", None)
    with Twin(spec, **kwargs) as twin:
        return twin.run(timeout_s=timeout_s)


def _child_env(domain_id: Optional[int]) -> Dict[str, str]:
    env = dict(os.environ)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env


def run_multiprocess(spec: TwinSpec, *, domain_id: Optional[int] = None, timeout_s: Optional[float] = None,
                     on_spawn: Optional[Callable[[Dict[str, subprocess.Popen]], None]] = None,
                     **kwargs) -> RunResult:
    """One process per participant, the coordinator (and ``extra_nodes``) in this one.

    ``on_spawn(processes)`` sees the participants' processes by name once
    they are started.
    """
    procs: Dict[str, subprocess.Popen] = {}
    env = {**_child_env(domain_id), PARENT_ENV: str(os.getpid())}
    line = (spec.to_json() + "\n").encode()
    try:
        for name in spec.participants:
            # the spec goes over stdin, which stays open for the run: a participant
            # reads EOF (and gets its parent-death signal) when this process is gone
            procs[name] = subprocess.Popen(
                [sys.executable, "-m", "mgs_twin.lockstep.participant_main", "-", name],
                env=env, stdin=subprocess.PIPE)
            procs[name].stdin.write(line)
            procs[name].stdin.flush()
        if on_spawn is not None:
            on_spawn(procs)

        def is_alive(name: str) -> Optional[str]:
            if name not in procs:
                return None
            rc = procs[name].poll()
            return None if rc is None else f"its process exited with code {rc}"

        def is_stopped(name: str) -> Optional[str]:
            return process_stopped(procs[name].pid) if name in procs else None

        options = dict(kwargs.pop("coordinator_options", None) or {})
        options.setdefault("is_stopped", is_stopped)
        with Twin(spec, domain_id=domain_id, local=(), is_alive=is_alive, coordinator_options=options,
                  **kwargs) as twin:
            result = twin.run(timeout_s=timeout_s)
        for p in procs.values():
            try:
                p.wait(timeout=10 if result.ok else 0.5)
            except subprocess.TimeoutExpired:
                p.kill()
        return result
    finally:
        _end_processes(procs.values())


def process_stopped(pid: int) -> Optional[str]:
    """Why process ``pid`` does not run, if it is stopped (its /proc state T or t: SIGSTOP,
    a debugger), else None (running, waiting, gone, or no /proc)."""
    try:
        with open(f"/proc/{int(pid)}/stat", "rb") as f:
            state = f.read().rsplit(b")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None
    return {b"T": "its process is stopped (SIGSTOP?)", b"t": "its process is held by a tracer"}.get(state)


def _end_processes(procs, grace_s: float = 2.0) -> None:
    """Close the participants' pipes, SIGTERM (and SIGCONT) those still running, SIGKILL
    any left after ``grace_s`` (SIGTERM lets them shut their DDS participants down cleanly)."""
    procs = list(procs)
    for p in procs:
        try:
            p.stdin.close()
        except (OSError, AttributeError):
            pass
        if p.poll() is None:
            p.terminate()
            p.send_signal(signal.SIGCONT)       # a stopped one (SIGSTOP) takes its SIGTERM too
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
