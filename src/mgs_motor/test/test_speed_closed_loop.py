"""Speed loop (PI, SMC) with the real drive on a rigid inertia, in the Jacobi lock-step.

The load model is the small helper ``RigidInertia``: J dω/dt = T_e - T_L - B ω (Eq. 6
without the lateral terms), integrated exactly over each drive sample (T_e held per
sample).  It produces ``RigidState`` objects with the DrivetrainState attribute names the
models read.  Schedule (mgs_twin/lockstep/model.py, Jacobi): at step k every model sees the others'
outputs stamped t_k, so the torque reaches the inertia ≈ 2.5 exchange steps after the
speed it responds to (see mgs_controller.speed_loop docstring).
"""
import math
from dataclasses import dataclass

import numpy as np
import pytest

from mgs_controller.speed_loop import SpeedController, SpeedLoopParams
from mgs_motor.drive import Drive
from mgs_motor.params import PmsmParams

RPM = 2.0 * math.pi / 60.0
W_REF = 1000.0 * RPM  # 104.72 rad/s


@dataclass(frozen=True)
class RigidState:
    motor_angle: float = 0.0
    motor_speed: float = 0.0
    rotor_x: float = 0.0
    rotor_y: float = 0.0


class RigidInertia:
    """J dω/dt = T_e - T_L - B ω [kg·m², N·m, N·m·s/rad]; exact per held-torque sample."""

    def __init__(self, j: float, b: float = 1e-3):
        self.j, self.b = j, b

    def step(self, st: RigidState, frame, t_load: float, dt: float) -> RigidState:
        tq = np.asarray(frame.torque)
        h = dt / tq.size
        tau = self.j / self.b
        e = math.exp(-h / tau)
        w, th = st.motor_speed, st.motor_angle
        for t_e in tq:
            w_inf = (t_e - t_load) / self.b
            th += w_inf * h + (w - w_inf) * tau * (1.0 - e)
            w = w_inf + (w - w_inf) * e
        return RigidState(th, w)


def simulate(kind, j, dt_ns, t_end, t_load_on, load=5.0):
    ctl, drv, mech = SpeedController(SpeedLoopParams(kind=kind)), Drive(), RigidInertia(j)
    cs, ds, ms = ctl.initial_state(), drv.initial_state(), RigidState()
    cmd = ctl.initial_outputs(cs)["command"]
    frame = drv.initial_outputs(ds)["drive"]
    n = int(round(t_end * 1e9 / dt_ns))
    w = np.zeros(n + 1)
    iq = np.zeros(n + 1)
    for k in range(n):
        t_ns = k * dt_ns
        t_l = load if t_ns * 1e-9 >= t_load_on else 0.0
        cs, oc = ctl.step(cs, {"drivetrain": ms, "speed_ref": W_REF}, t_ns, dt_ns)
        ds, od = drv.step(ds, {"command": cmd, "drivetrain": ms}, t_ns, dt_ns)
        ms = mech.step(ms, frame, t_l, dt_ns * 1e-9)
        cmd, frame = oc["command"], od["drive"]
        w[k + 1], iq[k + 1] = ms.motor_speed, cmd.iq_ref
    return np.arange(n + 1) * dt_ns * 1e-9, w, iq


def last_outside(t, w, band):
    idx = np.nonzero(np.abs(w - W_REF) > band)[0]
    return t[idx[-1] + 1] if idx.size else t[0]


@pytest.mark.parametrize("dt_ns", [1_000_000, 100_000])
@pytest.mark.parametrize("j", [0.008, 0.063])
@pytest.mark.parametrize("kind", ["pi", "smc"])
def test_speed_step_and_load_step(kind, j, dt_ns):
    """Standstill -> 1000 rpm with the default gains on the motor's own J and on the twin's
    J_total: within 1 % before 1.0 s (measured 0.05 s / 0.55 s), error < 1e-5 relative at
    1.5 s (integral action; measured <= 6e-7) and no chattering of i_q* (peak-to-peak
    < 1 mA over the last 0.1 s before the load: sat(s/φ) replaces sgn).  Then a 5 N·m
    load step: the dip must be 0.5-10 rad/s (it is T_L/(J ω_c)-sized: 2-4 rad/s) and the
    speed back within 1 % of the reference in < 0.5 s; at the end the current carries the
    load, i_q* = (T_L + B ω)/K_t within 1 %."""
    t_on, t_end = 1.5, 2.2
    t, w, iq = simulate(kind, j, dt_ns, t_end, t_on)
    pre = t < t_on
    t_settle = last_outside(t[pre], w[pre], 0.01 * W_REF)
    err = abs(w[pre][-1] - W_REF) / W_REF
    post = ~pre
    dip = W_REF - w[post].min()
    t_rec = last_outside(t[post], w[post], 0.01 * W_REF) - t_on
    print(f"\n{kind} J={j} dt={dt_ns / 1e3:.0f}us: settle {t_settle:.3f} s, overshoot "
          f"{100 * (w[pre].max() / W_REF - 1):.2f} %, err(1.5 s) {err:.1e}; 5 N*m load: dip "
          f"{dip:.3f} rad/s ({100 * dip / W_REF:.2f} %), back within 1 % after {t_rec:.3f} s")
    assert t_settle < 1.0
    assert err < 1e-5
    assert np.ptp(iq[(t > t_on - 0.1) & pre]) < 1e-3
    assert 0.5 < dip < 10.0
    assert t_rec < 0.5
    kt = PmsmParams().torque_constant
    assert np.mean(iq[-50:]) == pytest.approx((5.0 + 1e-3 * W_REF) / kt, rel=0.01)


def test_ports_wire_together():
    """The controller's output port feeds the drive; both read ``drivetrain`` (model.py)."""
    ctl, drv = SpeedController(), Drive()
    assert ctl.outputs == ("command",) and "command" in drv.inputs
    assert "drivetrain" in ctl.inputs and "drivetrain" in drv.inputs and drv.outputs == ("drive",)
