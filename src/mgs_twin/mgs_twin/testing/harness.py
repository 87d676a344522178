"""The handle a test drives the twin with: :class:`TwinHandle`.

A handle owns one twin over ROS 2 in this process (:class:`mgs_twin.lockstep.runtime.Twin`,
its own ``rclpy.Context``) on its own ROS domain
(:func:`mgs_twin.lockstep.domain.private_domain`), paused: simulated time advances
only when the test asks (``step``, ``run_until``, ``run_for``), through the
coordinator's horizon (``CoordinatorNode.step``).  Set-points change at run
time through coordinator events, effective at the current horizon, so every
participant sees the change at the same step and a test is deterministic.

Every port message is kept as bytes by a :class:`mgs_twin.lockstep.probe.PortProbe`
(declared as a listener, so producers wait for it) and decoded on demand
with ``conversions.PORTS[port].decode``; a :class:`mgs_twin.recording.recorder.RecorderNode`
writes the run into a rosbag2-compatible MCAP bag under the handle's
temporary folder (the pytest plugin keeps it when the test fails).

Failure: a participant that raises, dies or never starts ends the run; the
next call on the handle raises :class:`TwinError` with the coordinator's
message, which names the participant.  Start-up waits at most
``startup_timeout_s`` (10 s by default, rather than the CLI's 60 s).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..simtime.spec import OrdinaryNode
from .adapter import WIRING_ENV, AdapterError, External, check_model, write_wiring

ALL_PORTS = ("command", "drive", "drivetrain", "vibration")
#: set-point topics (mgs_twin.simtime.setpoints) the harness's bag records
_SETPOINT_RECORD = {"setpoint/speed": "std_msgs/msg/Float64", "load/torque": "std_msgs/msg/Float64",
                    "fault/crack_depth": "std_msgs/msg/Float64",
                    "setpoint/applied": "mgs_interfaces/msg/ScenarioEvent"}
PARTICIPANTS = ("controller", "motor", "gearbox")


class TwinError(RuntimeError):
    """The twin's run failed (the message names the participant and the time)."""


class HarnessError(ValueError):
    """Bad input to the harness: names what is wrong and the choices."""


def _resolve_port(name: str, namespace: str = "mgs") -> str:
    """A port name (``drivetrain``) or its topic (``gearbox/state``, ``/mgs/gearbox/state``)."""
    from mgs_twin.wire.conversions import PORTS
    if name in PORTS:
        return name
    for p, spec in PORTS.items():
        if name.strip("/") in (spec.topic, f"{namespace}/{spec.topic}"):
            return p
    choices = ", ".join(f"{p!r} (/{namespace}/{s.topic})" for p, s in PORTS.items())
    raise HarnessError(f"the twin publishes no port or topic {name!r}; it publishes {choices}")


def _ns(t_s: float, what: str) -> int:
    if not (isinstance(t_s, (int, float)) and math.isfinite(t_s) and t_s >= 0):
        raise HarnessError(f"{what} must be a finite time >= 0 [s], got {t_s!r}")
    return int(round(t_s * 1e9))


class TwinHandle:
    """A twin under test.

    Parameters
    ----------
    scenario : str or Scenario
        A shipped scenario name (``ros2_ws/scenarios``), a YAML path, or a
        :class:`mgs_twin.scenario.Scenario`.
    replace : mapping, optional
        Participant name -> your model (a SteppedModel-like object or a
        :func:`~mgs_twin.testing.adapter.lockstep_participant`), or
        ``"external"`` / :class:`~mgs_twin.testing.adapter.External` for a node
        in another process (start it with :meth:`spawn`, or with :meth:`env`).
    physics : "full" or "trivial"
        The twin's own models (``mgs_twin.lockstep.participants``).
    ports : sequence of str, optional
        Ports (or topics) the test reads; default all the twin publishes.
    record : bool
        Record a bag into :attr:`bag_dir` (a temporary folder).
    duration_s, speed_rpm, load_nm, crack, step_us, seed, controller :
        Scenario overrides (``Scenario.with_overrides``); the run cannot go
        beyond ``duration_s`` of simulated time.
    startup_timeout_s, stall_timeout_s : float
        Wall time [s] before a participant that never becomes ready / stops
        progressing fails the run (named in the message).
    domain_id : int, optional
        Use this ROS domain instead of a private one.
    workdir : path, optional
        Where the bag and the wiring file go (default: a new temporary folder).
    namespace : str
        The twin's ROS namespace (default ``mgs``: its topics are ``/mgs/...``);
        its participants, the gateway of ordinary nodes, probe, recorder and
        set-point topics all follow (``/clock`` stays absolute).
    """

    def __init__(self, scenario: Any = "default", *, replace: Optional[Mapping[str, Any]] = None,
                 physics: str = "full", ports: Optional[Sequence[str]] = None, record: bool = True,
                 startup_timeout_s: float = 10.0, stall_timeout_s: float = 3.0,
                 domain_id: Optional[int] = None, workdir: Optional[os.PathLike] = None,
                 namespace: str = "mgs", **overrides: Any):
        from mgs_twin.lockstep.participants import PHYSICS, build_models
        from mgs_twin.lockstep.runtime import TwinSpec
        from ..scenario import Scenario, load_scenario
        from mgs_twin.lockstep.schedule import wire

        self._stack = contextlib.ExitStack()      # the ROS domain: released by close()
        self._tmp = contextlib.ExitStack()        # the temporary folder: removed by discard()
        self.twin = None
        self.closed = False
        self._procs: Dict[str, subprocess.Popen] = {}
        self._stderr: Dict[str, Path] = {}
        self._tails: Dict[str, Any] = {}          # name -> recent output lines (mgs up streams them)
        self._beside: Dict[str, subprocess.Popen] = {}
        self.gateway = None
        self._twin_references: List[Any] = []    # diagnosis(reference="twin"): one per operating point
        try:
            ns = namespace.strip("/") if isinstance(namespace, str) else ""
            if not ns or not all(part and (part[0].isalpha() or part[0] == "_")
                                 and all(c.isalnum() or c == "_" for c in part) for part in ns.split("/")):
                raise HarnessError(f"namespace must be a ROS namespace (letters, digits, _ and /, each part "
                                   f"not starting with a digit), got {namespace!r}")
            self.namespace = ns
            if isinstance(scenario, Scenario):
                sc = scenario
            elif isinstance(scenario, (str, os.PathLike)):
                sc = load_scenario(str(scenario))        # ScenarioError names the shipped ones
            else:
                raise HarnessError(f"scenario must be a name, a path or a Scenario, got {scenario!r}")
            if overrides:
                sc = sc.with_overrides(**overrides)      # TypeError names an unknown override
            self.scenario = sc
            if physics not in PHYSICS:
                raise HarnessError(f"physics must be one of {list(PHYSICS)}, got {physics!r}")
            replace = dict(replace or {})
            unknown = [n for n in replace if n not in PARTICIPANTS]
            if unknown:
                raise HarnessError(f"the twin has no participant {unknown[0]!r} to replace; "
                                   f"its participants are {list(PARTICIPANTS)}")
            own = [n for n in PARTICIPANTS if n not in replace]
            builtin = {m.name: m for m in build_models(own, sc, physics)}
            self.external: Dict[str, Tuple[Tuple[str, ...], Tuple[str, ...]]] = {}
            self.ordinary: Dict[str, Any] = {}
            models: List[Any] = []
            for name in PARTICIPANTS:
                r = replace.get(name)
                if r is None:
                    models.append(builtin[name])
                    continue
                if isinstance(r, str):
                    if r not in ("external", "ordinary"):
                        raise HarnessError(f"replace[{name!r}] = {r!r}: give a model, 'external', External(), "
                                           f"'ordinary' or OrdinaryNode()")
                    r = External() if r == "external" else OrdinaryNode()
                if isinstance(r, OrdinaryNode):
                    from ..simtime.gateway import BridgeModel
                    ref = build_models([name], sc, physics)[0]
                    try:
                        decl = r.resolved(ref.inputs, ref.outputs)
                        ref_out = ref.initial_outputs(ref.initial_state())
                        bridge = BridgeModel(name, decl.inputs, decl.outputs,
                                             {p: ref_out[p] for p in decl.outputs if p in ref_out})
                    except ValueError as exc:
                        raise HarnessError(str(exc)) from None
                    self.ordinary[name] = decl
                    models.append(bridge)
                    continue
                if isinstance(r, External):
                    ref = None if (r.inputs and r.outputs) else build_models([name], sc, physics)[0]
                    decl = _Declared(name, tuple(r.inputs or ref.inputs), tuple(r.outputs or ref.outputs))
                    check_model(decl, name)
                    self.external[name] = (decl.inputs, decl.outputs)
                    models.append(decl)
                else:
                    check_model(r, name)
                    models.append(r)
            if self.ordinary:
                from ..simtime.spec import check_together
                try:
                    check_together(self.ordinary)
                except ValueError as exc:
                    raise HarnessError(str(exc)) from None
            produced = [p for m in models for p in m.outputs]
            if ports is None:
                self.ports = tuple(p for p in ALL_PORTS if p in produced)
            else:
                self.ports = tuple(dict.fromkeys(_resolve_port(p, ns) for p in ports))
                missing = [p for p in self.ports if p not in produced]
                if missing:
                    raise HarnessError(f"no participant produces ports {missing}; produced: {produced}")
            self.record = record
            rec_ports = tuple(p for p in ALL_PORTS if p in produced)
            self.listeners: Dict[str, Tuple[str, ...]] = {"probe": self.ports}
            if record:
                self.listeners["recorder"] = rec_ports
            if self.ordinary and self.external:
                raise HarnessError(
                    f"ordinary nodes {sorted(self.ordinary)} and lock-step participants in other processes "
                    f"{sorted(self.external)} cannot be mixed in one twin: the sim-time gateway releases each "
                    f"step's inputs to the ordinary nodes and needs every participant's outputs in this process "
                    f"(its LocalBus) to hold them back until /clock reaches their step, and a participant in "
                    f"another process publishes on its topics directly. Run {sorted(self.external)} in this "
                    f"process (replace= with its model, or the twin's own), or as ordinary nodes too "
                    f"(OrdinaryNode())")
            self.wiring = wire(models, self.listeners)   # WiringError names port and models
            self.models = models
            self.port_table = {m.name: (tuple(m.inputs), tuple(m.outputs)) for m in models}
            self.spec = TwinSpec(scenario=sc, physics=physics, participants=PARTICIPANTS,
                                 listeners=self.listeners, namespace=self.namespace)
            if workdir is None:
                workdir = self._tmp.enter_context(tempfile.TemporaryDirectory(prefix="mgs_twin_"))
            self.workdir = Path(workdir)
            self.workdir.mkdir(parents=True, exist_ok=True)
            self.bag_dir: Optional[Path] = self.workdir / "bag" if record else None
            self.wiring_path = self.workdir / "wiring.json"
            write_wiring(self.wiring_path, self.spec.to_json(), self.port_table, self.listeners)
            self.domain_id = (domain_id if domain_id is not None
                              else self._stack.enter_context(_private_domain()))
            self.startup_timeout_s = startup_timeout_s
            self.stall_timeout_s = stall_timeout_s
        except BaseException:
            self._stack.close()
            self._tmp.close()
            raise

    # -- set-up --------------------------------------------------------------------
    def env(self) -> Dict[str, str]:
        """The environment of a process that runs an external participant
        (``ROS_DOMAIN_ID`` and ``MGS_TWIN_WIRING``; see ``adapter.run_participant``)."""
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env[WIRING_ENV] = str(self.wiring_path)
        return env

    def _child_env(self, extra: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
        """:meth:`env` plus ``extra``, this interpreter's folder first on ``PATH`` (``python3``
        is the test's interpreter, as in an activated venv) and ``sys.path`` ahead of
        ``PYTHONPATH``."""
        child_env = self.env()
        child_env.update(extra or {})
        bindir = os.path.dirname(sys.executable)
        child_env["PATH"] = os.pathsep.join([bindir, *[p for p in child_env.get("PATH", "").split(os.pathsep)
                                                       if p and p != bindir]])
        paths = [p for p in sys.path if p]
        if child_env.get("PYTHONPATH"):
            paths.append(child_env["PYTHONPATH"])
        child_env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
        return child_env

    def spawn(self, name: str, args: Sequence[str], *, cwd: Optional[os.PathLike] = None,
              env: Optional[Mapping[str, str]] = None, **popen_kw: Any) -> subprocess.Popen:
        """Start the external participant or ordinary node ``name`` as ``args`` (a command
        line), watched: if it exits the run fails naming it.

        The child runs in ``cwd`` (default: this process's working directory) with
        :meth:`env` plus ``env``, and this process's ``sys.path`` ahead of its
        ``PYTHONPATH`` (so it imports what the test imports).  Its stderr goes to
        ``<workdir>/<name>.stderr`` (and its tail into a start-up error) unless
        ``stderr=`` is given.  It gets SIGTERM when the thread that spawned it ends
        (:mod:`mgs_twin.bringup.deathsig`): a killed test leaves no node behind.
        """
        if name not in self.external and name not in self.ordinary:
            raise HarnessError(f"participant {name!r} is neither external nor an ordinary node here; "
                               f"external: {sorted(self.external)}, ordinary: {sorted(self.ordinary)}")
        child_env = self._child_env(env)
        if "stderr" not in popen_kw:
            log = self.workdir / f"{name}.stderr"
            popen_kw["stderr"] = self._tmp.enter_context(open(log, "wb"))
            self._stderr[name] = log
        from ..bringup.deathsig import wrap      # dies with this process (a crashed test: no teardown)
        proc = subprocess.Popen(wrap(args), env=child_env, cwd=os.getcwd() if cwd is None else cwd, **popen_kw)
        self._procs[name] = proc
        return proc

    def spawn_beside(self, name: str, args: Sequence[str], **popen_kw: Any) -> subprocess.Popen:
        """Start a process beside the loop (a dashboard, a logger: not a participant) with
        the twin's environment; it is stopped (SIGINT, SIGTERM, SIGKILL) at :meth:`close`."""
        if name in self._beside or name in self._procs:
            raise HarnessError(f"a process named {name!r} is already started")
        env = self._child_env(popen_kw.pop("env", None))
        from ..bringup.deathsig import wrap
        proc = subprocess.Popen(wrap(args), env=env, **popen_kw)
        self._beside[name] = proc
        return proc

    def stderr_tail(self, name: str, lines: int = 15) -> str:
        """The last ``lines`` lines a spawned child wrote to stderr ("" if none kept)."""
        if name in self._tails:
            return "\n".join(list(self._tails[name])[-lines:])
        log = self._stderr.get(name)
        if log is None or not log.exists():
            return ""
        text = log.read_bytes().decode("utf-8", "replace").rstrip().splitlines()
        return "\n".join(text[-lines:])

    def start(self) -> "TwinHandle":
        """Bring the ROS graph up and wait until every participant is ready (at most
        ``startup_timeout_s``); called by the first ``step``/``run_until``/``set_*``."""
        if self.closed:
            raise TwinError("the twin was closed")
        if self.twin is None:
            from mgs_twin.lockstep.runtime import Twin
            stall = self.stall_timeout_s
            if self.ordinary:   # the gateway names a silent node before the coordinator's stall check
                stall = max(stall, max(d.step_timeout_s for d in self.ordinary.values()) + 1.0)
            self.twin = Twin(self.spec, domain_id=self.domain_id, pacing="paused", local=(),
                             stall_timeout_s=stall,
                             startup_timeout_s=self.startup_timeout_s,
                             is_alive=self._is_alive, extra_nodes=self._nodes,
                             coordinator_options={"publish_clock": not self.ordinary})
        self._spin_until(lambda: self.twin.coordinator.started, "start-up", self.startup_timeout_s + 5)
        return self

    def pin(self, twin_cpus: Sequence[int] = (0,), node_cpus: Sequence[int] = (1,)) -> None:
        """Pin this process's threads (the twin's) onto ``twin_cpus`` and the spawned nodes'
        onto ``node_cpus`` until :meth:`close` (which gives this process its CPUs back).

        Left to itself, Linux's scheduler wakes each side of the lock-step on the CPU of the
        side that woke it (wake-affine): the twin and an ordinary node then take turns on one
        CPU instead of computing side by side (bench/external_node.py ``--pin``,
        docs/design.md).  Opt-in: on a machine shared with other work, pinning keeps both
        off the other CPUs.  Call it after the nodes are spawned.
        """
        cpus = os.sched_getaffinity(0)
        bad = [c for c in (*twin_cpus, *node_cpus) if c not in cpus]
        if bad or not twin_cpus or not node_cpus:
            raise HarnessError(f"pin: CPUs {sorted(bad) or '(none given)'} are not among this process's "
                               f"{sorted(cpus)}")
        self.start()
        if not hasattr(self, "_cpus_before"):
            self._cpus_before = cpus
        _pin_threads(os.getpid(), set(twin_cpus))
        for proc in self._procs.values():
            if proc.poll() is None:
                _pin_threads(proc.pid, set(node_cpus))

    def _nodes(self, ctx) -> List[Any]:
        from mgs_twin.lockstep.probe import PortProbe
        from mgs_twin.recording.recorder import RecorderNode
        from .adapter import make_node
        bus = None
        if self.ordinary:       # every participant here, on one bus; the gateway owns /clock
            from ..simtime.gateway import build_loop
            bus, nodes, self.gateway = build_loop(self.models, self.ordinary, self.scenario, context=ctx,
                                                  namespace=self.namespace)
            nodes.append(self.gateway)
        else:
            nodes = [make_node(m, self.scenario, self.port_table, self.listeners, context=ctx,
                               namespace=self.namespace)
                     for m in self.models if m.name not in self.external]
        self.probe = PortProbe(self.ports, context=ctx, name="test_probe", namespace=self.namespace)
        nodes.append(self.probe)
        self.recorder = None
        if self.record:
            self.recorder = RecorderNode(self.bag_dir, self.listeners["recorder"], context=ctx,
                                         namespace=self.namespace,
                                         dt_ns=self.scenario.step_ns, record_topics=_SETPOINT_RECORD,
                                         metadata={"scenario": self.scenario.text,
                                                   "scenario_source": self.scenario.source,
                                                   "physics": self.spec.physics,
                                                   "replaced_participants": _replaced_text(self),
                                                   "replaced_by": _replaced_by(self)})
            nodes.append(self.recorder)
        if bus is not None:
            for n in nodes[-2 if self.record else -1:]:
                n.attach(bus, n.ports)
        from ..simtime.setpoints import SetpointNode
        cores = [n.core for n in nodes if hasattr(n, "core")]
        self.setpoints = SetpointNode(lambda: None if self.external else cores,
                                      lambda: None if self.twin is None else self.twin.coordinator, context=ctx,
                                      namespace=self.namespace)
        nodes.append(self.setpoints)
        if bus is not None:
            from ..simtime.gateway import off_sim_time
            self.gateway.own_nodes |= {n.get_fully_qualified_name() for n in nodes}
            off_sim_time(nodes)          # the gateway's /clock goes to the ordinary nodes only
        return nodes

    def _is_alive(self, name: str) -> Optional[str]:
        p = self._procs.get(name)
        if p is None:
            return None
        rc = p.poll()
        if rc is None:
            return None
        why = f"its process exited with code {rc}"
        if name in self.ordinary and self.gateway is not None:
            topics = ", ".join(self.gateway.topic(q) for q in self.ordinary[name].outputs)
            why = f"{self.gateway.label(name)}, which publishes {topics}: {why}"
        tail = self.stderr_tail(name)
        return why + (f"; its stderr ends:\n{tail}" if tail else "")

    # -- driving -------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """The exchange step [s]."""
        return self.scenario.step_ns * 1e-9

    @property
    def duration(self) -> float:
        """The end of the run [s] (the scenario's duration)."""
        return self.scenario.duration_ns * 1e-9

    @property
    def t(self) -> float:
        """Simulated time every participant has reached [s]."""
        return 0.0 if self.twin is None else self.twin.coordinator.min_progress_ns * 1e-9

    def step(self, n: int = 1) -> float:
        """Advance ``n`` exchange steps; returns the simulated time [s]."""
        if not (isinstance(n, int) and n >= 0):
            raise HarnessError(f"steps must be an integer >= 0, got {n!r}")
        self.start()
        c = self.twin.coordinator
        return self._advance_to(min(c.end_ns, c.horizon_ns + n * c.dt_ns))

    def run_until(self, t_s: float) -> float:
        """Advance to simulated time ``t_s`` [s] (rounded up to a step)."""
        target = _ns(t_s, "t_s")
        dt = self.scenario.step_ns
        target = -(-target // dt) * dt
        if target > self.scenario.duration_ns:
            raise HarnessError(f"t = {t_s:g} s is past the end of the run ({self.duration:g} s); "
                               f"pass duration_s= to the fixture")
        self.start()
        return self._advance_to(max(target, self.twin.coordinator.horizon_ns))

    def run_for(self, seconds: float) -> float:
        """Advance by ``seconds`` of simulated time."""
        self.start()
        return self.run_until(self.twin.coordinator.horizon_ns * 1e-9 + float(seconds))

    def run_to_end(self) -> float:
        """Advance to the end of the scenario."""
        return self.run_until(self.duration)

    def _advance_to(self, target_ns: int) -> float:
        c = self.twin.coordinator
        if target_ns > c.horizon_ns:
            c.step((target_ns - c.horizon_ns) // c.dt_ns)

        def reached() -> bool:
            if c.min_progress_ns < target_ns:
                return False
            got = self.probe.received
            return all(got[p] and got[p][-1][0] >= target_ns for p in self.ports)

        budget = 30.0 + 20.0 * (target_ns - c.min_progress_ns) * 1e-9   # wall [s]: generous
        self._spin_until(reached, f"t = {target_ns * 1e-9:g} s", budget)
        return self.t

    def _spin_until(self, cond, what: str, timeout_s: float) -> None:
        ex, c = self.twin.executor, self.twin.coordinator
        deadline = time.monotonic() + timeout_s
        while not cond():
            if c.done.done():
                r = c.done.result()
                if not r.ok:
                    if not c.started:
                        self._raise_if_exited_at_start()
                    raise TwinError(self._explain(r.message))
                if cond():
                    break
                raise TwinError(f"the run ended ({r.message}) before {what}")
            if not c.started:     # a child that exits before the run starts: named with its stderr
                self._raise_if_exited_at_start()
            if time.monotonic() > deadline:
                raise TwinError(f"{what} not reached within {timeout_s:g} s of wall time: "
                                f"{c._stall_diagnosis(time.monotonic())}")
            ex.spin_once(timeout_sec=0.05)

    def _raise_if_exited_at_start(self) -> None:
        for name, proc in self._procs.items():
            if proc.poll() is not None:
                tail = self.stderr_tail(name)
                kind = "ordinary node" if name in self.ordinary else "external participant"
                raise TwinError(f"twin failed: {kind} {name!r} exited with code {proc.returncode} before the run "
                                f"started" + (f"; its stderr ends:\n{tail}" if tail else ""))

    def _explain(self, message: str) -> str:
        """The coordinator's message, led by the external participants that never joined
        (the twin's own participants then wait for them too, and are listed with them)."""
        if "did not become ready" in message and self.ordinary and self.gateway is not None:
            why = [self.gateway.problem(n) for n in self.ordinary]
            why = [w for w in why if w]
            tails = [f"stderr of {n!r} ends:\n{self.stderr_tail(n)}" for n in self.ordinary if self.stderr_tail(n)]
            if why:
                return "twin failed: " + "; ".join(why) + "".join("\n" + t for t in tails) + f"\nCoordinator: {message}"
        if "did not become ready" in message:
            silent = [n for n in self.external
                      if f"'{n}'" in message and n not in self.twin.coordinator.ready
                      and n not in self._procs]
            if silent:
                names = ", ".join(repr(n) for n in silent)
                return (f"twin failed: external participant {names} never joined the run: start it with "
                        f"handle.spawn({silent[0]!r}, [...]) or run mgs_twin.testing.run_participant(model) "
                        f"in a process with handle.env(). Coordinator: {message}")
        return f"twin failed: {message}"

    def wait_until(self, condition, timeout_s: float = 5.0, what: str = "the condition") -> None:
        """Spin the twin's nodes (simulated time does not advance by itself: the twin is
        paused) until ``condition()`` holds; :class:`TwinError` naming ``what`` after
        ``timeout_s`` of wall time."""
        self.start()
        self._spin_until(condition, what, timeout_s)

    def wait_for_topic(self, topic: str, publishers: int = 1, timeout_s: float = 5.0) -> None:
        """Wait until ``topic`` (absolute, or relative to the twin's namespace) has at least
        ``publishers`` publishers other than the twin's own; :class:`TwinError`
        naming the topic and what publishes it otherwise."""
        self.start()
        full = topic if topic.startswith("/") else f"/{self.namespace}/{topic}"
        own = {n.get_fully_qualified_name() for n in self.twin.extra}
        node = self.twin.coordinator

        def others():
            return [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in node.get_publishers_info_by_topic(full)
                    if f"{i.node_namespace.rstrip('/')}/{i.node_name}" not in own]

        try:
            self._spin_until(lambda: len(others()) >= publishers, f"{publishers} publisher(s) on {full}", timeout_s)
        except TwinError:
            raise TwinError(f"{full}: {len(others())} publisher(s) other than the twin's within {timeout_s:g} s, "
                            f"expected {publishers} ({others() or 'none'})") from None

    # -- set-points ------------------------------------------------------------------
    def _event(self, port: str, value: float) -> float:
        self.start()
        ev = self.twin.coordinator.schedule_event(port, value)
        return ev.effective_ns * 1e-9

    def set_speed(self, rpm: float) -> float:
        """Speed reference [rpm] from the current time on; returns when it holds [s]."""
        from ..scenario import RATED_SPEED_RPM, RPM_TO_RAD_S
        if not (isinstance(rpm, (int, float)) and 0.0 <= rpm <= RATED_SPEED_RPM):
            raise HarnessError(f"speed must be within the rated 0-{RATED_SPEED_RPM:g} rpm, got {rpm!r}")
        return self._event("speed_ref", rpm * RPM_TO_RAD_S)

    def set_load(self, nm: float) -> float:
        """Brake torque [N*m] from the current time on."""
        from ..scenario import MAX_BRAKE_NM
        if not (isinstance(nm, (int, float)) and 0.0 <= nm <= MAX_BRAKE_NM):
            raise HarnessError(f"load must be within the brake's 0-{MAX_BRAKE_NM:g} N*m, got {nm!r}")
        return self._event("load_torque", float(nm))

    def set_crack(self, depth: float) -> float:
        """Pinion crack depth ratio [-] in [0, 1) from the current time on."""
        if not (isinstance(depth, (int, float)) and 0.0 <= depth < 1.0):
            raise HarnessError(f"crack depth is a ratio in [0, 1), got {depth!r}")
        return self._event("crack_depth", float(depth))

    # -- reading ---------------------------------------------------------------------
    def _port(self, name: str) -> str:
        p = _resolve_port(name, self.namespace)
        if p not in self.ports:
            raise HarnessError(f"port {p!r} is not collected by this twin; collected: {list(self.ports)} "
                               f"(pass ports= to the fixture)")
        return p

    def messages(self, port: str, end_s: Optional[float] = None) -> List[Tuple[int, Any]]:
        """Every message of ``port`` up to ``end_s`` (default: the current time), decoded:
        [(stamp [ns], value), ...] in stamp order.  Runs the twin on to ``end_s`` first
        if it is not there yet, as :meth:`collect` does."""
        from mgs_twin.wire.conversions import PORTS
        p = self._port(port)
        if end_s is not None and end_s > self.t + 1e-12:
            self.run_until(end_s)
        if self.twin is None:
            return []
        dec = PORTS[p].decode
        hi = None if end_s is None else _ns(end_s, "end_s")
        return [(s, dec(b)[1]) for s, b in sorted(self.probe.received[p], key=lambda x: x[0])
                if hi is None or s <= hi]

    def diagnosis(self, end_s: Optional[float] = None, reference: str = "table") -> List[Dict[str, Any]]:
        """The twin's condition monitor over what the twin produced up to ``end_s`` (runs
        on to it first), through the scenario's sensor noise: one dict per analysis window
        (``t_start_s``, ``t_end_s``, ``indicators``, ``levels`` per subsystem, ``reasons``),
        as ``mgs diagnose`` reports them.  Needs the ports ``drivetrain``, ``drive`` and
        ``vibration`` (the default ``ports``).

        reference : ``"table"`` (default) the shipped healthy table, interpolated between
            its grid nodes, as the live monitor of ``mgs run``
            (``mgs_twin.diagnosis.monitoring.default_monitor``); ``"twin"`` the twin's own
            healthy prediction at each measured operating point, as ``mgs diagnose BAG``
            and ``mgs run``'s check (``mgs_twin.diagnosis.twin_bag``; ~6 s of batch twin per
            s of data): between the table's nodes it calls a healthy pocket ERROR and misses
            50 % cracks the prediction finds (docs/design.md, "The twin's own prediction
            checks the run's verdict").  The twin's own prediction runs the twin's own
            controller and default parameters (a replaced participant is not in it).
        """
        from mgs_twin.diagnosis.monitoring import SensorNoise, default_monitor, feed, result_to_dict
        if reference not in ("table", "twin"):
            raise HarnessError(f"reference must be 'table' or 'twin', got {reference!r}")
        need = ("drivetrain", "drive", "vibration")
        lacking = [p for p in need if p not in self.ports]
        if lacking:
            raise HarnessError(f"the monitor needs ports {list(need)}; this twin does not collect {lacking} "
                               f"(pass ports= to the fixture)")
        if reference == "twin" and self.spec.physics != "full":
            raise HarnessError(f"reference='twin' predicts the full physics; this twin runs "
                               f"physics={self.spec.physics!r}")
        msgs = sorted((s, i, p, v) for i, p in enumerate(need) for s, v in self.messages(p, end_s))
        noise = SensorNoise(seed=self.scenario.seed)          # as mgs run's monitor
        if reference == "twin":
            from mgs_twin.diagnosis.reference import TwinContext
            from mgs_twin.diagnosis.twin_bag import diagnose_twin_windows
            ctx = TwinContext(step_us=int(round(self.scenario.step_ns / 1000)), controller=self.scenario.controller,
                              source="the twin under test")
            res = diagnose_twin_windows(lambda: ((p, s, v) for s, _, p, v in msgs), ctx, noise,
                                        cache=self._twin_references, log=lambda _: None)
            return [result_to_dict(w) for w in res["windows"]]
        monitor = default_monitor(self.scenario.step_ns)
        for s, _, p, v in msgs:
            feed(monitor, p, s, v, noise)
        return [result_to_dict(w) for w in monitor.poll() + monitor.flush()]

    def verdict(self, end_s: Optional[float] = None, reference: str = "table") -> Dict[str, str]:
        """The monitor's levels per subsystem (``"OK"``, ``"WARN"``, ``"ERROR"``, ``"UNKNOWN"``)
        in its last complete window up to ``end_s``, against ``reference``; see :meth:`diagnosis`."""
        windows = self.diagnosis(end_s, reference)
        if not windows:
            raise TwinError(f"no complete monitor window up to t = {self.t:g} s: run the twin longer")
        return dict(windows[-1]["levels"])

    def latest(self, port: str) -> Any:
        """The value of the latest message of ``port`` (its port value type)."""
        from mgs_twin.wire.conversions import PORTS
        p = self._port(port)
        got = self.probe.received[p] if self.twin is not None else []
        if not got:
            raise TwinError(f"no {p!r} message yet: step the twin first")
        return PORTS[p].decode(max(got, key=lambda x: x[0])[1])[1]

    def collect(self, port: str, start_s: float = 0.0, end_s: Optional[float] = None) -> Dict[str, np.ndarray]:
        """The samples of ``port`` with start_s <= t <= end_s as arrays.

        Runs the twin on to ``end_s`` first if it is not there yet (default:
        the current time).  Returns ``{"t": times [s], field: values}``: for
        ``command`` and ``drivetrain`` one sample per message (fields of
        ``CurrentCommand`` / ``DrivetrainState``); for ``drive`` the drive's
        samples (``DriveFrame`` arrays, ``t`` per sample); for ``vibration``
        one array per channel name.
        """
        p = self._port(port)
        if end_s is not None and end_s > self.t + 1e-12:
            self.run_until(end_s)
        lo, hi = _ns(start_s, "start_s"), _ns(self.t if end_s is None else end_s, "end_s")
        msgs = self.messages(p)
        return _to_arrays(p, msgs, lo, hi)

    # -- teardown -----------------------------------------------------------------------
    def close(self) -> None:
        """Stop the run (external participants exit), close the bag, shut ROS down.
        Idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            if self.twin is not None:
                c = self.twin.coordinator
                if not c.done.done():
                    c.stop("stopped by the test")         # participants see the stop and exit
                self.twin.drain()
                if self.recorder is not None and self.recorder.info is None:
                    self.recorder.close()
                self.twin.shutdown()
        finally:
            for name, proc in self._procs.items():
                # lock-step participants leave on the stop grant; ordinary nodes spin until told
                _stop_process(proc, first_wait_s=0.0 if name in self.ordinary else 5.0)
            for proc in reversed(list(self._beside.values())):
                _stop_process(proc, first_wait_s=0.0)
            if hasattr(self, "_cpus_before"):
                _pin_threads(os.getpid(), self._cpus_before)
            self._stack.close()

    def discard(self) -> None:
        """Close, then remove the temporary folder (bag included)."""
        self.close()
        self._tmp.close()

    def keep_bag(self, dest: os.PathLike) -> Optional[Path]:
        """Close the twin and copy its bag to a new folder inside ``dest`` (created);
        returns the copy, or None when nothing was recorded."""
        self.close()
        if self.bag_dir is None or not self.bag_dir.exists():
            return None
        dest = Path(dest)
        dest.mkdir(parents=True, exist_ok=True)
        target = dest / self.bag_dir.name
        i = 1
        while target.exists():
            target = dest / f"{self.bag_dir.name}_{i}"
            i += 1
        shutil.copytree(self.bag_dir, target)
        return target

    def __enter__(self) -> "TwinHandle":
        return self

    def __exit__(self, *exc) -> None:
        self.discard()


def _pin_threads(pid: int, cpus: set) -> None:
    """Every thread of process ``pid`` onto ``cpus`` (affinity is per thread on Linux; threads
    made later inherit their creator's)."""
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except FileNotFoundError:
        return
    for tid in tids:
        try:
            os.sched_setaffinity(int(tid), cpus)
        except (ProcessLookupError, PermissionError):     # a thread that has just ended
            pass


def _stop_process(proc: subprocess.Popen, first_wait_s: float = 5.0, grace_s: float = 3.0) -> Optional[int]:
    """Stop a child gracefully before forcefully: wait ``first_wait_s``, then SIGINT
    (rclpy shuts down cleanly), SIGTERM, SIGKILL, ``grace_s`` apart.  Returns its code."""
    steps = [(None, first_wait_s), (signal.SIGINT, grace_s), (signal.SIGTERM, grace_s), (signal.SIGKILL, grace_s)]
    for sig, wait_s in steps:
        if proc.poll() is not None:
            return proc.returncode
        if sig is not None:
            try:
                proc.send_signal(sig)
            except ProcessLookupError:
                return proc.poll()
        if wait_s > 0:
            try:
                return proc.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                continue
    return proc.poll()


class _Declared:
    """The ports of a participant in another process (wiring only: it never steps here)."""

    def __init__(self, name: str, inputs: Tuple[str, ...], outputs: Tuple[str, ...]):
        self.name, self.inputs, self.outputs = name, inputs, outputs

    def initial_state(self):
        raise AdapterError(f"participant {self.name!r} runs in another process")

    initial_outputs = step = initial_state


def _replaced_by(handle: "TwinHandle") -> str:
    """What stood in for each replaced participant, ``name=what`` joined by ``;``
    (``mgs rerun`` cannot reproduce these: the bag says so)."""
    out = []
    for name, m in zip(PARTICIPANTS, handle.models):
        if _is_builtin(m):
            continue
        if name in handle.ordinary:
            d = handle.ordinary[name]
            every = f", every {d.period_steps} steps" if d.period_steps > 1 else ""
            what = f"ordinary ROS node {d.node or '?'} (sim-time lock-step{every})"
        elif name in handle.external:
            what = "a lock-step participant in another process"
        else:
            what = f"{type(m).__module__}.{type(m).__qualname__} (in the test's process)"
        out.append(f"{name}={what}")
    return ";".join(out)


def _replaced_text(handle: "TwinHandle") -> str:
    return ",".join(n for n in PARTICIPANTS if not _is_builtin(handle.models[PARTICIPANTS.index(n)]))


def _is_builtin(model: Any) -> bool:
    mod = type(model).__module__
    return mod.startswith(("mgs_controller", "mgs_motor", "mgs_gearbox", "mgs_twin.lockstep.trivial"))


@contextlib.contextmanager
def _private_domain():
    from mgs_twin.lockstep.domain import private_domain
    with private_domain() as d:
        yield d


def _to_arrays(port: str, msgs: List[Tuple[int, Any]], lo: int, hi: int) -> Dict[str, np.ndarray]:
    """Decoded messages [(stamp_ns, value)] -> arrays of their fields within
    [lo, hi] ns (see :meth:`TwinHandle.collect`)."""
    if port in ("command", "drivetrain"):
        sel = [(s, v) for s, v in msgs if lo <= s <= hi]
        names = [f.name for f in dataclasses.fields(msgs[0][1])] if msgs else []
        out = {"t": np.array([s for s, _ in sel], dtype=np.int64) * 1e-9}
        for n in names:
            out[n] = np.array([getattr(v, n) for _, v in sel], dtype=np.float64)
        return out
    if port == "drive":
        from mgs_twin.wire.conversions import _DRIVE_ARRAYS
        ts, cols = [], {n: [] for n in _DRIVE_ARRAYS}
        for _, v in msgs:
            t = v.t0_ns + v.sample_period_ns * np.arange(len(v.i_q), dtype=np.int64)
            m = (t >= lo) & (t <= hi)
            ts.append(t[m])
            for n in _DRIVE_ARRAYS:
                cols[n].append(np.asarray(getattr(v, n))[m])
        out = {"t": (np.concatenate(ts) if ts else np.zeros(0, np.int64)) * 1e-9}
        out.update({n: np.concatenate(c) if c else np.zeros(0) for n, c in cols.items()})
        return out
    # vibration: one array per channel
    ts, cols = [], {}
    for _, v in msgs:
        n = v.samples.shape[1]
        t = v.t0_ns + np.round(np.arange(n) * 1e9 / v.sample_rate).astype(np.int64)
        m = (t >= lo) & (t <= hi)
        ts.append(t[m])
        for ch, row in zip(v.channels, v.samples):
            cols.setdefault(ch, []).append(row[m])
    out = {"t": (np.concatenate(ts) if ts else np.zeros(0, np.int64)) * 1e-9}
    out.update({ch: np.concatenate(c) for ch, c in cols.items()})
    return out
