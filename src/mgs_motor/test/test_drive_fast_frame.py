"""The default drive's compiled frame (mgs_motor.drive._frame_sample): the phase currents
(Eq. 1) and the torque (Eq. 4) of each control period computed inside the compiled loop
equal, bit for bit, what the vectorised ``transforms.dq_to_abc`` and
``pmsm.electromagnetic_torque`` give for the same currents and angles; the parameters'
cached constants follow a replaced ``Drive.params``."""
import dataclasses

import numpy as np

from mgs_controller.current_loop import CurrentLoopParams
from mgs_controller.ports import CurrentCommand
from mgs_controller.transforms import dq_to_abc
from mgs_motor import pmsm
from mgs_motor.drive import Drive, _frame_sample
from mgs_motor.params import DriveParams

MS = 1_000_000  # 1 ms in ns


@dataclasses.dataclass(frozen=True)
class Rotor:
    motor_angle: float
    motor_speed: float
    rotor_x: float = 0.0
    rotor_y: float = 0.0


def _vectorised(i_d, i_q, theta_k, w_m, ts, p):
    """The frame as Drive.step computes it on its general path."""
    n = i_d.size
    theta_e = p.n_p * (theta_k + w_m * (np.arange(1, n + 1) * ts))
    ia, ib, ic = dq_to_abc(i_d, i_q, theta_e)
    return ia, ib, ic, np.asarray(pmsm.electromagnetic_torque(i_d, i_q, p), dtype=float)


def test_frame_sample_equals_the_vectorised_transforms_bit_for_bit():
    p = DriveParams().motor
    rng = np.random.default_rng(7)
    ts = 1e-4
    for _ in range(200):
        n = int(rng.integers(1, 40))
        i_d = rng.normal(0.0, 5.0, n)
        i_q = rng.normal(0.0, 20.0, n)
        theta_k = float(rng.uniform(-1e4, 1e4))       # long runs: large unwrapped angles
        w_m = float(rng.uniform(-400.0, 400.0))
        ref = _vectorised(i_d, i_q, theta_k, w_m, ts, p)
        got = [np.empty(n) for _ in range(4)]
        for j in range(n):
            _frame_sample(j, i_d[j], i_q[j], float(p.n_p) * (theta_k + w_m * ((j + 1.0) * ts)),
                          float(p.n_p), float(p.l_d), float(p.l_q), float(p.phi_f), *got)
        for name, r, g in zip(("i_a", "i_b", "i_c", "torque"), ref, got):
            assert np.array_equal(r, g), name           # exact: same operations, same order


def test_a_step_frame_equals_the_vectorised_frame_of_its_own_currents():
    drive = Drive()
    p = drive.params.motor
    st = drive.initial_state()
    w_m = 104.7
    for k in range(40):                                  # a current step, then settling
        t_ns = k * MS
        st, out = drive.step(st, {"command": CurrentCommand(12.0, -1.5),
                                  "drivetrain": Rotor(1.3 + w_m * t_ns * 1e-9, w_m)}, t_ns, MS)
        fr = out["drive"]
        ref = _vectorised(fr.i_d, fr.i_q, 1.3 + w_m * t_ns * 1e-9, w_m, drive.params.ts_ns * 1e-9, p)
        for name, r in zip(("i_a", "i_b", "i_c", "torque"), ref):
            assert np.array_equal(getattr(fr, name), r), (k, name)
        assert abs(fr.i_a + fr.i_b + fr.i_c).max() < 1e-12     # balanced star winding (Eq. 1)


def test_replaced_params_are_used_not_the_cached_constants():
    slow = DriveParams(current=CurrentLoopParams(alpha=500.0))
    drive = Drive()
    cmd = {"command": CurrentCommand(10.0, 0.0), "drivetrain": Rotor(0.0, 50.0)}
    _, before = drive.step(drive.initial_state(), cmd, 0, MS)
    drive.params = slow
    _, after = drive.step(drive.initial_state(), cmd, 0, MS)
    fresh = Drive(slow)
    _, ref = fresh.step(fresh.initial_state(), cmd, 0, MS)
    assert np.array_equal(after["drive"].i_q, ref["drive"].i_q)
    # the bandwidth changes the rise: the first period's current differs by far more than round-off
    assert abs(after["drive"].i_q[0] - before["drive"].i_q[0]) > 1e-3
