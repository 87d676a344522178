"""Bring-your-own node: put your own code in place of one of the twin's participants.

The twin's participants ("controller", "motor", "gearbox") are pure models
stepped by the lock-step protocol (:mod:`mgs_twin.lockstep.protocol`): at step k a
participant holds its inputs stamped t_k, advances to t_{k+1} and publishes
its outputs stamped t_{k+1}; the coordinator grants how far it may go.  Your
code joins the same protocol, so the twin waits for it like for any
participant and a test of it is deterministic.  Two ways to write it:

1. A *SteppedModel*-like object (``mgs_twin/lockstep/model.py``): attributes
   ``name``, ``inputs``, ``outputs`` and methods ``initial_state()``,
   ``initial_outputs(state)``, ``step(state, inputs, t_ns, dt_ns) ->
   (state, outputs)``.  It is wrapped in a
   :class:`mgs_twin.lockstep.schedule.ParticipantCore` and a
   :class:`mgs_twin.lockstep.protocol.ParticipantNode` unchanged.
2. A step callback, with the :func:`lockstep_participant` decorator::

       @lockstep_participant("controller", inputs=("drivetrain", "speed_ref"),
                             outputs=("command",),
                             initial={"command": CurrentCommand(0.0)})
       def my_step(inputs, t_s, dt_s):
           return {"command": CurrentCommand(my_pi(inputs["speed_ref"],
                                                   inputs["drivetrain"].motor_speed))}

   The callback receives *decoded* inputs (the port value types of
   ``mgs_controller.ports``, ``mgs_motor.ports``, ``mgs_gearbox.ports``;
   scenario ports ``speed_ref`` [rad/s], ``load_torque`` [N*m],
   ``crack_depth`` [-] as floats) and returns the outputs stamped
   t_s + dt_s.  It may keep state in a closure or an object of yours.

In the test's process, pass the object to the harness
(``mgs_twin(replace={"controller": model})``).  In *another* process (your
real executable), call :func:`run_participant` there: it reads the twin's
wiring from the file named by the environment variable ``MGS_TWIN_WIRING``
and the domain from ``ROS_DOMAIN_ID`` (both set by ``TwinHandle.env()`` /
``TwinHandle.spawn()``), and spins one :class:`~mgs_twin.lockstep.protocol.ParticipantNode`
until the coordinator stops the run.  The coordinator only needs the node's
``lockstep/progress`` reports, so it does not matter which process it is in.

An exception raised in your step ends the run at once with a message naming
the participant, the exception and the simulated time.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Tuple

WIRING_ENV = "MGS_TWIN_WIRING"


class AdapterError(ValueError):
    """A user participant that does not fit the twin (names what is wrong)."""


class CallbackParticipant:
    """A SteppedModel made of a step callback (see :func:`lockstep_participant`).

    ``step_fn(inputs, t_s, dt_s) -> outputs``: inputs and outputs are mappings
    of port name -> port value; ``t_s`` is the step's start t_k [s], ``dt_s``
    the exchange step [s]; the outputs are stamped t_k + dt.  ``initial`` is
    the outputs stamped t_0 (every consumer needs a value at t_0).
    """

    def __init__(self, name: str, inputs: Sequence[str], outputs: Sequence[str],
                 step_fn: Callable[[Mapping[str, Any], float, float], Mapping[str, Any]],
                 initial: Mapping[str, Any]):
        self.name = name
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.step_fn = step_fn
        missing = [p for p in self.outputs if p not in initial]
        if missing:
            raise AdapterError(f"participant {name!r}: initial outputs lack {missing} "
                               f"(every output needs a value stamped t = 0)")
        self._initial = dict(initial)

    def initial_state(self) -> None:
        return None

    def initial_outputs(self, state: None) -> Mapping[str, Any]:
        return dict(self._initial)

    def step(self, state: None, inputs: Mapping[str, Any], t_ns: int, dt_ns: int) -> Tuple[None, Mapping[str, Any]]:
        out = self.step_fn(inputs, t_ns * 1e-9, dt_ns * 1e-9)
        if not isinstance(out, Mapping):
            raise TypeError(f"step callback of {self.name!r} returned {type(out).__name__}, "
                            f"expected a mapping of {list(self.outputs)}")
        missing = [p for p in self.outputs if p not in out]
        if missing:
            raise KeyError(f"step callback of {self.name!r} did not return outputs {missing}")
        return None, out


def lockstep_participant(name: str, *, inputs: Sequence[str], outputs: Sequence[str],
                         initial: Mapping[str, Any]) -> Callable[[Callable], CallbackParticipant]:
    """Decorator: a step callback ``fn(inputs, t_s, dt_s) -> outputs`` becomes a
    participant model (:class:`CallbackParticipant`) the twin can step."""
    def wrap(fn: Callable) -> CallbackParticipant:
        return CallbackParticipant(name, inputs, outputs, fn, initial)
    return wrap


@dataclass(frozen=True)
class External:
    """A participant that runs in another process (started by the test or CI).

    ``inputs``/``outputs`` default to those of the twin's own participant of
    that name; declare them when your node reads or writes other ports.
    """

    inputs: Optional[Tuple[str, ...]] = None
    outputs: Optional[Tuple[str, ...]] = None


def check_model(model: Any, name: Optional[str] = None) -> None:
    """Raise :class:`AdapterError` naming what ``model`` lacks to be a participant."""
    from mgs_twin.wire.conversions import PORTS
    from ..scenario import SCENARIO_PORTS
    missing = [a for a in ("name", "inputs", "outputs", "initial_state", "initial_outputs", "step")
               if not hasattr(model, a)]
    if missing:
        raise AdapterError(f"{type(model).__name__} is not a participant model: it lacks {missing} "
                           f"(see mgs_twin/lockstep/model.py, or use mgs_twin.testing.lockstep_participant)")
    if name is not None and model.name != name:
        raise AdapterError(f"the model given for participant {name!r} is named {model.name!r}")
    bad_out = [p for p in model.outputs if p not in PORTS]
    bad_in = [p for p in model.inputs if p not in PORTS and p not in SCENARIO_PORTS]
    if bad_out or bad_in:
        raise AdapterError(f"participant {model.name!r}: unknown ports {bad_in + bad_out}; topic ports "
                           f"{sorted(PORTS)}, scenario ports (inputs only) {sorted(SCENARIO_PORTS)}")


def write_wiring(path: Path, spec_json: str, ports: Mapping[str, Tuple[Sequence[str], Sequence[str]]],
                 listeners: Mapping[str, Sequence[str]]) -> None:
    """The file :func:`run_participant` reads: the twin's spec, every
    participant's (inputs, outputs) and the listeners' ports."""
    Path(path).write_text(json.dumps({
        "spec": spec_json,
        "ports": {n: {"inputs": list(i), "outputs": list(o)} for n, (i, o) in ports.items()},
        "listeners": {n: list(p) for n, p in listeners.items()}}))


def expected_subscribers(outputs: Sequence[str], ports: Mapping[str, Tuple[Sequence[str], Sequence[str]]],
                         listeners: Mapping[str, Sequence[str]]) -> Dict[str, int]:
    """How many subscriptions each output must match before the participant is
    ready: its consumers among the participants plus the listeners."""
    from ..scenario import SCENARIO_PORTS
    out = {}
    for p in outputs:
        if p in SCENARIO_PORTS:
            continue
        out[p] = (sum(p in ins for ins, _ in ports.values())
                  + sum(p in ps for ps in listeners.values()))
    return out


def make_node(model: Any, scenario, ports: Mapping[str, Tuple[Sequence[str], Sequence[str]]],
              listeners: Mapping[str, Sequence[str]], *, namespace: str = "mgs", context=None,
              window_steps: Optional[int] = None):
    """The :class:`~mgs_twin.lockstep.protocol.ParticipantNode` that steps ``model`` in the twin
    whose participants have ``ports`` (name -> (inputs, outputs))."""
    from mgs_twin.lockstep.protocol import DEFAULT_WINDOW_STEPS, ParticipantNode
    from ..scenario import SCENARIO_PORTS
    from mgs_twin.lockstep.schedule import OperatingSchedule, ParticipantCore
    check_model(model)
    if model.name not in ports:
        raise AdapterError(f"the twin has no participant {model.name!r}; it has {sorted(ports)}")
    want_in, want_out = ports[model.name]
    if tuple(model.outputs) != tuple(want_out) or set(model.inputs) != set(want_in):
        raise AdapterError(f"participant {model.name!r} was declared with inputs {list(want_in)} and "
                           f"outputs {list(want_out)}, but the model has inputs {list(model.inputs)} "
                           f"and outputs {list(model.outputs)}")
    core = ParticipantCore(model, tuple(p for p in model.inputs if p not in SCENARIO_PORTS),
                           OperatingSchedule(scenario), scenario.step_ns, scenario.duration_ns)
    return ParticipantNode(core, expected_subscribers(model.outputs, ports, listeners),
                           namespace=namespace, context=context,
                           window_steps=DEFAULT_WINDOW_STEPS if window_steps is None else window_steps)


def run_participant(model: Any, wiring: Optional[os.PathLike] = None, *,
                    startup_timeout_s: float = 60.0) -> int:
    """Run ``model`` as a participant of a twin in *this* process until the
    coordinator stops the run.

    ``wiring`` is the file the harness wrote (default: ``$MGS_TWIN_WIRING``);
    the ROS domain is ``$ROS_DOMAIN_ID``.  Returns 0 when the run was stopped
    normally, 1 when the model failed (the coordinator has the message), 2
    when no coordinator granted a first step within ``startup_timeout_s``.
    """
    import rclpy
    from mgs_twin.guard.shm import ros_context
    from rclpy.experimental import EventsExecutor

    from mgs_twin.lockstep.runtime import TwinSpec

    path = wiring if wiring is not None else os.environ.get(WIRING_ENV)
    if not path:
        raise AdapterError(f"no wiring file: pass wiring= or set ${WIRING_ENV} "
                           f"(TwinHandle.env() / TwinHandle.spawn() set it)")
    d = json.loads(Path(path).read_text())
    spec = TwinSpec.from_json(d["spec"])
    ports = {n: (tuple(v["inputs"]), tuple(v["outputs"])) for n, v in d["ports"].items()}
    ctx = ros_context()
    try:
        node = make_node(model, spec.scenario, ports, d["listeners"], namespace=spec.namespace,
                         context=ctx, window_steps=spec.window_steps)
        ex = EventsExecutor(context=ctx)
        from mgs_twin.lockstep.protocol import watch
        watch(ex, node)
        t0 = time.monotonic()
        while not node.done.done():
            ex.spin_once(timeout_sec=0.1)
            if not node._started and time.monotonic() - t0 > startup_timeout_s:
                node.get_logger().error(f"no grant from a coordinator within {startup_timeout_s:g} s")
                return 2
        for _ in range(10):              # let the last report go out
            ex.spin_once(timeout_sec=0.01)
        return 0 if node.done.result() is not None else 1
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)
