"""Tests of the potential-energy tooth stiffness (tvms.py)."""
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

from mgs_gearbox.geometry import GearPairParams, gear_geometry
from mgs_gearbox.tvms import (CrackParams, _tooth, crack_depth, hertz_stiffness,
                              pair_stiffness, single_tooth_stiffness)
from mgs_gearbox.mesh_table import mesh_table

# ISO 6336-1 (method B) for standard solid steel spur gears: single-pair
# stiffness c' ~ 14 N/(mm um) and mesh stiffness c_gamma = (0.75 eps + 0.25) c'.
ISO_C_PRIME = 14.0e9       # N/m per m of face width  (14 N/(mm um))


@pytest.fixture(scope="module")
def p():
    return GearPairParams()


@pytest.fixture(scope="module")
def g(p):
    return gear_geometry(p)


def test_hertz_standard_and_paper_factor(p):
    # Yang & Sun 1985: k_h = pi E B / (4 (1 - nu^2)) = 3.579e9 N/m for Table 1.
    k = hertz_stiffness(p)
    assert k == pytest.approx(math.pi * 210e9 * 0.02 / (4 * (1 - 0.28 ** 2)), rel=1e-12)
    assert k == pytest.approx(3.579e9, rel=1e-3)
    # Eq. (A1) of the paper is half of it (physics.md item 2).
    assert hertz_stiffness(p, "paper_A1") == pytest.approx(0.5 * k, rel=1e-15)
    with pytest.raises(ValueError, match="convention"):
        hertz_stiffness(p, "other")


def test_beam_terms_match_tian_closed_form():
    """The Cartesian quadrature reproduces Tian's (2004) angle integrals.

    z = 30 has r_b > r_f: the involute part must equal Tian's 1/k_b, 1/k_s,
    1/k_a integrated from the base circle (variable alpha from -alpha1 to
    alpha2, adaptive scipy quad to 1e-12), plus the straight constant-thickness
    flank below the base circle (Chen & Shao 2011), integrated analytically.
    Tolerance 1e-6 relative: the 32-node Gauss rule against a sqrt(r - r_b)
    behaviour at the base circle gives ~1.5e-7.
    """
    p = GearPairParams(z_pinion=30, z_gear=40, bore_pinion=0.01, bore_gear=0.01,
                       root_form="involute")
    t = _tooth(p, "pinion")
    assert t.x_line is not None                     # has the straight flank
    E, nu, L = p.youngs_modulus, p.poisson, p.face_width
    a2 = math.pi / (2 * t.z) + math.tan(p.pressure_angle) - p.pressure_angle
    for r_c in (0.0290, 0.0300, 0.0315):
        cb, cs, ca, _ = t.compliance(np.array([r_c]), None)
        ac = math.acos(t.r_b / r_c)
        psi = a2 - (math.tan(ac) - ac)
        a1 = ac - psi

        def D(a):
            return math.sin(a) + (a2 - a) * math.cos(a)

        def fb(a):
            return (3 * (1 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a))) ** 2
                    * (a2 - a) * math.cos(a) / (2 * E * L * D(a) ** 3))

        def fs(a):
            return 1.2 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(a1) ** 2 / (E * L * D(a))

        def fa(a):
            return (a2 - a) * math.cos(a) * math.sin(a1) ** 2 / (2 * E * L * D(a))

        tb, ts, ta = (quad(f, -a1, a2, epsabs=0, epsrel=1e-12)[0] for f in (fb, fs, fa))
        x0, x1 = t.x_line
        h = t.h_b
        I, A, G = 2 / 3 * h ** 3 * L, 2 * h * L, E / (2 * (1 + nu))
        x_c, y_c = r_c * math.cos(psi), r_c * math.sin(psi)

        def m(x):
            return math.cos(a1) * (x_c - x) - math.sin(a1) * y_c

        sb = (m(x1) ** 3 - m(x0) ** 3) / (-3 * math.cos(a1)) / (E * I)
        ss = 1.2 * math.cos(a1) ** 2 * (x1 - x0) / (G * A)
        sa = math.sin(a1) ** 2 * (x1 - x0) / (E * A)
        assert cb[0] == pytest.approx(tb + sb, rel=1e-6)
        assert cs[0] == pytest.approx(ts + ss, rel=1e-6)
        assert ca[0] == pytest.approx(ta + sa, rel=1e-6)


def test_quadrature_converged(g):
    """32-node Gauss vs a 20000-point trapezoid of the same integrand: 1e-5 rel
    (the involute extended to the root circle; the rack-generated tooth's
    quadrature is checked in test_tvms_rack.py)."""
    p = GearPairParams(root_form="involute")
    t = _tooth(p, "pinion")
    r_c = float(g.pinion_radius(g.L_N1P))
    cb, cs, ca, _ = t.compliance(np.array([r_c]), None)
    r = np.linspace(t.r_start, r_c, 20001)
    x, y, dx = t.profile(r)
    ac = math.acos(t.r_b / r_c)
    psi_c = math.atan2(float(t.profile(np.array([r_c]))[1][0]),
                       float(t.profile(np.array([r_c]))[0][0]))
    a1 = ac - psi_c
    x_c, y_c = r_c * math.cos(psi_c), r_c * math.sin(psi_c)
    I, A = 2 / 3 * y ** 3 * p.face_width, 2 * y * p.face_width
    fb = (math.cos(a1) * (x_c - x) - math.sin(a1) * y_c) ** 2 / (p.youngs_modulus * I) * dx
    assert cb[0] == pytest.approx(np.trapezoid(fb, r), rel=1e-5)
    fa = math.sin(a1) ** 2 / (p.youngs_modulus * A) * dx
    assert ca[0] == pytest.approx(np.trapezoid(fa, r), rel=1e-5)


def test_healthy_single_pair_against_iso_and_pe_literature(p, g):
    """Single-pair stiffness at the pitch point vs ISO 6336 c' B.

    ISO 6336-1: c' B = 14 N/(mm um) x 20 mm = 2.8e8 N/m.  Potential-energy
    results for similar steel gears (Tian 2004; Chen & Shao 2011; Liang, Zuo &
    Pandey 2014) lie at about 0.6-1.2 of ISO, single-pair maxima of
    ~1.5-2.5e8 N/m for m = 2-3 mm, B = 16-25 mm.  Tolerance: the band
    [0.6, 1.2] x ISO and the band [1.5e8, 2.5e8] N/m.  Measured: 2.38e8 N/m
    (0.85 x ISO) with the default bores and the rack-generated root (2.18e8,
    0.78 x ISO, with the involute extended to the root circle).
    """
    k_p = float(pair_stiffness(p, [g.L_N1P])[0])
    assert 0.6 <= k_p / (ISO_C_PRIME * p.face_width) <= 1.2
    assert 1.5e8 <= k_p <= 2.5e8
    # The pair is stiffest near mid-profile and softer at both ends (Tian 2004).
    s = np.linspace(g.L_N1A, g.L_N1D, 41)
    k = pair_stiffness(p, s)
    assert k[0] < k.max() and k[-1] < k.max()
    assert g.L_N1B - g.base_pitch / 2 < s[np.argmax(k)] < g.L_N1C + g.base_pitch / 2


def test_healthy_mesh_stiffness_against_iso(p, g):
    """Mean mesh stiffness vs ISO 6336 c_gamma B = (0.75 eps + 0.25) c' B.

    ISO: (0.75 x 1.794 + 0.25) x 14 x 20 = 4.47e8 N/m.  Band [0.6, 1.2] x ISO
    as above; measured mean 3.90e8 N/m (0.87 x ISO; 3.54e8 with the involute
    extended to the root circle).
    """
    t = mesh_table(p, CrackParams(), 64)
    iso = (0.75 * g.contact_ratio + 0.25) * ISO_C_PRIME * p.face_width
    assert 0.6 <= t.k.mean() / iso <= 1.2
    # single-contact minimum and double-contact maximum bracket the mean
    assert t.k.min() < t.k.mean() < t.k.max()
    assert 1.4 <= t.k.max() / t.k.min() <= 2.2


def test_components_are_physical(p, g):
    s = np.linspace(g.L_N1A, g.L_N1D, 25)
    tp = single_tooth_stiffness(p, s, "pinion")
    tg = single_tooth_stiffness(p, s, "gear")
    for t in (tp, tg):
        for k in (t.k_b, t.k_s, t.k_a, t.k_f, t.k):
            assert np.all(np.isfinite(k)) and np.all(k > 0)
        # series combination is softer than each component
        assert np.all(t.k < np.minimum.reduce([t.k_b, t.k_s, t.k_a, t.k_f]))
    # the pinion tooth bends more (softer) as the load moves to its tip (A -> D)
    assert np.all(np.diff(tp.k_b) < 0)
    # the gear tooth's contact moves from its tip to its root
    assert np.all(np.diff(tg.k_b) > 0)


def test_crack_depth_definition(p):
    t = _tooth(p, "pinion")
    q, h_c, y_t = crack_depth(p, CrackParams(depth_ratio=0.5, position="root_circle"))
    assert y_t == pytest.approx(t.y_root, rel=1e-15)
    assert q == pytest.approx(0.5 * 2 * y_t, rel=1e-15)                # full basis
    assert h_c == pytest.approx(y_t - q * math.sin(math.radians(45)), rel=1e-12)
    q2, _, _ = crack_depth(p, CrackParams(depth_ratio=0.5, basis="half", position="root_circle"))
    assert q2 == pytest.approx(0.5 * y_t, rel=1e-15)
    # the default starts at the 30 deg tangent section: its half thickness is the reference
    q3, h3, y3 = crack_depth(p, CrackParams(depth_ratio=0.5))
    assert y3 == pytest.approx(2.186e-3, abs=1e-6) and q3 == pytest.approx(y3, rel=1e-15)


def test_half_basis_equals_full_at_double_ratio(p, g):
    s = np.linspace(g.L_N1A, g.L_N1D, 9)
    a = single_tooth_stiffness(p, s, "pinion", CrackParams(depth_ratio=0.25)).k
    b = single_tooth_stiffness(p, s, "pinion", CrackParams(depth_ratio=0.5, basis="half")).k
    np.testing.assert_allclose(a, b, rtol=1e-12)


def test_crack_reduces_stiffness_monotonically(p, g):
    """0, 25, 50, 75 % (full basis): tooth stiffness falls at every position,
    and the drop grows with depth; it is largest near the tip (longest arm)."""
    s = np.linspace(g.L_N1A, g.L_N1D, 33)
    ks = [single_tooth_stiffness(p, s, "pinion", CrackParams(depth_ratio=d)).k
          for d in (0.0, 0.25, 0.5, 0.75)]
    for a, b in zip(ks, ks[1:]):
        assert np.all(b < a)
    drop = 1 - ks[3] / ks[0]
    assert drop[-1] > drop[0]
    # Gear tooth and Hertz are unchanged; crack on the gear is refused.
    with pytest.raises(ValueError, match="crack"):
        single_tooth_stiffness(p, s, "gear", CrackParams(depth_ratio=0.25))
    # crack angle: a steeper crack (larger theta) removes more section
    k30 = single_tooth_stiffness(p, s, "pinion", CrackParams(0.5, math.radians(30))).k
    k60 = single_tooth_stiffness(p, s, "pinion", CrackParams(0.5, math.radians(60))).k
    assert np.all(k60 < k30)


def test_contact_outside_path_raises(p, g):
    with pytest.raises(ValueError, match="s"):
        single_tooth_stiffness(p, [g.L_N1A - 1e-4])


@pytest.mark.parametrize("kw, field", [
    (dict(depth_ratio=1.0), "depth_ratio"),
    (dict(depth_ratio=-0.01), "depth_ratio"),
    (dict(depth_ratio=float("nan")), "depth_ratio"),
    (dict(angle=0.0), "angle"),
    (dict(angle=2.0), "angle"),
    (dict(basis="third"), "basis"),
    (dict(tooth_index=-1), "tooth_index"),
])
def test_bad_crack_raises(kw, field):
    with pytest.raises(ValueError, match=field):
        CrackParams(**kw)


def test_every_crack_field_has_unit_and_source():
    for f in dataclasses.fields(CrackParams):
        assert f.metadata.get("unit") and f.metadata.get("source"), f.name
