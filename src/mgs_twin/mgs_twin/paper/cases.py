"""One case of the paper's study: a batch run and the signals its figures show (pure, no ROS).

A case is the twin at one operating point (motor speed reference [rpm], brake
torque [N*m]), one speed controller (PI, Eq. 6'; SMC, Eqs. 13-20), one
pinion crack depth ratio (Section 2.5, constant from t = 0) and per-participant
parameter overrides (:mod:`mgs_twin.config`).  :func:`run_case` runs it with
:func:`mgs_twin.lockstep.schedule.run_batch` (the models and schedule of a ROS
run) and keeps, over the steady tail [settle_s, duration_s], noise-free (the
paper's simulation has no sensor):

* from the vibration frames (20 kHz): the pinion (gear-centre) lateral
  displacement y_p [m] (Fig. 13, Eq. 23), its acceleration [m/s^2] (Figs.
  11-12, "lateral acceleration of the gear center"), the DTE [m] (Fig. 14);
* from the drive frames (10 kHz): phase current i_a [A] (Fig. 17), the
  electromagnetic torque T_e [N*m] (Fig. 16, Eq. 4), i_q [A];
* from the drivetrain states (1 kHz): the motor speed [rad/s] (Fig. 15; the
  mean over each exchange step, what the encoder measures).

Spectral helpers: :func:`amplitude_spectrum` (Hann, amplitude-corrected) and
:func:`line_amplitude` (the amplitude of a sinusoid at an exact frequency,
the Hann-windowed projection), so a line at f_r = n/60 is measured where it
is, not at the nearest FFT bin.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping

import numpy as np

from mgs_twin.lockstep.participants import build_models
from mgs_twin.lockstep.schedule import run_batch
from mgs_twin.scenario import Scenario, parse_scenario

__all__ = ["CaseSpec", "CaseSignals", "run_case", "amplitude_spectrum", "line_amplitude", "scenario_for"]


@dataclass(frozen=True)
class CaseSpec:
    """What one case runs.

    speed_rpm : motor speed reference [rpm]; load_nm : brake torque [N*m];
    crack : pinion crack depth ratio [-] (CrackParams basis); controller : "pi" | "smc";
    duration_s : simulated seconds; settle_s : start of the analysed tail [s]
    (the start-up ramp ends at ~0.8 s at 1000 rpm); step_us : exchange step [µs];
    parameters : per-participant overrides, e.g. {"controller": {"bandwidth": 120.0}}.
    """

    speed_rpm: float = 1000.0
    load_nm: float = 5.0
    crack: float = 0.0
    controller: str = "pi"
    duration_s: float = 4.0
    settle_s: float = 1.0
    step_us: int = 1000
    parameters: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def key(self) -> tuple:
        items = json.dumps(self.parameters, sort_keys=True)
        return (self.speed_rpm, self.load_nm, self.crack, self.controller, self.duration_s,
                self.settle_s, self.step_us, items)


def scenario_for(spec: CaseSpec) -> Scenario:
    """The scenario of ``spec``: a constant operating point from t = 0, seed 0."""
    text = (f"name: paper\ndescription: paper study case\nduration_s: {spec.duration_s}\n"
            f"step_us: {spec.step_us}\nseed: 0\ncontroller: {spec.controller}\n"
            f"schedule:\n  - at_s: 0.0\n    speed_rpm: {spec.speed_rpm}\n    load_nm: {spec.load_nm}\n"
            f"    crack: {spec.crack}\n")
    return parse_scenario(text, source="paper case")


@dataclass
class CaseSignals:
    """The kept signals of one case, over the steady tail (module docstring).

    fs_vib, fs_drive, fs_state : sample rates [Hz]; f_r : pinion (= motor)
    rotational frequency [Hz] from the mean motor speed of the tail;
    speed_ref : the reference [rad/s].  Arrays are 1-D float64.
    """

    spec: CaseSpec
    fs_vib: float
    fs_drive: float
    fs_state: float
    t_vib: np.ndarray
    y_p: np.ndarray
    y_p_acc: np.ndarray
    dte: np.ndarray
    t_drive: np.ndarray
    i_a: np.ndarray
    i_q: np.ndarray
    torque: np.ndarray
    t_state: np.ndarray
    speed: np.ndarray
    speed_ref: float
    f_r: float
    z_pinion: int
    pole_pairs: int

    @property
    def f_m(self) -> float:
        """Mesh frequency z_1 f_r [Hz]."""
        return self.z_pinion * self.f_r

    @property
    def f_e(self) -> float:
        """Electrical (current) frequency n_p f_r [Hz] (Eq. 5)."""
        return self.pole_pairs * self.f_r


def run_case(spec: CaseSpec) -> CaseSignals:
    """Run ``spec`` with the batch twin and keep its signals (module docstring)."""
    if not 0.0 <= spec.crack < 1.0:
        raise ValueError(f"crack = {spec.crack!r}: the depth ratio must be in [0, 1)")
    if not 0.0 <= spec.settle_s < spec.duration_s:
        raise ValueError(f"settle_s = {spec.settle_s!r} s: must be in [0, duration_s = {spec.duration_s!r} s)")
    sc = scenario_for(spec)
    params = {k: dict(v) for k, v in spec.parameters.items()} or None
    models = build_models(("controller", "motor", "gearbox"), sc, parameters=params)
    gearbox = next(m for m in models if m.name == "gearbox")
    motor = next(m for m in models if m.name == "motor")
    res = run_batch(models, sc, keep=("vibration", "drive", "drivetrain"))
    t0 = int(round(spec.settle_s * 1e9))
    vib = [v for s, v in res.outputs["vibration"] if s > t0 and v.samples.shape[1]]
    ch = vib[0].channels
    fs_vib = float(vib[0].sample_rate)
    samples = np.hstack([v.samples for v in vib])
    t_vib = np.concatenate([v.t0_ns + np.arange(v.samples.shape[1]) * (1e9 / v.sample_rate) for v in vib]) * 1e-9
    drv = [d for s, d in res.outputs["drive"] if s > t0 and d.i_a.size]
    t_drive = np.concatenate([(d.t0_ns + d.sample_period_ns * np.arange(d.i_a.size)) * 1e-9 for d in drv])
    st = [(s, v) for s, v in res.outputs["drivetrain"] if s > t0]
    speed = np.array([v.motor_speed for _, v in st])
    pole_pairs = int(motor.params.motor.n_p)
    return CaseSignals(
        spec=spec, fs_vib=fs_vib, fs_drive=1e9 / drv[0].sample_period_ns, fs_state=1e9 / sc.step_ns,
        t_vib=t_vib, y_p=samples[ch.index("pinion_y")].copy(), y_p_acc=samples[ch.index("pinion_y_acc")].copy(),
        dte=samples[ch.index("dte")].copy(), t_drive=t_drive,
        i_a=np.concatenate([d.i_a for d in drv]), i_q=np.concatenate([d.i_q for d in drv]),
        torque=np.concatenate([d.torque for d in drv]),
        t_state=np.array([s * 1e-9 for s, _ in st]), speed=speed,
        speed_ref=spec.speed_rpm * 2 * math.pi / 60.0, f_r=float(np.mean(speed)) / (2 * math.pi),
        z_pinion=int(gearbox._pair.z_pinion), pole_pairs=pole_pairs)


def amplitude_spectrum(x: np.ndarray, fs: float):
    """Single-sided amplitude spectrum of ``x`` (mean removed, Hann window, amplitude-corrected):
    returns (f [Hz], |X| [unit of x]); a sinusoid of amplitude A reads A at its bin."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    w = np.hanning(x.size)
    return np.fft.rfftfreq(x.size, 1.0 / fs), np.abs(np.fft.rfft(x * w)) * 2.0 / np.sum(w)


def line_amplitude(x: np.ndarray, fs: float, f: float) -> float:
    """Amplitude [unit of x] of the component of ``x`` at frequency ``f`` [Hz]:
    A = 2 |Σ w_n x_n e^{-j 2π f n / fs}| / Σ w_n with the Hann window w (mean removed)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    n = np.arange(x.size)
    w = np.hanning(x.size)
    return float(2.0 * abs(np.sum(w * x * np.exp(-2j * math.pi * f * n / fs))) / np.sum(w))


def summary_numbers(c: CaseSignals) -> Dict[str, float]:
    """Scalar numbers of one case the claims use (units in the names' docs of claims.py)."""
    acc = c.y_p_acc
    return {
        "acc_rms": float(np.std(acc)),
        "acc_fr": line_amplitude(acc, c.fs_vib, c.f_r),
        "acc_fm": line_amplitude(acc, c.fs_vib, c.f_m),
        "acc_2fm": line_amplitude(acc, c.fs_vib, 2 * c.f_m),
        "yp_mean": float(np.mean(c.y_p)),
        "yp_pp": float(np.ptp(c.y_p)),
        "yp_rms": float(np.std(c.y_p)),
        "yp_sb": float(sum(line_amplitude(c.y_p, c.fs_vib, c.f_m + j * c.f_r)
                           for j in (-3, -2, -1, 1, 2, 3))),
        "dte_mean": float(np.mean(c.dte)),
        "dte_pp": float(np.ptp(c.dte)),
        "speed_fr": line_amplitude(c.speed, c.fs_state, c.f_r),
        "speed_std": float(np.std(c.speed)),
        "speed_err": float(np.mean(c.speed) - c.speed_ref),
        "torque_fr": line_amplitude(c.torque, c.fs_drive, c.f_r),
        "torque_std": float(np.std(c.torque)),
        "ia_rms": float(np.sqrt(np.mean(c.i_a ** 2))),
        "ia_main": line_amplitude(c.i_a, c.fs_drive, c.f_e),
        "ia_sb_lo": line_amplitude(c.i_a, c.fs_drive, c.f_e - c.f_r),
        "ia_sb_hi": line_amplitude(c.i_a, c.fs_drive, c.f_e + c.f_r),
        "iq_fr": line_amplitude(c.i_q, c.fs_drive, c.f_r),
    }
