"""Feeding the condition monitor from the twin's messages (live and offline alike).

The monitor node and ``mgs diagnose BAG`` both call :func:`feed` in stamp
order with the same port values — the node with the models' own values in
the twin's process (or decoded from the topic elsewhere), ``mgs diagnose``
with the bag's bytes decoded by the same codec (:mod:`mgs_twin.wire.conversions`,
which round-trips exactly) — so a live run and the analysis of its bag give
the same indicators.

What the monitor receives per port:

* ``drivetrain`` -> ``push_shaft`` (pinion and gear angle and speed) and
  ``push_operating_point`` (the measured motor speed [rad/s] and the output
  coupling torque [N*m], i.e. the brake load the gearbox carries: what a rig's
  tachometer and torque flange would give, no scenario needed);
* ``vibration`` -> ``push_vibration``;
* ``drive`` -> ``push_current`` (phase currents and i_q at the drive's
  control rate).

The sensor model (:class:`SensorNoise`)
---------------------------------------
The gearbox publishes the exact housing acceleration and the drive its
exact phase currents; a rig measures them with an accelerometer and current
probes.  That measurement noise is a model choice made HERE, at the
monitor's input, not in the physics: seeded white Gaussian noise added to
the monitored vibration channel (``vibration_std``, default 0.02 m/s² rms ≈
2 mg: a general-purpose 100 mV/g IEPE accelerometer with its DAQ over a
10 kHz band, e.g. 1-2 mg rms broadband) and to each phase current
(``current_std``, default 0.01 A rms: a Hall/fluxgate probe of 25-50 A range
at ~0.03 % of range plus a 16-bit ADC).  The i_q the monitor reads is what
a drive computes from its measured phase currents: the Park transform of the
noisy phases with the drive's electrical angle (:meth:`SensorNoise.currents`),
i.e. i_q plus the noise's q-axis part, of rms sqrt(2/3)·``current_std`` for
independent phases.  (Until the ninth session i_q was passed exact: its lines
then sat at −100 to −150 dB re the mean, where numerics, the start-up's tail and
mesh harmonics aliased by the speed loop moved them by 30-50 dB between the
grid's nodes and a healthy run read WARN or ERROR; a drive's own i_q has a noise
floor near −85 dB re its mean over a 4-revolution window.)
The noise of a frame is drawn from Philox keyed (seed, stream) at counter
t0_ns (``SensorNoise._normal``), so it is a function of the seed and the
sample times only: the monitor node and the
offline analysis of the bag (which records the exact signals) add the same
noise and give identical indicators.  ``SensorNoise(0, 0)`` (``NO_NOISE``)
feeds the exact signals.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
from mgs_monitor.monitor import ConditionMonitor, MonitorParams, WindowResult

from mgs_twin.wire.conversions import PORTS

#: Ports the monitor reads.
MONITOR_PORTS = ("drive", "drivetrain", "vibration")


@dataclass(frozen=True)
class SensorNoise:
    """Measurement noise at the monitor's input (module docstring, "The sensor model").

    vibration_std : rms of the white noise on the monitored vibration channel
        [channel unit, m/s²]; current_std : rms on each phase current [A];
        seed : noise seed (>= 0).
    """

    vibration_std: float = 0.02
    current_std: float = 0.01
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("vibration_std", "current_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"SensorNoise.{name} = {v!r}: must be a finite number >= 0")
        if not isinstance(self.seed, int) or not 0 <= self.seed < 1 << 64:
            raise ValueError(f"SensorNoise.seed = {self.seed!r}: must be an integer in [0, 2**64)")

    @functools.cached_property
    def _philox(self):
        bitgen = np.random.Philox(key=np.zeros(2, dtype=np.uint64))
        return bitgen, np.random.Generator(bitgen), bitgen.state

    def _normal(self, stream: int, t0_ns: int, shape) -> np.ndarray:
        """Standard normal draws of one frame: Philox with key (seed, stream) from
        counter (t0_ns, 0, 0, 0), i.e. a function of the seed, the stream and the
        frame's first sample time only (Salmon et al., "Parallel random numbers:
        as easy as 1, 2, 3", SC 2011: counter-based generation).  One generator is
        re-keyed per frame (~4 us) instead of built (~12 us)."""
        bitgen, gen, st = self._philox
        st["state"]["key"][:] = (self.seed, stream)
        st["state"]["counter"][:] = (int(t0_ns) & ((1 << 64) - 1), 0, 0, 0)
        st["buffer_pos"] = 4          # nothing buffered from the previous frame
        st["has_uint32"] = 0
        bitgen.state = st
        return gen.standard_normal(shape)

    def vibration_channel(self, t0_ns: int, samples: np.ndarray) -> np.ndarray:
        """One channel's samples (1, n) with the vibration noise added (a new array)."""
        if self.vibration_std == 0:
            return samples
        return samples + self.vibration_std * self._normal(1, t0_ns, samples.shape)

    def currents(self, t0_ns: int, i_a, i_b, i_c, i_d, i_q):
        """The three phase currents [A] with independent noise added, and the i_q [A] a
        drive computes from them: the amplitude-invariant Park transform of the noisy
        phases (Eq. 1's inverse) at the drive's electrical angle θ_e, recovered from the
        exact currents as ∠(i_α + j·i_β) − atan2(i_q, i_d) (any angle where the current
        is zero: the noise is isotropic in α-β).  Returns (i_a, i_b, i_c, i_q)."""
        if self.current_std == 0:
            return i_a, i_b, i_c, i_q
        x = np.array((i_a, i_b, i_c), dtype=float)
        n = self.current_std * self._normal(2, t0_ns, x.shape)
        x += n
        return x[0], x[1], x[2], np.asarray(i_q, dtype=float) + q_axis_noise(i_a, i_b, i_c, i_d, i_q, n)


def q_axis_noise(i_a, i_b, i_c, i_d, i_q, noise: np.ndarray) -> np.ndarray:
    """The q-axis part [A] of phase-current noise ``noise`` (3, n) [A] as a drive's Park
    transform sees it (amplitude-invariant, mgs_controller.transforms) at its electrical
    angle θ_e, recovered from the exact currents: θ_e = ∠(i_α + j·i_β) − atan2(i_q, i_d)
    (:meth:`SensorNoise.currents`; the rig emulators add their noise the same way)."""
    from mgs_controller.transforms import clarke, park
    alpha, beta = clarke(np.asarray(i_a, dtype=float), np.asarray(i_b, dtype=float), np.asarray(i_c, dtype=float))
    theta = np.arctan2(beta, alpha) - np.arctan2(np.asarray(i_q, dtype=float), np.asarray(i_d, dtype=float))
    return park(*clarke(noise[0], noise[1], noise[2]), theta)[1]


#: The default sensor model of the twin's monitor (live and offline).
DEFAULT_NOISE = SensorNoise()
#: Exact signals.
NO_NOISE = SensorNoise(0.0, 0.0)


def feed(monitor: ConditionMonitor, port: str, stamp_ns: int, value: Any,
         noise: SensorNoise = DEFAULT_NOISE, vibration: bool = True) -> None:
    """Push one decoded port value into ``monitor``, through the sensor model ``noise``.

    ``vibration=False`` feeds no vibration (a current-only monitor: set
    ``MonitorParams.require_vibration=False`` too).
    """
    if port == "drivetrain":
        monitor.push_shaft(stamp_ns, value.pinion_angle, value.pinion_speed, value.gear_angle,
                           value.gear_speed)
        monitor.push_operating_point(stamp_ns, value.motor_speed, value.output_torque)
    elif port == "vibration":
        if vibration:
            channels, samples = value.channels, value.samples
            ch = monitor.p.vibration_channel
            if ch in channels and samples.ndim == 2 and samples.shape[0] == len(channels):
                # only the monitored channel is read: only it gets noise (and is copied)
                i = list(channels).index(ch)
                channels, samples = (ch,), noise.vibration_channel(value.t0_ns, samples[i:i + 1])
            monitor.push_vibration(value.t0_ns, value.sample_rate, channels, samples)
    elif port == "drive":
        i_a, i_b, i_c, i_q = noise.currents(value.t0_ns, value.i_a, value.i_b, value.i_c, value.i_d, value.i_q)
        monitor.push_current(value.t0_ns, 1e9 / value.sample_period_ns, i_a, i_b, i_c, i_q)


def feed_bytes(monitor: ConditionMonitor, port: str, data: bytes,
               noise: SensorNoise = DEFAULT_NOISE) -> None:
    """Decode one message of ``port`` and push it (through the sensor model ``noise``)."""
    stamp, value = PORTS[port].decode(data)
    feed(monitor, port, stamp, value, noise)


def default_monitor(step_ns: Optional[int] = None) -> ConditionMonitor:
    """The monitor with the shipped healthy baseline and crack calibration, when present,
    for a twin exchanging every ``step_ns`` [ns] (its speed loop's rate; default the
    MonitorParams' 1 ms)."""
    from mgs_twin.diagnosis.baselines import load_shipped
    table, calibrations = load_shipped()
    return ConditionMonitor(twin_monitor_params(step_ns), baseline=table, calibrations=calibrations)


#: The twin's exchange step [ns] when none is given (scenarios' and ``mgs run``'s default).
DEFAULT_STEP_NS = 1_000_000


def twin_monitor_params(step_ns: Optional[int] = None, **overrides) -> MonitorParams:
    """MonitorParams of the twin at exchange step ``step_ns`` [ns] (default 1 ms): its speed
    loop samples the shaft speed once a step (MonitorParams.speed_loop_rate_hz, whose aliases
    of the mesh harmonics the current analysis fits apart); ``overrides`` as MonitorParams'."""
    overrides.setdefault("speed_loop_rate_hz", 1e9 / (DEFAULT_STEP_NS if step_ns is None else step_ns))
    return MonitorParams(**overrides)


def result_to_dict(r: WindowResult) -> Dict[str, Any]:
    """A JSON-ready view of one window's result."""
    d = r.diagnosis
    return {
        "t_start_s": r.t_start_ns * 1e-9, "t_end_s": r.t_end_ns * 1e-9, "valid": r.valid,
        "indicators": r.indicators, "units": r.units,
        "levels": dict(d.levels), "reasons": dict(d.reasons), "crack_estimate": d.crack_estimate,
        "crack_interval": list(d.crack_interval) if d.crack_interval else None, "severity": d.severity,
        "suspect": dict(d.suspect), "reference": d.reference, "counters": dict(r.counters),
    }


def current_detectability(r: WindowResult) -> str:
    """Words: the smallest crack the motor current could detect at the window's measured
    operating point (op.speed_ref [rad/s], op.load_torque [N*m]), from the detectability map
    shipped with mgs_twin.paper (``mgs detectability``); UNKNOWN outside the map."""
    from mgs_twin.paper.detectability_table import smallest_crack
    sp, ld = r.indicators.get("op.speed_ref"), r.indicators.get("op.load_torque")
    if sp is None or ld is None:
        return "smallest detectable crack from the current alone: UNKNOWN (no measured operating point)"
    return smallest_crack(sp * 60.0 / (2.0 * math.pi), ld, noise_a=DEFAULT_NOISE.current_std)[1]


#: Severity order of the levels (a run's verdict takes the worse on a tie).
LEVEL_ORDER = {"OK": 0, "UNKNOWN": 1, "WARN": 2, "ERROR": 3}


def is_steady(r: WindowResult) -> bool:
    """A window at a steady operating point: valid, not transient, and not the settling
    window that ``mgs diagnose`` leaves undiagnosed after a transient (twin_bag; it is
    UNKNOWN, and counted it outvoted the window after it: a 3 s run at 302.6 rpm read
    UNKNOWN 1, OK 1, UNKNOWN).  What a baseline takes, and what a run's verdict counts."""
    return bool(r.valid) and not any(v.startswith(("transient", "settling")) for v in r.diagnosis.reasons.values())


def steady_windows(results: Sequence[WindowResult]) -> List[WindowResult]:
    """The windows of ``results`` that :func:`is_steady` keeps, in order."""
    return [r for r in results if is_steady(r)]


def majority_level(levels: Sequence[str]) -> str:
    """The level most windows hold, ties to the worse (:data:`LEVEL_ORDER`); UNKNOWN without any.

    A run's verdict: one window's level flickers with the noise (a healthy window
    is WARN a few % of the time, a 50 % crack's window is missed about a third
    of the time off the grid: docs/design.md "The diagnosis off the grid"),
    most windows of a steady run do not.
    """
    if not levels:
        return "UNKNOWN"
    counts: Dict[str, int] = {}
    for lv in levels:
        counts[lv] = counts.get(lv, 0) + 1
    return max(counts, key=lambda k: (counts[k], LEVEL_ORDER.get(k, 0)))


def run_crack_estimate(results: Sequence[WindowResult]) -> Optional[float]:
    """The median crack depth estimate [1] over the windows that have one, or None."""
    e = [r.diagnosis.crack_estimate for r in results if r.diagnosis.crack_estimate is not None]
    return float(np.median(e)) if e else None


def run_levels(results: Sequence[WindowResult]) -> Dict[str, List[str]]:
    """Per subsystem (the last window's order), its level in each steady window of ``results``
    (:func:`steady_windows`); the run's verdict is :func:`majority_level` of each."""
    steady = steady_windows(results)
    subs = list(results[-1].diagnosis.levels) if results else []
    subs += sorted({k for r in steady for k in r.diagnosis.levels} - set(subs))
    return {sub: [r.diagnosis.levels.get(sub, "UNKNOWN") for r in steady] for sub in subs} if steady else {}


def run_verdict(results: Sequence[WindowResult]) -> Dict[str, str]:
    """Per subsystem, the run's verdict: :func:`majority_level` over its steady windows."""
    return {sub: majority_level(levels) for sub, levels in run_levels(results).items()}


def summarize(results: List[WindowResult], current_map: bool = True) -> str:
    """Lines for a person: the last window's state per subsystem, with reasons; the run's
    verdict over its steady windows (:func:`majority_level`, with the count per level) and
    the median crack estimate over them (:func:`run_crack_estimate`); with ``current_map``
    (the twin's own gearbox, not a rig's) also the smallest crack the motor current could
    detect at the measured operating point (:func:`current_detectability`)."""
    if not results:
        return "diagnosis: no complete analysis window (run shorter than the window, or no data)"
    last = results[-1]
    d = last.diagnosis
    worst: Dict[str, str] = {}
    for r in results:
        for sub, lvl in r.diagnosis.levels.items():
            if LEVEL_ORDER.get(lvl, 0) > LEVEL_ORDER.get(worst.get(sub, "OK"), 0):
                worst[sub] = lvl
    lines = [f"diagnosis over {len(results)} windows (last window "
             f"{last.t_start_ns * 1e-9:.3f}-{last.t_end_ns * 1e-9:.3f} s):"]
    for sub, lvl in d.levels.items():
        lines.append(f"  {sub:14s} {lvl:7s} (worst {worst.get(sub, lvl)}): {d.reasons.get(sub, '')}")
        if sub == "motor current" and current_map:
            lines.append(f"  {'':14s} {current_detectability(last)}")
    steady = steady_windows(results)
    if steady:
        lines.append(f"run verdict over {len(steady)} steady windows (the level most hold):")
        per_sub = run_levels(results)
        for sub in d.levels:
            levels = per_sub[sub]
            counts = ", ".join(f"{lv} {levels.count(lv)}" for lv in LEVEL_ORDER if levels.count(lv))
            lines.append(f"  {sub:14s} {majority_level(levels):7s} ({counts})")
        est = run_crack_estimate(steady)
        if est is not None:
            gear = majority_level([r.diagnosis.levels.get("gear mesh", "UNKNOWN") for r in steady])
            note = ("" if gear in ("WARN", "ERROR") or round(est, 2) == 0.0 else
                    f"; not significant: gear mesh {gear} over the run, and healthy runs can read"
                    " this much off the reference's points (docs/design.md, \"The diagnosis off the grid\")")
            lines.append(f"  crack estimate: {est:.2f} of the pinion tooth root (median over the steady "
                         f"windows{note})")
    elif d.crack_estimate is not None:
        lines.append(f"  crack estimate: {d.crack_estimate:.2f} of the pinion tooth root")
    return "\n".join(lines)
