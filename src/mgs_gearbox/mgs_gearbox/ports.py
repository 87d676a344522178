"""Values the gearbox exchanges on the lock-step schedule (see mgs_twin/lockstep/model.py)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np


@dataclass(frozen=True)
class DrivetrainState:
    """Port ``drivetrain``: the mechanical state at the step's stamp.

    Angles are absolute rotations [rad] (unwrapped), speeds [rad/s], all
    positive in the direction the motor drives.  Speeds are instantaneous at
    the stamp except ``motor_speed``.

    Attributes
    ----------
    motor_angle, motor_speed : motor rotor θ_m = θ_I (Eqs. 6, 23) and its speed,
        the mean over the exchange step (what an incremental encoder measures).
    rotor_x, rotor_y : motor rotor centre displacement X2, Y2 [m] (Eq. 22).
    pinion_angle, pinion_speed : pinion hub θ_p (Eq. 23).
    gear_angle, gear_speed : gear hub θ_g (Eq. 24).
    brake_angle, brake_speed : output inertia θ_O (Eq. 24).
    input_torque : input coupling torque k_I(θ_I-θ_p) + c_I(θ̇_I-θ̇_p) [N*m].
    output_torque : output coupling torque k_O(θ_g-θ_O) + c_O(θ̇_g-θ̇_O) [N*m].
    mesh_force : dynamic mesh force F_n along the line of action [N] (Eq. 25).
    dte : dynamic transmission error r_bp θ_p - r_bg θ_g + y_p - y_g - e(t) [m].
    mesh_stiffness : current TVMS value k(t) [N/m].
    crack_depth : pinion crack depth ratio in force [-].
    """

    motor_angle: float
    motor_speed: float
    rotor_x: float
    rotor_y: float
    pinion_angle: float
    pinion_speed: float
    gear_angle: float
    gear_speed: float
    brake_angle: float
    brake_speed: float
    input_torque: float
    output_torque: float
    mesh_force: float
    dte: float
    mesh_stiffness: float
    crack_depth: float


@dataclass(frozen=True)
class VibrationFrame:
    """Port ``vibration``: multi-channel samples within one exchange step.

    Sample j of every channel is at ``t0_ns + j * 1e9 / sample_rate``.  For
    the step [t_k, t_{k+1}] the samples are at t_k + Ts, ..., t_{k+1}.

    Attributes
    ----------
    t0_ns : int, stamp of the first sample [ns].
    sample_rate : float [Hz] (>= 20 kHz).
    channels : tuple of str, channel names, e.g. "bearing1_y_acc".
    units : tuple of str, one per channel, e.g. "m/s^2", "m".
    samples : ndarray, shape (len(channels), n), float64.
    """

    t0_ns: int
    sample_rate: float
    channels: Tuple[str, ...]
    units: Tuple[str, ...]
    samples: np.ndarray
