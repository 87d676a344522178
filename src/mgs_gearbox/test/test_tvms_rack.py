"""The rack-generated tooth (issue 15 item 1) and the crack position (item 2).

``test_whole_curve_matches_independent_implementation`` checks the whole
single-tooth and mesh stiffness curve of tvms.py / mesh_table.py against a
second implementation written here from the published closed forms, to
1e-9 relative.  What is independent of tvms.py:

* the fillet: generated here as the envelope of the rack cutter's tip round,
  parametrised by the gear's rotation φ during generation (the normal at the
  generating point passes through the pitch point; Litvin & Fuentes 2004,
  §6.1), not by Ma et al.'s normal angle γ as in tvms.py;
* the involute: parametrised by the pressure angle α_r, not the radius;
* derivatives by complex step, not the analytic ones of tvms.py;
* quadrature: adaptive scipy ``quad`` (epsrel 1e-13), not fixed Gauss panels;
* θ_f from the envelope's point on the root circle, u_f from the intersection
  of the load line with the centre line (Sainsot et al. 2004, Fig. 2);
* the crack's 30° tangent section by root finding on the envelope.

Shared (the model itself): the potential-energy integrands (Yang & Lin 1987;
Tian 2004: 1/k_b, 1/k_s = 1.2 cos²α1/(G A), 1/k_a), Sainsot's coefficient
table, the Hertz term, the crack's section law (paper Section 2.5, Chen & Shao
2011) and the parameters.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from mgs_gearbox.geometry import GearPairParams, gear_geometry
from mgs_gearbox.mesh_table import mesh_table
from mgs_gearbox.tvms import (SAINSOT_COEFFS, CrackParams, _tooth, crack_depth, crack_start,
                              hertz_stiffness, pair_stiffness, single_tooth_stiffness)

REL = 1e-9


class IndependentTooth:
    """A rack-generated tooth, built from the rack's dimensions (Ma et al. 2014)."""

    def __init__(self, p: GearPairParams, z: int, bore: float):
        m, a = p.module, p.pressure_angle
        self.p, self.z, self.a = p, z, a
        self.rp = z * m / 2
        self.rb = self.rp * math.cos(a)
        self.rf = self.rp - (p.addendum_coef + p.clearance_coef) * m
        self.ra = self.rp + p.addendum_coef * m
        self.rho = p.clearance_coef * m / (1 - math.sin(a))          # cutter tip radius
        self.d = (p.addendum_coef + p.clearance_coef) * m - self.rho  # depth of its centre
        # the round's centre: distance rho from the straight flank, whose
        # offset from the tooth centre line is pi m/4 + depth tan(a)
        self.u = math.pi * m / 4 + self.d * math.tan(a) + self.rho / math.cos(a)
        self.phi_root = self.u / self.rp
        self.phi_form = (self.u + self.d / math.tan(a)) / self.rp
        self.bore = bore
        self.theta_b = math.pi / (2 * z) + math.tan(a) - a
        yr, xr = self.fillet_point(self.phi_root)
        self.theta_f = math.atan2(yr, xr)
        self.x_root, self.y_root = xr, yr

    def fillet_point(self, phi):
        """(y, x) of the envelope point generated at gear rotation phi."""
        I = self.rp * np.array([np.sin(phi), np.cos(phi)])
        t = np.array([np.cos(phi), -np.sin(phi)])
        n = -np.array([np.sin(phi), np.cos(phi)])
        C = I + (self.u - self.rp * phi) * t + self.d * n
        v = C - I
        P = C + self.rho * v / np.sqrt(v[0] ** 2 + v[1] ** 2)
        return P[0], P[1]

    def involute_point(self, alpha):
        r = self.rb / np.cos(alpha)
        th = self.theta_b - (np.tan(alpha) - alpha)
        return r * np.sin(th), r * np.cos(th)

    @staticmethod
    def d_dt(f, t):
        """Complex-step derivative of both outputs of f at t."""
        h = 1e-30
        y, x = f(t + 1j * h)
        return y.imag / h, x.imag / h

    def tangent_section(self, deg=30.0):
        def f(phi):
            dy, dx = self.d_dt(self.fillet_point, phi)
            return math.degrees(math.atan2(abs(dy), abs(dx))) - deg
        phi = brentq(f, self.phi_root, self.phi_form, xtol=1e-16, rtol=1e-15)
        y, x = self.fillet_point(phi)
        return phi, float(x), float(y)

    def compliances(self, s_contact, r_contact, crack=None):
        E, nu, B = self.p.youngs_modulus, self.p.poisson, self.p.face_width
        G = E / (2 * (1 + nu))
        ac = math.acos(self.rb / r_contact)
        yc, xc = self.involute_point(ac)
        a1 = ac - math.atan2(yc, xc)
        if crack is None:
            hc, xs, phis = None, None, None
        else:
            if crack["position"] == "tangent_30":
                phis, xs, ys = self.tangent_section(30.0)
            else:
                phis, xs, ys = self.phi_root, self.x_root, self.y_root
            q = crack["ratio"] * 2 * ys
            hc = ys - q * math.sin(crack["angle"])

        def section(x, y):
            if hc is not None and y >= hc and x >= xs:
                return y + hc
            return 2 * y

        def integrands(point, t):
            y, x = point(t)
            dy, dx = self.d_dt(point, t)
            th = section(float(x), float(y))
            I, A = th ** 3 * B / 12, th * B
            arm = math.cos(a1) * (xc - float(x)) - math.sin(a1) * yc
            return (arm ** 2 / (E * I) * abs(dx), 1.2 * math.cos(a1) ** 2 / (G * A) * abs(dx),
                    math.sin(a1) ** 2 / (E * A) * abs(dx))

        def integrate(point, lo, hi, breaks):
            pts = sorted(b for b in breaks if lo < b < hi)
            edges = [lo] + pts + [hi]
            out = np.zeros(3)
            for a_, b_ in zip(edges[:-1], edges[1:]):
                for k in range(3):
                    out[k] += quad(lambda t: integrands(point, t)[k], a_, b_,
                                   epsabs=0, epsrel=1e-13, limit=200)[0]
            return out

        fb = []
        ib = []
        if hc is not None:
            fb.append(phis)
            g = lambda ph: float(self.fillet_point(ph)[0]) - hc  # noqa: E731
            if g(self.phi_root) * g(self.phi_form) < 0:
                fb.append(brentq(g, self.phi_root, self.phi_form, xtol=1e-16, rtol=1e-15))
            gi = lambda al: float(self.involute_point(al)[0]) - hc  # noqa: E731
            if gi(self.form_alpha()) * gi(ac) < 0:
                ib.append(brentq(gi, self.form_alpha(), ac, xtol=1e-16, rtol=1e-15))
        c = integrate(self.fillet_point, self.phi_root, self.phi_form, fb)
        c += integrate(self.involute_point, self.form_alpha(), ac, ib)
        # Sainsot et al. 2004: u_f from the root circle to where the load line
        # (through the contact point at angle a1 to the normal of the centre
        # line) crosses the centre line (y = 0)
        x_cross = xc - yc * math.tan(a1)
        uf = x_cross - self.rf
        sf = 2 * self.rf * self.theta_f
        h = self.rf / self.bore
        th = self.theta_f
        L, M, P, Q = [row[0] / th ** 2 + row[1] * h ** 2 + row[2] * h / th + row[3] / th
                      + row[4] * h + row[5] for row in SAINSOT_COEFFS]
        cf = math.cos(a1) ** 2 / (E * B) * (L * (uf / sf) ** 2 + M * uf / sf
                                            + P * (1 + Q * math.tan(a1) ** 2))
        return np.array([c[0], c[1], c[2], cf])

    def form_alpha(self):
        y, x = self.fillet_point(self.phi_form)
        return math.acos(self.rb / math.hypot(float(x), float(y)))


@pytest.fixture(scope="module")
def p():
    return GearPairParams()


@pytest.fixture(scope="module")
def indep(p):
    return (IndependentTooth(p, p.z_pinion, p.bore_pinion),
            IndependentTooth(p, p.z_gear, p.bore_gear))


def test_root_geometry_against_closed_forms(p, indep):
    """θ_f (Ma et al. 2014: [π/2 + 2 h_a* tan α + 2 ρ* cos α] / z, 0.05478 rad for
    the pinion, against 0.04160 for the involute extended to the root circle),
    the form circle (the involute start generated by the end of the rack's
    flank at depth h_a* m: r_s² = r_b² + (r_b tan α − h_a* m / sin α)²), and
    the fillet meeting the involute and the root circle (to 1e-12 m)."""
    a, m = p.pressure_angle, p.module
    rho_ = p.clearance_coef / (1 - math.sin(a))
    for z, which, ind in ((p.z_pinion, "pinion", indep[0]), (p.z_gear, "gear", indep[1])):
        t = _tooth(p, which)
        tf = (math.pi / 2 + 2 * p.addendum_coef * math.tan(a) + 2 * rho_ * math.cos(a)) / z
        assert t.theta_f == pytest.approx(tf, rel=1e-13)
        assert ind.theta_f == pytest.approx(tf, rel=1e-13)
        rs = math.hypot(t.r_b, t.r_b * math.tan(a) - p.addendum_coef * m / math.sin(a))
        assert t.r_start == pytest.approx(rs, rel=1e-13)
        x, y, _, _ = t.fillet(np.array([math.pi / 2, a]))
        assert math.hypot(x[0], y[0]) == pytest.approx(t.r_f, abs=1e-12)
        xi, yi, _ = t.profile(np.array([t.r_start]))
        assert (x[1], y[1]) == pytest.approx((xi[0], yi[0]), abs=1e-12)
    assert _tooth(p, "pinion").theta_f == pytest.approx(0.054778, abs=1e-6)
    old = _tooth(GearPairParams(root_form="involute"), "pinion").theta_f
    assert old == pytest.approx(0.041604, abs=1e-6)
    # every contact lies on the involute, above the fillet
    g = gear_geometry(p)
    assert g.pinion_radius(g.L_N1A) > _tooth(p, "pinion").r_start
    assert g.gear_radius(g.L_N1D) > _tooth(p, "gear").r_start


@pytest.mark.parametrize("crack", [None,
                                   dict(ratio=0.5, angle=math.radians(45), position="root_circle"),
                                   dict(ratio=0.5, angle=math.radians(45), position="tangent_30")])
def test_whole_curve_matches_independent_implementation(p, indep, crack):
    """Single-tooth compliances (bending, shear, axial, foundation) of pinion
    and gear at 13 contact points A..D, the pair stiffness, and the mesh table
    over one cycle (24 points), each to 1e-9 relative."""
    g = gear_geometry(p)
    cp = None if crack is None else CrackParams(depth_ratio=crack["ratio"], angle=crack["angle"],
                                                position=crack["position"])
    s = np.linspace(g.L_N1A, g.L_N1D, 13)
    tp = single_tooth_stiffness(p, s, "pinion", cp)
    tg = single_tooth_stiffness(p, s, "gear")
    ours_p = np.stack([1 / tp.k_b, 1 / tp.k_s, 1 / tp.k_a, 1 / tp.k_f], axis=1)
    ours_g = np.stack([1 / tg.k_b, 1 / tg.k_s, 1 / tg.k_a, 1 / tg.k_f], axis=1)
    ref_p = np.array([indep[0].compliances(si, math.hypot(g.r_b_pinion, si), crack) for si in s])
    ref_g = np.array([indep[1].compliances(si, math.hypot(g.r_b_gear, g.L_N1N2 - si))
                      for si in s])
    np.testing.assert_allclose(ours_p, ref_p, rtol=REL, atol=0)
    np.testing.assert_allclose(ours_g, ref_g, rtol=REL, atol=0)
    kh = math.pi * p.youngs_modulus * p.face_width / (4 * (1 - p.poisson ** 2))
    assert hertz_stiffness(p) == pytest.approx(kh, rel=1e-15)
    k_ref = 1 / (1 / kh + ref_p.sum(axis=1) + ref_g.sum(axis=1))
    np.testing.assert_allclose(pair_stiffness(p, s, cp), k_ref, rtol=REL, atol=0)
    # the mesh: pairs in parallel on the mesh_table grid (cycle of the cracked tooth, 0)
    N = 24
    mt = mesh_table(p, cp if cp is not None else CrackParams(), N)
    for i in range(0, N, 3):
        s1 = g.L_N1A + i * g.base_pitch / N
        s2 = s1 + g.base_pitch
        ks = []
        for sj, cr in ((s1, crack), (s2, None)):
            if sj < g.L_N1D:
                cpi = indep[0].compliances(sj, math.hypot(g.r_b_pinion, sj), cr)
                cgi = indep[1].compliances(sj, math.hypot(g.r_b_gear, g.L_N1N2 - sj))
                ks.append(1 / (1 / kh + cpi.sum() + cgi.sum()))
        assert mt.k[i] == pytest.approx(sum(ks), rel=REL)


def test_rack_form_stiffens_the_mesh(p):
    """The rack-generated root (θ_f 0.0548 instead of 0.0416 rad) makes Sainsot's
    foundation STIFFER (1/k_f falls with θ_f: S_f = 2 r_f θ_f grows and P* falls),
    so the healthy mean mesh stiffness rises from 3.538e8 to 3.896e8 N/m
    (+10.1 %, of which the fillet's extra beam material is ~0.6 %).  Tolerance
    1e-3 relative on the figures."""
    k_old = mesh_table(GearPairParams(root_form="involute"), CrackParams(), 64).k.mean()
    k_new = mesh_table(p, CrackParams(), 64).k.mean()
    assert k_old == pytest.approx(3.538e8, rel=1e-3)
    assert k_new == pytest.approx(3.896e8, rel=1e-3)
    g = gear_geometry(p)
    s = np.linspace(g.L_N1A, g.L_N1D, 9)
    kf_old = single_tooth_stiffness(GearPairParams(root_form="involute"), s).k_f
    assert np.all(single_tooth_stiffness(p, s).k_f > kf_old)


def test_tangent_section_position(p, indep):
    """The 30° tangent point lies on the fillet between the root circle and the
    form circle; its tangent makes 30° with the centre line (independent root
    find on the envelope, 1e-12 m); it is thinner than the root circle section
    (half thickness 2.186 mm vs 2.874 mm)."""
    x, y, gam = crack_start(p, CrackParams(position="tangent_30"))
    _, xi, yi = indep[0].tangent_section(30.0)
    assert (x, y) == pytest.approx((xi, yi), abs=1e-12)
    t = _tooth(p, "pinion")
    assert t.r_f < math.hypot(x, y) < t.r_start
    assert y == pytest.approx(2.186e-3, abs=1e-6)
    assert t.y_root == pytest.approx(2.874e-3, abs=1e-6)
    with pytest.raises(ValueError, match="root_form"):
        crack_start(GearPairParams(root_form="involute"), CrackParams(position="tangent_30"))
    with pytest.raises(ValueError, match="position"):
        CrackParams(position="pitch")


@pytest.mark.parametrize("position", ["root_circle", "tangent_30"])
def test_stiffness_monotone_in_depth_at_both_positions(p, position):
    """Depth 0..0.75 in steps of 0.05: the cracked tooth's stiffness falls at
    every contact point with each step, at both crack positions."""
    g = gear_geometry(p)
    s = np.linspace(g.L_N1A, g.L_N1D, 17)
    ks = [single_tooth_stiffness(p, s, "pinion",
                                 CrackParams(depth_ratio=d, position=position)).k
          for d in np.arange(0.0, 0.80, 0.05)]
    for a, b in zip(ks, ks[1:]):
        assert np.all(b < a)


def test_tangent_30_drop_against_root_circle(p):
    """Single-contact minimum of the mesh stiffness, drop against healthy, same
    depth ratio (full basis, 45°), root circle vs 30° tangent section:
    25 %: 0.74 % vs 2.05 %; 50 %: 8.54 % vs 8.11 %; 75 %: 27.85 % vs 20.99 %.
    The tangent crack starts higher (thinner section, so a smaller q for the
    same ratio) but nearer the load; shallow it removes more, deep less.
    Tolerance 0.05 percentage points."""
    k0 = mesh_table(p, CrackParams(), 64).k.min()
    want = {0.25: (0.74, 2.05), 0.5: (8.54, 8.11), 0.75: (27.85, 20.99)}
    for d, (root, tan30) in want.items():
        dr = 100 * (1 - mesh_table(p, CrackParams(depth_ratio=d, position="root_circle"),
                                   64).k.min() / k0)
        dt = 100 * (1 - mesh_table(p, CrackParams(depth_ratio=d, position="tangent_30"),
                                   64).k.min() / k0)
        assert dr == pytest.approx(root, abs=0.05)
        assert dt == pytest.approx(tan30, abs=0.05)
    q_r = crack_depth(p, CrackParams(depth_ratio=0.5, position="root_circle"))[0]
    q_t = crack_depth(p, CrackParams(depth_ratio=0.5, position="tangent_30"))[0]
    assert q_t < q_r
    assert CrackParams().position == "tangent_30"          # the paper's Fig. 7 (default)


def test_deep_cracks_at_both_positions():
    """The diagnosis's reference ladder goes to 0.9: at the 30 deg section a 0.95
    crack still leaves every section (straight-crack model, h_c < 0 allowed); at
    the root circle of the rack-generated tooth 0.9 severs it (ValueError naming
    depth_ratio), one reason the default is the 30 deg section."""
    g = gear_geometry(p := GearPairParams())
    s = np.linspace(g.L_N1A, g.L_N1D, 9)
    k = single_tooth_stiffness(p, s, "pinion", CrackParams(depth_ratio=0.95)).k
    assert np.all(np.isfinite(k)) and np.all(k > 0)
    with pytest.raises(ValueError, match="depth_ratio"):
        single_tooth_stiffness(p, s, "pinion", CrackParams(depth_ratio=0.9, position="root_circle"))
