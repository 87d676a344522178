"""Parameters of the lateral-torsional drivetrain model (one frozen dataclass per component).

Every field carries its SI unit and its source in ``metadata``; every class
validates itself in ``__post_init__`` and raises ``ValueError`` naming the
field, the value and the allowed range.  Sources: Table 1 / Table 2 of Yao et
al., Machines 2024, 12, 918 ("the paper"), and ``physics.md`` (the project's
notes on what the paper omits; "physics.md: assumed ...").

Conventions shared by all components
------------------------------------
* x horizontal, y vertical (up); the line of action of the mesh is along y
  (Eqs. 23-25); gravity acts along -y.
* Angles are absolute rotations [rad], positive in the direction the motor
  drives; the gear angle is positive in the direction the pinion drives it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Optional

__all__ = [
    "MotorRotorParams", "CouplingParams", "HubParams", "ShaftParams",
    "BearingParams", "MeshParams", "BrakeParams", "IntegratorParams",
    "DrivetrainParams", "input_coupling", "output_coupling", "pinion_hub",
    "gear_hub", "input_shaft", "output_shaft", "input_bearing",
    "output_bearing", "describe",
]


def _f(default, unit: str, source: str):
    return field(default=default, metadata={"unit": unit, "source": source})


def _check(obj, name: str, lo: float, hi: float, lo_open: bool = False,
           hi_open: bool = False) -> None:
    """Raise ValueError unless lo <= obj.name <= hi (open ends as flagged)."""
    v = getattr(obj, name)
    try:
        fv = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{type(obj).__name__}.{name} = {v!r}: must be a number") from None
    ok = math.isfinite(fv)
    ok = ok and (fv > lo if lo_open else fv >= lo)
    ok = ok and (fv < hi if hi_open else fv <= hi)
    if not ok:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ValueError(f"{type(obj).__name__}.{name} = {v!r}: allowed range "
                         f"{lb}{lo:g}, {hi:g}{rb}")


@dataclass(frozen=True)
class MotorRotorParams:
    """Motor rotor: torsion with eccentricity (Eq. 6) and Jeffcott lateral model (Eq. 22).

    The motor's own bearings (the F_x, F_y of Eq. 22, "method of ref. [38]",
    not given) are linear isotropic supports of stiffness ``k_support`` at the
    end masses m1, m3.
    """

    J: float = _f(0.008, "kg*m^2", "Table 1 (motor J); physics.md: J_I = motor J")
    B: float = _f(1e-3, "N*m*s/rad", "physics.md: assumed electromagnetic damping B (Eq. 6)")
    m1: float = _f(0.4, "kg", "physics.md: assumed Jeffcott left support mass (Eq. 22)")
    m2: float = _f(5.0, "kg", "physics.md: assumed Jeffcott rotor mass (Eq. 22, m of Eq. 6)")
    m3: float = _f(0.4, "kg", "physics.md: assumed Jeffcott right support mass (Eq. 22)")
    k1: float = _f(2.5e7, "N/m", "physics.md: assumed shaft bending stiffness k1 (Eq. 22)")
    k2: float = _f(2.5e7, "N/m", "physics.md: assumed shaft bending stiffness k2 (Eq. 22)")
    c1: float = _f(300.0, "N*s/m", "physics.md: Jeffcott damping c = 200-500 (Eq. 22)")
    c2: float = _f(300.0, "N*s/m", "physics.md: Jeffcott damping c = 200-500 (Eq. 22)")
    c3: float = _f(300.0, "N*s/m", "physics.md: Jeffcott damping c = 200-500 (Eq. 22)")
    eccentricity: float = _f(10e-6, "m", "physics.md: assumed eccentricity 10 um (Eqs. 6, 22)")
    phase: float = _f(0.0, "rad", "Eq. 22 unbalance phase beta; assumed 0")
    k_support: float = _f(1e8, "N/m",
                          "assumed linear radial stiffness of each motor bearing "
                          "(typical ball bearing order; the paper cites ref. [38] only)")

    def __post_init__(self):
        _check(self, "J", 1e-5, 10.0)
        _check(self, "B", 0.0, 10.0)
        for n in ("m1", "m2", "m3"):
            _check(self, n, 1e-3, 500.0)
        for n in ("k1", "k2", "k_support"):
            _check(self, n, 1e3, 1e12)
        for n in ("c1", "c2", "c3"):
            _check(self, n, 0.0, 1e6)
        _check(self, "eccentricity", 0.0, 1e-3)
        _check(self, "phase", -2 * math.pi, 2 * math.pi)


@dataclass(frozen=True)
class CouplingParams:
    """A torsional coupling (input: k_I, c_I; output: k_O, c_O; Eqs. 23-24, Table 2)."""

    k: float = _f(9e6, "N*m/rad", "Table 2 k_I")
    c: float = _f(17.0, "N*m*s/rad", "Table 2 c_I")

    def __post_init__(self):
        _check(self, "k", 1.0, 1e10)
        _check(self, "c", 0.0, 1e5)


def input_coupling() -> CouplingParams:
    """Input coupling k_I = 9e6 N*m/rad, c_I = 17 N*m*s/rad (Table 2)."""
    return CouplingParams(k=9e6, c=17.0)


def output_coupling() -> CouplingParams:
    """Output coupling k_O = 7e6 N*m/rad, c_O = 11 N*m*s/rad (Table 2)."""
    return CouplingParams(k=7e6, c=11.0)


@dataclass(frozen=True)
class HubParams:
    """A gear hub on its shaft (Eqs. 23-24): mass, inertia about the mass centre, eccentricity."""

    m: float = _f(2.328, "kg", "Table 1 m_p")
    J: float = _f(0.0195, "kg*m^2", "Table 1 J_p")
    eccentricity: float = _f(10e-6, "m", "physics.md: assumed gear eccentricity e1, e2 = 10 um")
    phase: float = _f(0.0, "rad", "assumed phase of the eccentricity at angle 0")

    def __post_init__(self):
        _check(self, "m", 1e-3, 1e3)
        _check(self, "J", 1e-6, 100.0)
        _check(self, "eccentricity", 0.0, 1e-3)
        _check(self, "phase", -2 * math.pi, 2 * math.pi)


def pinion_hub() -> HubParams:
    """Pinion hub, Table 1: m_p = 2.328 kg, J_p = 0.0195 kg*m^2."""
    return HubParams(m=2.328, J=0.0195)


def gear_hub() -> HubParams:
    """Gear hub, Table 1: m_g = 3.937 kg, J_g = 0.0614 kg*m^2."""
    return HubParams(m=3.937, J=0.0614)


@dataclass(frozen=True)
class ShaftParams:
    """Lateral shaft stiffness between the hub and its two bearings (Eqs. 23-24).

    The hub sits at ``zeta`` of the span: the shaft deflection at the hub is
    x_hub - (zeta x_far + (1 - zeta) x_near), i.e. the paper's zeta_1 = zeta
    (weight of bearing 2 / 4) and zeta_2 = 1 - zeta (weight of bearing 1 / 3),
    with the zeta_4 -> zeta_3 fix of physics.md item 8.
    """

    k: float = _f(3e8, "N/m", "Table 2 k_p (transverse, input shaft)")
    c: float = _f(1.1e3, "N*s/m", "Table 2 c_p (transverse, input shaft)")
    zeta: float = _f(0.5, "-", "paper Sec. 2.4: zeta_i = 0.5")

    def __post_init__(self):
        _check(self, "k", 1e3, 1e12)
        _check(self, "c", 0.0, 1e6)
        _check(self, "zeta", 0.0, 1.0, lo_open=True, hi_open=True)


def input_shaft() -> ShaftParams:
    """Input shaft, Table 2: k_p = 3e8 N/m, c_p = 1.1e3 N*s/m, zeta = 0.5."""
    return ShaftParams(k=3e8, c=1.1e3, zeta=0.5)


def output_shaft() -> ShaftParams:
    """Output shaft, Table 2: k_g = 2e8 N/m, c_g = 0.9e3 N*s/m, zeta = 0.5."""
    return ShaftParams(k=2e8, c=0.9e3, zeta=0.5)


@dataclass(frozen=True)
class BearingParams:
    """A rolling bearing (Harsha 2005 force law, physics.md).

    F = -k_b sum_i max(x cos th_i + y sin th_i - gamma0, 0)^1.5 (cos th_i, sin th_i),
    th_i = th_c + 2 pi (i - 1) / N, cage angle th_c = th_shaft r / (R + r)
    (outer race fixed).  Only the ratio r/(R + r) enters, so the physics.md
    item 12 doubt (diameters vs radii) does not change the model.
    ``model = "linear"`` replaces the law by F = -k_linear (x, y) (free-vibration
    checks, "nonlinearities off").
    """

    k_b: float = _f(1.334e10, "N/m^1.5", "Table 2 k_b1 (input shaft)")
    clearance: float = _f(20e-6, "m", "Table 2 gamma_01 = 0.02 mm (input shaft)")
    n_rollers: int = _f(14, "-", "Table 2 N1 (input shaft)")
    R: float = _f(0.09, "m", "Table 2 R1 (physics.md item 12: likely a diameter; only r/(R+r) used)")
    r: float = _f(0.05, "m", "Table 2 r1 (physics.md item 12: likely a diameter; only r/(R+r) used)")
    m: float = _f(0.5, "kg", "physics.md: assumed bearing mass m_b = 0.5 kg")
    c: float = _f(1e3, "N*s/m", "physics.md: bearing damping c_b = 1e3 N*s/m")
    model: str = _f("harsha", "-", "'harsha' (physics.md, Harsha 2005) or 'linear'")
    k_linear: float = _f(1e8, "N/m", "assumed stiffness for model='linear' only")

    def __post_init__(self):
        _check(self, "k_b", 1e3, 1e14)
        _check(self, "clearance", 0.0, 1e-3)
        if isinstance(self.n_rollers, bool) or not isinstance(self.n_rollers, int) \
                or not 3 <= self.n_rollers <= 64:
            raise ValueError(f"BearingParams.n_rollers = {self.n_rollers!r}: "
                             f"allowed range integer [3, 64]")
        _check(self, "R", 1e-3, 2.0, lo_open=True)
        _check(self, "r", 1e-3, 2.0, lo_open=True)
        _check(self, "m", 1e-3, 100.0)
        _check(self, "c", 0.0, 1e6)
        if self.model not in ("harsha", "linear"):
            raise ValueError(f"BearingParams.model = {self.model!r}: allowed "
                             f"values 'harsha', 'linear'")
        _check(self, "k_linear", 1e3, 1e12)

    @property
    def cage_ratio(self) -> float:
        """Cage speed over shaft speed r / (R + r) [-] (Harsha 2005)."""
        return self.r / (self.R + self.r)


def input_bearing() -> BearingParams:
    """Bearings 1, 2 (input shaft), Table 2: k_b = 1.334e10, gamma0 = 20 um, N = 14."""
    return BearingParams(k_b=1.334e10, clearance=20e-6, n_rollers=14, R=0.09, r=0.05)


def output_bearing() -> BearingParams:
    """Bearings 3, 4 (output shaft), Table 2: k_b = 1.056e10, gamma0 = 50 um, N = 18."""
    return BearingParams(k_b=1.056e10, clearance=50e-6, n_rollers=18, R=0.04, r=0.02)


FRICTION_LAWS = ("none", "constant", "benedict_kelley", "xu")


@dataclass(frozen=True)
class MeshParams:
    """Mesh force (Eq. 25), backlash (Appendix B), STE, mesh damping and friction.

    Friction laws: ``"constant"`` mu; ``"benedict_kelley"`` (Benedict & Kelley
    1961, in the SI form used by He, Gunda & Singh, Wear 2007):
    mu = 0.0127 C_R log10(3.17e8 w / (eta0 v_s v_e^2)), w = load per face
    width [N/m], eta0 [cP = mPa*s], v_s sliding, v_e entraining (sum of
    rolling) speed [m/s]; v_s is floored at ``v_band`` and mu clipped to
    [0, mu_max] (the log diverges at the pitch point).  CAUTION: the unit
    basis of the constant 3.17e8 is not verified here; with these defaults it
    gives mu ~ 0.1 (at the cap) at the rig's 5 N*m load, above physics.md's
    ~0.028, so calibrate oil_viscosity / bk_roughness before relying on it
    (the default law is the constant mu).

    ``"xu"``: Xu, Kahraman, Anderson & Maddock 2007 (*J. Tribol.* 129:58-68),
    the regression of thermal EHL predictions that physics.md names first:

        mu = exp(f) P_h^b2 |SR|^b3 V_e^b6 eta0^b7 R^b8,
        f  = b1 + b4 |SR| P_h log10(eta0) + b5 exp(-|SR| P_h log10(eta0)) + b9 exp(S),

    b1..b9 = -8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601,
    0.752755, -0.390958, 0.620305 (dynamics.XU_COEFFS), in Xu's units: P_h the
    maximum Hertzian pressure [GPa], SR = v_s / V_e the slide-to-roll ratio,
    V_e = (V_1 + V_2)/2 the entraining speed [m/s], eta0 the oil's inlet dynamic
    viscosity [cP = mPa*s], R = s_p s_g/(s_p + s_g) the effective radius of
    curvature [m] (s the involute radii of curvature, the contact's distances
    from N1 and N2), S the composite rms roughness [um].  P_h = sqrt(w E*/(pi
    R)) (Hertz line contact; w the pair's load per face width, 1/E* = 2 (1 -
    nu^2)/E).  mu vanishes at the pitch point (|SR|^1.036) and is clipped to
    mu_max.  At the rig's light load (5 N*m: P_h ~ 0.2 GPa) the formula is
    used below the pressures of Xu's regression; it gives mu ~ 0.02 there.
    The direction of every law is tanh(v_rel / v_band) of the relative sliding
    velocity (smoothed sign).
    """

    half_backlash: float = _f(60e-6, "m", "physics.md: half backlash b = 60 um (Appendix B f(x))")
    damping_ratio: float = _f(0.07, "-", "physics.md: mesh damping c = 2 xi sqrt(k m_e), xi = 0.07")
    ste_mean: float = _f(0.0, "m", "physics.md: e(t) = e0 + e_r sin(w t); e0 assumed 0")
    ste_amplitude: float = _f(5e-6, "m", "physics.md: e_r = 5-10 um (grade 6-7)")
    ste_order: float = _f(1.0, "-",
                          "physics.md: e(t) = e0 + e_r sin(w_m t): harmonic order of the "
                          "pinion rotation (1 = once per pinion revolution)")
    friction_law: str = _f("constant", "-", "physics.md item 11: 'none', 'constant', 'benedict_kelley', 'xu'")
    mu: float = _f(0.03, "-", "physics.md: constant mu 0.03-0.06")
    v_band: float = _f(0.01, "m/s", "assumed smoothing band of sgn(v_s) (tanh)")
    bk_roughness: float = _f(1.0, "-", "Benedict-Kelley roughness factor C_R, assumed 1")
    oil_viscosity: float = _f(50.0, "mPa*s", "assumed inlet dynamic viscosity eta0 of the oil (ISO VG 68 "
                              "warm), Benedict-Kelley and Xu laws")
    roughness_rms: float = _f(0.5e-6, "m", "assumed composite rms roughness S of the flanks (ground gears), "
                              "Xu law")
    mu_max: float = _f(0.1, "-", "assumed cap of a speed-dependent mu")

    def __post_init__(self):
        _check(self, "half_backlash", 0.0, 1e-3)
        _check(self, "damping_ratio", 0.0, 1.0)
        _check(self, "ste_mean", -1e-3, 1e-3)
        _check(self, "ste_amplitude", 0.0, 1e-3)
        _check(self, "ste_order", 0.0, 1000.0)
        if self.friction_law not in FRICTION_LAWS:
            raise ValueError(f"MeshParams.friction_law = {self.friction_law!r}: "
                             f"allowed values {FRICTION_LAWS}")
        _check(self, "mu", 0.0, 1.0)
        _check(self, "v_band", 1e-6, 10.0)
        _check(self, "bk_roughness", 0.1, 10.0)
        _check(self, "oil_viscosity", 0.1, 1e4)
        _check(self, "roughness_rms", 0.0, 5e-6)
        _check(self, "mu_max", 0.0, 1.0)


@dataclass(frozen=True)
class BrakeParams:
    """Powder brake on the output inertia J_O: T_O = -T_brake tanh(w_O / w_s) (Eq. 24)."""

    J: float = _f(0.005, "kg*m^2", "physics.md: assumed J_O = 0.005 (10 N*m powder brake)")
    omega_smooth: float = _f(1.0, "rad/s", "assumed smoothing speed w_s of the brake sign")

    def __post_init__(self):
        _check(self, "J", 1e-5, 10.0)
        _check(self, "omega_smooth", 1e-6, 1e3)


@dataclass(frozen=True)
class IntegratorParams:
    """Fixed-step RK4 integration, output sampling and divergence bounds."""

    substep: float = _f(10e-6, "s",
                        "chosen from the linearised modes (modes.py: |lambda|_max = 4.0e4 1/s, "
                        "|lambda h| = 0.40, RK4 limit 2.78) and the convergence test (halving "
                        "changes RMS and mesh peaks < 0.1 %); divides the 50 us sample period")
    sample_rate: float = _f(20e3, "Hz", "issue 4: vibration frames at >= 20 kHz")
    max_lateral: float = _f(1e-3, "m", "issue 4: lateral displacement beyond 1 mm = divergence")
    max_speed: float = _f(2e3, "rad/s", "assumed bound (13x the 1500 rpm rating) = divergence")

    def __post_init__(self):
        _check(self, "substep", 1e-8, 1e-3)
        _check(self, "sample_rate", 20e3, 1e7)
        _check(self, "max_lateral", 1e-6, 0.1)
        _check(self, "max_speed", 1.0, 1e5)
        ns = round(1.0 / (self.sample_rate * self.substep))
        if ns < 1 or abs(ns * self.substep * self.sample_rate - 1.0) > 1e-9:
            raise ValueError(f"IntegratorParams.substep = {self.substep!r}: must divide the "
                             f"sample period 1/sample_rate = {1 / self.sample_rate:g} s "
                             f"a whole number of times")


@dataclass(frozen=True)
class DrivetrainParams:
    """All parameters of the drivetrain (gearbox participant).

    ``gear_pair`` is a ``mgs_gearbox.geometry.GearPairParams`` (None = its
    defaults, Table 1); ``crack_angle`` etc. are those of
    ``mgs_gearbox.tvms.CrackParams`` (None = its defaults).
    """

    motor: MotorRotorParams = field(default_factory=MotorRotorParams,
                                    metadata={"unit": "-", "source": "Eqs. 6, 22"})
    input_coupling: CouplingParams = field(default_factory=input_coupling,
                                           metadata={"unit": "-", "source": "Table 2"})
    output_coupling: CouplingParams = field(default_factory=output_coupling,
                                            metadata={"unit": "-", "source": "Table 2"})
    pinion: HubParams = field(default_factory=pinion_hub, metadata={"unit": "-", "source": "Table 1"})
    gear: HubParams = field(default_factory=gear_hub, metadata={"unit": "-", "source": "Table 1"})
    input_shaft: ShaftParams = field(default_factory=input_shaft,
                                     metadata={"unit": "-", "source": "Table 2"})
    output_shaft: ShaftParams = field(default_factory=output_shaft,
                                      metadata={"unit": "-", "source": "Table 2"})
    bearing1: BearingParams = field(default_factory=input_bearing,
                                    metadata={"unit": "-", "source": "Table 2"})
    bearing2: BearingParams = field(default_factory=input_bearing,
                                    metadata={"unit": "-", "source": "Table 2"})
    bearing3: BearingParams = field(default_factory=output_bearing,
                                    metadata={"unit": "-", "source": "Table 2"})
    bearing4: BearingParams = field(default_factory=output_bearing,
                                    metadata={"unit": "-", "source": "Table 2"})
    mesh: MeshParams = field(default_factory=MeshParams, metadata={"unit": "-", "source": "Eq. 25"})
    brake: BrakeParams = field(default_factory=BrakeParams, metadata={"unit": "-", "source": "Eq. 24"})
    integrator: IntegratorParams = field(default_factory=IntegratorParams,
                                         metadata={"unit": "-", "source": "issue 4"})
    gear_pair: Optional[object] = field(default=None, metadata={
        "unit": "-", "source": "Table 1 via mgs_gearbox.geometry.GearPairParams"})
    crack_angle: Optional[float] = _f(None, "rad", "tvms.CrackParams default (physics.md: 45 deg)")
    crack_position: str = _f("tangent_30", "-",
                             "tvms.CrackParams.position: 'tangent_30' (the fillet's 30 deg "
                             "tangent section, paper Figs. 6-7; issue 15) or 'root_circle'")
    points_per_mesh_cycle: int = _f(64, "-", "mesh_table grid density (interpolated linearly)")
    modal_load_torque: float = _f(5.0, "N*m",
                                  "issue 15 item 3: brake torque of the loaded static equilibrium "
                                  "at which Drivetrain.linear_model linearises the bearings "
                                  "(cage-averaged); the shipped sweep's calibration point")
    gravity: float = _f(9.81, "m/s^2", "standard gravity (Eqs. 23-24 m g terms)")
    cage_rotation: bool = _f(True, "-", "Harsha 2005 roller-angle rotation with the cage")
    initial_speed: float = _f(0.0, "rad/s", "issue 4: initial motor speed (0 = at rest)")
    initial_crack_depth: float = _f(0.0, "-", "crack depth ratio at t = 0")

    def __post_init__(self):
        _check(self, "gravity", 0.0, 100.0)
        _check(self, "initial_speed", -1e3, 1e3)
        _check(self, "initial_crack_depth", 0.0, 1.0)
        if isinstance(self.points_per_mesh_cycle, bool) or \
                not isinstance(self.points_per_mesh_cycle, int) or \
                not 4 <= self.points_per_mesh_cycle <= 4096:
            raise ValueError(f"DrivetrainParams.points_per_mesh_cycle = "
                             f"{self.points_per_mesh_cycle!r}: allowed range integer [4, 4096]")
        if self.crack_angle is not None:
            _check(self, "crack_angle", 0.0, math.pi / 2)
        _check(self, "modal_load_torque", 0.0, 1e3)
        if self.crack_position not in ("root_circle", "tangent_30"):
            raise ValueError(f"DrivetrainParams.crack_position = {self.crack_position!r}: "
                             f"must be 'root_circle' or 'tangent_30'")


def describe(p, prefix: str = "") -> str:
    """A table "name [unit] = value  (source)" of a parameter dataclass, nested."""
    lines = []
    for f_ in fields(p):
        v = getattr(p, f_.name)
        if hasattr(v, "__dataclass_fields__") and type(v).__module__ == __name__:
            lines.append(describe(v, prefix + f_.name + "."))
        else:
            lines.append(f"{prefix}{f_.name} [{f_.metadata.get('unit', '?')}] = {v!r}"
                         f"  ({f_.metadata.get('source', '?')})")
    return "\n".join(lines)
