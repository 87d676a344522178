"""Physics checks of the lateral-torsional kernel (mgs_gearbox.dynamics).

Static deflection and bearing reactions against a hand calculation, free
vibration against the linearised eigenvalues, and energy conservation.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.optimize

from mgs_gearbox import dynamics as dyn
from mgs_gearbox import modes
from mgs_gearbox.drivetrain import Drivetrain
from mgs_gearbox.mesh_table import mesh_table
from mgs_gearbox.geometry import GearPairParams
from mgs_gearbox.params import (DrivetrainParams,
                                HubParams, MeshParams, MotorRotorParams, input_bearing, output_bearing)

R = dataclasses.replace


def test_static_deflection_and_bearing_reactions(constant_table):
    """Constant input torque, brake inertia clamped: F_n = T / r_bp, DTE = b + F_n / k,
    bearing reactions from the lever zeta (Eqs. 23-25).  Tolerance 1 %: the solve is
    converged to 1e-10 relative, so the only approximations are none (exact balance)."""
    T = 4.0     # [N*m] motor torque
    p = DrivetrainParams(
        motor=MotorRotorParams(eccentricity=0.0),
        pinion=HubParams(m=2.328, J=0.0195, eccentricity=0.0),
        gear=HubParams(m=3.937, J=0.0614, eccentricity=0.0),
        mesh=MeshParams(ste_amplitude=0.0))
    dt = Drivetrain(p, mesh_table_fn=constant_table())
    tb = dt.table(0.0)
    U = np.array([T, 0.0, 0.0])
    free = [0, 1, 2] + list(range(4, dyn.NDOF))        # theta_O clamped at 0
    mass = np.diag(dt.linear_model.M)
    dx = np.empty(dyn.NSTATE)
    aux = np.empty(dyn.NAUX)

    def res(z):
        x = np.zeros(dyn.NSTATE)
        x[free] = z * 1e-5
        dyn.rhs(x, U, dt.P, dt.BR, dt.RC, dt.RS, tb, dx, aux)
        return (dx[dyn.NDOF:][free] * mass[free])

    # starting guess from the hand calculation (the solve must still converge)
    F0 = T / dt.r_bp
    zi, zo = p.input_shaft.zeta, p.output_shaft.zeta
    sag = modes.static_bearing_sag(dt.P, dt.BR, dt.RC, dt.RS,
                                   extra_load=[(1 - zi) * F0, zi * F0, -(1 - zo) * F0, -zo * F0])
    x0 = np.zeros(dyn.NSTATE)
    x0[8:16] = sag.ravel()
    x0[5] = 0.5 * (sag[0, 1] + sag[1, 1]) - (F0 + p.pinion.m * p.gravity) / p.input_shaft.k
    x0[7] = 0.5 * (sag[2, 1] + sag[3, 1]) + (F0 - p.gear.m * p.gravity) / p.output_shaft.k
    x0[16:dyn.NDOF] = dt.initial_state().x[16:dyn.NDOF]
    x0[2] = T * dt.r_bg / dt.r_bp / p.output_coupling.k
    x0[1] = (F0 / dt.k_mean + p.mesh.half_backlash + dt.r_bg * x0[2] - x0[5] + x0[7]) / dt.r_bp
    x0[0] = x0[1] + T / p.input_coupling.k
    z0 = x0[free] / 1e-5
    sol = scipy.optimize.root(res, z0, method="hybr", options={"xtol": 1e-14})
    assert np.max(np.abs(res(sol.x))) < 1e-6     # [N] force residual
    x = np.zeros(dyn.NSTATE)
    x[free] = sol.x * 1e-5
    dyn.rhs(x, U, dt.P, dt.BR, dt.RC, dt.RS, tb, dx, aux)
    F_hand = T / dt.r_bp
    k = tb[0, 0]
    g = p.gravity
    assert aux[0] == pytest.approx(F_hand, rel=1e-2)
    assert aux[2] == pytest.approx(p.mesh.half_backlash + F_hand / k, rel=1e-2)
    assert aux[3] == pytest.approx(T, rel=1e-2)
    assert aux[4] == pytest.approx(T * dt.r_bg / dt.r_bp, rel=1e-2)
    z = p.input_shaft.zeta
    zo = p.output_shaft.zeta
    mb = p.bearing1.m
    hand = [mb * g + (1 - z) * (F_hand + p.pinion.m * g),
            mb * g + z * (F_hand + p.pinion.m * g),
            mb * g - (1 - zo) * (F_hand - p.gear.m * g),
            mb * g - zo * (F_hand - p.gear.m * g)]
    for j in range(4):
        fx, fy = dyn._bearing_force(j, x[8 + 2 * j], x[9 + 2 * j], x[1 if j < 2 else 2],
                                    dt.P, dt.BR, dt.RC, dt.RS)
        assert fy == pytest.approx(hand[j], rel=1e-2), f"bearing {j + 1}"
        assert abs(fx) < 1e-2 * abs(hand[j])


def _linear_params(no_damping):
    """Nonlinearities off: linear bearings, no backlash, no eccentricity, undamped, no gravity."""
    lin = dict(model="linear", k_linear=2e8)
    p = DrivetrainParams(
        motor=MotorRotorParams(eccentricity=0.0),
        pinion=HubParams(m=2.328, J=0.0195, eccentricity=0.0),
        gear=HubParams(m=3.937, J=0.0614, eccentricity=0.0),
        bearing1=R(input_bearing(), **lin), bearing2=R(input_bearing(), **lin),
        bearing3=R(output_bearing(), **lin), bearing4=R(output_bearing(), **lin),
        mesh=MeshParams(half_backlash=0.0), gravity=0.0, cage_rotation=False)
    return no_damping(p)


def _zero_crossing_frequency(t, y):
    """Mean frequency [Hz] from the interpolated upward zero crossings of y(t)."""
    i = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    return (len(tc) - 1) / (tc[-1] - tc[0])


@pytest.mark.parametrize("mode", [1, 4, 8, 12, 16, 21])
def test_free_vibration_matches_linearised_modes(mode, no_damping, constant_table):
    """Start in eigenvector ``mode`` of (K, M): the simulated modal coordinate oscillates
    at that eigenfrequency within 1 % (RK4 at h = 10 us has a phase error (w h)^4/120
    < 3e-4 even for the 6.4 kHz mode) and stays in that mode (other modes < 1e-3)."""
    p = _linear_params(no_damping)
    dt = Drivetrain(p, mesh_table_fn=constant_table())
    lin = dt.linear_model
    w2, V = np.linalg.eigh(np.diag(1 / np.sqrt(np.diag(lin.M))) @ lin.K
                           @ np.diag(1 / np.sqrt(np.diag(lin.M))))
    Phi = np.diag(1 / np.sqrt(np.diag(lin.M))) @ V        # M-orthonormal modes
    f_lin = math.sqrt(w2[mode]) / (2 * math.pi)
    x = np.zeros(dyn.NSTATE)
    x[:dyn.NDOF] = 1e-6 * Phi[:, mode] / np.max(np.abs(Phi[:, mode]))
    tb = dt.table(0.0)
    n_chunk, n_steps = 2, int(round(40 / f_lin / dt.h / 2))    # ~40 periods
    out = np.empty((dyn.NCHAN, 0))
    aux = np.empty(dyn.NAUX)
    U = np.zeros(3)
    eta = np.empty((n_steps + 1, dyn.NDOF))
    q0 = Phi.T @ lin.M @ x[:dyn.NDOF]
    eta[0] = q0
    for s in range(n_steps):
        dyn.advance(x, n_chunk, dt.h, dt.P, dt.BR, dt.RC, dt.RS, tb, U, n_chunk + 1, out, aux)
        eta[s + 1] = Phi.T @ lin.M @ x[:dyn.NDOF]
    t = np.arange(n_steps + 1) * n_chunk * dt.h
    f_sim = _zero_crossing_frequency(t, eta[:, mode])
    assert f_sim == pytest.approx(f_lin, rel=1e-2)
    others = np.delete(np.abs(eta), mode, axis=1).max()
    assert others < 1e-3 * abs(q0[mode])


def test_energy_conserved_without_damping(no_damping, constant_table):
    """Damping, friction, STE and cage rotation off, constant mesh stiffness; spinning
    at 100 rad/s with eccentric hubs, Harsha bearings with clearance, backlash and
    gravity, released 5 um off equilibrium: total mechanical energy conserved within
    1e-4 relative over 0.1 s -- and, stricter, within 1e-4 of the vibration energy
    E0 - E_equilibrium alone (the spin energy is 5 orders larger).  Run at h = 2.5 us:
    the drift is RK4's own dissipation, shrinking as h^5 (measured 3.3e-3, 9.5e-5,
    2.8e-6 of the vibration energy at 10, 5, 2.5 us), so the model is conservative."""
    p = no_damping(DrivetrainParams(initial_speed=100.0, cage_rotation=False,
                                    integrator=R(DrivetrainParams().integrator, substep=2.5e-6)))
    dt = Drivetrain(p, mesh_table_fn=constant_table())
    x = np.array(dt.initial_state().x)
    rng = np.random.default_rng(7)
    x[4:dyn.NDOF] += 5e-6 * rng.standard_normal(dyn.NDOF - 4)
    tb = dt.table(0.0)
    E_eq = dyn.mechanical_energy(np.array(dt.initial_state().x), dt.P, dt.BR, dt.RC, dt.RS, tb)
    E0 = dyn.mechanical_energy(x, dt.P, dt.BR, dt.RC, dt.RS, tb)
    E_vib = E0 - E_eq
    assert E_vib > 0
    out = np.empty((dyn.NCHAN, 0))
    aux = np.empty(dyn.NAUX)
    worst = 0.0
    n_chunk = 100
    for _ in range(int(round(0.1 / dt.h)) // n_chunk):
        bad, _s = dyn.advance(x, n_chunk, dt.h, dt.P, dt.BR, dt.RC, dt.RS, tb, np.zeros(4),
                              n_chunk + 1, out, aux)
        assert bad == -1
        worst = max(worst, abs(dyn.mechanical_energy(x, dt.P, dt.BR, dt.RC, dt.RS, tb) - E0))
    assert worst < 1e-4 * abs(E0)
    assert worst < 1e-4 * E_vib


def _loaded_state(dt, theta_p, rng):
    """A state in contact (delta = b + 1 um) at pinion angle theta_p, random velocities."""
    x = np.zeros(dyn.NSTATE)
    x[1] = theta_p
    x[2] = (dt.r_bp * theta_p - dt.P[dyn.P_BL] - 1e-6) / dt.r_bg
    x[dyn.NDOF:] = rng.standard_normal(dyn.NDOF) * np.r_[[1.0] * 4, [1e-3] * 18]
    x[dyn.NDOF + 1] += 150.0
    x[dyn.NDOF + 2] += 150.0 * dt.r_bp / dt.r_bg
    return x


@pytest.mark.parametrize("law", ["constant", "benedict_kelley", "xu"])
def test_friction_only_dissipates_and_reverses_at_the_pitch_point(law):
    """Appendix B friction: (1) its power M (a_fric - a_nofric) . v is <= 0 for 200 seeded
    random loaded states (round-off tolerance 1e-9 W); (2) in single contact the pinion
    friction torque changes sign where the contact passes the pitch point P
    (s_p = L_N1P), i.e. where the sliding velocity w_p s_p - w_g s_g changes sign."""
    rng = np.random.default_rng(3)
    base = DrivetrainParams(mesh=MeshParams(friction_law=law, mu=0.05), gravity=0.0)
    fr = Drivetrain(base)
    nf = Drivetrain(R(base, mesh=R(base.mesh, friction_law="none")))
    tb = fr.table(0.0)
    M = np.diag(fr.linear_model.M)
    dx1, dx0, aux = np.empty(dyn.NSTATE), np.empty(dyn.NSTATE), np.empty(dyn.NAUX)
    U = np.zeros(3)
    for th in rng.uniform(0, 2 * math.pi, 200):
        x = _loaded_state(fr, th, rng)
        dyn.rhs(x, U, fr.P, fr.BR, fr.RC, fr.RS, tb, dx1, aux)
        dyn.rhs(x, U, nf.P, nf.BR, nf.RC, nf.RS, tb, dx0, aux)
        power = np.sum(M * (dx1 - dx0)[dyn.NDOF:] * x[dyn.NDOF:])
        assert power <= 1e-9
    # sign of the friction torque on the pinion along one mesh cycle, rigid rolling
    mt = mesh_table(GearPairParams())
    L_N1P = fr.geometry.L_N1P
    signs = []
    for i in range(mt.points_per_mesh_cycle):
        if mt.share[i, 1] > 0:          # skip double contact
            continue
        x = _loaded_state(fr, mt.phi[i], rng)
        x[dyn.NDOF:] = 0.0
        x[dyn.NDOF + 1] = 150.0
        x[dyn.NDOF + 2] = 150.0 * fr.r_bp / fr.r_bg
        dyn.rhs(x, U, fr.P, fr.BR, fr.RC, fr.RS, tb, dx1, aux)
        dyn.rhs(x, U, nf.P, nf.BR, nf.RC, nf.RS, tb, dx0, aux)
        tq = (dx1 - dx0)[dyn.NDOF + 1] * M[1]
        if abs(mt.s_pinion[i, 0] - L_N1P) > 2 * mt.dphi * fr.r_bp:   # away from the band
            signs.append((mt.s_pinion[i, 0] > L_N1P, np.sign(tq)))
    before = {s for after, s in signs if not after}
    after = {s for a, s in signs if a}
    assert len(before) == 1 and len(after) == 1 and before != after


def test_xu_friction_coefficient_closed_form():
    """Xu et al. 2007 regression (dynamics.xu_friction) against the formula evaluated here
    (coefficients typed again from the paper) at P_h = 1 GPa, SR = 0.3, V_e = 10 m/s,
    eta0 = 10 cP, R = 10 mm, S = 0.5 um: mu = 0.0210 (physics.md: ~0.02-0.024); zero at the
    pitch point (SR = 0) and without load; along SR the EHL traction curve: rising to a
    maximum near SR ~ 0.4-0.8 and falling past it (thermal softening of the film)."""
    e_star = 210e9 / (2 * (1 - 0.28 ** 2))
    R_eff, p_h = 0.01, 1.0                          # [m], [GPa]
    w = (p_h * 1e9) ** 2 * math.pi * R_eff / e_star    # load per face width giving p_h [N/m]
    s_p = s_g = 2 * R_eff                             # R = s_p s_g / (s_p + s_g)
    v_e, sr = 10.0, 0.3
    v_s = sr * v_e
    v_1, v_2 = v_e + v_s / 2, v_e - v_s / 2
    x = sr * p_h * math.log10(10.0)
    f = -8.916465 - 0.354068 * x + 2.812084 * math.exp(-x) + 0.620305 * math.exp(0.5)
    expected = (math.exp(f) * p_h ** 1.03303 * sr ** 1.036077 * v_e ** -0.100601 * 10.0 ** 0.752755
                * R_eff ** -0.390958)
    mu = dyn.xu_friction(w, s_p, s_g, v_1, v_2, v_s, e_star, 10.0, 0.5e-6, 0.01)
    assert mu == pytest.approx(expected, rel=1e-12)
    assert mu == pytest.approx(0.0210, abs=5e-4)
    assert dyn.xu_friction(w, s_p, s_g, v_e, v_e, 0.0, e_star, 10.0, 0.5e-6, 0.01) == 0.0
    assert dyn.xu_friction(0.0, s_p, s_g, v_1, v_2, v_s, e_star, 10.0, 0.5e-6, 0.01) == 0.0
    mus = [dyn.xu_friction(w, s_p, s_g, v_e, v_e, s * v_e, e_star, 10.0, 0.5e-6, 0.01)
           for s in (0.05, 0.1, 0.2, 0.4, 0.8)]
    assert np.all(np.diff(mus[:4]) > 0) and mus[4] < mus[3]
