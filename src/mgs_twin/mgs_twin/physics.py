"""The twin's physics participants, built for a scenario and a parameter set.

controller: the speed loop of ``mgs_controller`` (PI, Eq. 6', or SMC,
Eqs. 13-20, as the scenario's ``controller`` says); motor: the drive of
``mgs_motor`` (PMSM Eqs. 2-5 with the alpha-tuned current loop, Eqs. 7-12);
gearbox: the drivetrain of ``mgs_gearbox`` (Eqs. 6, 22-25, Appendices A-B).
Parameters are the packages' defaults (the paper's rig, Tables 1-2, with the
documented assumptions of notes/physics.md), then the scenario's choices
(controller kind, noise seed, crack depth at t = 0), then a parameter file's
overrides (:mod:`mgs_twin.config`).
"""
from __future__ import annotations

import math

from typing import Any, Mapping, Optional

from .scenario import Scenario


def default_params(name: str, scenario: Scenario) -> Any:
    """The parameter dataclass of participant ``name`` for ``scenario``."""
    if name == "controller":
        from mgs_controller.speed_loop import SpeedLoopParams
        return SpeedLoopParams(kind=scenario.controller)
    if name == "motor":
        from mgs_motor.params import DriveParams
        return DriveParams(seed=scenario.seed)
    if name == "gearbox":
        from mgs_gearbox.params import DrivetrainParams
        return DrivetrainParams(initial_crack_depth=scenario.port_value("crack_depth", 0))
    raise ValueError(f"no physics model for participant {name!r}")


def effective_params(name: str, scenario: Scenario, overrides: Optional[Mapping[str, Any]] = None,
                     where: Optional[str] = None) -> Any:
    """The parameters participant ``name`` runs with: defaults, scenario, ``overrides``
    (``where`` names the source in errors)."""
    params = default_params(name, scenario)
    if overrides:
        from .config import apply_overrides
        params = apply_overrides(params, overrides, where or name)
    return params


def check_consistency(scenario: Scenario, parameters: Optional[Mapping[str, Mapping[str, Any]]] = None,
                      where: str = "parameters") -> None:
    """Raise ValueError when the participants' effective parameters contradict each other.

    The speed loop's current limit must not exceed the drive's: the drive rejects
    every command beyond ``CurrentLoopParams.i_max`` and holds the last one it
    accepted, so a saturated speed loop would stall the motor (mgs_motor.drive).
    """
    parameters = parameters or {}
    ctl = effective_params("controller", scenario, parameters.get("controller"), f"{where}: controller")
    mot = effective_params("motor", scenario, parameters.get("motor"), f"{where}: motor")
    top = max((e.speed_rpm for e in scenario.schedule if e.speed_rpm is not None), default=0.0)
    if getattr(ctl, "kind", "pi") != "torque" and top * 2 * math.pi / 60 > ctl.max_speed * (1 + 1e-12):
        raise ValueError(f"{where}: the scenario asks for {top:g} rpm, beyond the speed loop's max_speed = "
                         f"{ctl.max_speed:.4g} rad/s ({ctl.max_speed * 60 / (2 * math.pi):g} rpm), which "
                         f"rejects such a reference (the motor would not move): raise controller max_speed "
                         f"in the parameter set")
    if ctl.iq_max > mot.current.i_max:
        raise ValueError(f"{where}: controller iq_max = {ctl.iq_max!r} A exceeds the drive's current limit "
                         f"motor current.i_max = {mot.current.i_max!r} A: every saturated command would be "
                         f"rejected and the motor would stall; keep iq_max <= i_max")


def build(name: str, scenario: Scenario, overrides: Optional[Mapping[str, Any]] = None):
    """The model of participant ``name`` for ``scenario`` with parameter ``overrides``."""
    params = effective_params(name, scenario, overrides)
    if name == "controller":
        from mgs_controller.speed_loop import SpeedController
        return SpeedController(params)
    if name == "motor":
        from mgs_motor.drive import Drive
        return Drive(params)
    from mgs_gearbox.drivetrain import Drivetrain
    return Drivetrain(params)
