"""Lateral-torsional multibody dynamics of the motor-gear drivetrain (numba kernel).

Pure code: explicit scalar right-hand side and a fixed-step RK4 loop compiled
with numba (``@njit(cache=True, fastmath=False)``), so the Python overhead is
per exchange step, not per substep.

Model (Yao et al., Machines 2024, 12, 918, "the paper"; physics.md)
-------------------------------------------------------------------
22 degrees of freedom ``q`` (state ``x = [q, dq/dt]``, 44 values):

====  ==========  ======================================================  ======
idx   name        meaning                                                 unit
====  ==========  ======================================================  ======
0     theta_I     motor rotor = input inertia angle (Eqs. 6, 23)         rad
1     theta_p     pinion hub angle (Eq. 23)                               rad
2     theta_g     gear hub angle (Eq. 24)                                 rad
3     theta_O     brake (output) inertia angle (Eq. 24)                   rad
4-7   x_p y_p     pinion centre; x_g y_g gear centre (Eqs. 23-24)         m
8-15  x_b1..y_b4  bearing masses 1..4 (1, 2 input shaft; 3, 4 output)     m
16-21 X1..Y3      Jeffcott motor rotor: left support, rotor, right (Eq.22) m
====  ==========  ======================================================  ======

* Eccentric bodies (motor rotor, pinion, gear) use the exact kinematics of a
  rigid disc whose mass centre is at (x + e cos(psi), y + e sin(psi)), psi the
  counter-clockwise angle of the mass centre.  The motor rotor and the pinion
  turn counter-clockwise (psi = theta + phi); the gear meshes with the pinion
  and turns clockwise for theta_g > 0 (the mesh and friction signs below
  assume this, checked by virtual work), so psi_g = phi_g - theta_g: its
  unbalance orbits the other way, and the closed form below holds with
  (theta, w, alpha) -> (-theta_g, -w_g, -alpha_g) and Q -> -Q_g.  For the
  counter-clockwise bodies:
  m (a_x - e alpha sin - e w^2 cos) = F_x, m (a_y + e alpha cos - e w^2 sin) = F_y,
  (J + m e^2) alpha = Q + m e (a_x sin - a_y cos)  (Eqs. 6, 22-24 with the
  absolute angle in place of w t + theta).  Solved in closed form:
  J alpha = Q + e (F_x sin - F_y cos), F without gravity (gravity acts at the
  mass centre, so the model is conservative; the paper's m g sits on y only).
* Mesh force Eq. (25): F_n = k(t) f(delta) + c(t) d(delta)/dt with the dead
  zone f of Appendix B, delta = r_bp theta_p - r_bg theta_g + y_p - y_g - e(t),
  c(t) = 2 xi sqrt(k(t) m_e) (physics.md); the damping acts only while the
  teeth touch (|delta| > b): no force is transmitted across an open gap, and
  a contact only pushes: F_n >= 0 on the drive flank (delta > b), F_n <= 0 on
  the back flank (delta < -b), so the damping of separating teeth (d delta/dt
  << 0) cannot pull them together (Hunt-Crossley-type clamp).
* Contact positions (Appendix B) are analytic, not tabulated: within a mesh
  cycle u = mod(theta_p, theta_m), theta_m = 2 pi / z1, the pair that entered
  last is at s_p = L_N1A + r_bp u, the previous one at s_p + p_b, and
  s_g = L_N1N2 - s_p.  Only k and the load shares L_d1, L_d2 are interpolated
  from the table, and the shares only per tooth: in the last grid cell of a
  cycle (where the table columns swap) the tooth at C blends its pair-1 share
  into its pair-2 share of the next cycle and the entering tooth (at
  s_p - p_b, just before A) ramps from 0 to its pair-1 share, so every load
  share sits at its own tooth's contact point and the sliding velocity
  changes sign only at the pitch point (``mesh_contacts``).
* Load sharing F_npi = L_di F_n and sliding friction (Appendix B) on the
  pairs in contact; the friction on the pinion at contact i is
  F_i = -mu_i L_di |F_n| tanh(v_i / v_band), v_i = (dx_p - dx_g)
  - (s_pi w_p - s_gi w_g) the relative sliding velocity of the pinion flank
  (its sign reverses at the pitch point); F_i acts along +x on the pinion
  centre with torque -F_i s_pi, and -F_i, +F_i s_gi on the gear: the virtual
  work of the contact force, so friction only dissipates.
* Shafts (Eqs. 23-24): pinion deflection x_p - zeta_1 x_b2 - zeta_2 x_b1
  (zeta_1 = zeta_in, zeta_2 = 1 - zeta_in), gear x_g - zeta_3 x_b4 - zeta_4 x_b3
  (physics.md item 8 fix), each bearing mass carries its lever share.
* Bearings: Harsha 2005 (physics.md) with cage angle r/(R + r) theta_shaft,
  theta_shaft = theta_p for bearings 1, 2 and -theta_g for bearings 3, 4 (the
  gear shaft turns clockwise); the roller directions are rotated by one
  cos/sin pair per bearing (one per shaft when both bearings' cage ratios are
  equal), and rollers whose approach cannot be positive are screened out
  cheaply (``_bearing_force_cs``; bit-identical to visiting every roller).
* Motor Jeffcott (Eq. 22) with linear supports k_support at m1, m3, the UMP
  force (input) on the rotor centre, unbalance from its eccentricity; gravity
  is applied to its masses too (Eq. 22 omits it; it only adds a static sag).
* Back-flank contact (delta < -b) uses the drive-flank shares and contact
  positions for the friction (the table holds the drive flank only).
* Powder brake: J_O alpha_O = T_Oc - T_brake tanh(w_O / w_s).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

NDOF = 22
NSTATE = 2 * NDOF
TWO_PI = 2.0 * math.pi

STATE_NAMES = (
    "theta_I", "theta_p", "theta_g", "theta_O",
    "x_p", "y_p", "x_g", "y_g",
    "x_b1", "y_b1", "x_b2", "y_b2", "x_b3", "y_b3", "x_b4", "y_b4",
    "X1", "Y1", "X2", "Y2", "X3", "Y3",
)
STATE_NAMES = STATE_NAMES + tuple("d" + n + "/dt" for n in STATE_NAMES)
STATE_UNITS = ("rad",) * 4 + ("m",) * 18 + ("rad/s",) * 4 + ("m/s",) * 18

# ---- parameter vector P (float64) -------------------------------------------
(P_JI, P_B, P_M1, P_M2, P_M3, P_K1, P_K2, P_C1, P_C2, P_C3, P_ER, P_BETA, P_KMS,
 P_KI, P_CI, P_KO, P_CO,
 P_MP, P_JP, P_EP, P_PHP, P_MG, P_JG, P_EG, P_PHG,
 P_KPS, P_CPS, P_ZIN, P_KGS, P_CGS, P_ZOUT,
 P_BL, P_XI, P_ME, P_E0, P_ERR, P_EORD, P_FLAW, P_MU, P_VB, P_BKC, P_ETA0,
 P_MUMAX, P_FW,
 P_RBP, P_RBG, P_JO, P_WS, P_G, P_CAGE, P_MAXLAT, P_MAXW,
 P_LA, P_LNN, P_PB, P_Z1, P_ESTAR, P_ROUGH) = range(58)
NPARAM = 58
# ---- bearing table BR (4, 8) ------------------------------------------------
B_M, B_C, B_KB, B_GAM, B_CAGE, B_LIN, B_KLIN, B_N = range(8)
# ---- mesh table TB (n, 3): k [N/m], share1, share2 [-] (pair 1 entered last) --
# n a multiple of z1 (P_Z1), grid phi_i = 2 pi i / n, cycle starts on grid points
# ---- inputs U (3): T_e [N*m], UMP stiffness k_e [N/m], T_brake [N*m] ---------
# ---- auxiliary outputs AUX (5): F_n [N], k [N/m], DTE [m], T_I, T_O [N*m] ---
NAUX = 5

CHANNELS = (
    "pinion_x", "pinion_y", "gear_x", "gear_y",
    "pinion_x_acc", "pinion_y_acc", "gear_x_acc", "gear_y_acc",
    "bearing1_x_acc", "bearing1_y_acc", "bearing2_x_acc", "bearing2_y_acc",
    "bearing3_x_acc", "bearing3_y_acc", "bearing4_x_acc", "bearing4_y_acc",
    "rotor_x", "rotor_y", "dte",
)
CHANNEL_UNITS = ("m",) * 4 + ("m/s^2",) * 12 + ("m", "m", "m")
NCHAN = len(CHANNELS)


#: Xu, Kahraman, Anderson & Maddock 2007 (J. Tribol. 129:58-68), b1..b9 of the EHL friction regression.
XU_COEFFS = (-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755, -0.390958, 0.620305)


@njit(cache=True, fastmath=False)
def xu_friction(w_load, s_p, s_g, v_1, v_2, v_s, e_star, eta0, roughness, v_floor):
    """Friction coefficient of one tooth contact, Xu et al. 2007 (params.MeshParams) [-].

    w_load : the pair's normal load per face width [N/m]; s_p, s_g : radii of
    curvature of the pinion and gear involutes at the contact [m] (distances
    from N1, N2); v_1, v_2 : rolling speeds ω_p s_p, ω_g s_g [m/s]; v_s : sliding
    speed [m/s]; e_star : contact modulus E* with 1/E* = Σ(1 - ν²)/E [Pa];
    eta0 : inlet dynamic viscosity [mPa*s = cP]; roughness : composite rms
    roughness [m]; v_floor : lower bound of the entraining speed [m/s].
    0 without load or curvature.
    """
    if w_load <= 0.0 or s_p <= 0.0 or s_g <= 0.0:
        return 0.0
    b1, b2, b3, b4, b5, b6, b7, b8, b9 = XU_COEFFS
    R = s_p * s_g / (s_p + s_g)
    p_h = math.sqrt(w_load * e_star / (math.pi * R)) * 1e-9      # max Hertz pressure [GPa]
    v_e = max(0.5 * (v_1 + v_2), v_floor)                        # entraining speed [m/s]
    sr = v_s / v_e                                               # slide-to-roll ratio [-]
    if sr <= 0.0:
        return 0.0
    x = sr * p_h * math.log10(eta0)
    f = b1 + b4 * x + b5 * math.exp(-x) + b9 * math.exp(roughness * 1e6)
    return math.exp(f) * p_h ** b2 * sr ** b3 * v_e ** b6 * eta0 ** b7 * R ** b8


@njit(cache=True, fastmath=False)
def _bearing_force(j, xb, yb, th_shaft, P, BR, RC, RS):
    """Force (F_x, F_y) [N] of bearing j on its mass at (xb, yb) [m] (Harsha 2005)."""
    if BR[j, B_LIN] > 0.5:
        return -BR[j, B_KLIN] * xb, -BR[j, B_KLIN] * yb
    thc = P[P_CAGE] * BR[j, B_CAGE] * th_shaft
    return _bearing_force_cs(j, xb, yb, math.cos(thc), math.sin(thc), BR, RC, RS)


@njit(cache=True, fastmath=False)
def _bearing_force_cs(j, xb, yb, c0, s0, BR, RC, RS):
    """``_bearing_force`` given (c0, s0) = (cos, sin) of the cage angle [-].

    The roller directions th_i = th_c + 2 pi i / N are rotated from the
    precomputed (RC, RS) = (cos, sin)(2 pi i / N) by angle addition, so one
    cos/sin pair serves every roller (and both bearings of a shaft when their
    cage ratios are equal: ``rhs``).
    """
    if BR[j, B_LIN] > 0.5:
        return -BR[j, B_KLIN] * xb, -BR[j, B_KLIN] * yb
    gam = BR[j, B_GAM]
    kb = BR[j, B_KB]
    fx = 0.0
    fy = 0.0
    nr = int(BR[j, B_N])
    # screening: the roller's approach u RC + v RS - gamma with (u, v) the displacement in
    # the cage frame costs 2 multiplications instead of 6; it differs from the exact form
    # below by round-off only (< ~2e-15 (|x_b| + |y_b|)), so a roller screened out by the
    # 1e-12 margin has d < 0 for certain and every other one is computed exactly as
    # before: the force is bit-identical, and most rollers (out of contact) cost less
    u = xb * c0 + yb * s0
    v = yb * c0 - xb * s0
    tol = 1e-12 * (abs(xb) + abs(yb))
    for i in range(nr):
        rc = RC[j, i]
        rs = RS[j, i]
        if u * rc + v * rs - gam > -tol:
            ci = c0 * rc - s0 * rs
            si = s0 * rc + c0 * rs
            d = xb * ci + yb * si - gam
            if d > 0.0:
                f = kb * d * math.sqrt(d)
                fx -= f * ci
                fy -= f * si
    return fx, fy


@njit(cache=True, fastmath=False)
def mesh_contacts(thp, P, TB):
    """Mesh stiffness and the three candidate tooth contacts at pinion angle thp [rad].

    Returns (k [N/m], sh0, sh1, sh2 [-], sp0, sp1, sp2 [m]): contact 1 is the
    tooth that entered last (pair 1, s_p1 = L_N1A + r_bp u, u = mod(thp,
    theta_m)), contact 2 the previous tooth (pair 2, s_p1 + p_b), contact 0
    the next tooth (s_p1 - p_b), loaded only by the interpolation over the
    last grid cell of a cycle (see the module docstring).  Shares sum to the
    interpolated sum of the table shares (1 for a real table); a share of 0
    means out of contact.  s_g = L_N1N2 - s_p (Appendix B, physics.md item 10).
    """
    n = TB.shape[0]
    z1 = int(P[P_Z1] + 0.5)
    npc = n // z1
    ug = thp * (n / TWO_PI)
    ug = ug - math.floor(ug / n) * n
    i0 = int(ug)
    if i0 >= n:
        i0 = n - 1
    if i0 < 0:
        i0 = 0
    fr = ug - i0
    i1 = i0 + 1
    if i1 == n:
        i1 = 0
    k = TB[i0, 0] + fr * (TB[i1, 0] - TB[i0, 0])
    j0 = i0 % npc
    u = (j0 + fr) * (TWO_PI / n)                 # rotation within the cycle [rad]
    sp1 = P[P_LA] + P[P_RBP] * u
    pb = P[P_PB]
    if j0 == npc - 1:                            # the pair roles swap at i1
        sh0 = fr * TB[i1, 1]
        sh1 = (1.0 - fr) * TB[i0, 1] + fr * TB[i1, 2]
        sh2 = (1.0 - fr) * TB[i0, 2]
    else:
        sh0 = 0.0
        sh1 = TB[i0, 1] + fr * (TB[i1, 1] - TB[i0, 1])
        sh2 = TB[i0, 2] + fr * (TB[i1, 2] - TB[i0, 2])
    return k, sh0, sh1, sh2, sp1 - pb, sp1, sp1 + pb


@njit(cache=True, fastmath=False)
def rhs(x, U, P, BR, RC, RS, TB, dx, aux):
    """dx/dt of the 44-state model into ``dx``; F_n, k, DTE, T_I, T_O into ``aux``.

    Shapes: x, dx (44,); U (3,); P (NPARAM,); BR (4, 8); RC, RS (4, 64); TB (n, 3);
    aux (5,).  Units as in the module table.
    """
    nd = NDOF
    for i in range(nd):
        dx[i] = x[nd + i]
    g = P[P_G]
    thI = x[0]
    thp = x[1]
    thg = x[2]
    thO = x[3]
    wI = x[nd + 0]
    wp = x[nd + 1]
    wg = x[nd + 2]
    wO = x[nd + 3]
    xp = x[4]
    yp = x[5]
    xg = x[6]
    yg = x[7]
    vxp = x[nd + 4]
    vyp = x[nd + 5]
    vxg = x[nd + 6]
    vyg = x[nd + 7]

    # couplings (Eqs. 23, 24)
    TI = P[P_KI] * (thI - thp) + P[P_CI] * (wI - wp)
    TO = P[P_KO] * (thg - thO) + P[P_CO] * (wg - wO)

    # mesh: k and shares interpolated, contact positions analytic (Appendix B)
    k, sh0, sh1, sh2, sp0, sp1, sp2 = mesh_contacts(thp, P, TB)
    lnn = P[P_LNN]

    # static transmission error e(t) = e0 + e_r sin(n_e theta_p) (physics.md); with
    # n_e = 1 and phi_p = 0 (the defaults) its angle is the pinion's eccentricity angle,
    # bit for bit: one cos/sin pair serves both (the same float argument, the same values)
    ph = P[P_EORD] * thp
    aph = thp + P[P_PHP]
    cthp = math.cos(aph)
    sthp = math.sin(aph)
    if ph == aph:
        sph = sthp
        cph = cthp
    else:
        sph = math.sin(ph)
        cph = math.cos(ph)
    e = P[P_E0] + P[P_ERR] * sph
    ed = P[P_ERR] * P[P_EORD] * wp * cph
    rbp = P[P_RBP]
    rbg = P[P_RBG]
    d = rbp * thp - rbg * thg + yp - yg - e
    dd = rbp * wp - rbg * wg + vyp - vyg - ed
    b = P[P_BL]
    # backlash dead zone f(x) (Appendix B)
    if d > b:
        fd = d - b
        touching = True
    elif d < -b:
        fd = d + b
        touching = True
    else:
        fd = 0.0
        touching = False
    Fn = k * fd
    if touching:
        Fn += 2.0 * P[P_XI] * math.sqrt(max(k, 0.0) * P[P_ME]) * dd   # c(t), physics.md
        # a contact only pushes: no tensile force from the damping of separating teeth
        if fd > 0.0 and Fn < 0.0:
            Fn = 0.0
        elif fd < 0.0 and Fn > 0.0:
            Fn = 0.0
    absFn = abs(Fn)

    # sliding friction on the pairs in contact (Appendix B)
    Ffx = 0.0     # x force on the pinion [N] (gear gets -Ffx)
    Tfp = 0.0     # friction torque on the pinion [N*m]
    Tfg = 0.0     # friction torque on the gear [N*m]
    law = int(P[P_FLAW])
    if law > 0 and absFn > 0.0:
        vb = P[P_VB]
        for pair in range(3):
            if pair == 0:
                sh = sh0
                sp = sp0
            elif pair == 1:
                sh = sh1
                sp = sp1
            else:
                sh = sh2
                sp = sp2
            if sh <= 0.0:
                continue
            sg = lnn - sp
            vrel = (vxp - vxg) - (sp * wp - sg * wg)
            if law == 1:
                mu = P[P_MU]
            else:                         # speed-dependent laws, capped at mu_max
                w_load = sh * absFn / P[P_FW]
                if law == 3:
                    mu = xu_friction(w_load, sp, sg, abs(sp * wp), abs(sg * wg), abs(vrel),
                                     P[P_ESTAR], P[P_ETA0], P[P_ROUGH], P[P_VB])
                else:
                    # Benedict & Kelley 1961 (SI form of He, Gunda & Singh 2007)
                    vs = max(abs(vrel), vb)
                    ve = max(abs(sp * wp) + abs(sg * wg), vb)
                    arg = 3.17e8 * w_load / (P[P_ETA0] * vs * ve * ve)
                    mu = 0.0
                    if arg > 1.0:
                        mu = 0.0127 * P[P_BKC] * math.log10(arg)
                if mu > P[P_MUMAX]:
                    mu = P[P_MUMAX]
            Fi = -mu * sh * absFn * math.tanh(vrel / vb)
            Ffx += Fi
            Tfp -= Fi * sp
            Tfg += Fi * sg

    # input shaft (Eq. 23): lever zeta_1 (bearing 2), zeta_2 (bearing 1)
    z1 = P[P_ZIN]
    z2 = 1.0 - z1
    kps = P[P_KPS]
    cps = P[P_CPS]
    sx = xp - z1 * x[10] - z2 * x[8]
    sxd = vxp - z1 * x[nd + 10] - z2 * x[nd + 8]
    sy = yp - z1 * x[11] - z2 * x[9]
    syd = vyp - z1 * x[nd + 11] - z2 * x[nd + 9]
    Fsx = kps * sx + cps * sxd
    Fsy = kps * sy + cps * syd
    Fxp = -Fsx + Ffx
    Fyp = -Fsy - Fn
    Qp = TI - Fn * rbp + Tfp
    cth = cthp
    sth = sthp
    ep = P[P_EP]
    ap = (Qp + ep * (Fxp * sth - Fyp * cth)) / P[P_JP]
    dx[nd + 1] = ap
    dx[nd + 4] = Fxp / P[P_MP] + ep * (wp * wp * cth + ap * sth)
    dx[nd + 5] = Fyp / P[P_MP] - g + ep * (wp * wp * sth - ap * cth)
    # bearings 1, 2 share the cage angle (and its cos/sin) when their cage ratios are equal
    c0 = 1.0
    s0 = 0.0
    for j in range(2):
        ix = 8 + 2 * j
        lev = z2 if j == 0 else z1
        if j == 0 or BR[1, B_CAGE] != BR[0, B_CAGE]:
            thc = P[P_CAGE] * BR[j, B_CAGE] * thp
            c0 = math.cos(thc)
            s0 = math.sin(thc)
        fbx, fby = _bearing_force_cs(j, x[ix], x[ix + 1], c0, s0, BR, RC, RS)
        mb = BR[j, B_M]
        cb = BR[j, B_C]
        dx[nd + ix] = (-cb * x[nd + ix] + lev * Fsx + fbx) / mb
        dx[nd + ix + 1] = (-cb * x[nd + ix + 1] + lev * Fsy + fby) / mb - g

    # output shaft (Eq. 24): lever zeta_3 (bearing 4), zeta_4 (bearing 3)
    z3 = P[P_ZOUT]
    z4 = 1.0 - z3
    kgs = P[P_KGS]
    cgs = P[P_CGS]
    sx = xg - z3 * x[14] - z4 * x[12]
    sxd = vxg - z3 * x[nd + 14] - z4 * x[nd + 12]
    sy = yg - z3 * x[15] - z4 * x[13]
    syd = vyg - z3 * x[nd + 15] - z4 * x[nd + 13]
    Fsx = kgs * sx + cgs * sxd
    Fsy = kgs * sy + cgs * syd
    Fxg = -Fsx - Ffx
    Fyg = -Fsy + Fn
    Qg = -TO + Fn * rbg + Tfg
    # the gear turns clockwise: mass centre at psi = phi_g - theta_g (module docstring)
    cth = math.cos(P[P_PHG] - thg)
    sth = math.sin(P[P_PHG] - thg)
    eg = P[P_EG]
    ag = (Qg - eg * (Fxg * sth - Fyg * cth)) / P[P_JG]
    dx[nd + 2] = ag
    dx[nd + 6] = Fxg / P[P_MG] + eg * (wg * wg * cth - ag * sth)
    dx[nd + 7] = Fyg / P[P_MG] - g + eg * (wg * wg * sth + ag * cth)
    for j in range(2, 4):
        ix = 8 + 2 * j
        lev = z4 if j == 2 else z3
        if j == 2 or BR[3, B_CAGE] != BR[2, B_CAGE]:
            thc = P[P_CAGE] * BR[j, B_CAGE] * -thg          # the cage turns clockwise
            c0 = math.cos(thc)
            s0 = math.sin(thc)
        fbx, fby = _bearing_force_cs(j, x[ix], x[ix + 1], c0, s0, BR, RC, RS)
        mb = BR[j, B_M]
        cb = BR[j, B_C]
        dx[nd + ix] = (-cb * x[nd + ix] + lev * Fsx + fbx) / mb
        dx[nd + ix + 1] = (-cb * x[nd + ix + 1] + lev * Fsy + fby) / mb - g

    # motor rotor: torsion with eccentricity (Eq. 6) + Jeffcott (Eq. 22)
    X1 = x[16]
    Y1 = x[17]
    X2 = x[18]
    Y2 = x[19]
    X3 = x[20]
    Y3 = x[21]
    k1 = P[P_K1]
    k2 = P[P_K2]
    kms = P[P_KMS]
    # UMP, linear: F = k_e (X2, Y2) towards the narrower gap (physics.md; Eq. 22)
    F2x = -P[P_C2] * x[nd + 18] - k1 * (X2 - X1) - k2 * (X2 - X3) + U[1] * X2
    F2y = -P[P_C2] * x[nd + 19] - k1 * (Y2 - Y1) - k2 * (Y2 - Y3) + U[1] * Y2
    QI = U[0] - TI - P[P_B] * wI
    cth = math.cos(thI + P[P_BETA])
    sth = math.sin(thI + P[P_BETA])
    er = P[P_ER]
    aI = (QI + er * (F2x * sth - F2y * cth)) / P[P_JI]
    dx[nd + 0] = aI
    dx[nd + 18] = F2x / P[P_M2] + er * (wI * wI * cth + aI * sth)
    dx[nd + 19] = F2y / P[P_M2] - g + er * (wI * wI * sth - aI * cth)
    dx[nd + 16] = (-P[P_C1] * x[nd + 16] - k1 * (X1 - X2) - kms * X1) / P[P_M1]
    dx[nd + 17] = (-P[P_C1] * x[nd + 17] - k1 * (Y1 - Y2) - kms * Y1) / P[P_M1] - g
    dx[nd + 20] = (-P[P_C3] * x[nd + 20] - k2 * (X3 - X2) - kms * X3) / P[P_M3]
    dx[nd + 21] = (-P[P_C3] * x[nd + 21] - k2 * (Y3 - Y2) - kms * Y3) / P[P_M3] - g

    # powder brake on J_O (Eq. 24)
    dx[nd + 3] = (TO - U[2] * math.tanh(wO / P[P_WS])) / P[P_JO]

    aux[0] = Fn
    aux[1] = k
    aux[2] = d
    aux[3] = TI
    aux[4] = TO


@njit(cache=True, fastmath=False)
def _check_state(x, P):
    """Index of the first state out of bounds (NaN, |lateral| > max, |w| > max) or -1."""
    maxlat = P[P_MAXLAT]
    maxw = P[P_MAXW]
    for i in range(4, NDOF):
        if not abs(x[i]) <= maxlat:
            return i
    for i in range(NDOF, NDOF + 4):
        if not abs(x[i]) <= maxw:
            return i
    for i in range(4):
        if not abs(x[i]) < 1e300:
            return i
    for i in range(NDOF + 4, NSTATE):
        if not abs(x[i]) < 1e300:
            return i
    return -1


@njit(cache=True, fastmath=False)
def _record(x, dx, aux, out, j):
    out[0, j] = x[4]
    out[1, j] = x[5]
    out[2, j] = x[6]
    out[3, j] = x[7]
    out[4, j] = dx[NDOF + 4]
    out[5, j] = dx[NDOF + 5]
    out[6, j] = dx[NDOF + 6]
    out[7, j] = dx[NDOF + 7]
    for b in range(8):
        out[8 + b, j] = dx[NDOF + 8 + b]
    out[16, j] = x[18]
    out[17, j] = x[19]
    out[18, j] = aux[2]


@njit(cache=True, fastmath=False)
def advance(x, n_sub, h, P, BR, RC, RS, TB, U, n_per_sample, out, aux):
    """Advance ``x`` in place by ``n_sub`` RK4 substeps of ``h`` [s], inputs ``U`` held.

    Every ``n_per_sample`` substeps the channels of ``CHANNELS`` are written
    into column j of ``out`` (shape (NCHAN, n_sub // n_per_sample)); the
    accelerations are the right-hand side at the sample state.  ``aux``
    receives F_n, k, DTE, T_I, T_O at the final state.

    Returns (index, substep): index of the first state out of bounds and the
    substep (0-based) after which it was found, or (-1, n_sub) on success.
    """
    k1 = np.empty(NSTATE)
    k2 = np.empty(NSTATE)
    k3 = np.empty(NSTATE)
    k4 = np.empty(NSTATE)
    tmp = np.empty(NSTATE)
    have_k1 = False
    j = 0
    h2 = 0.5 * h
    h6 = h / 6.0
    for s in range(n_sub):
        if not have_k1:
            rhs(x, U, P, BR, RC, RS, TB, k1, aux)
        for i in range(NSTATE):
            tmp[i] = x[i] + h2 * k1[i]
        rhs(tmp, U, P, BR, RC, RS, TB, k2, aux)
        for i in range(NSTATE):
            tmp[i] = x[i] + h2 * k2[i]
        rhs(tmp, U, P, BR, RC, RS, TB, k3, aux)
        for i in range(NSTATE):
            tmp[i] = x[i] + h * k3[i]
        rhs(tmp, U, P, BR, RC, RS, TB, k4, aux)
        for i in range(NSTATE):
            x[i] = x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        have_k1 = False
        bad = _check_state(x, P)
        if bad >= 0:
            return bad, s
        if (s + 1) % n_per_sample == 0:
            rhs(x, U, P, BR, RC, RS, TB, k1, aux)
            have_k1 = True
            _record(x, k1, aux, out, j)
            j += 1
    if not have_k1:
        rhs(x, U, P, BR, RC, RS, TB, k1, aux)
    return -1, n_sub


@njit(cache=True, fastmath=False)
def mechanical_energy(x, P, BR, RC, RS, TB):
    """Total mechanical energy [J]: kinetic + elastic + gravitational.

    Exact for the conservative part of the model (constant mesh stiffness,
    e(t) = e0, fixed roller angles): the mesh potential is 1/2 k f(delta)^2
    with k taken from the table at theta_p (constant table assumed).
    """
    nd = NDOF
    g = P[P_G]
    E = 0.0
    # kinetic: plain inertias
    E += 0.5 * P[P_JO] * x[nd + 3] ** 2
    for j in range(4):
        E += 0.5 * BR[j, B_M] * (x[nd + 8 + 2 * j] ** 2 + x[nd + 9 + 2 * j] ** 2)
        E += BR[j, B_M] * g * x[9 + 2 * j]
    E += 0.5 * P[P_M1] * (x[nd + 16] ** 2 + x[nd + 17] ** 2) + P[P_M1] * g * x[17]
    E += 0.5 * P[P_M3] * (x[nd + 20] ** 2 + x[nd + 21] ** 2) + P[P_M3] * g * x[21]
    # eccentric discs: (angle idx, x idx, mass, J, e, phase)
    for body in range(3):
        if body == 0:
            ia, ix, m, J, e, phs = 0, 18, P[P_M2], P[P_JI], P[P_ER], P[P_BETA]
        elif body == 1:
            ia, ix, m, J, e, phs = 1, 4, P[P_MP], P[P_JP], P[P_EP], P[P_PHP]
        else:
            ia, ix, m, J, e, phs = 2, 6, P[P_MG], P[P_JG], P[P_EG], P[P_PHG]
        # psi and d(psi)/dt of the mass centre: the gear turns clockwise
        th = x[ia] + phs if body < 2 else phs - x[ia]
        w = x[nd + ia] if body < 2 else -x[nd + ia]
        vx = x[nd + ix] - e * w * math.sin(th)
        vy = x[nd + ix + 1] + e * w * math.cos(th)
        E += 0.5 * m * (vx * vx + vy * vy) + 0.5 * J * w * w
        E += m * g * (x[ix + 1] + e * math.sin(th))
    # couplings
    E += 0.5 * P[P_KI] * (x[0] - x[1]) ** 2 + 0.5 * P[P_KO] * (x[2] - x[3]) ** 2
    # mesh
    d = P[P_RBP] * x[1] - P[P_RBG] * x[2] + x[5] - x[7] - P[P_E0]
    b = P[P_BL]
    fd = d - b if d > b else (d + b if d < -b else 0.0)
    E += 0.5 * TB[0, 0] * fd * fd
    # shafts
    z1 = P[P_ZIN]
    z3 = P[P_ZOUT]
    for c in range(2):
        s = x[4 + c] - z1 * x[10 + c] - (1.0 - z1) * x[8 + c]
        E += 0.5 * P[P_KPS] * s * s
        s = x[6 + c] - z3 * x[14 + c] - (1.0 - z3) * x[12 + c]
        E += 0.5 * P[P_KGS] * s * s
    # bearings (potential of the Harsha force at the current roller angles)
    for j in range(4):
        xb = x[8 + 2 * j]
        yb = x[9 + 2 * j]
        if BR[j, B_LIN] > 0.5:
            E += 0.5 * BR[j, B_KLIN] * (xb * xb + yb * yb)
            continue
        th_s = x[1] if j < 2 else -x[2]
        thc = P[P_CAGE] * BR[j, B_CAGE] * th_s
        c0 = math.cos(thc)
        s0 = math.sin(thc)
        for i in range(int(BR[j, B_N])):
            ci = c0 * RC[j, i] - s0 * RS[j, i]
            si = s0 * RC[j, i] + c0 * RS[j, i]
            dd = xb * ci + yb * si - BR[j, B_GAM]
            if dd > 0.0:
                E += BR[j, B_KB] * dd ** 2.5 / 2.5
    # Jeffcott springs and motor supports
    for c in range(2):
        E += 0.5 * P[P_K1] * (x[16 + c] - x[18 + c]) ** 2
        E += 0.5 * P[P_K2] * (x[18 + c] - x[20 + c]) ** 2
        E += 0.5 * P[P_KMS] * (x[16 + c] ** 2 + x[20 + c] ** 2)
    return E


# ---- packing of the parameter dataclasses into the kernel arrays ------------

_LAW_CODE = {"none": 0, "constant": 1, "benedict_kelley": 2, "xu": 3}


def equivalent_mesh_mass(J_p: float, J_g: float, r_bp: float, r_bg: float) -> float:
    """m_e = J_p J_g / (J_p r_bg^2 + J_g r_bp^2) [kg], the mass along the line of action.

    Standard torsional equivalent mass used in c(t) = 2 xi sqrt(k m_e)
    (physics.md); J [kg*m^2], r [m].
    """
    return J_p * J_g / (J_p * r_bg ** 2 + J_g * r_bp ** 2)


def pack_params(dp, r_bp: float, r_bg: float, pair, geometry):
    """Kernel arrays (P, BR, RC, RS) from a ``DrivetrainParams``.

    r_bp, r_bg : base radii [m] (geometry.gear_geometry); pair : the
    ``geometry.GearPairParams`` (face width [m], E [Pa], ν for the contact);
    geometry : the ``geometry.GearGeometry`` of the pair (L_N1A, L_N1N2, p_b
    [m] and z1 = 2 pi / mesh_angle for the analytic contact positions).
    """
    P = np.zeros(NPARAM)
    m = dp.motor
    P[P_JI], P[P_B] = m.J, m.B
    P[P_M1], P[P_M2], P[P_M3] = m.m1, m.m2, m.m3
    P[P_K1], P[P_K2] = m.k1, m.k2
    P[P_C1], P[P_C2], P[P_C3] = m.c1, m.c2, m.c3
    P[P_ER], P[P_BETA], P[P_KMS] = m.eccentricity, m.phase, m.k_support
    P[P_KI], P[P_CI] = dp.input_coupling.k, dp.input_coupling.c
    P[P_KO], P[P_CO] = dp.output_coupling.k, dp.output_coupling.c
    P[P_MP], P[P_JP], P[P_EP], P[P_PHP] = (dp.pinion.m, dp.pinion.J,
                                           dp.pinion.eccentricity, dp.pinion.phase)
    P[P_MG], P[P_JG], P[P_EG], P[P_PHG] = (dp.gear.m, dp.gear.J,
                                           dp.gear.eccentricity, dp.gear.phase)
    P[P_KPS], P[P_CPS], P[P_ZIN] = dp.input_shaft.k, dp.input_shaft.c, dp.input_shaft.zeta
    P[P_KGS], P[P_CGS], P[P_ZOUT] = dp.output_shaft.k, dp.output_shaft.c, dp.output_shaft.zeta
    me = dp.mesh
    P[P_BL], P[P_XI] = me.half_backlash, me.damping_ratio
    P[P_ME] = equivalent_mesh_mass(dp.pinion.J, dp.gear.J, r_bp, r_bg)
    P[P_E0], P[P_ERR], P[P_EORD] = me.ste_mean, me.ste_amplitude, me.ste_order
    P[P_FLAW] = _LAW_CODE[me.friction_law]
    P[P_MU], P[P_VB] = me.mu, me.v_band
    P[P_BKC], P[P_ETA0], P[P_MUMAX] = me.bk_roughness, me.oil_viscosity, me.mu_max
    P[P_ROUGH] = me.roughness_rms
    P[P_FW] = pair.face_width
    P[P_ESTAR] = pair.youngs_modulus / (2.0 * (1.0 - pair.poisson ** 2))   # E* of two equal steels
    P[P_RBP], P[P_RBG] = r_bp, r_bg
    P[P_JO], P[P_WS] = dp.brake.J, dp.brake.omega_smooth
    P[P_G] = dp.gravity
    P[P_CAGE] = 1.0 if dp.cage_rotation else 0.0
    P[P_MAXLAT], P[P_MAXW] = dp.integrator.max_lateral, dp.integrator.max_speed
    P[P_LA], P[P_LNN], P[P_PB] = geometry.L_N1A, geometry.L_N1N2, geometry.base_pitch
    P[P_Z1] = round(TWO_PI / geometry.mesh_angle)
    BR = np.zeros((4, 8))
    RC = np.zeros((4, 64))
    RS = np.zeros((4, 64))
    for j, b in enumerate((dp.bearing1, dp.bearing2, dp.bearing3, dp.bearing4)):
        BR[j] = (b.m, b.c, b.k_b, b.clearance, b.cage_ratio,
                 1.0 if b.model == "linear" else 0.0, b.k_linear, b.n_rollers)
        phi = TWO_PI * np.arange(b.n_rollers) / b.n_rollers   # 2 pi (i-1)/N, Harsha 2005
        RC[j, :b.n_rollers] = np.cos(phi)
        RS[j, :b.n_rollers] = np.sin(phi)
    return P, BR, RC, RS


def pack_table(k, share, z_pinion: int) -> np.ndarray:
    """Mesh table array (n, 3) from k (n,) [N/m] and share (n, 2) [-].

    The grid must hold a whole number of points per mesh cycle (n a multiple
    of ``z_pinion``, n / z_pinion >= 2) so that every cycle start lies on a
    grid point (mesh_table convention); the contact positions are not
    tabulated (analytic in the kernel, ``mesh_contacts``).
    """
    k = np.asarray(k, dtype=float)
    share = np.asarray(share, dtype=float)
    if k.ndim != 1 or share.shape != (k.shape[0], 2):
        raise ValueError(f"mesh table: k shape {k.shape}, share shape {share.shape}: "
                         f"must be (n,) and (n, 2)")
    n = k.shape[0]
    if n % z_pinion or n // z_pinion < 2:
        raise ValueError(f"mesh table: n = {n} samples: must be a multiple of z_pinion = "
                         f"{z_pinion} with >= 2 points per mesh cycle")
    TB = np.empty((n, 3))
    TB[:, 0] = k
    TB[:, 1:3] = share
    if not np.all(np.isfinite(TB)) or np.any(TB[:, 0] < 0) or np.any(TB[:, 1:] < 0):
        raise ValueError("mesh table: k and shares must be finite and >= 0")
    return np.ascontiguousarray(TB)
