"""Values the controller exchanges on the lock-step schedule (see mgs_twin/lockstep/model.py)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CurrentCommand:
    """Port ``command``: the speed loop's current reference for the drive.

    Attributes
    ----------
    iq_ref : float
        q-axis current reference i_q* [A] (torque-producing; Eq. 6' or Eq. 20).
    id_ref : float
        d-axis current reference i_d* [A]; 0 for a surface PMSM (Section 2.2).
    """

    iq_ref: float
    id_ref: float = 0.0
