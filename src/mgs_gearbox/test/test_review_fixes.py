"""Regression tests of the gearbox physics review (docs/design.md, "Review fixes (gearbox)").

1. Contact positions across the mesh-cycle start: analytic (Appendix B), each
   load share on its own tooth, friction reversing only at the pitch point.
2. The gear turns clockwise: its unbalance (and the cage of bearings 3, 4) too.
3. The mesh force never pulls the teeth together (no tensile damping force).
4. motor_speed is the mean over the exchange step (encoder M-method): the
   mesh-frequency ripple reaches the drive attenuated by |sinc(f_m dt)|.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mgs_gearbox import dynamics as dyn
from mgs_gearbox.drivetrain import Drivetrain
from mgs_gearbox.geometry import GearPairParams
from mgs_gearbox.mesh_table import contacts, mesh_table
from mgs_gearbox.params import (DrivetrainParams, HubParams, MeshParams, input_bearing,
                                output_bearing)
from mgs_motor.ports import DriveFrame

R = dataclasses.replace
ND = dyn.NDOF


def drive(torque: float) -> DriveFrame:
    """A one-sample drive frame with electromagnetic torque ``torque`` [N*m]."""
    z = np.zeros(1)
    return DriveFrame(t0_ns=0, sample_period_ns=100_000, i_a=z, i_b=z, i_c=z, i_d=z,
                      i_q=z, u_d=z, u_q=z, torque=np.array([torque]), omega_e=z,
                      ump_x=0.0, ump_y=0.0, ump_stiffness=0.0)


# ---------------------------------------------------------------- finding 1
def test_contact_positions_analytic_and_friction_reverses_only_at_the_pitch_point():
    """Fine sweep (16 points per grid cell) over one mesh cycle and across both of its
    ends: (a) the kernel's contact positions equal the analytic ones of their own tooth,
    s_j = L_N1A + r_bp (phi - j theta_m), within 1e-12 m, and the shares sum to 1
    (1e-12); the numpy twin ``mesh_table.contacts`` agrees (1e-12); (b) the friction
    force on the pinion from rhs equals the per-tooth sum -mu L_i |F_n| tanh(v_i/v_b)
    at those positions (1e-9 relative), and the friction direction on each tooth is
    sign(s_j - L_N1P): it flips only where the tooth passes the pitch point; (c) the
    net friction force keeps the recess sign across the cycle start (the interpolated
    arms of the old kernel put ~70 % of the load on the approach side there)."""
    base = DrivetrainParams(gravity=0.0, mesh=MeshParams(friction_law="constant", mu=0.05,
                                                         ste_amplitude=0.0),
                            pinion=HubParams(m=2.328, J=0.0195, eccentricity=0.0),
                            gear=HubParams(m=3.937, J=0.0614, eccentricity=0.0))
    fr = Drivetrain(base)
    nf = Drivetrain(R(base, mesh=R(base.mesh, friction_law="none")))
    g = fr.geometry
    mt = mesh_table(GearPairParams(), points_per_mesh_cycle=base.points_per_mesh_cycle)
    tb = fr.table(0.0)
    th_m = g.mesh_angle
    c = 7                                                    # any cycle
    dphi = mt.dphi
    phis = np.concatenate([
        np.linspace(c * th_m - 3 * dphi, c * th_m + 3 * dphi, 97),
        np.linspace(c * th_m, (c + 1) * th_m, 64 * 16 + 1),
        np.linspace((c + 1) * th_m - 3 * dphi, (c + 1) * th_m + 3 * dphi, 97)])
    w_p = 150.0
    w_g = w_p * fr.r_bp / fr.r_bg                           # rigid rolling
    mu, vb = base.mesh.mu, base.mesh.v_band
    dx1, dx0, aux = np.empty(dyn.NSTATE), np.empty(dyn.NSTATE), np.empty(dyn.NAUX)
    U = np.zeros(3)
    phis = phis + 1.234e-7               # off the grid points (tooth labels unambiguous)
    k_np, sh_np, sp_np, sg_np = contacts(mt, phis)
    flips = {}
    net_sign_near_start = set()
    for n, phi in enumerate(phis):
        k, s0, s1, s2, p0, p1, p2 = dyn.mesh_contacts(phi, fr.P, tb)
        shares = np.array([s0, s1, s2])
        sp = np.array([p0, p1, p2])
        j_last = math.floor(phi / th_m)                     # tooth that entered last
        teeth = np.array([j_last + 1, j_last, j_last - 1])
        np.testing.assert_allclose(sp, g.L_N1A + fr.r_bp * (phi - teeth * th_m), rtol=0,
                                   atol=1e-12)
        assert shares.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(shares >= 0)
        np.testing.assert_allclose(sh_np[n], shares, atol=1e-12)
        np.testing.assert_allclose(sp_np[n], sp, atol=1e-12)
        np.testing.assert_allclose(sg_np[n], g.L_N1N2 - sp, atol=1e-12)
        assert k_np[n] == pytest.approx(k, rel=1e-12)
        # friction from the kernel: loaded state, rigid rolling, no lateral motion
        x = np.zeros(dyn.NSTATE)
        x[1] = phi
        x[2] = (fr.r_bp * phi - fr.P[dyn.P_BL] - 1e-6) / fr.r_bg
        x[ND + 1] = w_p
        x[ND + 2] = w_g
        dyn.rhs(x, U, fr.P, fr.BR, fr.RC, fr.RS, tb, dx1, aux)
        Fn = aux[0]
        dyn.rhs(x, U, nf.P, nf.BR, nf.RC, nf.RS, tb, dx0, aux)
        Ffx = (dx1 - dx0)[ND + 4] * base.pinion.m           # friction x force on the pinion
        vrel = -(sp * w_p - (g.L_N1N2 - sp) * w_g)
        Fi = -mu * shares * abs(Fn) * np.tanh(vrel / vb)
        assert Ffx == pytest.approx(Fi.sum(), rel=1e-9, abs=1e-9)
        for j, s, sh, f in zip(teeth, sp, shares, Fi):
            if sh > 0 and abs(s - g.L_N1P) > 1e-6:
                assert np.sign(f) == np.sign(s - g.L_N1P)
                flips.setdefault(j, set()).add(bool(f > 0))
        if min(abs(phi - c * th_m), abs(phi - (c + 1) * th_m)) <= 3 * dphi:
            net_sign_near_start.add(bool(Ffx > 0))
    assert net_sign_near_start == {True}                    # recess tooth dominates
    assert any(v == {False, True} for v in flips.values())  # a tooth crossing P seen


# ---------------------------------------------------------------- finding 2
def test_gear_unbalance_orbits_clockwise_pinion_counter_clockwise():
    """(a) Free hubs (no deflection, open backlash, gravity off): the unbalance
    acceleration e w^2 points to the mass centre at phi_p + theta_p on the pinion and
    at phi_g - theta_g on the gear (1e-9 rad).  (b) Spinning 0.4 s at 150 rad/s, teeth
    in the backlash: the hub orbits at 1x are counter-clockwise on the pinion and
    clockwise on the gear (the other-sense component < 20 % of the dominant one; linear
    isotropic bearings, so the forced orbit is circular in the sense of the unbalance)."""
    lin_in = R(input_bearing(), model="linear")
    lin_out = R(output_bearing(), model="linear")
    p = DrivetrainParams(gravity=0.0, initial_speed=150.0,
                         bearing1=lin_in, bearing2=lin_in, bearing3=lin_out, bearing4=lin_out,
                         pinion=HubParams(m=2.328, J=0.0195, eccentricity=20e-6, phase=0.3),
                         gear=HubParams(m=3.937, J=0.0614, eccentricity=20e-6, phase=1.1),
                         mesh=MeshParams(friction_law="none", ste_amplitude=0.0))
    m = Drivetrain(p)
    tb = m.table(0.0)
    dx, aux = np.empty(dyn.NSTATE), np.empty(dyn.NAUX)
    for th in np.linspace(0.0, 2 * math.pi, 13):
        x = np.zeros(dyn.NSTATE)
        x[0] = x[1] = th                                     # couplings unstrained
        x[2] = x[3] = m.r_bp * th / m.r_bg                   # delta = 0: in the backlash
        x[ND + 0] = x[ND + 1] = 150.0
        x[ND + 2] = x[ND + 3] = 150.0 * m.r_bp / m.r_bg
        dyn.rhs(x, np.zeros(3), m.P, m.BR, m.RC, m.RS, tb, dx, aux)
        assert aux[0] == 0.0
        for ia, (ax, ay), want in ((1, dx[ND + 4:ND + 6], 0.3 + x[1]),
                                   (2, dx[ND + 6:ND + 8], 1.1 - x[2])):
            assert math.hypot(ax, ay) == pytest.approx(20e-6 * x[ND + ia] ** 2, rel=1e-9)
            err = math.remainder(math.atan2(ay, ax) - want, 2 * math.pi)
            assert abs(err) < 1e-9
    # orbit sense over time, no load: the teeth stay in the backlash
    s = m.initial_state()
    xs, ts, ths = [], [], []
    for k in range(400):
        s, o = m.step(s, {"drive": drive(0.0), "load_torque": 0.0, "crack_depth": 0.0},
                      k * 1_000_000, 1_000_000)
        v = o["vibration"]
        xs.append(v.samples[[v.channels.index(c) for c in
                             ("pinion_x", "pinion_y", "gear_x", "gear_y")]])
        ths.append((s.x[1], s.x[2]))
    X = np.concatenate(xs, axis=1)
    X = X - X.mean(axis=1, keepdims=True)
    t = np.arange(X.shape[1]) / p.integrator.sample_rate
    for (ix, iy), w, sense in (((0, 1), 150.0, +1), ((2, 3), 150.0 * m.r_bp / m.r_bg, -1)):
        z = X[ix] + 1j * X[iy]
        ccw = abs(np.mean(z * np.exp(-1j * w * t)))
        cw = abs(np.mean(z * np.exp(1j * w * t)))
        dom, other = (ccw, cw) if sense > 0 else (cw, ccw)
        assert dom > 0 and other < 0.2 * dom, (ix, ccw, cw)


def test_energy_conserved_with_the_gear_unbalance_clockwise(no_damping, constant_table):
    """Conservative model (damping, friction, STE, cage off), large eccentricities
    (50 um, both hubs) so the unbalance terms dominate: energy conserved within 1e-4 of
    the vibration energy over 50 ms at h = 2.5 us (rhs and mechanical_energy agree on
    the gear's mass-centre angle phi_g - theta_g; with the old +theta_g in only one of
    them the drift is O(1) of it)."""
    p = no_damping(DrivetrainParams(
        initial_speed=150.0, cage_rotation=False,
        pinion=HubParams(m=2.328, J=0.0195, eccentricity=50e-6, phase=0.4),
        gear=HubParams(m=3.937, J=0.0614, eccentricity=50e-6, phase=2.0),
        integrator=R(DrivetrainParams().integrator, substep=2.5e-6)))
    m = Drivetrain(p, mesh_table_fn=constant_table())
    x = np.array(m.initial_state().x)
    tb = m.table(0.0)
    rng = np.random.default_rng(11)
    E_eq = dyn.mechanical_energy(x, m.P, m.BR, m.RC, m.RS, tb)
    x[4:ND] += 3e-6 * rng.standard_normal(ND - 4)
    E0 = dyn.mechanical_energy(x, m.P, m.BR, m.RC, m.RS, tb)
    E_vib = E0 - E_eq
    assert E_vib > 0
    out, aux = np.empty((dyn.NCHAN, 0)), np.empty(dyn.NAUX)
    worst = 0.0
    for _ in range(200):
        bad, _s = dyn.advance(x, 100, m.h, m.P, m.BR, m.RC, m.RS, tb, np.zeros(3), 101,
                              out, aux)
        assert bad == -1
        worst = max(worst, abs(dyn.mechanical_energy(x, m.P, m.BR, m.RC, m.RS, tb) - E0))
    assert worst < 1e-4 * E_vib


# ---------------------------------------------------------------- finding 3
@pytest.mark.parametrize("flank", [+1, -1])
def test_separating_impulse_gives_no_tensile_mesh_force(flank):
    """Teeth pressed 2 um into contact (drive flank, or back flank for flank = -1) and
    separated by a relative velocity of 0.5 m/s along the line of action: k f + c
    d(delta)/dt would be tensile (checked), the mesh force is 0 instead; integrating
    substep by substep through the separation, F_n never has the tensile sign
    (F_n >= 0 while delta > b, <= 0 while delta < -b, 0 in the gap)."""
    p = DrivetrainParams(gravity=0.0, mesh=MeshParams(friction_law="none", ste_amplitude=0.0))
    m = Drivetrain(p)
    tb = m.table(0.0)
    b = m.P[dyn.P_BL]
    x = np.zeros(dyn.NSTATE)
    x[0] = x[1] = 0.123
    x[2] = x[3] = (m.r_bp * x[1] - flank * (b + 2e-6)) / m.r_bg
    x[ND + 0] = x[ND + 1] = 100.0
    x[ND + 2] = x[ND + 3] = (m.r_bp * 100.0 + flank * 0.5) / m.r_bg   # d(delta)/dt = -0.5 flank
    dx, aux = np.empty(dyn.NSTATE), np.empty(dyn.NAUX)
    dyn.rhs(x, np.zeros(3), m.P, m.BR, m.RC, m.RS, tb, dx, aux)
    k = aux[1]
    unclamped = k * flank * 2e-6 + 2 * m.P[dyn.P_XI] * math.sqrt(k * m.P[dyn.P_ME]) * (-0.5 * flank)
    assert flank * unclamped < -1e3                      # the old law pulled (> 1 kN)
    assert aux[0] == 0.0
    out = np.empty((dyn.NCHAN, 0))
    seen_gap = False
    for _ in range(400):                                 # 4 ms at 10 us
        bad, _s = dyn.advance(x, 1, m.h, m.P, m.BR, m.RC, m.RS, tb, np.zeros(3), 2, out, aux)
        assert bad == -1
        Fn, d = aux[0], aux[2]
        if d > b:
            assert Fn >= 0.0
        elif d < -b:
            assert Fn <= 0.0
        else:
            assert Fn == 0.0
            seen_gap = True
    assert seen_gap


# ---------------------------------------------------------------- finding 4
def test_motor_speed_is_the_step_mean_attenuating_mesh_ripple_by_sinc(constant_table):
    """Constant mesh stiffness and a pure mesh-order STE e_r sin(z1 theta_p), e_r = 1 um
    (a pure f_m excitation; friction off), loaded (50 N m brake, balancing drive torque)
    at 100 rad/s (f_m = 875 Hz, above the 500 Hz Nyquist rate of 1 ms), settled 0.5 s:
    the ripple A cos(z1 theta_p + phase) of the instantaneous motor speed (fit at 20 kHz
    over 0.25 s) and of the reported 1 ms motor_speed (fit at the step mid-points) have
    the ratio |sinc(f_m dt)| = 0.139 within 5 % (measured 0.4 %; the instantaneous
    speed, reported before, aliases the ripple unattenuated to 125 Hz); the reported
    value is exactly (theta_m(t_k+1) - theta_m(t_k)) / dt (1e-12)."""
    T_b, w0 = 50.0, 100.0
    p = DrivetrainParams(initial_speed=w0,
                         mesh=MeshParams(friction_law="none", ste_amplitude=1e-6, ste_order=55.0))
    m = Drivetrain(p, mesh_table_fn=constant_table())
    ratio = m.r_bp / m.r_bg
    U = {"drive": drive(T_b * ratio + p.motor.B * w0), "load_torque": T_b, "crack_depth": 0.0}
    settle_ns, T = 500_000_000, 0.25
    s_settled, _o = m.step(m.initial_state(), U, 0, settle_ns)
    # fine run: instantaneous speed and pinion angle every 50 us
    fine_ns = 50_000
    s = s_settled
    w_inst, th_p, f_n = [s.x[ND]], [s.x[1]], []
    for k in range(int(round(T * 1e9 / fine_ns))):
        s, o = m.step(s, U, settle_ns + k * fine_ns, fine_ns)
        w_inst.append(s.x[ND])
        th_p.append(s.x[1])
        f_n.append(o["drivetrain"].mesh_force)
    assert min(f_n) > 0.0                                # in contact throughout: linear
    w_inst, th_p = np.array(w_inst), np.array(th_p)
    t = np.arange(w_inst.size) * fine_ns * 1e-9
    # reported 1 ms means from the same settled state
    dt_ns = 1_000_000
    s = s_settled
    rep = []
    for k in range(int(round(T * 1e9 / dt_ns))):
        s0 = s
        s, o = m.step(s, U, settle_ns + k * dt_ns, dt_ns)
        assert o["drivetrain"].motor_speed == pytest.approx((s.x[0] - s0.x[0]) / 1e-3,
                                                            rel=1e-12)
        rep.append(o["drivetrain"].motor_speed)
    rep = np.array(rep)
    t_mid = (np.arange(rep.size) + 0.5) * 1e-3
    th_mid = th_p[np.round(t_mid / (fine_ns * 1e-9)).astype(int)]

    def ripple(tt, y, th):
        tc = tt - tt.mean()
        A = np.column_stack([np.ones(tc.size), tc, tc ** 2, np.cos(55 * th), np.sin(55 * th)])
        coef = np.linalg.lstsq(A, y, rcond=None)[0]
        return math.hypot(coef[3], coef[4])

    a_inst = ripple(t, w_inst, th_p)
    a_rep = ripple(t_mid, rep, th_mid)
    f_m = 55 * (th_p[-1] - th_p[0]) / T / (2 * math.pi)
    assert 800.0 < f_m < 950.0
    expected = abs(np.sinc(f_m * 1e-3))                   # numpy sinc: sin(pi x)/(pi x)
    assert a_inst > 1e-3                                  # a real ripple to attenuate [rad/s]
    assert a_rep / a_inst == pytest.approx(expected, rel=0.05)
