"""The kernel's shared trigonometry (issue 18 item 2) computes what the model says.

``dynamics.rhs`` evaluates one cos/sin pair for both bearings of a shaft when
their cage ratios are equal, and one for the static transmission error and
the pinion's eccentricity when their angles are the same float; otherwise
each gets its own.  Checked against the independent per-bearing
``_bearing_force`` (its own cage angle) and the closed-form DTE, with equal
and with unequal cage ratios / STE angles, at seeded random loaded states.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mgs_gearbox import dynamics as dyn
from mgs_gearbox.drivetrain import Drivetrain
from mgs_gearbox.params import DrivetrainParams, input_bearing, output_bearing

R = dataclasses.replace


def _states(dt, rng, n=40):
    """Random states with every bearing mass 1-8 um beyond its clearance (rollers loaded)."""
    for _ in range(n):
        x = np.zeros(dyn.NSTATE)
        x[:4] = rng.uniform(-20.0, 20.0, 4)
        x[4:8] = rng.normal(0.0, 20e-6, 4)
        for j in range(4):
            a = rng.uniform(0.0, 2.0 * math.pi)
            r = dt.BR[j, dyn.B_GAM] + rng.uniform(1e-6, 8e-6)
            x[8 + 2 * j:10 + 2 * j] = r * math.cos(a), r * math.sin(a)
        x[16:22] = rng.normal(0.0, 5e-6, 6)
        x[dyn.NDOF:] = rng.normal(0.0, 1.0, dyn.NDOF) * np.r_[[100.0] * 4, [1e-3] * 18]
        yield x


@pytest.mark.parametrize("params", [
    DrivetrainParams(),                                                   # equal cage ratios
    DrivetrainParams(bearing2=R(input_bearing(), R=0.07),                # unequal on both shafts
                     bearing4=R(output_bearing(), r=0.03)),
], ids=["equal-cage-ratios", "unequal-cage-ratios"])
def test_bearing_forces_in_rhs_equal_the_per_bearing_force(params):
    """Bearing j's force in rhs, m_b (a - a without that bearing), equals
    _bearing_force(j, x_b, y_b, theta_shaft) within 1e-9 of the bearing's load scale
    (round-off of the difference of two accelerations: ~1e-13)."""
    dt = Drivetrain(params)
    tb = dt.table(0.0)
    U = np.array([2.0, 0.0, 5.0])
    dx = np.empty(dyn.NSTATE)
    dx0 = np.empty(dyn.NSTATE)
    aux = np.empty(dyn.NAUX)
    rng = np.random.default_rng(18)
    checked = 0
    for x in _states(dt, rng):
        dyn.rhs(x, U, dt.P, dt.BR, dt.RC, dt.RS, tb, dx, aux)
        for j in range(4):
            br = dt.BR.copy()
            br[j, dyn.B_KB] = 0.0
            dyn.rhs(x, U, dt.P, br, dt.RC, dt.RS, tb, dx0, aux)
            ix = dyn.NDOF + 8 + 2 * j
            got = (dx[ix:ix + 2] - dx0[ix:ix + 2]) * dt.BR[j, dyn.B_M]
            th = x[1] if j < 2 else -x[2]
            want = np.array(dyn._bearing_force(j, x[8 + 2 * j], x[9 + 2 * j], th,
                                               dt.P, dt.BR, dt.RC, dt.RS))
            scale = dt.BR[j, dyn.B_KB] * (8e-6) ** 1.5
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * scale)
            checked += np.any(want != 0.0)
    assert checked >= 100          # the rollers were loaded in most cases


@pytest.mark.parametrize("order, phase", [(1.0, 0.0), (2.0, 0.0), (1.0, 0.3)],
                         ids=["shared-angle", "ste-order-2", "pinion-phase"])
def test_dte_uses_its_own_ste_angle(order, phase):
    """aux DTE = r_bp theta_p - r_bg theta_g + y_p - y_g - (e0 + e_r sin(n_e theta_p)) within
    1e-18 m, whether the STE angle n_e theta_p equals the pinion's theta_p + phi_p (shared
    cos/sin) or not; and the pinion's acceleration uses theta_p + phi_p (checked by the
    DTE being independent of phi_p, the acceleration not)."""
    base = DrivetrainParams()
    p = R(base, mesh=R(base.mesh, ste_order=order, ste_amplitude=8e-6),
          pinion=R(base.pinion, phase=phase))
    dt = Drivetrain(p)
    tb = dt.table(0.0)
    dx = np.empty(dyn.NSTATE)
    aux = np.empty(dyn.NAUX)
    rng = np.random.default_rng(5)
    for x in _states(dt, rng, 20):
        dyn.rhs(x, np.zeros(3), dt.P, dt.BR, dt.RC, dt.RS, tb, dx, aux)
        e = p.mesh.ste_mean + p.mesh.ste_amplitude * math.sin(order * x[1])
        d = dt.r_bp * x[1] - dt.r_bg * x[2] + x[5] - x[7] - e
        assert aux[2] == pytest.approx(d, rel=0, abs=1e-18)


def test_pinion_phase_enters_the_pinion_acceleration():
    """With phi_p = 0.3 the pinion's angular acceleration differs from phi_p = 0 at the same
    state (the eccentric pinion uses its own angle, not the STE's shared one)."""
    base = DrivetrainParams()
    a = Drivetrain(base)
    b = Drivetrain(R(base, pinion=R(base.pinion, phase=0.3)))
    tb = a.table(0.0)
    x = next(_states(a, np.random.default_rng(3), 1))
    out = []
    for dt in (a, b):
        dx = np.empty(dyn.NSTATE)
        aux = np.empty(dyn.NAUX)
        dyn.rhs(x, np.zeros(3), dt.P, dt.BR, dt.RC, dt.RS, tb, dx, aux)
        out.append(dx[dyn.NDOF + 1])
    assert abs(out[0] - out[1]) > 1e-6 * abs(out[0])
