"""Which model each participant of the twin runs.

``physics="full"`` is the twin: the speed loop (mgs_controller), the drive
(mgs_motor) and the drivetrain (mgs_gearbox).  ``physics="trivial"`` swaps
in the trivial models of :mod:`mgs_twin.lockstep.trivial` to measure or test the
protocol alone.
"""
from __future__ import annotations

from typing import Any, List, Mapping, Optional, Sequence

from mgs_twin.scenario import Scenario

KNOWN_PARTICIPANTS = ("controller", "motor", "gearbox")
PHYSICS = ("full", "trivial")


def _trivial(name: str, scenario: Scenario, overrides=None):
    from mgs_twin.lockstep import trivial
    return {"controller": trivial.TrivialController, "motor": trivial.TrivialDrive,
            "gearbox": trivial.TrivialGearbox}[name]()


def _full(name: str, scenario: Scenario, overrides=None):
    from mgs_twin import physics
    return physics.build(name, scenario, overrides)


def build_models(names: Sequence[str], scenario: Scenario, physics: str = "full",
                 parameters: Optional[Mapping[str, Mapping[str, Any]]] = None) -> List[Any]:
    """The models of participants ``names`` for ``scenario``; ``parameters`` maps a
    participant to its parameter overrides (:mod:`mgs_twin.config`)."""
    if physics not in PHYSICS:
        raise ValueError(f"physics must be one of {list(PHYSICS)}, got {physics!r}")
    unknown = [n for n in names if n not in KNOWN_PARTICIPANTS]
    if unknown:
        raise ValueError(f"unknown participants {unknown}; the twin knows {list(KNOWN_PARTICIPANTS)}")
    make = _trivial if physics == "trivial" else _full
    parameters = parameters or {}
    if physics == "full":
        from mgs_twin.physics import check_consistency
        check_consistency(scenario, parameters)
    return [make(n, scenario, parameters.get(n)) for n in names]
