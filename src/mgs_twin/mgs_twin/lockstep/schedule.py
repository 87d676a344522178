"""The Jacobi lock-step schedule, without ROS.

This module holds everything about *when* a model steps that does not depend
on how values travel: the wiring of ports between models, the operating
schedule (scenario plus run-time events), the per-participant stepping rule
(:class:`ParticipantCore`, which the ROS participant node wraps) and the
batch runner (:func:`run_batch`) that composes the same cores in the same
schedule in one loop.  A ROS run and a batch run therefore execute the same
code on the same inputs in the same order, and their outputs agree exactly.

Schedule (DESIGN.md): at step k every participant holds the others' outputs
stamped t_k = k * dt_ns, advances to t_{k+1}, and publishes outputs stamped
t_{k+1}.  A participant never steps past the horizon the coordinator grants.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from mgs_twin.scenario import SCENARIO_PORTS, Scenario


class WiringError(ValueError):
    """Models whose ports do not fit together (names the port and the models)."""


@dataclass(frozen=True)
class Wiring:
    """Who produces and who consumes each port."""

    producers: Dict[str, str]
    consumers: Dict[str, Tuple[str, ...]]

    def message_inputs(self, model) -> Tuple[str, ...]:
        """The inputs of ``model`` that other participants produce (cross a topic)."""
        return tuple(p for p in model.inputs if p not in SCENARIO_PORTS)


def wire(models: Sequence[Any], extra_consumers: Mapping[str, Sequence[str]] = ()) -> Wiring:
    """Check that every input has exactly one producer; ``extra_consumers``
    maps a consumer name (monitor, recorder) to the ports it reads."""
    producers: Dict[str, str] = {}
    names = [m.name for m in models]
    if len(set(names)) != len(names):
        raise WiringError(f"participant names must be unique, got {names}")
    for m in models:
        for p in m.outputs:
            if p in producers:
                raise WiringError(f"port {p!r} is produced by both {producers[p]!r} and {m.name!r}")
            if p in SCENARIO_PORTS:
                raise WiringError(f"port {p!r} of {m.name!r} is a scenario port")
            producers[p] = m.name
    consumers: Dict[str, List[str]] = {p: [] for p in producers}
    readers = [(m.name, m.inputs) for m in models] + [(n, tuple(ps)) for n, ps in dict(extra_consumers).items()]
    for name, inputs in readers:
        for p in inputs:
            if p in SCENARIO_PORTS:
                continue
            if p not in producers:
                raise WiringError(f"{name!r} reads port {p!r} but no participant produces it; "
                                  f"produced ports: {sorted(producers)}")
            consumers[p].append(name)
    return Wiring(producers=producers, consumers={p: tuple(c) for p, c in consumers.items()})


@dataclass(frozen=True)
class Event:
    """A run-time change of a scenario port, holding from ``effective_ns`` on."""

    effective_ns: int
    port: str
    value: float


class OperatingSchedule:
    """Scenario ports over time: the scenario's schedule, overridden by events.

    Events come from the coordinator (``set speed``, ``set load``, ``set crack``
    at run time); each holds from its effective time on.  Because the
    coordinator only grants events effective at or after every participant's
    progress, every participant sees the same value at the same step.
    """

    def __init__(self, scenario: Scenario, events: Iterable[Event] = ()):
        self.scenario = scenario
        self._events: Dict[str, List[Tuple[int, float]]] = {p: [] for p in SCENARIO_PORTS}
        for e in events:
            self.add(e)

    def add(self, event: Event) -> None:
        if event.port not in SCENARIO_PORTS:
            raise ValueError(f"unknown scenario port {event.port!r}; known: {sorted(SCENARIO_PORTS)}")
        lst = self._events[event.port]
        if lst and event.effective_ns < lst[-1][0]:
            raise ValueError(f"event for {event.port!r} at {event.effective_ns} ns is earlier than the "
                             f"last one at {lst[-1][0]} ns")
        lst.append((event.effective_ns, float(event.value)))

    @property
    def events(self) -> List[Event]:
        out = [Event(t, p, v) for p, lst in self._events.items() for t, v in lst]
        return sorted(out, key=lambda e: (e.effective_ns, e.port))

    def value(self, port: str, t_ns: int) -> float:
        lst = self._events[port]
        if lst:
            i = bisect.bisect_right(lst, (t_ns, float("inf")))
            if i:
                return lst[i - 1][1]
        return self.scenario.port_value(port, t_ns)


class ParticipantCore:
    """One participant's stepping rule, independent of transport.

    Holds the model's state and the inputs received, keyed by stamp.  The
    participant steps from t_k when it holds every message input stamped t_k
    and ``t_k + dt <= horizon``.  Outputs are stamped t_{k+1}.
    """

    def __init__(self, model, message_inputs: Sequence[str], schedule: OperatingSchedule,
                 dt_ns: int, end_ns: int):
        if dt_ns <= 0 or end_ns % dt_ns:
            raise ValueError(f"exchange step {dt_ns} ns must be positive and divide the end time {end_ns} ns")
        self.model = model
        self.name = model.name
        self.message_inputs = tuple(message_inputs)
        self.scenario_inputs = tuple(p for p in model.inputs if p in SCENARIO_PORTS)
        self.schedule = schedule
        self.dt_ns = dt_ns
        self.end_ns = end_ns
        self.t_ns = 0
        self.horizon_ns = 0
        self.state = model.initial_state()
        self._pending: Dict[str, Dict[int, Any]] = {p: {} for p in self.message_inputs}

    def initial_outputs(self) -> Mapping[str, Any]:
        return self.model.initial_outputs(self.state)

    def offer(self, port: str, stamp_ns: int, value: Any) -> None:
        """An input value stamped ``stamp_ns`` has arrived."""
        if stamp_ns < self.t_ns:
            raise ValueError(f"{self.name}: input {port!r} stamped {stamp_ns} ns is older than "
                             f"the participant's time {self.t_ns} ns")
        self._pending[port][stamp_ns] = value

    def can_step(self) -> bool:
        t = self.t_ns
        if t + self.dt_ns > self.horizon_ns or t >= self.end_ns:
            return False
        for p in self.message_inputs:
            if t not in self._pending[p]:
                return False
        return True

    def missing_inputs(self) -> List[str]:
        return [p for p in self.message_inputs if self.t_ns not in self._pending[p]]

    def step(self) -> Tuple[int, Mapping[str, Any]]:
        """Advance one exchange step; returns (stamp t_{k+1}, outputs)."""
        t = self.t_ns
        inputs: Dict[str, Any] = {p: self._pending[p].pop(t) for p in self.message_inputs}
        for p in self.scenario_inputs:
            inputs[p] = self.schedule.value(p, t)
        self.state, outputs = self.model.step(self.state, inputs, t, self.dt_ns)
        self.t_ns = t + self.dt_ns
        return self.t_ns, outputs


@dataclass
class BatchResult:
    """Outputs of a batch run: ``outputs[port]`` is a list of (stamp_ns, value)."""

    outputs: Dict[str, List[Tuple[int, Any]]] = field(default_factory=dict)
    steps: int = 0


def run_batch(models: Sequence[Any], scenario: Scenario, events: Iterable[Event] = (),
              n_steps: Optional[int] = None,
              sink: Optional[Callable[[str, int, Any], None]] = None,
              keep: Sequence[str] | None = None) -> BatchResult:
    """Run ``models`` in the Jacobi schedule without ROS.

    ``sink(port, stamp_ns, value)`` is called for every output (initial
    outputs stamped 0 included) in the order a ROS run would publish them;
    ``keep`` lists the ports whose values are kept in the result (all when
    None).
    """
    wiring = wire(models)
    schedule = OperatingSchedule(scenario, events)
    n = scenario.n_steps if n_steps is None else n_steps
    end_ns = scenario.step_ns * n
    cores = [ParticipantCore(m, wiring.message_inputs(m), schedule, scenario.step_ns, end_ns)
             for m in models]
    result = BatchResult(outputs={p: [] for p in wiring.producers})
    keep_set = set(wiring.producers if keep is None else keep)
    consumers = {p: [c for c in cores if p in c.message_inputs] for p in wiring.producers}

    def deliver(stamp: int, outputs: Mapping[str, Any]) -> None:
        for port, value in outputs.items():
            if sink is not None:
                sink(port, stamp, value)
            if port in keep_set:
                result.outputs[port].append((stamp, value))
            for c in consumers.get(port, ()):
                c.offer(port, stamp, value)

    for c in cores:
        c.horizon_ns = end_ns
        deliver(0, c.initial_outputs())
    for _ in range(n):
        for c in cores:
            if not c.can_step():
                raise RuntimeError(f"{c.name}: missing inputs {c.missing_inputs()} at {c.t_ns} ns")
        produced = [c.step() for c in cores]   # Jacobi: all step on inputs stamped t_k
        for stamp, outputs in produced:
            deliver(stamp, outputs)
        result.steps += 1
    return result
