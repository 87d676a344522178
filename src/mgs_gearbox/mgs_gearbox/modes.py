"""Linearised modes of the drivetrain and the choice of the RK4 substep.

Pure code.  The mass, damping and stiffness matrices M, C, K (22 x 22, DOF
order of ``dynamics.STATE_NAMES``) are assembled element by element from the
same parameters the kernel uses, linearised

* at the mean mesh stiffness k_bar (teeth in contact, no backlash gap),
* with each Harsha bearing linearised at its LOADED static equilibrium
  (``loaded_linear_model``, issue 15 item 3): its weight, its lever share of
  the hub weight and of the mesh force F = T_load / r_bg at the operating
  brake torque (Eqs. 23-25), the bearing brought to equilibrium at each of 32
  cage angles over one roller pitch and the analytic tangent K_b = 1.5 k_b
  sum_i sqrt(d_i) n_i n_i^T (rollers in contact, d_i = x cos th_i + y sin th_i
  - gamma0) averaged over them; ``k_linear`` for ``model = "linear"``
  bearings.  ``linearise`` alone keeps the former linearisation (gravity
  sag, cage angle 0), which misses the lateral modes by up to 22 % at 5 N m
  (-16 % at 2 N m, +46 % at 8 N m: the mesh force first unloads the gear
  bearings against gravity, then loads them); the torsional modes and
  |lambda|_max (4.006e4 1/s, the 6.2-6.4 kHz coupling modes) do not move,
* without the eccentricities (they add m e^2 ~ 1e-10 kg*m^2 to the inertias).

``Drivetrain.linear_model`` is the loaded, cage-averaged model at
``DrivetrainParams.modal_load_torque`` (computed on first use); the substep
check (``check_substep`` in ``Drivetrain.__init__``) takes the larger
|lambda h| of the gravity-sag linearisation and the loaded one at 4 cage
angles (|lambda|_max is the couplings', the bearings do not set it).  Checked against the kernel's free vibration about its own
loaded static equilibrium (test_modes.py).

RK4 is stable for a mode lambda when |lambda h| < 2.78 (conservative bound of
the RK4 stability region, whose real-axis limit is 2.785 and imaginary-axis
limit 2.83; Hairer & Wanner, *Solving ODEs II*, Sec. IV.2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from . import dynamics as dyn

__all__ = ["LinearModel", "linearise", "natural_frequencies", "recommend_substep",
           "check_substep", "harsha_stiffness", "RK4_STABILITY_LIMIT",
           "loaded_linear_model", "loaded_bearing_stiffness", "bearing_equilibrium",
           "mesh_load_shares"]

RK4_STABILITY_LIMIT = 2.78
"""|lambda h| below which an RK4 substep is accepted [-]."""


@dataclass(frozen=True)
class LinearModel:
    """Linearised matrices: M [kg | kg*m^2], C [N*s/m ...], K [N/m ...], (22, 22) each."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray

    def state_matrix(self) -> np.ndarray:
        """A (44, 44) of dx/dt = A x, x = [q, dq/dt] [1/s]."""
        n = self.M.shape[0]
        Minv = np.diag(1.0 / np.diag(self.M))
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ self.K
        A[n:, n:] = -Minv @ self.C
        return A


def harsha_stiffness(P, BR, RC, RS, j: int, xb: float, yb: float,
                     cage_angle: float = 0.0) -> np.ndarray:
    """Tangent stiffness (2, 2) [N/m] of bearing j at displacement (xb, yb) [m].

    The rollers sit at their angles turned by ``cage_angle`` [rad] (the
    kernel's θ_c = cage ratio · shaft angle, ``dynamics._bearing_force``).
    """
    if BR[j, dyn.B_LIN] > 0.5:
        return BR[j, dyn.B_KLIN] * np.eye(2)
    c0, s0 = math.cos(cage_angle), math.sin(cage_angle)
    nr = int(BR[j, dyn.B_N])
    nx = c0 * RC[j, :nr] - s0 * RS[j, :nr]
    ny = s0 * RC[j, :nr] + c0 * RS[j, :nr]
    d = xb * nx + yb * ny - BR[j, dyn.B_GAM]
    w = 1.5 * BR[j, dyn.B_KB] * np.sqrt(np.maximum(d, 0.0))
    kxy = float(np.sum(w * nx * ny))
    return np.array([[float(np.sum(w * nx * nx)), kxy], [kxy, float(np.sum(w * ny * ny))]])


def mesh_load_shares(P, load_torque: float) -> np.ndarray:
    """Downward static load (4,) [N] the mesh force puts on each bearing.

    The mesh force F = T_load / r_bg [N] (brake torque T_load [N*m] at the gear
    shaft, friction neglected; = T_pinion / r_bp) acts along y (Eq. 25): down
    on the pinion, up on the gear, shared by the bearings by the lever zeta
    (Eqs. 23-24), as in the static balance of test_dynamics.
    """
    F = load_torque / P[dyn.P_RBG]
    z1, z3 = P[dyn.P_ZIN], P[dyn.P_ZOUT]
    return np.array([(1.0 - z1) * F, z1 * F, -(1.0 - z3) * F, -z3 * F])


def bearing_equilibrium(P, BR, RC, RS, j: int, W: float, cage_angle: float = 0.0,
                        start=None):
    """Displacement (x, y) [m] of bearing j's mass carrying W [N] downward at a cage angle.

    Solves F_bearing(x, y) = (0, W) (Harsha force law of the kernel) as the
    minimum of the total potential Pi = 2/5 k_b sum d_i^(5/2) + W y (convex in
    (x, y)), by Levenberg-damped Newton steps with the analytic tangent
    ``harsha_stiffness`` and a descent check on Pi, from ``start`` (default
    the roller-symmetric solution x = 0 of ``static_bearing_sag``); residual
    < 1e-6 of the load (typically 1e-10).  With the rollers turned, one roller alone cannot
    carry a vertical load: the mass moves sideways in the clearance until a
    second one takes it.
    """
    if start is None:
        start = (0.0, -_solve_sag(P, BR, RC, RS, j, W))
    if BR[j, dyn.B_LIN] > 0.5 or W == 0.0:
        return 0.0, -_solve_sag(P, BR, RC, RS, j, W)
    gam, kb = BR[j, dyn.B_GAM], BR[j, dyn.B_KB]
    c0, s0 = math.cos(cage_angle), math.sin(cage_angle)
    nr = int(BR[j, dyn.B_N])
    n = np.stack([c0 * RC[j, :nr] - s0 * RS[j, :nr], s0 * RC[j, :nr] + c0 * RS[j, :nr]], axis=1)
    load = np.array([0.0, W])

    def energy(q):
        d = np.maximum(n @ q - gam, 0.0)
        return 0.4 * kb * np.sum(d ** 2.5) + W * q[1]

    def grad(q):          # = -(F_bearing - (0, W))
        d = np.maximum(n @ q - gam, 0.0)
        return kb * (d ** 1.5) @ n + load

    q = np.array(start, dtype=float)
    k_ref = abs(W) / max(gam, 1e-9)           # [N/m] scale of the damping
    mu = 1e-6
    for _ in range(200):
        g = grad(q)
        if np.max(np.abs(g)) < 1e-10 * abs(W):
            break
        H = harsha_stiffness(P, BR, RC, RS, j, q[0], q[1], cage_angle)
        e0 = energy(q)
        while True:
            a_, b_, d_ = H[0, 0] + mu * k_ref, H[0, 1], H[1, 1] + mu * k_ref
            det = a_ * d_ - b_ * b_
            step = np.array([-(d_ * g[0] - b_ * g[1]) / det, -(a_ * g[1] - b_ * g[0]) / det])
            if energy(q + step) <= e0 + 1e-14 * abs(e0):
                q = q + step
                mu = max(mu / 10.0, 1e-6)
                break
            mu *= 10.0
            if mu > 1e12:
                break
    res = grad(q)
    if not np.max(np.abs(res)) < 1e-6 * abs(W):
        raise FloatingPointError(f"bearing {j + 1}: no static equilibrium under {W:.4g} N at "
                                 f"cage angle {cage_angle:.4g} rad (residual {res} N)")
    return float(q[0]), float(q[1])


def _rotated_force(P, BR, RC, RS, j, xb, yb, cage_angle):
    """Harsha force (F_x, F_y) [N] with the rollers turned by cage_angle (kernel law)."""
    c0, s0 = math.cos(cage_angle), math.sin(cage_angle)
    fx = fy = 0.0
    for i in range(int(BR[j, dyn.B_N])):
        ci = c0 * RC[j, i] - s0 * RS[j, i]
        si = s0 * RC[j, i] + c0 * RS[j, i]
        d = xb * ci + yb * si - BR[j, dyn.B_GAM]
        if d > 0.0:
            f = BR[j, dyn.B_KB] * d * math.sqrt(d)
            fx -= f * ci
            fy -= f * si
    return fx, fy


def loaded_bearing_stiffness(P, BR, RC, RS, load_torque: float = 0.0, n_cage: int = 32,
                             cage_angle=None):
    """Bearing stiffness (4, 2, 2) [N/m] at the loaded static equilibrium.

    Each bearing carries its weight, its lever share of the hub weight and of
    the mesh force at ``load_torque`` [N*m] (``static_bearing_sag``,
    ``mesh_load_shares``); at each of ``n_cage`` cage angles evenly spaced
    over one roller pitch 2 pi / N (the stiffness is periodic in it) the
    bearing is brought to equilibrium under that load (``bearing_equilibrium``)
    and linearised there; the tangents are averaged (a mode slow against the
    roller pass, or the mean over a run, sees the mean; midpoint rule, 32
    angles: 0.13 % on the frequencies against 256).  ``cage_angle`` [rad],
    scalar or (4,) per bearing, given: that one angle instead of the average.
    """
    g = P[dyn.P_G]
    z1, z3 = P[dyn.P_ZIN], P[dyn.P_ZOUT]
    W = np.array([
        BR[0, 0] * g + (1.0 - z1) * P[dyn.P_MP] * g,
        BR[1, 0] * g + z1 * P[dyn.P_MP] * g,
        BR[2, 0] * g + (1.0 - z3) * P[dyn.P_MG] * g,
        BR[3, 0] * g + z3 * P[dyn.P_MG] * g,
    ]) + mesh_load_shares(P, load_torque)
    out = np.zeros((4, 2, 2))
    for j in range(4):
        nr = max(int(BR[j, dyn.B_N]), 1)
        angles = ([float(np.broadcast_to(np.asarray(cage_angle, dtype=float), (4,))[j])]
                  if cage_angle is not None else (2.0 * math.pi / nr) * ((np.arange(n_cage) + 0.5) / n_cage))
        start = (0.0, -_solve_sag(P, BR, RC, RS, j, W[j]))
        for a in angles:            # continuation: start from the previous angle's solution
            xb, yb = bearing_equilibrium(P, BR, RC, RS, j, W[j], a, start)
            start = (xb, yb)
            out[j] += harsha_stiffness(P, BR, RC, RS, j, xb, yb, a)
        out[j] /= len(angles)
    return out


def loaded_linear_model(P, BR, RC, RS, k_mean: float, load_torque: float = 0.0,
                        n_cage: int = 32, cage_angle=None) -> LinearModel:
    """``linearise`` with the bearings of ``loaded_bearing_stiffness`` (issue 15 item 3).

    k_mean [N/m] mean mesh stiffness, load_torque [N*m] brake torque of the
    operating point (gravity always included), n_cage cage angles averaged
    (or one ``cage_angle`` [rad]).
    """
    Kb = loaded_bearing_stiffness(P, BR, RC, RS, load_torque, n_cage, cage_angle)
    return linearise(P, BR, RC, RS, k_mean, bearing_stiffness=Kb)


def _spring(K, idx, coef, k):
    """Add a spring k on the coordinate s = sum coef_i q_idx_i."""
    v = np.zeros(K.shape[0])
    v[list(idx)] = coef
    K += k * np.outer(v, v)


def linearise(P, BR, RC, RS, k_mean: float, bearing_disp=None,
              bearing_stiffness=None) -> LinearModel:
    """Linearised M, C, K of the kernel model (arrays from ``dynamics.pack_params``).

    k_mean : mean mesh stiffness [N/m]; bearing_disp : (4, 2) bearing-mass
    displacements [m] at which the Harsha bearings are linearised, cage
    angle 0 (None: the gravity-loaded static sag from ``static_bearing_sag``);
    bearing_stiffness : (4, 2, 2) [N/m] bearing tangents to use instead
    (``loaded_bearing_stiffness``: loaded, cage-averaged).
    """
    if bearing_disp is None and bearing_stiffness is None:
        bearing_disp = static_bearing_sag(P, BR, RC, RS)
    n = dyn.NDOF
    M = np.zeros((n, n))
    C = np.zeros((n, n))
    K = np.zeros((n, n))
    m = np.array([P[dyn.P_JI], P[dyn.P_JP], P[dyn.P_JG], P[dyn.P_JO],
                  P[dyn.P_MP], P[dyn.P_MP], P[dyn.P_MG], P[dyn.P_MG],
                  BR[0, 0], BR[0, 0], BR[1, 0], BR[1, 0],
                  BR[2, 0], BR[2, 0], BR[3, 0], BR[3, 0],
                  P[dyn.P_M1], P[dyn.P_M1], P[dyn.P_M2], P[dyn.P_M2],
                  P[dyn.P_M3], P[dyn.P_M3]])
    M[np.diag_indices(n)] = m
    # couplings (Eqs. 23, 24)
    _spring(K, (0, 1), (1, -1), P[dyn.P_KI])
    _spring(C, (0, 1), (1, -1), P[dyn.P_CI])
    _spring(K, (2, 3), (1, -1), P[dyn.P_KO])
    _spring(C, (2, 3), (1, -1), P[dyn.P_CO])
    C[0, 0] += P[dyn.P_B]
    # mesh (Eq. 25) at k_mean, c = 2 xi sqrt(k m_e)
    mesh = ((1, 2, 5, 7), (P[dyn.P_RBP], -P[dyn.P_RBG], 1.0, -1.0))
    _spring(K, *mesh, k_mean)
    _spring(C, *mesh, 2.0 * P[dyn.P_XI] * math.sqrt(k_mean * P[dyn.P_ME]))
    # shafts with the zeta lever (Eqs. 23, 24; physics.md item 8)
    z1 = P[dyn.P_ZIN]
    z3 = P[dyn.P_ZOUT]
    for c in range(2):
        idx = (4 + c, 10 + c, 8 + c)
        _spring(K, idx, (1.0, -z1, -(1.0 - z1)), P[dyn.P_KPS])
        _spring(C, idx, (1.0, -z1, -(1.0 - z1)), P[dyn.P_CPS])
        idx = (6 + c, 14 + c, 12 + c)
        _spring(K, idx, (1.0, -z3, -(1.0 - z3)), P[dyn.P_KGS])
        _spring(C, idx, (1.0, -z3, -(1.0 - z3)), P[dyn.P_CGS])
    # bearings
    for j in range(4):
        s = slice(8 + 2 * j, 10 + 2 * j)
        K[s, s] += (harsha_stiffness(P, BR, RC, RS, j, *bearing_disp[j])
                    if bearing_stiffness is None else bearing_stiffness[j])
        C[s, s] += BR[j, dyn.B_C] * np.eye(2)
    # Jeffcott rotor (Eq. 22) with linear supports
    for c in range(2):
        _spring(K, (16 + c, 18 + c), (1, -1), P[dyn.P_K1])
        _spring(K, (18 + c, 20 + c), (1, -1), P[dyn.P_K2])
        K[16 + c, 16 + c] += P[dyn.P_KMS]
        K[20 + c, 20 + c] += P[dyn.P_KMS]
        C[16 + c, 16 + c] += P[dyn.P_C1]
        C[18 + c, 18 + c] += P[dyn.P_C2]
        C[20 + c, 20 + c] += P[dyn.P_C3]
    return LinearModel(M=M, C=C, K=K)


def static_bearing_sag(P, BR, RC, RS, extra_load=None) -> np.ndarray:
    """Bearing-mass displacements (4, 2) [m] under gravity (+ extra vertical loads [N]).

    Each bearing carries its own weight plus its lever share of the hub
    weight (zeta, Eqs. 23-24); extra_load (4,) adds a downward force per
    bearing [N].  Solved per bearing for the Harsha force balance (Newton).
    """
    g = P[dyn.P_G]
    z1 = P[dyn.P_ZIN]
    z3 = P[dyn.P_ZOUT]
    loads = np.array([
        BR[0, 0] * g + (1.0 - z1) * P[dyn.P_MP] * g,
        BR[1, 0] * g + z1 * P[dyn.P_MP] * g,
        BR[2, 0] * g + (1.0 - z3) * P[dyn.P_MG] * g,
        BR[3, 0] * g + z3 * P[dyn.P_MG] * g,
    ])
    if extra_load is not None:
        loads = loads + np.asarray(extra_load, dtype=float)
    out = np.zeros((4, 2))
    for j in range(4):
        out[j, 1] = -_solve_sag(P, BR, RC, RS, j, loads[j])
    return out


def _solve_sag(P, BR, RC, RS, j, W):
    """Downward displacement y [m] of bearing j carrying W [N] downward (x = 0).

    W < 0 (an upward load) gives y < 0: the roller set of an even N is
    symmetric about the x axis.
    """
    if W == 0.0:
        return 0.0
    if W < 0.0:
        return -_solve_sag(P, BR, RC, RS, j, -W)
    if BR[j, dyn.B_LIN] > 0.5:
        return W / BR[j, dyn.B_KLIN]
    gam = BR[j, dyn.B_GAM]
    lo, hi = gam, gam + 1e-6
    while dyn._bearing_force(j, 0.0, -hi, 0.0, P, BR, RC, RS)[1] < W:
        hi = gam + 2.0 * (hi - gam)
    for _ in range(200):          # bisection: monotone force, robust near the clearance
        mid = 0.5 * (lo + hi)
        if dyn._bearing_force(j, 0.0, -mid, 0.0, P, BR, RC, RS)[1] < W:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


def natural_frequencies(lin: LinearModel) -> np.ndarray:
    """Undamped natural frequencies [Hz], ascending (generalised eigenproblem K v = w^2 M v)."""
    w2 = scipy.linalg.eigh(lin.K, lin.M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0.0, None)) / (2.0 * math.pi)


def max_eigenvalue_modulus(lin: LinearModel) -> float:
    """max |lambda| [1/s] of the damped state matrix."""
    return float(np.max(np.abs(np.linalg.eigvals(lin.state_matrix()))))


def recommend_substep(lin: LinearModel, sample_period: float, accuracy: float = 0.45) -> float:
    """Largest h = sample_period / n [s] with |lambda|_max h <= accuracy.

    ``accuracy`` [-] bounds the error on the fastest mode: for RK4 at w h = 0.45
    the relative frequency error is (w h)^4 / 120 = 3.4e-4 and the numerical
    damping ratio (w h)^5 / 144 = 1.3e-4, far below the physical damping of
    that mode (coupling damping, zeta ~ 0.03).  For the defaults this gives
    10 us (|lambda|_max = 4.0e4 1/s); the convergence test confirms it.
    """
    lam = max_eigenvalue_modulus(lin)
    n = max(1, math.ceil(sample_period * lam / accuracy - 1e-9))
    return sample_period / n


def check_substep(lin: LinearModel, h: float) -> float:
    """Return |lambda|_max h; raise ValueError if RK4 is unstable for substep h [s]."""
    lam = max_eigenvalue_modulus(lin)
    r = lam * h
    if not r < RK4_STABILITY_LIMIT:
        raise ValueError(f"substep = {h:g} s: RK4 unstable for the fastest linearised mode "
                         f"(|lambda| = {lam:.4g} 1/s, |lambda h| = {r:.3f}); allowed range "
                         f"substep < {RK4_STABILITY_LIMIT / lam:.4g} s")
    return r
