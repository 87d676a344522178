"""Trivial participants for the lock-step protocol's tests and benchmark.

They exchange the real port types with the real sizes (a drive frame of one
sample per 100 us, a vibration frame at 20 kHz) but their dynamics are a
proportional speed loop, a current lag and a rigid inertia: the protocol's
cost is measured without the physics' (bench/lockstep.py).  Not a model of
the rig.
"""
from __future__ import annotations

import math

import numpy as np

from mgs_controller.ports import CurrentCommand
from mgs_gearbox.ports import DrivetrainState, VibrationFrame
from mgs_motor.ports import DriveFrame

KT = 1.5 * 3 * 0.175        # torque constant 1.5 n_p phi_f [N*m/A] (Eq. 4, Table 1)
J_TOTAL = 0.063             # inertia seen by the motor [kg*m^2]
CONTROL_PERIOD_NS = 100_000
VIBRATION_RATE = 20_000.0


class TrivialController:
    name = "controller"
    inputs = ("drivetrain", "speed_ref")
    outputs = ("command",)

    def initial_state(self):
        return 0.0

    def initial_outputs(self, state):
        return {"command": CurrentCommand(0.0)}

    def step(self, state, inputs, t_ns, dt_ns):
        iq = 0.5 * (inputs["speed_ref"] - inputs["drivetrain"].motor_speed)
        return state, {"command": CurrentCommand(max(-20.0, min(20.0, iq)))}


class TrivialDrive:
    name = "motor"
    inputs = ("command", "drivetrain")
    outputs = ("drive",)

    def initial_state(self):
        return 0.0

    def _frame(self, t0_ns, iq):
        n = len(iq)
        z = np.zeros(n)
        return DriveFrame(t0_ns=t0_ns, sample_period_ns=CONTROL_PERIOD_NS, i_a=iq, i_b=-0.5 * iq,
                          i_c=-0.5 * iq, i_d=z, i_q=iq, u_d=z, u_q=z, torque=KT * iq, omega_e=z,
                          ump_x=0.0, ump_y=0.0)

    def initial_outputs(self, state):
        return {"drive": self._frame(0, np.zeros(1))}

    _decay = {}

    def step(self, state, inputs, t_ns, dt_ns):
        n = dt_ns // CONTROL_PERIOD_NS
        target = inputs["command"].iq_ref
        decay = self._decay.get(n)
        if decay is None:   # first-order lag at 1500 rad/s, sampled every control period
            decay = self._decay[n] = np.exp(-CONTROL_PERIOD_NS * 1e-9 * 1500.0 * np.arange(1, n + 1))
        iq = target + (state - target) * decay
        return float(iq[-1]), {"drive": self._frame(t_ns + CONTROL_PERIOD_NS, iq)}


class TrivialGearbox:
    name = "gearbox"
    inputs = ("drive", "load_torque", "crack_depth")
    outputs = ("drivetrain", "vibration")
    channels = ("bearing1_y_acc", "pinion_y")
    units = ("m/s^2", "m")

    def initial_state(self):
        return (0.0, 0.0)

    def _state(self, angle, speed, torque, crack):
        return DrivetrainState(motor_angle=angle, motor_speed=speed, rotor_x=0.0, rotor_y=0.0,
                               pinion_angle=angle, pinion_speed=speed, gear_angle=angle * 55 / 75,
                               gear_speed=speed * 55 / 75, brake_angle=angle * 55 / 75,
                               brake_speed=speed * 55 / 75, input_torque=torque,
                               output_torque=torque * 75 / 55, mesh_force=0.0, dte=0.0,
                               mesh_stiffness=0.0, crack_depth=crack)

    def initial_outputs(self, state):
        return {"drivetrain": self._state(0.0, 0.0, 0.0, 0.0),
                "vibration": VibrationFrame(0, VIBRATION_RATE, self.channels, self.units,
                                            np.zeros((2, 1)))}

    def step(self, state, inputs, t_ns, dt_ns):
        angle, speed = state
        torque = float(inputs["drive"].torque[-1])
        load = inputs["load_torque"] * 55 / 75
        dt = dt_ns * 1e-9
        speed_new = speed + (torque - load * math.tanh(speed / 1.0)) / J_TOTAL * dt
        angle_new = angle + 0.5 * (speed + speed_new) * dt
        n = int(round(dt * VIBRATION_RATE))
        phase = angle + speed * (np.arange(1, n + 1) / VIBRATION_RATE)
        samples = np.empty((2, n))
        np.sin(55 * phase, out=samples[0])
        np.cos(phase, out=samples[1])
        samples[1] *= 1e-6
        t0 = t_ns + int(round(1e9 / VIBRATION_RATE))
        return (angle_new, speed_new), {
            "drivetrain": self._state(angle_new, speed_new, torque, inputs["crack_depth"]),
            "vibration": VibrationFrame(t0, VIBRATION_RATE, self.channels, self.units, samples)}
