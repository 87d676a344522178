"""Tooth stiffness by the potential-energy method, with a pinion root crack.

Pure code (no ROS).  The paper (Yao et al. 2024, Section 2.5 and Appendix A)
names the potential-energy method; physics.md item 4 allows it if documented.
Each tooth is a non-uniform cantilever on the gear body:

* bending, shear and axial compression of the tooth as a beam (Yang & Lin
  1987; Tian 2004; Chen & Shao 2011, *Eng. Fail. Anal.* 18:2149):

      1/k_b = ∫ [cos α1 (x_c − x) − sin α1 y_c]² / (E I_x) dx
      1/k_s = ∫ 1.2 cos² α1 / (G A_x) dx,        G = E / (2 (1 + ν))
      1/k_a = ∫ sin² α1 / (E A_x) dx

  integrated along the tooth centre line x from the root section to the
  contact point (x_c, y_c); α1 = α_r − ψ(r) is the angle between the load
  (along the line of action) and the normal to the centre line, α_r the
  pressure angle and ψ(r) the angular half thickness at the contact radius r.
  Healthy sections: I_x = (2/3) h_x³ B, A_x = 2 h_x B (h_x half thickness).
  E is used as is (plane stress, as Tian 2004 and Chen & Shao 2011); a
  plane-strain E/(1 − ν²) would stiffen the beam terms by 8.5 % for ν = 0.28.
* fillet foundation (gear-body flexibility), Sainsot, Velex & Duverger 2004
  (*J. Mech. Des.* 126:748), Appendix A "δ_FB":

      1/k_f = cos² α1 / (E B) [L* (u_f/S_f)² + M* (u_f/S_f) + P* (1 + Q* tan² α1)]

  u_f: distance from the root circle to where the load line crosses the
  centre line; S_f = 2 r_f θ_f the root chord (arc); X* = A/θ_f² + B h_f² +
  C h_f/θ_f + D/θ_f + E h_f + F with h_f = r_f / r_bore (coefficients below).
  θ_f is the angle from the centre line at which the TOOTH meets the root
  circle (Sainsot et al. 2004, Fig. 2: the tooth's root chord).  For the
  rack-generated tooth (``GearPairParams.root_form = "rack"``, default since
  issue 15) that is the end of the trochoidal fillet, θ_f = [π/2 + 2 h_a* tan α
  + 2 ρ* cos α] / z, ρ* = c* / (1 − sin α) (Ma, Song, Pang & Wen 2014, *Eng.
  Fail. Anal.* 44:179, the "improved" potential-energy method with the
  transition curve, also Wan et al. 2014 *Eng. Fail. Anal.* 42:157): 0.05478 rad
  for the pinion, 0.04017 for the gear.  The involute's own half angle at the
  root circle (``root_form = "involute"``, the model before issue 15) is
  0.04160 / 0.03132 rad.  ROSS (petrobras/ross, ``gear_mesh_TVMS.py``,
  ``_notable_angles``) writes the same formula with the gear's h_a* = 1 where
  the cutter's addendum h_a* + c* belongs and gets 0.0515 rad, inconsistent
  with its own transition curve (whose root point, γ = π/2, lies at b1 / r_p
  = 0.05478 rad); the formula here is derived from the rack (class ``_Tooth``).
  Sainsot's foundation grows STIFFER with θ_f (S_f grows, P* falls): the
  healthy mean mesh stiffness is 3.896e8 N/m with the rack-generated root and
  3.538e8 N/m with the involute one (+10.1 %; the fillet's beam material adds
  0.6 % of it).  The equation numbers of the two Ma/Wan papers were not
  checked here (papers not at hand); the formulas are those of ROSS's source.
  The term is sensitive to the bore (physics.md): for Table 1 the pair
  stiffness at the pitch point is 1.84e8, 2.38e8, 2.95e8, 3.21e8, 3.35e8 N/m
  for pinion bore radii 10, 15 (default), 25, 35, 45 mm (gear bore 5 mm
  larger).  B h_f² grows for small bores, i.e. Sainsot's fit is extrapolated
  there; set the bores of the real rig.
* Hertzian contact, one pair (Yang & Sun 1985): k_h = π E B / (4 (1 − ν²)).
  The paper's Eq. (A1) gives half of this (physics.md item 2); it is
  available as ``hertz_stiffness(p, convention="paper_A1")`` but not used.

Tooth shape (``root_form = "rack"``): the involute from the form circle r_s
(where the end of the rack's straight flank, at depth h_a* m, generates it)
to the tip, and the trochoidal fillet the rack's tip round generates from
the root circle to r_s (Ma et al. 2014; ``_Tooth.fillet``), integrated as part
of the beam.  Every contact lies on the involute (lowest contact radius
53.404 mm > r_s = 53.284 mm for the pinion).  ``"involute"``: the standard
involute between max(r_f, r_b) and the tip; when r_b > r_f (z < 42 for
α = 20°) the flank below the base circle is a straight line of constant half
thickness h_b parallel to the centre line (Chen & Shao 2011).

Crack (Section 2.5 with physics.md item 5; Chen & Shao 2011): a straight crack
of depth q starts on the loaded flank at the section ``CrackParams.position``
(``"tangent_30"``, default: the fillet point whose tangent makes 30° with the
centre line, the critical section of the 30° tangent method, paper Figs. 6-7
and ISO 6336-3, where the paper puts the crack; ``"root_circle"``: where the
profile meets the root circle, as before issue 15 — with the rack-generated
root that is the bottom of the fillet, where a crack of ratio 0.9 severs the
tooth and one of 0.25 lowers the mesh stiffness by only 0.7 %) and runs into
the tooth at angle θ to the centre line (Chen & Shao's ν), so its tip sits at half height h_c = y_t − q sin θ (y_t = half
thickness at the start: 2.874 mm at the root circle, 2.186 mm at the 30°
section).  Sections above the start with h_x ≥ h_c lose the part of the
cracked side above h_c (sections below the start are intact):
I_x = (h_c + h_x)³ B / 12, A_x = (h_c + h_x) B; sections with h_x < h_c are
intact.  The fillet-foundation and Hertz terms are unchanged by the crack.
Depth basis (physics.md item 7): ``basis="full"`` q = depth_ratio · 2 y_t
(over the full thickness at the start, default), ``"half"`` q = depth_ratio · y_t.
When h_c < 0 (crack beyond the centre line) the same straight-line model is
kept; a crack that would leave a section of zero thickness raises ValueError.

Units: lengths [m], angles [rad], stiffness [N/m], E [Pa].
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from .geometry import GearPairParams, gear_geometry, half_tooth_angle

__all__ = [
    "CrackParams",
    "ToothStiffness",
    "SAINSOT_COEFFS",
    "crack_depth",
    "crack_start",
    "hertz_stiffness",
    "single_tooth_stiffness",
    "pair_stiffness",
]

# Sainsot, Velex & Duverger 2004, Table 1 (also Chen & Shao 2013; Liang, Zuo &
# Pandey 2014): rows L*, M*, P*, Q*; columns A, B, C, D, E, F.
SAINSOT_COEFFS = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])

_GAUSS_N = 32  # Gauss–Legendre nodes per panel (convergence: tests/test_tvms.py)
_XI, _WI = np.polynomial.legendre.leggauss(_GAUSS_N)


@dataclass(frozen=True)
class CrackParams:
    """A straight tooth-root crack on one pinion tooth (Section 2.5).

    ``tooth_index`` counts pinion teeth in the order they enter the mesh,
    tooth 0 entering at point A at pinion angle φ = 0 (see mesh_table.py).
    """

    depth_ratio: float = field(default=0.0, metadata={
        "unit": "-", "source": "Section 2.5, Fig. 8 (0, 25, 50, 75 %); basis see `basis`"})
    angle: float = field(default=math.radians(45.0), metadata={
        "unit": "rad", "source": "physics.md: assumed 45 deg (not given in the paper)"})
    basis: str = field(default="full", metadata={
        "unit": "-", "source": "physics.md item 7: 'full' q = ratio*2*y_t, 'half' q = ratio*y_t"})
    tooth_index: int = field(default=0, metadata={
        "unit": "-", "source": "cracked pinion tooth, counted in mesh order from φ = 0"})
    position: str = field(default="tangent_30", metadata={
        "unit": "-", "source": "issue 15 item 2: 'tangent_30' (default) = at the 30 deg "
                               "tangent section of the fillet, the critical section of the "
                               "paper's Figs. 6-7 (ISO 6336-3); 'root_circle' = where the "
                               "profile meets the root circle (the model before issue 15)"})

    def __post_init__(self):
        d = self.depth_ratio
        if not (isinstance(d, (int, float, np.floating)) and math.isfinite(d)
                and 0.0 <= d < 1.0):
            raise ValueError(f"depth_ratio = {d!r}: outside the allowed range [0, 1)")
        a = self.angle
        if not (math.isfinite(a) and 0.0 < a <= math.pi / 2):
            raise ValueError(f"angle = {a!r}: outside the allowed range (0, pi/2] rad")
        if self.basis not in ("full", "half"):
            raise ValueError(f"basis = {self.basis!r}: must be 'full' or 'half'")
        t = self.tooth_index
        if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or t < 0:
            raise ValueError(f"tooth_index = {t!r}: must be an integer >= 0")
        if self.position not in ("root_circle", "tangent_30"):
            raise ValueError(f"position = {self.position!r}: must be 'root_circle' or "
                             f"'tangent_30'")


@dataclass(frozen=True)
class ToothStiffness:
    """Stiffness components of one tooth at an array of contact points [N/m].

    k_b bending, k_s shear, k_a axial compression, k_f fillet foundation;
    ``k`` the tooth in series, 1/k = 1/k_b + 1/k_s + 1/k_a + 1/k_f.
    """

    k_b: np.ndarray
    k_s: np.ndarray
    k_a: np.ndarray
    k_f: np.ndarray

    @property
    def k(self) -> np.ndarray:
        return 1.0 / (1.0 / self.k_b + 1.0 / self.k_s + 1.0 / self.k_a + 1.0 / self.k_f)


def hertz_stiffness(p: GearPairParams, convention: str = "standard") -> float:
    """Hertzian contact stiffness of one tooth pair [N/m].

    ``"standard"``: k_h = π E B / (4 (1 − ν²)) (Yang & Sun 1985; Tian 2004).
    ``"paper_A1"``: the paper's Eq. (A1), δ = 4F/(πB) Σ(1 − ν_i²)/E_i, which
    for equal materials is half the standard value (physics.md item 2).
    """
    E, nu, B = p.youngs_modulus, p.poisson, p.face_width
    k = math.pi * E * B / (4.0 * (1.0 - nu ** 2))
    if convention == "standard":
        return k
    if convention == "paper_A1":
        return 0.5 * k
    raise ValueError(f"convention = {convention!r}: must be 'standard' or 'paper_A1'")


class _Tooth:
    """Profile of one tooth in its own frame.

    Origin at the gear centre, x along the tooth centre line [m], y the half
    thickness [m].  Immutable after construction.

    ``root_form = "rack"`` (default): the tooth a standard rack cutter
    generates (Ma et al. 2014; Litvin & Fuentes 2004 §10.4): the involute from
    the form circle r_s (generated by the end of the rack's straight flank)
    to the tip, and below it the trochoidal fillet generated by the rack's tip
    round of radius ρ = c* m / (1 − sin α), which meets the root circle
    tangentially at the angle θ_f = b1 / r_p from the centre line, with
    a1 = (h_a* + c*) m − ρ (depth of the round's centre below the rack's pitch
    line) and b1 = π m / 4 + a1 tan α + ρ / cos α (its distance from the tooth
    centre line); for the standard ρ, b1 = π m / 4 + h_a* m tan α + ρ cos α
    (Ma et al. 2014), i.e. θ_f = [π/2 + 2 h_a* tan α + 2 ρ* cos α] / z.
    ``"involute"``: the involute extended down to the root circle (the model
    before issue 15; Chen & Shao 2011), with the straight flank below r_b.
    """

    def __init__(self, z: int, p: GearPairParams, bore: float):
        m, a0 = p.module, p.pressure_angle
        self.z = z
        self.a0 = a0
        self.form = p.root_form
        self.r_p = z * m / 2
        self.r_b = z * m * math.cos(a0) / 2
        self.r_f = z * m / 2 - (p.addendum_coef + p.clearance_coef) * m
        self.r_a = z * m / 2 + p.addendum_coef * m
        psi_b = float(half_tooth_angle(self.r_b, self.r_b, z, a0))
        self.h_b = self.r_b * math.sin(psi_b)
        self.x_line = None                          # straight segment below r_b
        if self.form == "rack":
            self.rho = p.clearance_coef * m / (1.0 - math.sin(a0))
            self.a1 = (p.addendum_coef + p.clearance_coef) * m - self.rho
            self.b1 = math.pi * m / 4 + self.a1 * math.tan(a0) + self.rho / math.cos(a0)
            self.theta_f = self.b1 / self.r_p
            xs, ys, _, _ = self.fillet(np.array([a0]))
            self.r_start = float(math.hypot(xs[0], ys[0]))   # form circle (involute start)
            self.x_root = self.r_f * math.cos(self.theta_f)
            self.y_root = self.r_f * math.sin(self.theta_f)
        else:
            self.r_start = max(self.r_f, self.r_b)    # lowest involute radius
            if self.r_f >= self.r_b:
                self.theta_f = float(half_tooth_angle(self.r_f, self.r_b, z, a0))
                self.x_root = self.r_f * math.cos(self.theta_f)
                self.y_root = self.r_f * math.sin(self.theta_f)
            else:
                # straight flank of constant half thickness h_b below r_b (Chen & Shao 2011)
                self.theta_f = math.asin(self.h_b / self.r_f)
                self.x_root = math.sqrt(self.r_f ** 2 - self.h_b ** 2)
                self.y_root = self.h_b
                self.x_line = (self.x_root, self.r_b * math.cos(psi_b))
        self.E = p.youngs_modulus
        self.G = p.youngs_modulus / (2.0 * (1.0 + p.poisson))
        self.B = p.face_width
        h_f = self.r_f / bore
        th = self.theta_f
        basis = np.array([1 / th ** 2, h_f ** 2, h_f / th, 1 / th, h_f, 1.0])
        self.LMPQ = SAINSOT_COEFFS @ basis          # (L*, M*, P*, Q*)
        self.S_f = 2.0 * self.r_f * th

    def fillet(self, gam):
        """(x, y, dx/dγ, dy/dγ) of the trochoidal fillet ("rack" form) [m, m/rad].

        γ [rad] ∈ [α, π/2] is the angle between the rack's pitch line and the
        common normal at the generating point; the normal passes through the
        pitch point, so the gear has turned φ = (a1 cot γ + b1) / r_p from the
        position where the round's centre faces the centre line, and the point
        lies a distance R = a1 / sin γ + ρ from the pitch point along the
        normal (Ma et al. 2014):
        y = r_p sin φ − R cos(γ − φ),  x = r_p cos φ − R sin(γ − φ).
        γ = π/2 gives the root circle at θ_f, γ = α the form circle r_s.
        """
        gam = np.asarray(gam, dtype=float)
        a1, b1, rp, rho = self.a1, self.b1, self.r_p, self.rho
        s, c = np.sin(gam), np.cos(gam)
        phi = (a1 * c / s + b1) / rp
        dphi = -a1 / (rp * s * s)
        R = a1 / s + rho
        dR = -a1 * c / (s * s)
        w = gam - phi
        dw = 1.0 - dphi
        y = rp * np.sin(phi) - R * np.cos(w)
        x = rp * np.cos(phi) - R * np.sin(w)
        dy = rp * np.cos(phi) * dphi - dR * np.cos(w) + R * np.sin(w) * dw
        dx = -rp * np.sin(phi) * dphi - dR * np.sin(w) - R * np.cos(w) * dw
        return x, y, dx, dy

    def _fillet_root(self, f) -> float:
        """γ ∈ (α, π/2) [rad] where f(γ) changes sign (bracketed, brentq)."""
        return float(scipy.optimize.brentq(f, self.a0, math.pi / 2, xtol=1e-15, rtol=1e-15))

    def tangent_section(self, angle: float = math.radians(30.0)):
        """(γ, x, y): the fillet point whose tangent makes ``angle`` [rad] with the
        centre line (the 30° tangent method, the paper's Fig. 6; ISO 6336-3's
        critical section).  Only for the "rack" form.
        """
        if self.form != "rack":
            raise ValueError("position = 'tangent_30': the 30 deg tangent section lies on "
                             "the trochoidal fillet; needs GearPairParams.root_form = 'rack'")

        def f(g):
            _, _, dx, dy = self.fillet(np.array([g]))
            return math.atan2(abs(dy[0]), abs(dx[0])) - angle

        g = self._fillet_root(f)
        x, y, _, _ = self.fillet(np.array([g]))
        return g, float(x[0]), float(y[0])

    def profile(self, r):
        """(x, y, dx/dr) of the involute flank at radius r [m] (r ≥ r_b)."""
        psi = half_tooth_angle(r, self.r_b, self.z, self.a0)
        # dψ/dr = −sqrt(r² − r_b²) / (r_b r)  (derivative of −inv(arccos(r_b/r)))
        dpsi = -np.sqrt(np.maximum(r * r - self.r_b ** 2, 0.0)) / (self.r_b * r)
        x = r * np.cos(psi)
        y = r * np.sin(psi)
        dx = np.cos(psi) - r * np.sin(psi) * dpsi
        return x, y, dx

    def crack_breaks(self, h_c: float):
        """Radii [m] on the involute where the half thickness crosses h_c."""
        r = np.linspace(self.r_start, self.r_a, 4001)
        _, y, _ = self.profile(r)
        f = y - h_c
        idx = np.nonzero(np.signbit(f[:-1]) != np.signbit(f[1:]))[0]
        out = []
        for i in idx:
            g = lambda rr: float(self.profile(np.array([rr]))[1][0]) - h_c  # noqa: E731
            out.append(scipy.optimize.brentq(g, r[i], r[i + 1], xtol=1e-16, rtol=1e-15))
        return np.array(out)

    def _fillet_nodes(self, h_c, g_start):
        """Gauss nodes (x, y, w) [m, m, m] over the whole fillet, root → form circle.

        Panels split at the crack's start γ ``g_start`` and where y = h_c.
        """
        edges = [self.a0, math.pi / 2]
        if g_start is not None and self.a0 < g_start < math.pi / 2:
            edges.append(g_start)
        if h_c is not None:
            y_lo = float(self.fillet(np.array([self.a0]))[1][0])
            if y_lo < h_c < self.y_root:
                edges.append(self._fillet_root(
                    lambda g: float(self.fillet(np.array([g]))[1][0]) - h_c))
        edges = np.sort(np.array(edges))
        lo, hi = edges[:-1, None], edges[1:, None]
        gam = (lo + 0.5 * (_XI + 1.0) * (hi - lo)).ravel()
        x, y, dx, _ = self.fillet(gam)
        w = (0.5 * (hi - lo) * _WI).ravel() * np.abs(dx)   # x grows as γ falls
        return x, y, w

    def compliance(self, r_c, h_c, x_start=None, g_start=None):
        """Compliances 1/k_b, 1/k_s, 1/k_a, 1/k_f [m/N] for contact radii r_c [m].

        ``h_c`` [m] is the crack-tip half height, or None for a healthy tooth;
        the crack starts at x_start [m] on the centre line (None: the root,
        x_root), on the fillet at γ = g_start [rad] ("rack" form).
        """
        r_c = np.atleast_1d(np.asarray(r_c, dtype=float))
        psi_c = half_tooth_angle(r_c, self.r_b, self.z, self.a0)
        alpha_c = np.arccos(self.r_b / r_c)
        a1 = alpha_c - psi_c                                   # load angle α1 [rad]
        x_c, y_c = r_c * np.cos(psi_c), r_c * np.sin(psi_c)
        ca, sa = np.cos(a1)[:, None], np.sin(a1)[:, None]

        edges = [self.r_start]
        if h_c is not None:
            edges += [b for b in self.crack_breaks(h_c) if self.r_start < b < self.r_a]
        edges = np.array(edges + [self.r_a])
        lo = np.broadcast_to(edges[:-1][None, :], (r_c.size, edges.size - 1))
        hi = np.minimum(edges[1:][None, :], r_c[:, None])
        length = np.where(hi > lo, hi - lo, 0.0)               # (M, K)
        r = lo[..., None] + 0.5 * (_XI + 1.0) * length[..., None]   # (M, K, G)
        x, y, dx = self.profile(r)
        w = 0.5 * length[..., None] * _WI * dx
        x, y, w = (a.reshape(r_c.size, -1) for a in (x, y, w))
        extra = None
        if self.x_line is not None:                            # straight segment
            x0, x1 = self.x_line
            xl = x0 + 0.5 * (_XI + 1.0) * (x1 - x0)
            extra = (xl, np.full(_GAUSS_N, self.h_b), 0.5 * (x1 - x0) * _WI)
        elif self.form == "rack":                              # trochoidal fillet
            extra = self._fillet_nodes(h_c, g_start)
        if extra is not None:
            n = extra[0].size
            x = np.concatenate([np.broadcast_to(extra[0], (r_c.size, n)), x], axis=1)
            y = np.concatenate([np.broadcast_to(extra[1], (r_c.size, n)), y], axis=1)
            w = np.concatenate([np.broadcast_to(extra[2], (r_c.size, n)), w], axis=1)
        if h_c is None:
            thick = 2.0 * y
        else:
            xs = self.x_root if x_start is None else x_start
            cut = (y >= h_c) & (x >= xs * (1.0 - 1e-12))
            thick = np.where(cut, y + h_c, 2.0 * y)            # Section 2.5 (fixed)
            if np.any(thick[w != 0] <= 0.0):
                raise ValueError("depth_ratio: the crack severs the tooth "
                                 "(a section of zero thickness); use a smaller depth")
        I = thick ** 3 * self.B / 12.0                         # [m^4]
        A = thick * self.B                                     # [m^2]
        moment_arm = ca * (x_c[:, None] - x) - sa * y_c[:, None]
        cb = np.sum(w * moment_arm ** 2 / (self.E * I), axis=1)
        cs = np.sum(w * 1.2 * ca ** 2 / (self.G * A), axis=1)
        cax = np.sum(w * sa ** 2 / (self.E * A), axis=1)
        u_f = x_c - y_c * np.tan(a1) - self.r_f
        L_, M_, P_, Q_ = self.LMPQ
        uS = u_f / self.S_f
        cf = np.cos(a1) ** 2 / (self.E * self.B) * (
            L_ * uS ** 2 + M_ * uS + P_ * (1.0 + Q_ * np.tan(a1) ** 2))
        return cb, cs, cax, cf


@functools.lru_cache(maxsize=16)
def _tooth(p: GearPairParams, which: str) -> _Tooth:
    if which == "pinion":
        return _Tooth(p.z_pinion, p, p.bore_pinion)
    if which == "gear":
        return _Tooth(p.z_gear, p, p.bore_gear)
    raise ValueError(f"which = {which!r}: must be 'pinion' or 'gear'")


def crack_start(p: GearPairParams, crack: CrackParams):
    """(x_s, y_s, γ_s): where the crack starts on the loaded flank of the pinion.

    x_s [m] along the centre line from the gear centre, y_s [m] the half
    thickness there (the crack's reference thickness 2 y_s), γ_s [rad] the
    fillet parameter (None at the root circle).  ``"root_circle"``: the point
    where the profile meets the root circle, (x_root, y_root);
    ``"tangent_30"``: the fillet point whose tangent makes 30° with the centre
    line (paper Fig. 6; needs ``root_form = "rack"``).
    """
    t = _tooth(p, "pinion")
    if crack.position == "tangent_30":
        g, x, y = t.tangent_section(math.radians(30.0))
        return x, y, g
    return t.x_root, t.y_root, None


def crack_depth(p: GearPairParams, crack: CrackParams):
    """(q, h_c, y_t) [m]: crack depth, crack-tip half height, start half thickness.

    q = depth_ratio · 2 y_t ("full") or depth_ratio · y_t ("half");
    h_c = y_t − q sin θ (Section 2.5), y_t the half thickness where the crack
    starts (``crack_start``: the root circle or the 30° tangent section).
    """
    _, y_t, _ = crack_start(p, crack)
    scale = 2.0 if crack.basis == "full" else 1.0
    q = crack.depth_ratio * scale * y_t
    return q, y_t - q * math.sin(crack.angle), y_t


def single_tooth_stiffness(p: GearPairParams, s, which: str = "pinion",
                           crack: CrackParams | None = None) -> ToothStiffness:
    """Stiffness of one pinion or gear tooth versus its contact position.

    Parameters
    ----------
    p : the gear pair.
    s : array_like, distance [m] from N1 along the line of action to the
        contact point (the pinion contact radius is hypot(r_bp, s), the gear's
        hypot(r_bg, L_N1N2 − s)); must lie within [L_N1A, L_N1D].
    which : "pinion" or "gear".
    crack : a crack on this tooth (pinion only); None or depth 0 = healthy.

    Returns
    -------
    ToothStiffness with arrays shaped like ``s`` flattened [N/m].
    """
    g = gear_geometry(p)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    tol = 1e-12
    if np.any(s < g.L_N1A - tol) or np.any(s > g.L_N1D + tol):
        raise ValueError(f"s: contact positions must lie in [L_N1A, L_N1D] = "
                         f"[{g.L_N1A:.6e}, {g.L_N1D:.6e}] m")
    s = np.clip(s, g.L_N1A, g.L_N1D)
    tooth = _tooth(p, which)
    r_c = g.pinion_radius(s) if which == "pinion" else g.gear_radius(s)
    r_c = np.clip(r_c, tooth.r_start, tooth.r_a)
    h_c = None
    if crack is not None and crack.depth_ratio > 0.0:
        if which != "pinion":
            raise ValueError("crack: only the pinion carries a crack (Section 2.5)")
        h_c = crack_depth(p, crack)[1]
        x_s, _, g_s = crack_start(p, crack)
        cb, cs, ca, cf = tooth.compliance(r_c, h_c, x_s, g_s)
    else:
        cb, cs, ca, cf = tooth.compliance(r_c, None)
    return ToothStiffness(1.0 / cb, 1.0 / cs, 1.0 / ca, 1.0 / cf)


def pair_stiffness(p: GearPairParams, s, crack: CrackParams | None = None) -> np.ndarray:
    """Stiffness of one tooth pair in contact at s [m] from N1 [N/m].

    Hertz, pinion tooth and gear tooth in series (Appendix A, last equation):
    1/k = 1/k_h + 1/k_pinion + 1/k_gear.
    """
    kp = single_tooth_stiffness(p, s, "pinion", crack).k
    kg = single_tooth_stiffness(p, s, "gear").k
    return 1.0 / (1.0 / hertz_stiffness(p) + 1.0 / kp + 1.0 / kg)
