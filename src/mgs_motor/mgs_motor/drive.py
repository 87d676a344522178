"""The drive participant: PMSM (Eqs. 2-5) + averaged inverter + current loop (Eqs. 7, 12).

Within one exchange step [t_k, t_k + dt] the drive

1. holds the rotor speed ω_m,k and extrapolates the angle
   θ_m(t) = θ_m,k + ω_m,k (t - t_k) (both from ``drivetrain`` at t_k);
2. every control period T_s (dt must be a whole multiple of T_s) samples the
   currents, measures the angle (encoder model of ``DriveParams``), runs the
   current PI of ``mgs_controller.current_loop`` and holds the resulting
   d-q voltage over the period (averaged inverter by default; the inverter
   limits |u_dq| to V_dc/√3 as well; ``DriveParams.pwm`` applies the SVPWM
   switching pattern instead, see mgs_motor.inverter, and u_dq in the frame is
   then the period average).  Sampling and computation are taken as
   instantaneous (no computation delay), as the continuous design of Eq. (12)
   assumes;
3. integrates the d-q currents over the period exactly (2x2 matrix exponential,
   ``pmsm.exact_discretisation``) for constant L_d, L_q, φ_f, or with
   ``DriveParams.substeps`` RK4 steps for current-dependent ones.

Output ``DriveFrame``: one sample per control period at t_k + T_s .. t_k + dt;
i_dq, torque (Eq. 4) and i_abc (Eq. 1 via inverse Park/Clarke at the true
electrical angle n_p θ_m) at the sample instant; u_dq the (true-frame) voltage
held over the period ending at that instant; omega_e = n_p ω_m,k (Eq. 5);
ump_x, ump_y = k_e (rotor_x, rotor_y) at t_k (physics.md linear UMP) and, when
the port declares it, ump_stiffness = k_e [N/m].

Modelling choices and their limits (physics review):

* ω_e is frozen over the exchange step (the drivetrain's step-mean speed of
  the step before); given that ω_e, the cross-coupling ω_e L i and the
  back-EMF ω_e φ_f are integrated exactly within each period (they are in the
  A of the ZOH transition, not held), while the controller's decoupling terms
  of Eq. (7) are sampled and held like the PI output.  Speed ripple inside a
  step (the mesh rate) reaches the currents only through the step means.
* The averaged inverter holds u_dq constant in the rotor frame.  A real
  averaged VSI holds u_αβ = inverse Park(u_dq*, θ_k) over the period, whose
  mean in d-q is rotated by -ω_e T_s/2 (1.35° = 3.0 V at 1500 rpm and rated
  torque) unless the controller advances the angle by ω_e T_s/2 as the twin
  in effect assumes; the PWM mode makes the same assumption (mid-period
  angle).  The integrators absorb the difference; u_dq in the frame would
  differ by it.
* No dead time, no device drops, a stiff bus (no 100 Hz ripple of the
  rectified supply).  A dead time t_d would add a square-wave error of about
  (t_d/T_s) V_dc per phase (6.2 V for 2 µs at 10 kHz), i.e. 5th/7th
  harmonics in the phase currents (6 f_e in d-q) that the twin's current
  spectra do not have.
* Encoder: floor quantisation of the mechanical angle (an incremental
  counter: mean offset half a count, -π n_p/N electrical) and white angle
  noise, both only in the current loop's Park transforms.  The speed the
  loops use is the drivetrain's exact step mean Δθ/Δt, not quantised: with N
  counts a real M-method would resolve 2π/(N dt) (1.53 rad/s at 4096
  counts and 1 ms).
* The rotor touches the stator at the mechanical air gap δ
  (``PmsmParams.airgap``); the magnet thickness over μ_r enters only the
  magnetic gap of the UMP stiffness.

Runtime commands: a non-finite i_q*/i_d* or one with |i*| > i_max is rejected
(the previous accepted command is kept, ``DriveState.rejected`` counts it).
A non-finite drivetrain input raises ValueError; a non-finite current, or
|i_dq| > PmsmParams.i_trip, or a rotor displacement reaching the air gap δ
raises FloatingPointError naming the quantity and the time.  (A speed loop
whose i_q* limit exceeds i_max has every saturated command rejected, so the
drive holds its last accepted one: keep SpeedLoopParams.iq_max <=
CurrentLoopParams.i_max.)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping, Optional, Tuple

import numpy as np
from numba import njit

from mgs_controller.current_loop import CurrentLoopState, current_loop_step, limit_voltage, pi_sample
from mgs_controller.transforms import SQRT3, dq_to_abc

from . import pmsm
from .inverter import svpwm_intervals
from .params import DriveParams
from .ports import DriveFrame

__all__ = ["DriveState", "Drive"]

_FRAME_FIELDS = frozenset(f.name for f in fields(DriveFrame))


@dataclass(frozen=True)
class DriveState:
    """Explicit state of the drive at the start of a step.

    Attributes
    ----------
    i_d, i_q : float, d-q currents [A].
    loop : CurrentLoopState, current-PI integrators [V].
    u_d, u_q : float, last applied (true-frame) voltage [V].
    id_ref, iq_ref : float, last accepted current command [A].
    omega_e : float, electrical speed of the last step [rad/s].
    ump_x, ump_y : float, last UMP force [N].
    rejected : int, count of refused commands.
    rng_state : dict or None, PCG64 state of the encoder noise (None when off).
    """

    i_d: float = 0.0
    i_q: float = 0.0
    loop: CurrentLoopState = CurrentLoopState()
    u_d: float = 0.0
    u_q: float = 0.0
    id_ref: float = 0.0
    iq_ref: float = 0.0
    omega_e: float = 0.0
    ump_x: float = 0.0
    ump_y: float = 0.0
    rejected: int = 0
    rng_state: Optional[dict] = None


class Drive:
    """The "motor" participant of the lock-step schedule (SteppedModel).

    Ports: inputs ("command", "drivetrain"), outputs ("drive",).
    """

    name = "motor"
    inputs = ("command", "drivetrain")
    outputs = ("drive",)

    def __init__(self, params: DriveParams | None = None):
        self.params = DriveParams() if params is None else params
        # DriveFrame.ump_stiffness (k_e [N/m], for the gearbox to apply k_e (X2, Y2) at its
        # own substeps) is filled when the port type declares it
        self._extra = ({"ump_stiffness": float(self.params.motor.ump_stiffness)}
                       if "ump_stiffness" in _FRAME_FIELDS else {})
        self._constants_for: Optional[DriveParams] = None
        self._constants_cache: tuple = ()

    # -- contract ---------------------------------------------------------
    def initial_state(self) -> DriveState:
        """Currents and integrators at zero; noise stream seeded when enabled."""
        rng_state = None
        if self.params.encoder_noise > 0.0:
            rng_state = np.random.PCG64(self.params.seed).state
        return DriveState(rng_state=rng_state)

    def initial_outputs(self, state: DriveState) -> Mapping[str, Any]:
        """A one-sample frame at t = 0 from ``state``."""
        p = self.params.motor
        i_d = np.array([state.i_d])
        i_q = np.array([state.i_q])
        ia, ib, ic = dq_to_abc(i_d, i_q, 0.0)
        frame = DriveFrame(
            t0_ns=0, sample_period_ns=self.params.ts_ns,
            i_a=np.atleast_1d(ia), i_b=np.atleast_1d(ib), i_c=np.atleast_1d(ic),
            i_d=i_d, i_q=i_q, u_d=np.array([state.u_d]), u_q=np.array([state.u_q]),
            torque=np.atleast_1d(pmsm.electromagnetic_torque(i_d, i_q, p)),
            omega_e=np.array([state.omega_e]), ump_x=float(state.ump_x), ump_y=float(state.ump_y),
            **self._extra)
        return {"drive": frame}

    def _constants(self) -> tuple:
        """The compiled loop's arguments that depend on the parameters only (cached for
        ``self.params``, a frozen dataclass; rebuilt if the attribute is replaced)."""
        if self._constants_for is not self.params:
            p = self.params.motor
            cl = self.params.current
            self._constants_cache = (
                float(p.l_d), float(p.l_q), float(p.phi_f), float(p.i_trip),
                float(cl.kp_d), float(cl.kp_q), float(cl.ki * cl.ts), float(cl.l_d), float(cl.l_q),
                float(cl.phi_f), bool(cl.decoupling), bool(cl.anti_windup), float(cl.i_max),
                float(cl.u_max), float(p.n_p))
            self._constants_for = self.params
        return self._constants_cache

    def _accept(self, cmd: Any) -> Optional[Tuple[float, float]]:
        try:
            iq = float(cmd.iq_ref)
            i_d = float(cmd.id_ref)
        except (AttributeError, TypeError, ValueError):
            return None
        if not (math.isfinite(iq) and math.isfinite(i_d)):
            return None
        if math.hypot(i_d, iq) > self.params.current.i_max:
            return None
        return i_d, iq

    def step(self, state: DriveState, inputs: Mapping[str, Any], t_ns: int,
             dt_ns: int) -> Tuple[DriveState, Mapping[str, Any]]:
        """Advance [t_ns, t_ns + dt_ns]; return the new state and the frame stamped t_ns + dt_ns."""
        par = self.params
        p = par.motor
        cl = par.current
        ts_ns = par.ts_ns
        if dt_ns <= 0 or dt_ns % ts_ns != 0:
            raise ValueError(f"Drive.step: dt_ns = {dt_ns} must be a positive whole multiple of the "
                             f"control period {ts_ns} ns")
        n = dt_ns // ts_ns
        ts = ts_ns * 1e-9
        t_k = t_ns * 1e-9

        accepted = self._accept(inputs["command"])
        rejected = state.rejected
        if accepted is None:
            id_ref, iq_ref = state.id_ref, state.iq_ref
            rejected += 1
        else:
            id_ref, iq_ref = accepted

        dtr = inputs["drivetrain"]
        theta_k = float(dtr.motor_angle)
        w_m = float(dtr.motor_speed)
        rx = float(dtr.rotor_x)
        ry = float(dtr.rotor_y)
        for nm, v in (("motor_angle", theta_k), ("motor_speed", w_m), ("rotor_x", rx), ("rotor_y", ry)):
            if not math.isfinite(v):
                raise ValueError(f"drivetrain.{nm} = {v!r} is not finite at t = {t_k:.9f} s")
        ecc = math.hypot(rx, ry)
        # contact at the mechanical gap δ: h_m/μ_r widens only the magnetic gap of the UMP
        if ecc >= p.airgap:
            raise FloatingPointError(f"rotor displacement {ecc!r} m reaches the air gap "
                                     f"{p.airgap!r} m at t = {t_k:.9f} s")
        w_e = p.n_p * w_m  # Eq. (5)
        exact = p.constant_inductance
        if exact:
            p00, p01, p10, p11, g00, g01, g10, g11 = pmsm.exact_coefficients(w_e, ts, p)

        enc = par.encoder_counts
        noisy = par.encoder_noise > 0.0
        if noisy:
            bitgen = np.random.PCG64()
            bitgen.state = state.rng_state
            noise = np.random.Generator(bitgen).standard_normal(n) * par.encoder_noise
        u_lim = p.u_max

        i_d, i_q = state.i_d, state.i_q
        loop = state.loop
        out_id = np.empty(n)
        out_iq = np.empty(n)
        out_ud = np.empty(n)
        out_uq = np.empty(n)
        fast = exact and not (enc or noisy or par.pwm)
        if fast:   # the same arithmetic as the loop below, compiled (current_loop.pi_sample)
            ia = np.empty(n)
            ib = np.empty(n)
            ic = np.empty(n)
            torque = np.empty(n)
            j, err, i_d, i_q, x_d, x_q = _exact_periods(
                n, float(i_d), float(i_q), float(loop.x_d), float(loop.x_q), float(id_ref), float(iq_ref),
                float(w_e), float(u_lim), p00, p01, p10, p11, g00, g01, g10, g11,
                *self._constants(), float(theta_k), float(w_m), ts,
                out_id, out_iq, out_ud, out_uq, ia, ib, ic, torque)
            loop = CurrentLoopState(x_d, x_q)
            if err == 1:
                raise FloatingPointError(f"drive current i_dq = ({i_d!r}, {i_q!r}) A is not finite at "
                                         f"t = {t_k + (j + 1) * ts:.9f} s")
            if err == 2:
                raise FloatingPointError(f"drive current |i_dq| = {math.hypot(i_d, i_q):.6g} A exceeds the "
                                         f"trip level {p.i_trip} A at t = {t_k + (j + 1) * ts:.9f} s")
        for j in range(0 if fast else n):
            theta_m = theta_k + w_m * (j * ts)
            if enc or noisy:  # measured angle, current loop works in that frame
                th = theta_m
                if enc:
                    step_ang = 2.0 * math.pi / enc
                    th = math.floor(th / step_ang) * step_ang
                if noisy:
                    th += noise[j]
                delta = p.n_p * (th - theta_m)
                cd, sd = math.cos(delta), math.sin(delta)
                id_m = i_d * cd + i_q * sd
                iq_m = -i_d * sd + i_q * cd
                loop, ud_c, uq_c, _ = current_loop_step(cl, loop, id_ref, iq_ref, id_m, iq_m, w_e)
                u_d = ud_c * cd - uq_c * sd
                u_q = ud_c * sd + uq_c * cd
            else:
                loop, u_d, u_q, _ = current_loop_step(cl, loop, id_ref, iq_ref, i_d, i_q, w_e)
            u_d, u_q = limit_voltage(u_d, u_q, u_lim)  # averaged inverter
            if par.pwm:
                i_d, i_q = _pwm_period(i_d, i_q, u_d, u_q, w_e, theta_k + w_m * (j * ts), w_m,
                                       ts, par.substeps, p)
            elif exact:
                f_d = u_d / p.l_d
                f_q = (u_q - w_e * p.phi_f) / p.l_q
                i_d, i_q = (p00 * i_d + p01 * i_q + g00 * f_d + g01 * f_q,
                            p10 * i_d + p11 * i_q + g10 * f_d + g11 * f_q)
            else:
                i_d, i_q = _rk4(i_d, i_q, u_d, u_q, w_e, ts, par.substeps, p)
            if not (math.isfinite(i_d) and math.isfinite(i_q)):
                raise FloatingPointError(f"drive current i_dq = ({i_d!r}, {i_q!r}) A is not finite at "
                                         f"t = {t_k + (j + 1) * ts:.9f} s")
            mag = math.hypot(i_d, i_q)
            if mag > p.i_trip:
                raise FloatingPointError(f"drive current |i_dq| = {mag:.6g} A exceeds the trip level "
                                         f"{p.i_trip} A at t = {t_k + (j + 1) * ts:.9f} s")
            out_id[j] = i_d
            out_iq[j] = i_q
            out_ud[j] = u_d
            out_uq[j] = u_q

        if not fast:
            theta_e = p.n_p * (theta_k + w_m * (np.arange(1, n + 1) * ts))
            ia, ib, ic = dq_to_abc(out_id, out_iq, theta_e)
            torque = np.asarray(pmsm.electromagnetic_torque(out_id, out_iq, p), dtype=float)
        fx, fy = pmsm.ump_force(rx, ry, p)
        frame = DriveFrame(t0_ns=t_ns + ts_ns, sample_period_ns=ts_ns, i_a=ia, i_b=ib, i_c=ic,
                           i_d=out_id, i_q=out_iq, u_d=out_ud, u_q=out_uq,
                           torque=torque, omega_e=np.full(n, w_e),
                           ump_x=float(fx), ump_y=float(fy), **self._extra)
        new = DriveState(i_d=i_d, i_q=i_q, loop=loop, u_d=float(out_ud[-1]), u_q=float(out_uq[-1]),
                         id_ref=id_ref, iq_ref=iq_ref, omega_e=w_e, ump_x=float(fx), ump_y=float(fy),
                         rejected=rejected, rng_state=bitgen.state if noisy else state.rng_state)
        return new, {"drive": frame}


@njit(cache=True)
def _exact_periods(n, i_d, i_q, x_d, x_q, id_ref, iq_ref, w_e, u_lim, p00, p01, p10, p11, g00, g01,
                   g10, g11, l_d, l_q, phi_f, i_trip, kp_d, kp_q, ki_ts, cl_l_d, cl_l_q, cl_phi_f,
                   decoupling, anti_windup, i_max, cl_u_max, n_p, theta_k, w_m, ts,
                   out_id, out_iq, out_ud, out_uq, out_ia, out_ib, out_ic, out_torque):
    """``n`` control periods of the default drive (exact ZOH of Eq. 2, constant L, ideal
    encoder, averaged inverter): the loop of ``Drive.step``, compiled, and the frame's
    phase currents and torque (``_frame_sample``).  Returns (j, err, i_d, i_q, x_d, x_q):
    err 0 = done, 1 = non-finite current after period j, 2 = |i_dq| above i_trip after
    period j (the frame's arrays are then incomplete and unused)."""
    for j in range(n):
        x_d, x_q, u_d, u_q, _ = pi_sample(kp_d, kp_q, ki_ts, cl_l_d, cl_l_q, cl_phi_f, decoupling,
                                          anti_windup, i_max, cl_u_max, x_d, x_q, id_ref, iq_ref,
                                          i_d, i_q, w_e)
        u_d, u_q = limit_voltage(u_d, u_q, u_lim)  # averaged inverter
        f_d = u_d / l_d
        f_q = (u_q - w_e * phi_f) / l_q
        i_d, i_q = (p00 * i_d + p01 * i_q + g00 * f_d + g01 * f_q,
                    p10 * i_d + p11 * i_q + g10 * f_d + g11 * f_q)
        if not (math.isfinite(i_d) and math.isfinite(i_q)):
            return j, 1, i_d, i_q, x_d, x_q
        if math.hypot(i_d, i_q) > i_trip:
            return j, 2, i_d, i_q, x_d, x_q
        out_id[j] = i_d
        out_iq[j] = i_q
        out_ud[j] = u_d
        out_uq[j] = u_q
        _frame_sample(j, i_d, i_q, n_p * (theta_k + w_m * ((j + 1.0) * ts)), n_p, l_d, l_q, phi_f,
                      out_ia, out_ib, out_ic, out_torque)
    return n, 0, i_d, i_q, x_d, x_q


@njit(cache=True)
def _frame_sample(j, i_d, i_q, theta_e, n_p, l_d, l_q, phi_f, out_ia, out_ib, out_ic, out_torque):
    """Sample j of the frame's phase currents (Eq. 1: ``transforms.dq_to_abc``) and torque
    (Eq. 4: ``pmsm.electromagnetic_torque``, constant L), the same operations in the same
    order as those vectorised functions (bit for bit: ``test/test_drive_fast_frame.py``).
    ``theta_e`` [rad] is the electrical angle at the sample's end, n_p (θ_k + ω_m (j+1) t_s)."""
    co = math.cos(theta_e)
    si = math.sin(theta_e)
    alpha = i_d * co - i_q * si
    beta = i_d * si + i_q * co
    out_ia[j] = alpha
    out_ib[j] = -0.5 * alpha + 0.5 * SQRT3 * beta
    out_ic[j] = -0.5 * alpha - 0.5 * SQRT3 * beta
    out_torque[j] = 1.5 * n_p * ((l_d * i_d + phi_f) * i_q - (l_q * i_q) * i_d)


def _pwm_period(i_d, i_q, u_d, u_q, w_e, theta_m0, w_m, ts, nsub, p):
    """One carrier period of centre-aligned SVPWM (mgs_motor.inverter) applied to Eq. (2).

    The average d-q command is turned into a stationary-frame vector at the period's
    mid angle; each constant-voltage interval is rotated into d-q at its own mid angle
    (second-order accurate in ω_e τ) and integrated exactly (constant L) or with RK4
    steps no longer than ts/nsub.
    """
    n_p = p.n_p
    th = n_p * (theta_m0 + w_m * 0.5 * ts)
    co, si = math.cos(th), math.sin(th)
    durs, va, vb = svpwm_intervals(u_d * co - u_q * si, u_d * si + u_q * co, p.v_dc, ts)
    t_in = 0.0
    for dur, a, b in zip(durs.tolist(), va.tolist(), vb.tolist()):
        th = n_p * (theta_m0 + w_m * (t_in + 0.5 * dur))
        co, si = math.cos(th), math.sin(th)
        vd = a * co + b * si
        vq = -a * si + b * co
        if p.constant_inductance:
            f00, f01, f10, f11, g00, g01, g10, g11 = pmsm.exact_coefficients(w_e, dur, p)
            f_d = vd / p.l_d
            f_q = (vq - w_e * p.phi_f) / p.l_q
            i_d, i_q = (f00 * i_d + f01 * i_q + g00 * f_d + g01 * f_q,
                        f10 * i_d + f11 * i_q + g10 * f_d + g11 * f_q)
        else:
            i_d, i_q = _rk4(i_d, i_q, vd, vq, w_e, dur, max(1, math.ceil(dur * nsub / ts)), p)
        t_in += dur
    return i_d, i_q


def _rk4(i_d, i_q, u_d, u_q, w_e, ts, nsub, p):
    """Classical RK4 over ``ts`` [s] in ``nsub`` steps of Eq. (2) with current-dependent L."""
    h = ts / nsub
    for _ in range(nsub):
        k1d, k1q = pmsm.dq_derivatives(i_d, i_q, u_d, u_q, w_e, p)
        k2d, k2q = pmsm.dq_derivatives(i_d + 0.5 * h * k1d, i_q + 0.5 * h * k1q, u_d, u_q, w_e, p)
        k3d, k3q = pmsm.dq_derivatives(i_d + 0.5 * h * k2d, i_q + 0.5 * h * k2q, u_d, u_q, w_e, p)
        k4d, k4q = pmsm.dq_derivatives(i_d + h * k3d, i_q + h * k3q, u_d, u_q, w_e, p)
        i_d = i_d + h / 6.0 * (k1d + 2 * k2d + 2 * k3d + k4d)
        i_q = i_q + h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q)
    return i_d, i_q
