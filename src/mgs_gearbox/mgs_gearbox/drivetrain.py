"""The gearbox participant of the lock-step schedule (a SteppedModel, see mgs_twin/lockstep/model.py).

Pure code (no ROS).  ``Drivetrain(params)`` wraps the numba kernel of
``dynamics``: each ``step`` integrates the 44-state lateral-torsional model
from t_k to t_k + dt with fixed RK4 substeps, holding the inputs (zero-order
hold of the last drive torque sample T_e(t_k), the UMP stiffness and the
brake torque; the UMP force k_e (X2, Y2) itself is evaluated at every substep,
see mgs_motor.ports.DriveFrame.ump_stiffness for why), and returns the ``drivetrain`` state and the ``vibration`` frame.

Reported motor speed
--------------------
``DrivetrainState.motor_speed`` of a step is the mean rotor speed over that
step, (theta_m(t_k + dt) - theta_m(t_k)) / dt [rad/s]: what an incremental
encoder with the M-method (count difference over the sample period) gives a
real drive.  The drive and the speed loop hold this value over the next
step; the instantaneous speed would carry the mesh-frequency ripple
(f_m = z1 n / 60 = 917-1375 Hz at 1000-1500 rpm) above the 500 Hz Nyquist
rate of a 1 ms exchange, folded to 83-375 Hz into i_q* and the currents.  The
mean is a sinc filter, |H(f)| = |sin(pi f dt) / (pi f dt)|, with zeros at
multiples of 1/dt.  The initial outputs report the initial speed.  Chunking:
N short steps report the mean over each short step (so the last report
differs from one long step's mean); the state itself, the vibration samples
and the other outputs agree within round-off (1e-12).  The other shafts'
speeds are instantaneous at the stamp.

Ports
-----
inputs:  ``drive`` (duck-typed mgs_motor DriveFrame: ``torque`` [N*m] array,
         ``ump_stiffness`` [N/m]), ``load_torque`` (brake torque >= 0 [N*m]),
         ``crack_depth`` (pinion crack depth ratio [-]).
outputs: ``drivetrain`` (ports.DrivetrainState), ``vibration`` (ports.VibrationFrame).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Tuple

import numpy as np
import scipy.optimize

from . import dynamics as dyn
from . import modes
from .params import DrivetrainParams
from .ports import DrivetrainState, VibrationFrame

__all__ = ["Drivetrain", "GearboxState"]


@dataclass(frozen=True)
class GearboxState:
    """State owned by the schedule between steps.

    x : (44,) read-only [q, dq/dt] in the order of ``dynamics.STATE_NAMES``
        (units ``dynamics.STATE_UNITS``).
    crack_depth : crack depth ratio of the mesh table in force [-].
    """

    x: np.ndarray
    crack_depth: float


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class Drivetrain:
    """SteppedModel "gearbox": motor rotor, couplings, shafts, bearings, gear pair, brake.

    Parameters
    ----------
    params : DrivetrainParams.
    mesh_table_fn : optional callable ``crack_depth -> (k, share)`` replacing
        ``mesh_table.mesh_table`` (e.g. a constant-stiffness table for modal
        checks).  Arrays shaped (n,) [N/m], (n, 2) [-] on a uniform pinion-angle
        grid over [0, 2 pi) in the mesh_table convention (n a multiple of
        z_pinion); the contact positions are analytic (dynamics.mesh_contacts).

    Raises
    ------
    ValueError
        If the substep is not a whole number of nanoseconds dividing the
        sample period, or if the linearised modes make RK4 unstable
        (|lambda h| >= 2.78, ``modes.check_substep``).
    """

    name = "gearbox"
    inputs = ("drive", "load_torque", "crack_depth")
    outputs = ("drivetrain", "vibration")

    def __init__(self, params: DrivetrainParams = DrivetrainParams(), mesh_table_fn=None):
        from .geometry import GearPairParams, gear_geometry
        self.params = params
        self._pair = params.gear_pair if params.gear_pair is not None else GearPairParams()
        geo = gear_geometry(self._pair)
        self.geometry = geo
        self.r_bp = geo.r_b_pinion
        self.r_bg = geo.r_b_gear
        self.P, self.BR, self.RC, self.RS = dyn.pack_params(
            params, self.r_bp, self.r_bg, self._pair, geo)
        ip = params.integrator
        self.substep_ns = int(round(ip.substep * 1e9))
        if abs(self.substep_ns - ip.substep * 1e9) > 1e-6 or self.substep_ns < 1:
            raise ValueError(f"IntegratorParams.substep = {ip.substep!r}: must be a whole "
                             f"number of nanoseconds")
        self.sample_ns = int(round(1e9 / ip.sample_rate))
        if abs(self.sample_ns - 1e9 / ip.sample_rate) > 1e-6 or self.sample_ns % self.substep_ns:
            raise ValueError(f"IntegratorParams.sample_rate = {ip.sample_rate!r}: the sample "
                             f"period must be a whole number of ns and of substeps")
        self.h = self.substep_ns * 1e-9
        self._tables: Dict[float, np.ndarray] = {}
        self._table_fn = mesh_table_fn
        tb0 = self.table(0.0)
        self.k_mean = float(np.mean(tb0[:, 0]))
        # the substep check covers the unloaded linearisation and the loaded one (issue 15
        # item 3) with 4 cage angles: |lambda|_max is the couplings' (6.2-6.4 kHz), the
        # bearings do not set it, and the check stays cheap for every construction
        self._linear_model = None
        self.stability = max(
            modes.check_substep(modes.linearise(self.P, self.BR, self.RC, self.RS,
                                                self.k_mean), self.h),
            modes.check_substep(modes.loaded_linear_model(self.P, self.BR, self.RC, self.RS,
                                                          self.k_mean, params.modal_load_torque,
                                                          n_cage=4), self.h))

    @property
    def linear_model(self):
        """Modes at the loaded static equilibrium, bearings averaged over 32 cage angles
        (``modes.loaded_linear_model`` at ``params.modal_load_torque``), computed once."""
        if self._linear_model is None:
            self._linear_model = modes.loaded_linear_model(
                self.P, self.BR, self.RC, self.RS, self.k_mean, self.params.modal_load_torque)
        return self._linear_model

    # ---------------------------------------------------------------- tables
    def table(self, crack_depth: float) -> np.ndarray:
        """Kernel mesh table (n, 7) for a crack depth ratio [-] (cached)."""
        d = float(crack_depth)
        if not (math.isfinite(d) and 0.0 <= d < 1.0):
            raise ValueError(f"crack_depth = {crack_depth!r}: allowed range [0, 1)")
        tb = self._tables.get(d)
        if tb is None:
            if self._table_fn is not None:
                k, sh = self._table_fn(d)
            else:
                from .mesh_table import mesh_table
                from .tvms import CrackParams
                kw = {} if self.params.crack_angle is None else {"angle": self.params.crack_angle}
                kw["position"] = self.params.crack_position
                mt = mesh_table(self._pair, CrackParams(depth_ratio=d, **kw),
                                self.params.points_per_mesh_cycle)
                k, sh = mt.k, mt.share
            tb = dyn.pack_table(k, sh, self._pair.z_pinion)
            self._tables[d] = tb
        return tb

    # ---------------------------------------------------------------- states
    def static_lateral(self, x: np.ndarray, U=None, crack_depth: float = 0.0) -> np.ndarray:
        """Lateral positions q[4:22] [m] in static equilibrium for the angles of ``x``.

        Speeds are taken as zero; U the held inputs (default none).  Newton-type
        solve (scipy ``root``, hybr) of the lateral accelerations = 0.
        """
        U = np.zeros(3) if U is None else np.asarray(U, dtype=float)
        tb = self.table(crack_depth)
        base = np.array(x, dtype=float)
        base[dyn.NDOF:] = 0.0
        dx = np.empty(dyn.NSTATE)
        aux = np.empty(dyn.NAUX)
        scale = 1e-5

        def res(z):
            xx = base.copy()
            xx[4:dyn.NDOF] = z * scale
            dyn.rhs(xx, U, self.P, self.BR, self.RC, self.RS, tb, dx, aux)
            return dx[dyn.NDOF + 4:] * 1e-3

        sag = modes.static_bearing_sag(self.P, self.BR, self.RC, self.RS)
        z0 = np.zeros(dyn.NDOF - 4)
        z0[4:12] = sag.ravel() / scale
        z0[1] = 0.5 * (sag[0, 1] + sag[1, 1]) / scale
        z0[3] = 0.5 * (sag[2, 1] + sag[3, 1]) / scale
        sol = scipy.optimize.root(res, z0, method="hybr", options={"xtol": 1e-13})
        r = np.max(np.abs(res(sol.x))) * 1e3
        if not r < 1e-6:
            raise FloatingPointError(f"static equilibrium: residual lateral acceleration "
                                     f"{r:.3g} m/s^2 at t = 0 s")
        return sol.x * scale

    def initial_state(self) -> GearboxState:
        """Spinning at ``initial_speed`` (motor, rad/s) with the shafts in static
        equilibrium under gravity, the teeth centred in the backlash (zero torque)."""
        p = self.params
        x = np.zeros(dyn.NSTATE)
        e0 = self.P[dyn.P_E0]
        for _ in range(3):   # -theta_g turns the cage of bearings 3, 4: iterate to a fixed point
            x[4:dyn.NDOF] = self.static_lateral(x, crack_depth=p.initial_crack_depth)
            # centre of the backlash: delta = 0 -> theta_g from the lateral positions
            x[2] = (x[5] - x[7] - e0) / self.r_bg
            x[3] = x[2]
        w = p.initial_speed
        ratio = self.r_bp / self.r_bg
        x[dyn.NDOF + 0] = w
        x[dyn.NDOF + 1] = w
        x[dyn.NDOF + 2] = w * ratio
        x[dyn.NDOF + 3] = w * ratio
        return GearboxState(x=_frozen(x), crack_depth=float(p.initial_crack_depth))

    def initial_outputs(self, state: GearboxState) -> Mapping[str, Any]:
        """Outputs stamped t_0: the drivetrain state (motor_speed: the initial
        speed) and an empty vibration frame."""
        aux = self._aux(state, np.zeros(3))
        return {"drivetrain": self._drivetrain_state(state.x, aux, state.crack_depth,
                                                     float(state.x[dyn.NDOF])),
                "vibration": VibrationFrame(
                    t0_ns=0, sample_rate=float(self.params.integrator.sample_rate),
                    channels=dyn.CHANNELS, units=dyn.CHANNEL_UNITS,
                    samples=np.zeros((dyn.NCHAN, 0)))}

    def _aux(self, state: GearboxState, U) -> np.ndarray:
        dx = np.empty(dyn.NSTATE)
        aux = np.empty(dyn.NAUX)
        dyn.rhs(np.array(state.x), np.asarray(U, float), self.P, self.BR, self.RC, self.RS,
                self.table(state.crack_depth), dx, aux)
        return aux

    def _drivetrain_state(self, x, aux, crack, motor_speed) -> DrivetrainState:
        nd = dyn.NDOF
        return DrivetrainState(
            motor_angle=float(x[0]), motor_speed=float(motor_speed),
            rotor_x=float(x[18]), rotor_y=float(x[19]),
            pinion_angle=float(x[1]), pinion_speed=float(x[nd + 1]),
            gear_angle=float(x[2]), gear_speed=float(x[nd + 2]),
            brake_angle=float(x[3]), brake_speed=float(x[nd + 3]),
            input_torque=float(aux[3]), output_torque=float(aux[4]),
            mesh_force=float(aux[0]), dte=float(aux[2]), mesh_stiffness=float(aux[1]),
            crack_depth=float(crack))

    # ------------------------------------------------------------------ step
    def inputs_vector(self, inputs: Mapping[str, Any]) -> np.ndarray:
        """U = [T_e, k_UMP, T_brake] from the port values (ValueError if invalid)."""
        drive = inputs.get("drive")
        if drive is None:
            te, ke = 0.0, 0.0
        else:
            tq = np.asarray(drive.torque, dtype=float)
            te = float(tq[-1]) if tq.size else 0.0
            ke = float(drive.ump_stiffness)
        tb = float(inputs.get("load_torque", 0.0))
        for name, v in (("drive.torque", te), ("drive.ump_stiffness", ke), ("load_torque", tb)):
            if not math.isfinite(v):
                raise ValueError(f"{name} = {v!r}: must be finite")
        if tb < 0.0:
            raise ValueError(f"load_torque = {tb!r}: allowed range [0, inf) N*m "
                             f"(brake torque magnitude)")
        if ke < 0.0:
            raise ValueError(f"drive.ump_stiffness = {ke!r}: allowed range [0, inf) N/m")
        return np.array([te, ke, tb])

    def step(self, state: GearboxState, inputs: Mapping[str, Any], t_ns: int,
             dt_ns: int) -> Tuple[GearboxState, Mapping[str, Any]]:
        """Advance from t_ns to t_ns + dt_ns [ns]; see the module docstring."""
        if dt_ns <= 0 or dt_ns % self.substep_ns or dt_ns % self.sample_ns:
            raise ValueError(f"dt_ns = {dt_ns}: must be a positive whole multiple of the "
                             f"substep ({self.substep_ns} ns) and of the sample period "
                             f"({self.sample_ns} ns)")
        U = self.inputs_vector(inputs)
        crack = float(inputs.get("crack_depth", state.crack_depth))
        tb = self.table(crack)
        x = np.array(state.x, dtype=float)
        n_sub = dt_ns // self.substep_ns
        nps = self.sample_ns // self.substep_ns
        out = np.empty((dyn.NCHAN, n_sub // nps))
        aux = np.empty(dyn.NAUX)
        bad, s = dyn.advance(x, n_sub, self.h, self.P, self.BR, self.RC, self.RS, tb, U,
                             nps, out, aux)
        if bad >= 0:
            t = (t_ns + (s + 1) * self.substep_ns) * 1e-9
            raise FloatingPointError(
                f"gearbox diverged: {dyn.STATE_NAMES[bad]} = {x[bad]!r} "
                f"{dyn.STATE_UNITS[bad]} out of bounds at t = {t:.9f} s")
        new = GearboxState(x=_frozen(x), crack_depth=crack)
        w_mean = (x[0] - state.x[0]) / (dt_ns * 1e-9)   # encoder M-method (module docstring)
        return new, {
            "drivetrain": self._drivetrain_state(x, aux, crack, w_mean),
            "vibration": VibrationFrame(
                t0_ns=int(t_ns + self.sample_ns),
                sample_rate=float(self.params.integrator.sample_rate),
                channels=dyn.CHANNELS, units=dyn.CHANNEL_UNITS, samples=out),
        }
