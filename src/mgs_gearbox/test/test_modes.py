"""Linearised modes and the substep choice (mgs_gearbox.modes)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mgs_gearbox import dynamics as dyn
from mgs_gearbox import modes
from mgs_gearbox.drivetrain import Drivetrain
from mgs_gearbox.params import (CouplingParams, DrivetrainParams, IntegratorParams,
                                MeshParams)

R = dataclasses.replace


def test_rigid_body_mode_and_frequency_range():
    """One free rotation (zero eigenvalue, < 1e-3 Hz numerically) and the fastest mode
    below 10 kHz for the Table 1/2 defaults (inertias 0.005-0.06 kg m^2 on 7e6-9e6
    N m/rad couplings put it at ~6 kHz)."""
    dt = Drivetrain(DrivetrainParams())
    f = modes.natural_frequencies(dt.linear_model)
    assert f[0] < 1e-3
    assert f[1] > 10.0
    assert 3e3 < f[-1] < 1e4


def test_torsional_chain_matches_two_inertia_formula():
    """Decoupled check: with the mesh removed (k_mean = 0) the brake J_O on k_O against the
    gear J_g is a two-inertia chain, f = sqrt(k_O (1/J_g + 1/J_O)) / 2 pi, exactly
    (tolerance 1e-9 relative: eigen-solver round-off)."""
    p = DrivetrainParams()
    dt = Drivetrain(p)
    lin = modes.linearise(dt.P, dt.BR, dt.RC, dt.RS, 0.0)
    f = modes.natural_frequencies(lin)
    k, Jg, JO = p.output_coupling.k, p.gear.J, p.brake.J
    f_hand = math.sqrt(k * (1 / Jg + 1 / JO)) / (2 * math.pi)
    assert np.min(np.abs(f - f_hand)) < 1e-9 * f_hand
    f_in = math.sqrt(p.input_coupling.k * (1 / p.motor.J + 1 / p.pinion.J)) / (2 * math.pi)
    assert np.min(np.abs(f - f_in)) < 1e-9 * f_in


def test_harsha_stiffness_matches_finite_difference():
    """Analytic bearing Jacobian equals the central difference of the kernel's force law
    within 1e-5 relative (difference step 1e-10 m on a 20 um loaded deflection)."""
    dt = Drivetrain(DrivetrainParams())
    xb, yb = 1e-6, -2.5e-5
    Kb = modes.harsha_stiffness(dt.P, dt.BR, dt.RC, dt.RS, 0, xb, yb)
    e = 1e-10
    fd = np.zeros((2, 2))
    for c, (dxx, dyy) in enumerate(((e, 0.0), (0.0, e))):
        fp = dyn._bearing_force(0, xb + dxx, yb + dyy, 0.0, dt.P, dt.BR, dt.RC, dt.RS)
        fm = dyn._bearing_force(0, xb - dxx, yb - dyy, 0.0, dt.P, dt.BR, dt.RC, dt.RS)
        fd[:, c] = -(np.array(fp) - np.array(fm)) / (2 * e)
    np.testing.assert_allclose(Kb, fd, rtol=1e-5, atol=1e-5 * np.abs(Kb).max())


def test_recommended_substep_and_default_is_stable():
    """The recommended substep divides the 50 us sample period, keeps |lambda h| <= 0.45
    and equals the default 10 us (|lambda h| ~ 0.4 < 2.78)."""
    dt = Drivetrain(DrivetrainParams())
    h = modes.recommend_substep(dt.linear_model, 50e-6)
    n = 50e-6 / h
    assert abs(n - round(n)) < 1e-9
    assert modes.max_eigenvalue_modulus(dt.linear_model) * h <= 0.45 + 1e-12
    assert h == pytest.approx(DrivetrainParams().integrator.substep, rel=1e-12)
    assert 0.2 < dt.stability < 0.6


def test_unstable_substep_refused_before_the_run():
    """A 100x stiffer input coupling puts a mode at |lambda| ~ 3.4e5 1/s: a 50 us substep
    (|lambda h| ~ 17) is refused with ValueError naming the substep."""
    p = DrivetrainParams(input_coupling=CouplingParams(k=9e8, c=17.0),
                         integrator=IntegratorParams(substep=50e-6))
    with pytest.raises(ValueError, match="substep"):
        Drivetrain(p)


def test_bad_parameters_name_field_value_and_range():
    with pytest.raises(ValueError, match=r"MeshParams.half_backlash = -1e-05: allowed range"):
        MeshParams(half_backlash=-1e-5)
    with pytest.raises(ValueError, match=r"IntegratorParams.substep = 3e-05"):
        IntegratorParams(substep=30e-6)      # does not divide the 50 us sample period
    with pytest.raises(ValueError, match="friction_law"):
        MeshParams(friction_law="stribeck")


def _clamped_static_equilibrium(dt, T, theta0):
    """Static equilibrium of the kernel (dyn.rhs) with motor torque T [N*m] and the
    brake angle clamped at theta0 r_bp / r_bg [rad]: the state (44,).  Solved here
    with scipy from a hand guess (as test_dynamics), independently of modes.py."""
    import scipy.optimize
    p = dt.params
    tb = dt.table(0.0)
    U = np.array([T, 0.0, 0.0])
    free = [0, 1, 2] + list(range(4, dyn.NDOF))        # theta_O clamped
    mass = np.diag(dt.linear_model.M)
    dx = np.empty(dyn.NSTATE)
    aux = np.empty(dyn.NAUX)
    base = np.zeros(dyn.NSTATE)
    base[3] = theta0 * dt.r_bp / dt.r_bg

    def res(z):
        x = base.copy()
        x[free] = z * 1e-5
        dyn.rhs(x, U, dt.P, dt.BR, dt.RC, dt.RS, tb, dx, aux)
        return dx[dyn.NDOF:][free] * mass[free]

    F0 = T / dt.r_bp
    zi, zo = p.input_shaft.zeta, p.output_shaft.zeta
    sag = modes.static_bearing_sag(dt.P, dt.BR, dt.RC, dt.RS,
                                   extra_load=[(1 - zi) * F0, zi * F0, -(1 - zo) * F0, -zo * F0])
    x0 = base.copy()
    x0[8:16] = sag.ravel()
    x0[5] = 0.5 * (sag[0, 1] + sag[1, 1]) - (F0 + p.pinion.m * p.gravity) / p.input_shaft.k
    x0[7] = 0.5 * (sag[2, 1] + sag[3, 1]) + (F0 - p.gear.m * p.gravity) / p.output_shaft.k
    x0[16:dyn.NDOF] = dt.initial_state().x[16:dyn.NDOF]
    x0[2] = base[3] + T * dt.r_bg / dt.r_bp / p.output_coupling.k
    x0[1] = (F0 / dt.k_mean + p.mesh.half_backlash + dt.r_bg * x0[2] - x0[5] + x0[7]) / dt.r_bp
    x0[0] = x0[1] + T / p.input_coupling.k
    sol = scipy.optimize.root(res, x0[free] / 1e-5, method="hybr", options={"xtol": 1e-14})
    assert np.max(np.abs(res(sol.x))) < 1e-6     # [N] force residual
    x = base.copy()
    x[free] = sol.x * 1e-5
    return x


@pytest.mark.parametrize("theta0", [0.0, 0.25])
def test_loaded_modes_match_the_time_domain_response(theta0, no_damping):
    """Modes at the loaded static equilibrium against the kernel's free vibration.

    Damping, friction and mesh excitation off (constant mesh stiffness), gravity
    and Harsha bearings with clearance on; motor torque 3.67 N m (brake 5 N m)
    held against the brake angle clamped.  The kernel (dyn.rhs,
    RK4 at 10 us) starts at its own static equilibrium (solved here, not by
    modes.py) displaced 2 nm along one mode of ``loaded_linear_model`` at the
    cage angles of that state (two pinion angles: different roller positions);
    the modal coordinate's zero-crossing frequency over ~40 periods equals the
    mode's within 1e-3 for the six lowest lateral modes, 87-449 Hz (measured
    < 3e-8 at theta0 = 0 and < 1.6e-4 at 0.25 rad, where a roller sits near the
    contact threshold; RK4's phase error is < 1e-6).  The gravity-only
    linearisation at cage angle 0 (the one shipped before issue 15) misses them
    by 12-18 %; the test asserts > 10 % for at least one.
    """
    p = no_damping(DrivetrainParams(), eccentricity=False)   # gravity, Harsha bearings on
    dt = Drivetrain(p)
    T = 5.0 * dt.r_bp / dt.r_bg
    x_eq = _clamped_static_equilibrium(dt, T, theta0)
    cage = [dt.P[dyn.P_CAGE] * dt.BR[j, dyn.B_CAGE] * x_eq[1 if j < 2 else 2] for j in range(4)]
    lin = modes.loaded_linear_model(dt.P, dt.BR, dt.RC, dt.RS, dt.k_mean, 5.0, cage_angle=cage)
    keep = [0, 1, 2] + list(range(4, dyn.NDOF))        # theta_O clamped
    M = lin.M[np.ix_(keep, keep)]
    K = lin.K[np.ix_(keep, keep)]
    w2, V = np.linalg.eigh(np.diag(1 / np.sqrt(np.diag(M))) @ K @ np.diag(1 / np.sqrt(np.diag(M))))
    Phi = np.diag(1 / np.sqrt(np.diag(M))) @ V
    old = modes.linearise(dt.P, dt.BR, dt.RC, dt.RS, dt.k_mean)
    f_old = np.sqrt(np.clip(np.linalg.eigvalsh(
        np.diag(1 / np.sqrt(np.diag(M))) @ old.K[np.ix_(keep, keep)]
        @ np.diag(1 / np.sqrt(np.diag(M)))), 0, None)) / (2 * math.pi)
    tb = dt.table(0.0)
    U = np.array([T, 0.0, 0.0])
    dx = np.empty(dyn.NSTATE)
    aux = np.empty(dyn.NAUX)
    h = dt.h
    worst_old = 0.0
    # lateral modes: the M-weighted share of the lateral DOFs above 50 %
    share = np.sum(V[3:, :] ** 2, axis=0)
    lateral = [i for i in range(len(w2)) if share[i] > 0.5]

    def acc(x):
        dyn.rhs(x, U, dt.P, dt.BR, dt.RC, dt.RS, tb, dx, aux)
        d = dx.copy()
        d[3] = d[dyn.NDOF + 3] = 0.0                    # theta_O clamped
        return d

    for mode in lateral[:6]:
        f_lin = math.sqrt(w2[mode]) / (2 * math.pi)
        x = x_eq.copy()
        x[keep] += 2e-9 * Phi[:, mode] / np.max(np.abs(Phi[:, mode]))
        n = int(round(40 / f_lin / h))
        eta = np.empty(n + 1)
        proj = Phi[:, mode] @ M
        eta[0] = proj @ (x - x_eq)[keep]
        for s in range(n):
            k1 = acc(x)
            k2 = acc(x + 0.5 * h * k1)
            k3 = acc(x + 0.5 * h * k2)
            k4 = acc(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            eta[s + 1] = proj @ (x - x_eq)[keep]
        t = np.arange(n + 1) * h
        f_sim = _zero_crossing_frequency(t, eta - eta.mean())
        assert f_sim == pytest.approx(f_lin, rel=1e-3), f"mode {mode}"
        worst_old = max(worst_old, np.min(np.abs(f_old / f_lin - 1)))
    assert worst_old > 0.10


def _zero_crossing_frequency(t, y):
    """Mean frequency [Hz] from the interpolated upward zero crossings of y(t)."""
    i = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    return (len(tc) - 1) / (tc[-1] - tc[0])
