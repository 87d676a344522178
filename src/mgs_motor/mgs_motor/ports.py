"""Values the drive exchanges on the lock-step schedule (see mgs_twin/lockstep/model.py)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DriveFrame:
    """Port ``drive``: the drive's samples within one exchange step.

    The drive samples at its control period ``sample_period_ns``; sample j is
    at ``t0_ns + j * sample_period_ns`` (j = 0..n-1).  For the frame produced
    by the step [t_k, t_{k+1}] the samples are at t_k + Ts, ..., t_{k+1}, so
    ``t0_ns = t_k + Ts`` and the last sample is at the frame's stamp t_{k+1}.

    Attributes (arrays of shape (n,), float64)
    ----------
    i_a, i_b, i_c : phase currents [A] (Eq. 1, inverse Park/Clarke).
    i_d, i_q : d-q currents [A].
    u_d, u_q : d-q voltages applied by the inverter [V].
    torque : electromagnetic torque T_e [N*m] (Eq. 4).
    omega_e : electrical angular speed used by the drive [rad/s] (Eq. 5).
    ump_x, ump_y : float, unbalanced magnetic pull k_e (X2, Y2) on the rotor
        centre [N] at the rotor displacement of the step's ``drivetrain``
        input, i.e. at t_k, one step before the frame's stamp, in the
        gearbox's fixed X, Y axes (Eq. 22); reported for the record.
    ump_stiffness : float, the linear UMP stiffness k_e [N/m] in force over
        the next step: the gearbox applies F_UMP = k_e (X2, Y2) at every
        substep of its integrator.  Why not the force: the rotor's lateral
        mode (~500 Hz) lies at the Nyquist rate of a 1 ms exchange, and a UMP
        force sampled and held per exchange step pumped it until the rotor
        reached the air gap at t = 0.36 s (measured, default scenario); the
        slowly varying coefficient crosses the topic, the fast feedback stays
        inside one solver (DESIGN.md: stiff links never cross a topic).
    """

    t0_ns: int
    sample_period_ns: int
    i_a: np.ndarray
    i_b: np.ndarray
    i_c: np.ndarray
    i_d: np.ndarray
    i_q: np.ndarray
    u_d: np.ndarray
    u_q: np.ndarray
    torque: np.ndarray
    omega_e: np.ndarray
    ump_x: float
    ump_y: float
    ump_stiffness: float = 0.0
