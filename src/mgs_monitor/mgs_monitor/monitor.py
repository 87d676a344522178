"""The streaming condition monitor (pure, no ROS): windows, indicators, diagnosis.

Data flow
---------
``push_shaft`` (1 kHz typ.) feeds a track of pinion/gear angle and speed;
windows of ``revolutions_per_window`` whole pinion revolutions are cut on the
unwrapped pinion angle at multiples of 2π (the crossing times solved on the
cubic Hermite interpolant of angle and speed, signals.hermite_crossing).
``push_vibration`` / ``push_current`` fill buffers on an absolute sample-index
grid (streams.UniformStream), so what a window sees does not depend on how
the input was chunked.  ``poll`` evaluates every window whose data is
complete, in time order:

* vibration (one channel): RMS, peak, crest factor, kurtosis of the raw
  samples; resampled to the pinion angle (order tracking): TSA, FM0, FM4,
  M6A, M8A, NA4 (running baseline), SER / sideband level / line level at
  the mesh harmonics k·z_p, level at the pinion rate; resampled to the gear
  angle over the whole gear revolutions inside the window: gear-rate
  sidebands and level (indicators.py, signals.py);
* current: the phase-current lines f_e ± k·f_r,pinion and f_e ± k·f_r,gear in
  dB re f_e, and the i_q lines k·f_r in dB re the mean i_q (mcsa.py);
* diagnosis against the baseline at the operating point (diagnosis.py).

Indicator names (units in ``WindowResult.units``)
-------------------------------------------------
``vib.rms``, ``vib.peak`` [vibration unit]; ``vib.crest``, ``vib.kurtosis``,
``vib.fm0``, ``vib.fm4``, ``vib.m6a``, ``vib.m8a``, ``vib.na4`` [1];
``vib.tsa_rms`` [vibration unit]; ``vib.ser_mesh{k}`` [1] and
``vib.sb_db_mesh{k}`` [dB] around mesh harmonic k (pinion-rate sidebands);
``vib.mesh{k}_energy``, ``vib.fr_energy``, ``vib.fr2_energy`` — line energies
A²/2 as levels [dB re 1 unit²]; ``gear.ser_mesh{k}``, ``gear.sb_db_mesh{k}``,
``gear.fr_energy`` — the same on the gear-angle record (gear-rate sidebands);
``cur.fe_amp`` [A]; ``cur.sb_lower{k}_db`` / ``cur.sb_upper{k}_db`` (f_e ∓ k f_r,pinion)
and ``cur.gsb_lower{k}_db`` / ``cur.gsb_upper{k}_db`` (f_e ∓ k f_r,gear) [dB re f_e];
``iq.mean`` [A]; ``iq.fr_db``, ``iq.fr{k}_db``, ``iq.gfr_db``, ``iq.gfr{k}_db``
[dB re mean i_q]; informational ``op.fr_hz`` [Hz], ``op.pinion_speed`` [rad/s],
``op.speed_ref`` [rad/s], ``op.load_torque`` [N*m] (never diagnosed).

Transients
----------
The baseline holds steady operating points.  A window in which the operating
point changes (the start-up speed ramp, a speed or load step) is compared
with nothing: its indicators are reported but every subsystem is UNKNOWN
with the reason "transient: speed changed x % over the window" (or "load
changed ...") and no crack estimate is given.  The speed change is the
range (max − min) of the R per-revolution mean pinion speeds of the window
(from the Hermite angle track) over the window mean ω̄, signed by
ω_last − ω_first; the load change is the difference of the mean pushed load
over the first and the last revolution.  Speed threshold 0.5 %
(``transient_speed_rel``), measured on the twin at 1500 rpm, 5 N*m
(4-revolution windows of 0.16 s): the window that ends the start-up ramp
has per-revolution speeds 155.2, 156.8, 157.4, 157.6 rad/s (1.5 %) and its
sideband ratios are 14-19 × the steady baseline (gear.ser_mesh3 +224 σ);
the next window, still in the overshoot (157.5 → 157.3 rad/s, 0.16 %), is
within the healthy spread, and steady windows change by < 0.05 %.  An
acceleration adds J·dω/dt to the mesh load (J_motor + J_pinion =
0.0275 kg*m²) and moves the mesh through the structural resonances;
0.5 % over three revolutions at 157 rad/s is 6.5 rad/s², 0.18 N*m, under
4 % of the nominal 5 N*m.  Load threshold: 10 % of the mean load, floored
at 0.3 N*m (``transient_load_rel``, ``transient_load_abs``).  The speed loop
settles more slowly than the speed: a window whose per-revolution mean i_q
span more than 1 % of their mean (floor 0.05 A; ``transient_iq_rel``,
``transient_iq_abs``) is a transient too.  The range, not the first and the
last revolution's difference (until the ninth session), as for the speed: an
overshoot that comes back within the window (1235 rpm, 4.19 N*m, the window at
0.64-0.83 s: window means 3.86 A, then 4.01, 4.07 A steady) passed the
difference and read iq.gfr_db 23 dB above the table, a healthy WARN.  Counted in
``windows_transient``.

Call ``poll`` after each exchange step (buffers are trimmed there) and
``flush`` at the end of a recording.

Mesh frequency f_m = z_p f_r,pinion; gear rate f_r,gear = f_r,pinion z_p/z_g;
the pinion is on the motor shaft (f_r,motor = f_r,pinion, f_e = n_p f_r).

Counters (cumulative, in every result): the stream counters of streams.py
(prefixes ``vib_``, ``cur_``, ``shaft_``), which count what was pushed before the
``poll`` that evaluated the result (a caller that polls after a batch of steps sees
them ahead of one that polls every step; the rest of a result does not depend on
when ``poll`` is called), and

``windows_evaluated``       windows returned with at least one subsystem evaluated
``windows_flagged``         windows with a subsystem not evaluated because a delivering
                            stream had bad or missing data there
``windows_invalid``         windows with nothing evaluated (returned, valid=False)
``windows_aborted``         windows abandoned: shaft reversal, shaft-state gap, too slow
``windows_incomplete``      a window in progress at ``flush`` (>= 1 revolution)
``windows_shorter_than_one_rev``  data ending less than one revolution into a window
``shaft_reversals``, ``shaft_gaps``, ``vib_channel_missing``, ``op_nan``,
``indicators_undefined`` (non-finite indicator left out), ``no_operating_point``,
``tacho_out_of_order``, ``windows_transient`` (operating point not steady, not diagnosed).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import indicators as ind
from ._params import param, validate_ranges
from .baseline import Baseline, BaselineTable, CrackCalibration, estimate_relative
from .diagnosis import SUBSYSTEMS, Diagnosis, diagnose
from .mcsa import aliased_mesh_lines, current_lines, iq_lines
from .signals import amplitude_spectrum, difference_signal, hermite_crossing, hermite_eval, \
    resample_to_angle, residual_signal, tsa
from .streams import ShaftTrack, UniformStream

__all__ = ["MonitorParams", "ConditionMonitor", "WindowResult", "Diagnosis"]

TWO_PI = 2.0 * math.pi
_VIB_MARGIN = 4          # samples each side of a window kept for the resampling spline
_CURRENT_CHANNELS = ("abc", "a", "b", "c")


@dataclass(frozen=True)
class MonitorParams:
    """Condition-monitor parameters (SI; validated on construction)."""

    revolutions_per_window: int = param(4, "rev", "assumed: 4 pinion revolutions ≈ 0.16 s at 1500 rpm "
                                        "(bin spacing f_r/4 resolves the gear rate 0.73 f_r)", 1, 10000, True)
    z_pinion: int = param(55, "1", "Table 1 (z1)", 1, 1000, True)
    z_gear: int = param(75, "1", "Table 1 (z2)", 1, 1000, True)
    pole_pairs: int = param(3, "1", "Table 1 (n_p)", 1, 100, True)
    vibration_channel: str = field(default="bearing1_y_acc", metadata={
        "unit": "-", "source": "gearbox VibrationFrame channel name (bearing housing, physics.md item 16)"})
    vibration_unit: str = field(default="m/s^2", metadata={"unit": "-", "source": "the channel's unit"})
    current_channel: str = field(default="abc", metadata={
        "unit": "-", "source": "assumed: MCSA line amplitudes averaged over phases a, b, c "
                               "('a', 'b' or 'c' for one phase)"})
    meshes: Tuple[Tuple[str, float], ...] = field(default=(), metadata={
        "unit": "1/rev", "source": "the rig description (mgs_twin.rig.config): (stage, mesh order per "
                                   "pinion revolution); empty: (('s1', z_pinion),)"})
    shafts: Tuple[Tuple[str, float], ...] = field(default=(), metadata={
        "unit": "1/rev", "source": "the rig description: (shaft, rate in pinion orders); empty: "
                                   "(('pinion', 1), ('gear', z_pinion/z_gear))"})
    sidebands: int = param(3, "1", "assumed (Hanna 2011 use 6 for SER)", 1, 50, True)
    harmonics: int = param(3, "1", "assumed: f_m, 2f_m, 3f_m (Yao et al. 2024, §3.2: f_r, f_m, 2f_m)", 1, 20, True)
    speed_loop_rate_hz: float = param(
        0.0, "Hz", "the drive's speed-sampling rate, whose aliases of the mesh harmonics the current "
        "analysis fits apart (mcsa.py, 'Mesh harmonics aliased by the drive's speed sampling'); 0: not "
        "known (a rig whose drive is not described), nothing fitted; the twin's speed loop samples once "
        "per exchange step (mgs_twin.diagnosis.monitoring.twin_monitor_params: 1 kHz at 1 ms)", 0.0, 1e9)
    alias_mesh_harmonics: int = param(
        6, "1", "assumed: mesh harmonics 1..6 whose speed-sampling aliases are fitted (measured on the "
        "twin: the 2nd and 3rd raised iq.fr3_db 30 dB between the 950 and 1200 rpm nodes)", 0, 1000, True)
    warn_sigma: float = param(3.0, "1", "assumed: 3σ Shewhart limit (Montgomery 2009, ch. 6)", 0.1, 1e6)
    error_sigma: float = param(6.0, "1", "assumed: twice the warning limit", 0.1, 1e6)
    spread_floor_rel: float = param(0.05, "1", "assumed: 5 % of the baseline mean", 0.0, 10.0)
    spread_floor_db: float = param(0.5, "dB", "assumed: level repeatability of a spectrum line", 0.0, 100.0)
    residual_shaft_orders: int = param(2, "1", "Zakrajsek 1993: shaft orders 1..2 removed", 0, 50, True)
    difference_sideband_orders: int = param(1, "1", "Lebold 2000: first-order mesh sidebands removed", 0, 10, True)
    min_samples_per_rev: int = param(512, "1/rev", "assumed: Nyquist order 256 > 3·75 + 3, the highest order analysed", 16, 1 << 20, True)
    max_window_s: float = param(10.0, "s", "assumed: below 0.1 rev/s no window is cut", 1e-3, 1e6)
    shaft_max_gap_s: float = param(0.02, "s", "assumed: 20 exchange steps of 1 ms", 1e-6, 1e3)
    max_gap_fill_s: float = param(2.0, "s", "assumed: longer gaps restart the stream", 0.0, 1e6)
    require_vibration: bool = field(default=True, metadata={
        "unit": "-", "source": "a window waits for vibration data up to max_pending_windows"})
    require_current: bool = field(default=True, metadata={
        "unit": "-", "source": "a window waits for current data up to max_pending_windows"})
    keep_spectra: bool = field(default=False, metadata={
        "unit": "-", "source": "assumed: WindowResult.spectra for plots and reports (off: saves memory)"})
    two_sided: bool = field(default=False, metadata={
        "unit": "-", "source": "diagnosis.py: one-sided scores, the indicators grow with damage"})
    max_pending_windows: int = param(16, "1", "assumed: then evaluated without the lagging stream", 1, 1 << 20, True)
    transient_speed_rel: float = param(
        0.005, "1", "measured on the twin: a window whose per-revolution mean pinion speeds span more than "
        "0.5 % of its mean speed is a transient and is not diagnosed (module docstring, 'Transients')",
        0.0, 10.0)
    transient_load_rel: float = param(
        0.10, "1", "assumed: a load change of more than 10 % of the window's mean load between its first "
        "and last revolution is a transient (with transient_load_abs as the floor)", 0.0, 10.0)
    transient_load_abs: float = param(
        0.3, "N*m", "assumed: floor of the load-change threshold (a light load's ripple)", 0.0, 1e6)
    transient_iq_rel: float = param(
        0.01, "1", "measured on the twin (default scenario, 1000 rpm): the mean i_q of the first and "
        "last revolution of a window differ by 2.4 % while the speed loop settles after the start-up "
        "ramp (that window raised a motor-current WARN on a healthy gearbox), 0.35 % in the next "
        "window, < 0.05 % when steady; the test is on the range of the per-revolution means", 0.0, 10.0)
    transient_iq_abs: float = param(
        0.05, "A", "assumed: floor of the i_q-change threshold (near no load)", 0.0, 1e6)

    def __post_init__(self) -> None:
        validate_ranges(self)
        if self.error_sigma <= self.warn_sigma:
            raise ValueError(f"MonitorParams.error_sigma = {self.error_sigma}: must be > warn_sigma "
                             f"= {self.warn_sigma}")
        if self.current_channel not in _CURRENT_CHANNELS:
            raise ValueError(f"MonitorParams.current_channel = {self.current_channel!r}: "
                             f"allowed {_CURRENT_CHANNELS}")
        if not self.vibration_channel:
            raise ValueError("MonitorParams.vibration_channel = '': must name a channel")
        if self.harmonics * self.z_pinion + self.sidebands >= self.min_samples_per_rev // 2:
            raise ValueError(f"MonitorParams.min_samples_per_rev = {self.min_samples_per_rev}: must exceed "
                             f"2·(harmonics·z_pinion + sidebands) = "
                             f"{2 * (self.harmonics * self.z_pinion + self.sidebands)}")

    @property
    def mesh_orders(self) -> Tuple[Tuple[str, float], ...]:
        """(stage, mesh order per pinion revolution) [1/rev]: ``meshes`` or the one stage."""
        return self.meshes or (("s1", float(self.z_pinion)),)

    @property
    def shaft_orders(self) -> Tuple[Tuple[str, float], ...]:
        """(shaft, rate in pinion orders) [1]: ``shafts`` or pinion and gear."""
        return self.shafts or (("pinion", 1.0), ("gear", self.gear_order))

    @property
    def gear_order(self) -> float:
        """Gear shaft rate in pinion orders, z_p/z_g [1]."""
        return self.z_pinion / self.z_gear


@dataclass(frozen=True)
class WindowResult:
    """Indicators and diagnosis of one window of whole pinion revolutions.

    Attributes
    ----------
    t_start_ns, t_end_ns : window bounds [ns] (pinion angle crossings).
    indicators : name -> value (units in ``units``).
    units : name -> unit string ("1", "dB", "m/s^2", ...).
    diagnosis : the :class:`Diagnosis` of the window.
    counters : cumulative data-quality counters (module docstring).
    valid : False when nothing could be evaluated (indicators empty).
    spectra : with ``MonitorParams.keep_spectra``: "vib_order" (orders [1/rev],
        peak amplitudes [vibration unit]) of the R-revolution angle record,
        "vib_tsa" (angles [rad], TSA [vibration unit]) and "vib_hz" (f [Hz],
        Hann amplitude spectrum of the raw window); None otherwise.
    """

    t_start_ns: int
    t_end_ns: int
    indicators: Dict[str, float]
    units: Dict[str, str]
    diagnosis: Diagnosis
    counters: Dict[str, int]
    valid: bool = True
    spectra: Optional[Dict[str, Tuple[np.ndarray, np.ndarray]]] = None


@dataclass(frozen=True)
class _Window:
    t_s: float       # [s after the shaft epoch]
    t_e: float
    th_s: float      # pinion angle [rad]
    th_e: float


def _db10(e: float) -> float:
    """Line energy as a level, 10 log10(E / 1 unit²) [dB], floored at −300 dB.

    Levels rather than energies: a line at the noise floor has an
    exponentially distributed energy whose long upper tail would raise
    false alarms on a σ score; its level has a light upper tail.
    """
    return 10.0 * math.log10(max(e, 1e-30))


def _pow2_at_least(x: float) -> int:
    return 1 << max(0, math.ceil(math.log2(max(x, 1.0))))


class ConditionMonitor:
    """Streaming analysis of shaft state, vibration and current (see module docstring).

    Parameters
    ----------
    params : MonitorParams.
    baseline : the healthy baseline table (default source of the reference),
        or None.
    learn_baseline_windows : N > 0 opts in to learning the baseline from the
        first N evaluated windows instead (only with ``baseline=None``: a
        gearbox cracked from the start would otherwise be learned as healthy).
    calibrations : crack calibration curves (baseline.CrackCalibration, or
        baseline.RelativeCrackCalibration against the reference at the window's
        operating point); the crack estimate is the median of the absolute ones'
        estimates, or the joint fit of the relative ones (baseline.estimate_relative).
    """

    def __init__(self, params: MonitorParams, baseline: Optional[BaselineTable] = None,
                 learn_baseline_windows: int = 0,
                 calibrations: Sequence[CrackCalibration] = ()) -> None:
        if not isinstance(learn_baseline_windows, int) or learn_baseline_windows < 0:
            raise ValueError(f"learn_baseline_windows = {learn_baseline_windows!r}: must be an integer >= 0")
        if learn_baseline_windows and baseline is not None:
            raise ValueError(f"learn_baseline_windows = {learn_baseline_windows} with a baseline table: "
                             f"give one source of the healthy reference, not both")
        self.p = params
        self.table = baseline
        self.learn_n = learn_baseline_windows
        self.calibrations = tuple(calibrations)
        self._learned: Optional[Baseline] = None
        self._learn_samples: List[Dict[str, float]] = []
        self.counters: Dict[str, int] = {}
        for key in ("windows_evaluated", "windows_flagged", "windows_invalid", "windows_aborted",
                    "windows_incomplete", "windows_shorter_than_one_rev", "shaft_reversals",
                    "shaft_gaps", "vib_channel_missing", "op_nan", "indicators_undefined",
                    "no_operating_point", "tacho_out_of_order", "windows_transient"):
            self.counters[key] = 0
        self.shaft = ShaftTrack(self.counters)
        self.vib = UniformStream("vib", 1, self.counters, params.max_gap_fill_s)
        self.cur = UniformStream("cur", 4, self.counters, params.max_gap_fill_s)
        self._ops_t: List[int] = []
        self._ops: List[Tuple[float, float]] = []
        self._next_b: Optional[float] = None
        self._win_start: Optional[Tuple[float, float]] = None
        self._pending: List[_Window] = []
        self._na4 = ind.NA4Baseline()
        self._windows_cut = 0
        self._polls = 0
        self._tacho: List[Tuple[int, int]] = []
        self._spectra: Optional[Dict[str, Tuple[np.ndarray, np.ndarray]]] = None

    # ------------------------------------------------------------------ input
    def push_shaft(self, t_ns: int, pinion_angle: float, pinion_speed: float,
                   gear_angle: float, gear_speed: float) -> None:
        """Shaft state at t_ns [ns]: unwrapped angles [rad], speeds [rad/s]."""
        if not self.shaft.push(int(t_ns), (float(pinion_angle), float(pinion_speed),
                                           float(gear_angle), float(gear_speed))):
            return
        self._cut()

    def push_vibration(self, t0_ns: int, sample_rate: float, channels: Sequence[str],
                       samples: np.ndarray) -> None:
        """Vibration frame: samples (n_channels, n), sample j at t0_ns + j/sample_rate."""
        try:
            i = list(channels).index(self.p.vibration_channel)
        except ValueError:
            self.counters["vib_channel_missing"] += 1
            return
        samples = np.asarray(samples, dtype=float)
        if samples.ndim != 2 or samples.shape[0] != len(channels):
            self.counters["vib_bad_frames"] += 1
            return
        self.vib.push(int(t0_ns), sample_rate, samples[i:i + 1])

    def push_current(self, t0_ns: int, sample_rate: float, i_a, i_b, i_c, i_q) -> None:
        """Current frame: phase currents and i_q [A], 1-D arrays of one length."""
        try:
            x = np.array((i_a, i_b, i_c, i_q), dtype=float)
        except ValueError:
            x = None
        if x is None or x.ndim != 2:
            self.counters["cur_bad_frames"] += 1
            return
        self.cur.push(int(t0_ns), sample_rate, x)

    def push_tacho(self, t_ns: int, pulses_per_rev: int = 1) -> None:
        """A tachometer pulse at t_ns [ns] (a rig without a shaft-state signal).

        Pulse k is at pinion angle 2π k / pulses_per_rev [rad] (the first
        pulse is angle 0, so windows start on a pulse); the speed at pulse k
        is the central difference (θ_{k+1} − θ_{k−1}) / (t_{k+1} − t_{k−1})
        [rad/s] (one-sided at the first pulse), so pulse k enters the shaft
        track when pulse k+1 arrives.  The gear angle is θ_p z_p/z_g (rigid
        mesh).  Use either push_tacho or push_shaft, not both; with few
        pulses per revolution set ``shaft_max_gap_s`` above the pulse
        interval.  Out-of-order or repeated pulses are counted
        (``tacho_out_of_order``) and dropped.
        """
        if not isinstance(pulses_per_rev, int) or pulses_per_rev < 1:
            raise ValueError(f"push_tacho: pulses_per_rev = {pulses_per_rev!r}: must be an integer >= 1")
        tp = self._tacho
        if tp and int(t_ns) <= tp[-1][0]:
            self.counters["tacho_out_of_order"] += 1
            return
        k = tp[-1][1] + 1 if tp else 0
        tp.append((int(t_ns), k))
        del tp[:-3]
        if len(tp) < 2:
            return
        step = TWO_PI / pulses_per_rev
        (ta, ka), (tb, kb) = tp[-3] if len(tp) == 3 else tp[-2], tp[-1]
        tk, kk = tp[-2]
        omega = (kb - ka) * step / ((tb - ta) * 1e-9)
        rho = self.p.gear_order
        self.push_shaft(tk, kk * step, omega, kk * step * rho, omega * rho)

    def push_operating_point(self, t_ns: int, speed_ref: float, load_torque: float) -> None:
        """Operating point in force from t_ns: motor speed [rad/s], brake torque [N*m]."""
        if not (math.isfinite(speed_ref) and math.isfinite(load_torque)):
            self.counters["op_nan"] += 1
            return
        i = bisect.bisect_right(self._ops_t, int(t_ns))
        self._ops_t.insert(i, int(t_ns))
        self._ops.insert(i, (float(speed_ref), float(load_torque)))

    # ---------------------------------------------------------------- windows
    def _restart_boundary(self, theta: float) -> None:
        self._win_start = None
        self._next_b = TWO_PI * (math.floor(theta / TWO_PI) + 1)

    def _cut(self) -> None:
        t1, th1, w1 = self.shaft.last
        if self.shaft.prev is None or self._next_b is None:
            self._restart_boundary(th1)
            return
        t0, th0, w0 = self.shaft.prev
        if t1 - t0 > self.p.shaft_max_gap_s:
            self.counters["shaft_gaps"] += 1
            if self._win_start is not None:
                self.counters["windows_aborted"] += 1
            self._restart_boundary(th1)
            return
        if th1 < th0:
            self.counters["shaft_reversals"] += 1
            if self._win_start is not None:
                self.counters["windows_aborted"] += 1
            self._restart_boundary(th1)
            return
        span = TWO_PI * self.p.revolutions_per_window
        while th0 < self._next_b <= th1:
            b = self._next_b
            tc = hermite_crossing(t0, t1, th0, th1, w0, w1, b)
            if self._win_start is not None:
                self._pending.append(_Window(self._win_start[0], tc, self._win_start[1], b))
                self._windows_cut += 1
            self._win_start = (tc, b)
            self._next_b = b + span
        if self._win_start is not None and t1 - self._win_start[0] > self.p.max_window_s:
            self.counters["windows_aborted"] += 1
            self._restart_boundary(th1)

    def _ns(self, t_s: float) -> int:
        return self.shaft.epoch_ns + int(round(t_s * 1e9))

    def _ready(self, stream: UniformStream, t_e_ns: int, margin: int) -> bool:
        end = stream.end_ns()
        return end is not None and end >= t_e_ns + margin * 1e9 / stream.fs

    def poll(self) -> List[WindowResult]:
        """Evaluate the windows whose data is complete; return them in time order."""
        out: List[WindowResult] = []
        while self._pending:
            w = self._pending[0]
            t_e_ns = self._ns(w.t_e)
            waiting = ((self.p.require_vibration and not self._ready(self.vib, t_e_ns, _VIB_MARGIN + 1))
                       or (self.p.require_current and not self._ready(self.cur, t_e_ns, 1)))
            # the spline margin after t_e must lie inside the shaft track (interpolated,
            # never extrapolated), or the result would depend on when poll is called
            if self.vib.fs is not None and self.shaft.last[0] < w.t_e + (_VIB_MARGIN + 1) / self.vib.fs:
                break
            if waiting and len(self._pending) <= self.p.max_pending_windows:
                break
            out.append(self._evaluate(self._pending.pop(0)))
        self._polls += 1
        if out or self._polls % 64 == 0:
            self._trim()
        return out

    def flush(self) -> List[WindowResult]:
        """End of input: evaluate every pending window with the data there is.

        A window still in progress is counted (``windows_incomplete`` or
        ``windows_shorter_than_one_rev``) and discarded.
        """
        out = [self._evaluate(w) for w in self._pending]
        self._pending.clear()
        if self.shaft.n and self._win_start is not None:
            revs = (self.shaft.arrays()[1, -1] - self._win_start[1]) / TWO_PI
            key = "windows_incomplete" if revs >= 1.0 else "windows_shorter_than_one_rev"
            self.counters[key] += 1
        elif self.shaft.n and self._windows_cut == 0:
            self.counters["windows_shorter_than_one_rev"] += 1
        self._win_start = None
        return out

    def _trim(self) -> None:
        if self.shaft.epoch_ns is None:
            return
        if self._pending:
            keep = self._pending[0].t_s
        elif self._win_start is not None:
            keep = self._win_start[0]
        else:
            keep = self.shaft.arrays()[0, -1]
        keep_ns = self._ns(keep) - 1e6
        self.vib.trim_before(keep_ns - (_VIB_MARGIN + 2) * 1e9 / (self.vib.fs or 1e9))
        self.cur.trim_before(keep_ns)
        self.shaft.trim_before(keep - 1e-3)
        # operating points: keep the one in force at keep and everything after it
        i = bisect.bisect_right(self._ops_t, int(keep_ns)) - 1
        if i > 64:
            del self._ops_t[:i], self._ops[:i]

    # ------------------------------------------------------------- evaluation
    def _op_mean(self, a_ns: int, b_ns: int) -> Optional[Tuple[float, float]]:
        """Time-weighted mean of the pushed operating point over [a_ns, b_ns] (piecewise
        constant between pushes), or None when none is in force at a_ns."""
        i = bisect.bisect_right(self._ops_t, a_ns) - 1
        if i < 0 or b_ns <= a_ns:
            return None
        j = bisect.bisect_left(self._ops_t, b_ns)
        sp = ld = 0.0
        for k in range(i, j):
            lo = max(self._ops_t[k], a_ns)
            hi = min(self._ops_t[k + 1], b_ns) if k + 1 < j else b_ns
            wgt = (hi - lo) / (b_ns - a_ns)
            sp += wgt * self._ops[k][0]
            ld += wgt * self._ops[k][1]
        return sp, ld

    def _operating_point(self, t_s_ns: int, t_e_ns: int, mean_speed: float) -> Tuple[float, float, str]:
        """Window-mean operating point (speed [rad/s], load [N*m]) and a note."""
        m = self._op_mean(t_s_ns, t_e_ns)
        if m is None:
            self.counters["no_operating_point"] += 1
            return mean_speed, 0.0, "no operating point pushed: measured speed, load 0 N*m assumed"
        return m[0], m[1], ""

    def _transient(self, w: _Window, sh: np.ndarray, R: int, omega: float) -> str:
        """Why the window's operating point is not steady ("" when it is): module docstring."""
        p = self.p
        T1 = (w.t_e - w.t_s) / R
        th = hermite_eval(w.t_s + T1 * np.arange(R + 1), sh[0], sh[1], sh[2])
        rev = np.diff(th) / T1
        w_first, w_last = float(rev[0]), float(rev[-1])
        dw = math.copysign(float(rev.max() - rev.min()), w_last - w_first) / omega
        if abs(dw) > p.transient_speed_rel:
            return (f"transient: speed changed {100 * dw:+.1f} % over the window "
                    f"({w_first:.4g} -> {w_last:.4g} rad/s; steady means within "
                    f"±{100 * p.transient_speed_rel:g} %): not compared with the steady baseline")
        a, b = self._ns(w.t_s), self._ns(w.t_e)
        d1 = int(round(T1 * 1e9))
        first, last = self._op_mean(a, a + d1), self._op_mean(b - d1, b)
        if first is not None and last is not None:
            l_mean = 0.5 * (first[1] + last[1])
            dl = last[1] - first[1]
            limit = max(p.transient_load_rel * abs(l_mean), p.transient_load_abs)
            if abs(dl) > limit:
                return (f"transient: load changed {dl:+.3g} N*m over the window ({first[1]:.4g} -> "
                        f"{last[1]:.4g} N*m; steady within ±{limit:.3g} N*m): not compared with the "
                        f"steady baseline")
        return ""

    def _evaluate(self, w: _Window) -> WindowResult:
        p = self.p
        sh = self.shaft.arrays()
        t_s_ns, t_e_ns = self._ns(w.t_s), self._ns(w.t_e)
        R = p.revolutions_per_window
        omega = (w.th_e - w.th_s) / (w.t_e - w.t_s)
        f_r = omega / TWO_PI
        vals: Dict[str, float] = {"op.fr_hz": f_r, "op.pinion_speed": omega}
        units: Dict[str, str] = {"op.fr_hz": "Hz", "op.pinion_speed": "rad/s"}
        unavailable: Dict[str, str] = {}
        notes: List[str] = []

        vib_ok = self._vibration(w, sh, R, f_r, vals, units, unavailable)
        self._iq_transient = ""
        cur_ok = self._current(w, sh, R, vals, units, unavailable)
        if not vib_ok:
            unavailable.setdefault("gear mesh", unavailable.get("vibration", "no vibration"))
            unavailable.setdefault("shafts", unavailable.get("vibration", "no vibration"))
        if not cur_ok:
            unavailable.setdefault("motor current", unavailable.get("current", "no current"))
        for k in [k for k, v in vals.items() if not math.isfinite(v)]:
            self.counters["indicators_undefined"] += 1
            notes.append(f"{k} undefined (e.g. constant signal), left out")
            del vals[k]
            units.pop(k, None)

        speed, load, op_note = self._operating_point(t_s_ns, t_e_ns, omega)
        if op_note:
            notes.append(op_note)
        vals["op.speed_ref"], vals["op.load_torque"] = speed, load
        units["op.speed_ref"], units["op.load_torque"] = "rad/s", "N*m"

        transient = (self._transient(w, sh, R, omega) or self._iq_transient) if (vib_ok or cur_ok) else ""
        if transient:
            self.counters["windows_transient"] += 1
            notes.append(transient)
            for sub in SUBSYSTEMS:
                unavailable.setdefault(sub, transient)
            reference, ref_note = None, "transient"
        else:
            reference, ref_note = self._reference(speed, load, vals,
                                                  vib_ok and (cur_ok or not p.require_current))
        crack = None
        if (vib_ok or cur_ok) and not transient:
            rel = [c for c in self.calibrations if getattr(c, "relative", False)]
            if rel:      # relative to the reference at this point: one joint fit (baseline.estimate_relative)
                crack = estimate_relative(rel, vals, reference, speed, load)
            else:
                est = [c.estimate(vals[c.indicator]) for c in self.calibrations if c.indicator in vals]
                est = [e for e in est if math.isfinite(e)]
                crack = float(np.median(est)) if est else None
        if "vibration" in unavailable:
            notes.append("vibration: " + unavailable["vibration"])
        if "current" in unavailable:
            notes.append("current: " + unavailable["current"])
        valid = vib_ok or cur_ok
        key = "windows_evaluated" if valid else "windows_invalid"
        self.counters[key] += 1
        # flagged: a stream that is delivering data had bad or missing data in the window
        # (a stream never received, e.g. a rig without current, does not flag every window)
        if valid and ((not vib_ok and self.vib.fs is not None) or (not cur_ok and self.cur.fs is not None)):
            self.counters["windows_flagged"] += 1
        unav = {k: v for k, v in unavailable.items() if k in SUBSYSTEMS}
        diag = diagnose(vals if valid else {}, units, reference, ref_note, p.warn_sigma, p.error_sigma,
                        p.spread_floor_rel, p.spread_floor_db, unav, crack, self.counters,
                        "; ".join(notes), p.two_sided)
        if not valid:
            vals, units = {}, {}
        spectra, self._spectra = self._spectra, None
        return WindowResult(t_s_ns, t_e_ns, vals, units, diag, dict(self.counters), valid,
                            spectra if vib_ok else None)

    def _reference(self, speed: float, load: float, vals: Dict[str, float], complete: bool):
        # a reference source with its own coverage and spread (BaselineTable.reference, the
        # twin's own prediction: mgs_twin.diagnosis.reference) -> (reference or None, note)
        if self.table is not None and hasattr(self.table, "reference"):
            return self.table.reference(speed, load)
        if self.table is not None:
            ref, outside = self.table.lookup(speed, load)
            note = f"table at {speed:.4g} rad/s, {load:.4g} N*m"
            if outside:
                note += (f", outside the table's range {self.table.speeds[0]:.4g}..{self.table.speeds[-1]:.4g}"
                         f" rad/s × {self.table.loads[0]:.4g}..{self.table.loads[-1]:.4g} N*m: edge values")
            return ref, note
        if self.learn_n:
            if self._learned is None:
                if complete:
                    self._learn_samples.append({k: v for k, v in vals.items() if not k.startswith("op.")})
                if len(self._learn_samples) >= self.learn_n:
                    self._learned = Baseline.from_samples(self._learn_samples, speed, load)
                return None, f"learning the baseline from the first windows ({len(self._learn_samples)}/{self.learn_n})"
            b = self._learned
            note = f"learned from the first {self.learn_n} windows at {b.speed:.4g} rad/s, {b.load:.4g} N*m"
            return {k: (b.mean[k], b.std[k]) for k in b.mean}, note
        return None, "none given"

    def _vibration(self, w: _Window, sh: np.ndarray, R: int, f_r: float, vals, units, unavailable) -> bool:
        p, s = self.p, self.vib
        if s.fs is None:
            unavailable["vibration"] = "no vibration data received"
            return False
        i_a, i_b = s.index_range(self._ns(w.t_s), self._ns(w.t_e))
        x = s.get(i_a - _VIB_MARGIN, i_b + _VIB_MARGIN)
        if x is None:
            unavailable["vibration"] = "vibration data missing for the window (late, restarted or lost)"
            return False
        x = x[0]
        n_bad = int(np.count_nonzero(np.isnan(x)))
        if n_bad:
            unavailable["vibration"] = f"{n_bad} missing or NaN vibration samples in the window: not evaluated"
            return False
        t = s.times_s(i_a - _VIB_MARGIN, i_b + _VIB_MARGIN, self.shaft.epoch_ns)
        th = hermite_eval(t, sh[0], sh[1], sh[2])
        if np.any(np.diff(th) <= 0):
            unavailable["vibration"] = "pinion angle not increasing within the window"
            return False
        raw = x[_VIB_MARGIN:_VIB_MARGIN + (i_b - i_a)]
        u = p.vibration_unit
        vals["vib.rms"], units["vib.rms"] = ind.rms(raw), u
        vals["vib.peak"], units["vib.peak"] = ind.peak(raw), u
        vals["vib.crest"], units["vib.crest"] = ind.crest_factor(raw), "1"
        vals["vib.kurtosis"], units["vib.kurtosis"] = ind.kurtosis(raw), "1"

        n_rev = max(p.min_samples_per_rev, _pow2_at_least(s.fs / f_r))
        xa = resample_to_angle(th, x, w.th_s, R, n_rev)
        spec = np.fft.rfft(xa)
        n = xa.size
        avg = tsa(xa, R)
        zp, H, S = p.z_pinion, p.harmonics, p.sidebands
        r = residual_signal(avg, zp, H, p.residual_shaft_orders)
        d = difference_signal(avg, zp, H, p.residual_shaft_orders, p.difference_sideband_orders)
        for name, v in (("fm0", ind.fm0(avg, zp, H)), ("fm4", ind.fm4(d)), ("m6a", ind.m6a(d)),
                        ("m8a", ind.m8a(d)), ("na4", self._na4.update(r))):
            vals["vib." + name], units["vib." + name] = v, "1"
        vals["vib.tsa_rms"], units["vib.tsa_rms"] = ind.rms(avg), u
        for name, (v, unit) in ind.fault_evidence(xa, R, p.mesh_orders, p.shaft_orders, S, H,
                                                  p.residual_shaft_orders, spec).items():
            vals[name], units[name] = v, unit
        if p.keep_spectra:
            amp = 2.0 * np.abs(spec) / n
            amp[0] *= 0.5
            self._spectra = {"vib_order": (np.arange(spec.size) / R, amp),
                             "vib_tsa": (TWO_PI * np.arange(n_rev) / n_rev, avg),
                             "vib_hz": amplitude_spectrum(raw, s.fs, "hann")}
        ue = f"dB re 1 ({u})^2"
        vals["vib.fr_energy"] = _db10(ind.line_energy(spec, n, R, 1))
        vals["vib.fr2_energy"] = _db10(ind.line_energy(spec, n, R, 2))
        units["vib.fr_energy"] = units["vib.fr2_energy"] = ue
        for k in range(1, H + 1):
            vals[f"vib.ser_mesh{k}"] = ind.sideband_energy_ratio(spec, n, R, k * zp, S)
            vals[f"vib.sb_db_mesh{k}"] = ind.sideband_level_db(spec, n, R, k * zp, S)
            vals[f"vib.mesh{k}_energy"] = _db10(ind.line_energy(spec, n, R, k * zp))
            units[f"vib.ser_mesh{k}"], units[f"vib.sb_db_mesh{k}"] = "1", "dB"
            units[f"vib.mesh{k}_energy"] = ue

        # gear shaft: whole gear revolutions inside the window, gear-angle order domain
        thg = hermite_eval(t, sh[0], sh[3], sh[4])
        g0 = TWO_PI * math.ceil(thg[_VIB_MARGIN] / TWO_PI)
        G = int(math.floor((thg[-_VIB_MARGIN - 1] - g0) / TWO_PI))
        if G >= 1 and np.all(np.diff(thg) > 0):
            f_g = f_r * p.gear_order
            ng = max(p.min_samples_per_rev, _pow2_at_least(s.fs / f_g))
            if H * p.z_gear + S < ng // 2:
                xg = resample_to_angle(thg, x, g0, G, ng)
                sg = np.fft.rfft(xg)
                vals["gear.fr_energy"] = _db10(ind.line_energy(sg, xg.size, G, 1))
                units["gear.fr_energy"] = ue
                for k in range(1, H + 1):
                    vals[f"gear.ser_mesh{k}"] = ind.sideband_energy_ratio(sg, xg.size, G, k * p.z_gear, S)
                    vals[f"gear.sb_db_mesh{k}"] = ind.sideband_level_db(sg, xg.size, G, k * p.z_gear, S)
                    units[f"gear.ser_mesh{k}"], units[f"gear.sb_db_mesh{k}"] = "1", "dB"
        return True

    def _current(self, w: _Window, sh: np.ndarray, R: int, vals, units, unavailable) -> bool:
        p, s = self.p, self.cur
        if s.fs is None:
            unavailable["current"] = "no current data received"
            return False
        i_a, i_b = s.index_range(self._ns(w.t_s), self._ns(w.t_e))
        x = s.get(i_a, i_b)
        if x is None:
            unavailable["current"] = "current data missing for the window (late, restarted or lost)"
            return False
        n_bad = int(np.count_nonzero(np.isnan(x).any(axis=0)))
        if n_bad:
            unavailable["current"] = f"{n_bad} missing or NaN current samples in the window: not evaluated"
            return False
        if x.shape[1] < 8 * R * (p.pole_pairs + p.sidebands):
            unavailable["current"] = f"{x.shape[1]} current samples are too few for the lines analysed"
            return False
        t = s.times_s(i_a, i_b, self.shaft.epoch_ns)
        th = hermite_eval(t, sh[0], sh[1], sh[2])
        # torque-producing current still settling (the speed loop's integrator after a
        # ramp or step): the range of the per-revolution mean i_q, as for the speed
        # (module docstring, 'Transients')
        rev = np.floor((th - th[0]) / TWO_PI).astype(int)
        means = [float(x[3][rev == k].mean()) for k in range(R) if np.any(rev == k)]
        if len(means) >= 2:
            lo, hi = min(means), max(means)
            limit = max(p.transient_iq_rel * abs(float(np.mean(means))), p.transient_iq_abs)
            if hi - lo > limit:
                change = math.copysign(hi - lo, means[-1] - means[0])
                self._iq_transient = (f"transient: i_q changed {change:+.3g} A over the window "
                                      f"(per-revolution means {means[0]:.4g} -> {means[-1]:.4g} A, range "
                                      f"{lo:.4g}..{hi:.4g}; steady within ±{limit:.3g} A): the speed loop "
                                      f"is settling, not compared with the steady baseline")
        phases = {"abc": x[0:3], "a": x[0:1], "b": x[1:2], "c": x[2:3]}[p.current_channel]
        aliases = aliased_mesh_lines(th, t, p.z_pinion, p.speed_loop_rate_hz, p.alias_mesh_harmonics,
                                     p.sidebands + 1.0)
        for k, v in current_lines(th, phases.T, p.pole_pairs, p.gear_order, p.sidebands, R, aliases).items():
            vals["cur." + k] = v
            units["cur." + k] = "A" if k == "fe_amp" else "dB"
        for k, v in iq_lines(th, x[3], p.gear_order, p.sidebands, R, aliases).items():
            name = "iq." + k
            vals[name] = v
            units[name] = "A" if k == "mean" else "dB"
        return True
