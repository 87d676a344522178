"""The contract every lock-step participant's pure model fulfils.

A model is advanced by the schedule one *exchange step* at a time (Jacobi:
DESIGN.md, "Time and the lock-step protocol").  At step k it holds the other
models' outputs stamped ``t_k = k * dt_ns`` and returns its own outputs
stamped ``t_{k+1}``.  Models never read a clock; time is passed in as integer
nanoseconds.

Port names (the keys of ``inputs`` / returned outputs) and their values:

==================  =========================================  =================
port                value                                      produced by
==================  =========================================  =================
``speed_ref``       float, motor speed reference [rad/s]       scenario
``load_torque``     float, brake torque on output shaft [N*m]  scenario
``crack_depth``     float, pinion crack depth ratio [-]        scenario
``torque_ref``      float, torque reference [N*m] (torque mode) scenario
``command``         ``mgs_controller.CurrentCommand``          controller
``drive``           ``mgs_motor.DriveFrame``                   motor
``drivetrain``      ``mgs_gearbox.DrivetrainState``            gearbox
``vibration``       ``mgs_gearbox.VibrationFrame``             gearbox
==================  =========================================  =================

Scenario ports are evaluated by the schedule at ``t_k`` and passed to every
model that declares them in ``inputs``.
"""
from __future__ import annotations

from typing import Any, Mapping, Protocol, Tuple


class SteppedModel(Protocol):
    """A pure model that the lock-step schedule advances.

    Attributes
    ----------
    name : str
        The participant's name ("controller", "motor", "gearbox", ...).
    inputs : tuple of str
        Ports read at every step (other models' outputs or scenario ports).
    outputs : tuple of str
        Ports written at every step.
    """

    name: str
    inputs: Tuple[str, ...]
    outputs: Tuple[str, ...]

    def initial_state(self) -> Any:
        """The state at t = 0."""

    def initial_outputs(self, state: Any) -> Mapping[str, Any]:
        """The outputs stamped t_0, from the initial state."""

    def step(self, state: Any, inputs: Mapping[str, Any], t_ns: int,
             dt_ns: int) -> Tuple[Any, Mapping[str, Any]]:
        """Advance from ``t_ns`` to ``t_ns + dt_ns``.

        Returns the new state and the outputs stamped ``t_ns + dt_ns``.
        Must not mutate ``state`` in place if the caller keeps it (return a
        new object or document that the state is owned by the model).
        Raises ``FloatingPointError`` naming the quantity and the time when
        the state diverges (NaN, beyond a physical bound), ``ValueError`` for
        an input it refuses.
        """
