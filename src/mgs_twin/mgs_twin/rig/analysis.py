"""Windows of whole reference-shaft revolutions of a rig recording -> indicators.

1. The reference shaft's angle at every sample (:mod:`mgs_monitor.speed`),
   from the source the rig's description names (``speed.source``):
   ``vibration`` (track the mesh of ``speed.track_stage`` in the analysed
   channel), ``nominal`` (θ = 2π f_nominal t).  A stamped encoder or tacho
   pulses are not part of an imported bag; ``none`` cannot be analysed.
2. Windows of ``revolutions`` whole revolutions cut at multiples of 2π
   (inside the track's valid part, and inside ``[t_from, t_to]``).
3. Each window resampled to ``n_per_rev`` points per revolution (computed
   order tracking, signals.resample_to_angle) and analysed with the same
   indicator functions as the twin's monitor (indicators.py): levels
   (``vib.rms``, ``vib.peak``, ``vib.crest``, ``vib.kurtosis``,
   ``vib.mesh{h}_energy`` of the first tracked stage), the TSA statistics
   (``vib.fm0``, ``vib.fm4``, ``vib.m6a``, ``vib.m8a``) and the fault evidence
   per stage and shaft (indicators.fault_evidence: ``vib.sbfam_*``,
   ``vib.env_*``, ``vib.nb4_*``, ``vib.er``, ``vib.res_*``).

The operating point of a window: the shaft speed [rad/s] at the recording's
sample rate (a wrong nominal rate scales it, never the angle-domain
indicators) and the recording's nominal load.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

from mgs_monitor import indicators as ind
from mgs_monitor.signals import difference_signal, resample_to_angle, tsa
from mgs_monitor.speed import (AngleTrack, SpeedEstimateError, angle_from_nominal, angle_from_tacho,
                               angle_from_vibration)

from mgs_twin.rig.config import RigConfig
from .recording import RecordingError, RigRecording

__all__ = ["AnalysisParams", "RigWindow", "angle_track", "analyse", "channels_of", "base_name"]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class AnalysisParams:
    """Window and indicator settings of the rig path (defaults as the twin's monitor)."""

    revolutions: int = 4          # [rev] per window (monitor.MonitorParams.revolutions_per_window)
    sidebands: int = 3            # S: sideband orders per side (Hanna 2011 use 6)
    harmonics: int = 3            # H: mesh harmonics analysed
    min_samples_per_rev: int = 512  # angle-domain points per revolution (a power of two >= this)
    residual_shaft_orders: int = 2  # Zakrajsek 1993


@dataclass(frozen=True)
class RigWindow:
    t_start_s: float
    t_end_s: float
    speed: float          # [rad/s] at the recording's sample rate
    load: Optional[float]
    indicators: Dict[str, float]
    units: Dict[str, str]


def angle_track(rig: RigConfig, x: np.ndarray, fs: float, rec: Optional[RigRecording] = None) -> AngleTrack:
    """The reference shaft's angle for record x (module docstring, 1)."""
    sp = rig.speed
    if sp.source in ("vibration", "none"):
        order = rig.gearbox.mesh_orders()[sp.track_stage]
        if abs(order - round(order)) > 1e-9:
            raise RecordingError(f"{rig.source}: speed.track_stage {sp.track_stage!r} has a mesh order {order:g} "
                                 f"that is not a whole number of reference-shaft orders")
        return angle_from_vibration(x, int(round(order)))
    if sp.source == "nominal":
        return angle_from_nominal(TWO_PI * sp.nominal_hz, fs, x.size)
    if rec is not None and sp.source in rec.channels:
        y = rec.channel(sp.source)
        if sp.source == "encoder":
            theta = np.unwrap(y * sp.angle_scale)
            if theta[-1] < theta[0]:
                theta = -theta
            if np.any(np.diff(theta) <= 0):
                raise RecordingError(f"{rec.bag}: the encoder angle is not increasing (a reversal or a "
                                     f"stuck encoder): not analysed")
            spr = TWO_PI * (theta.size - 1) / (theta[-1] - theta[0])
            return AngleTrack(theta, spr, "encoder", float("nan"), np.ones(theta.size, dtype=bool),
                              f"angle from the encoder channel ({theta.size} samples)")
        return angle_from_tacho(tacho_pulses(y), y.size, sp.pulses_per_rev)
    raise RecordingError(f"{rig.source}: speed.source {sp.source!r}: the recording has no {sp.source} channel "
                         f"(give speed.column at import), or use 'vibration' (track a mesh of known order) or "
                         f"'nominal'")


def tacho_pulses(y: np.ndarray) -> np.ndarray:
    """Rising crossings of the mid level of a pulse train, at fractional sample
    positions (linear interpolation between the two samples) [samples]."""
    mid = 0.5 * (float(np.min(y)) + float(np.max(y)))
    i = np.flatnonzero((y[:-1] < mid) & (y[1:] >= mid))
    return i + (mid - y[i]) / (y[i + 1] - y[i])


def channels_of(rig: RigConfig, channel: Optional[str]) -> List[str]:
    """The channels a ``--channel`` value names: one name, several joined by ',', or
    'all' (every configured vibration channel); default the first configured."""
    if channel is None:
        return [rig.vibration_channels[0].name]
    names = [c.name for c in rig.vibration_channels] if channel == "all" else \
        [c.strip() for c in channel.split(",") if c.strip()]
    for c in names:
        rig.channel(c)                            # named in the config (else a clear error)
    if not names:
        raise RecordingError(f"--channel {channel!r} names no channel")
    return names


def base_name(name: str) -> str:
    """An indicator's name without its channel prefix ("a1/vib.er" -> "vib.er")."""
    return name.split("/", 1)[-1]


def analyse(rec: RigRecording, rig: RigConfig, channel: Optional[str] = None,
            params: AnalysisParams = AnalysisParams(), t_from: Optional[float] = None,
            t_to: Optional[float] = None) -> Tuple[List[RigWindow], AngleTrack, List[str]]:
    """Indicators of every whole-revolution window of ``channel`` (:func:`channels_of`;
    default the config's first vibration channel) within [t_from, t_to] [s after the
    first sample].  With several channels the windows are the same revolutions of
    one angle track (``speed.channel``, else the first channel's) and each
    indicator name is prefixed with its channel ("a2/vib.er").  Returns
    (windows, the angle track, notes in words)."""
    chs = channels_of(rig, channel)
    xs = [rec.channel(c) for c in chs]
    units_ch = [rec.units[rec.channels.index(c)] for c in chs]
    tracked = rig.speed.channel or chs[0]
    try:
        track = angle_track(rig, rec.channel(tracked), rec.fs, rec)
    except SpeedEstimateError as exc:
        raise RecordingError(f"{rec.bag}: channel {tracked}: {exc}") from None
    notes = [f"channel {tracked}: {track.note}"] + rig.gearbox.unknown()
    meshes = list(rig.gearbox.mesh_orders().items())
    shafts = list(rig.gearbox.shaft_orders().items())
    p = params
    th = track.theta
    n = xs[0].size
    lo = 0 if t_from is None else max(0, int(math.ceil(t_from * rec.fs)))
    hi = n if t_to is None else min(n, int(math.floor(t_to * rec.fs)))
    ok = np.flatnonzero(track.valid[lo:hi]) + lo
    if ok.size < 2:
        raise RecordingError(f"{rec.bag}: no samples to analyse in [{t_from}, {t_to}] s "
                             f"(the recording is {rec.duration_s:.4g} s)")
    margin = 4
    b0 = TWO_PI * math.ceil(th[ok[0] + margin] / TWO_PI)
    b_last = th[ok[-1] - margin]
    n_rev = 1 << max(0, math.ceil(math.log2(max(p.min_samples_per_rev, track.samples_per_rev))))
    out: List[RigWindow] = []
    k_all = np.arange(n)
    b = b0
    span = TWO_PI * p.revolutions
    while b + span <= b_last:
        i0 = int(np.searchsorted(th, b)) - margin
        i1 = int(np.searchsorted(th, b + span)) + margin
        vals: Dict[str, float] = {}
        units: Dict[str, str] = {}
        for ch, x, unit in zip(chs, xs, units_ch):
            v, u = _indicators(x[i0:i1], th[i0:i1], b, n_rev, unit, meshes, shafts, p, margin)
            pre = f"{ch}/" if len(chs) > 1 else ""
            vals.update({pre + k: val for k, val in v.items()})
            units.update({pre + k: un for k, un in u.items()})
        t_s = float(np.interp(b, th, k_all)) / rec.fs
        t_e = float(np.interp(b + span, th, k_all)) / rec.fs
        out.append(RigWindow(t_s, t_e, span / (t_e - t_s), rec.load, vals, units))
        b += span
    return out, track, notes


def _indicators(x, th, b, n_rev, unit, meshes, shafts, p: AnalysisParams, margin: int):
    """The indicators of one channel over one window (module docstring, 3)."""
    R = p.revolutions
    xa = resample_to_angle(th, x, b, R, n_rev)
    raw = x[margin:x.size - margin]
    vals: Dict[str, float] = {}
    units: Dict[str, str] = {}
    vals["vib.rms"], units["vib.rms"] = ind.rms(raw - raw.mean()), unit
    vals["vib.peak"], units["vib.peak"] = ind.peak(raw - raw.mean()), unit
    vals["vib.crest"], units["vib.crest"] = ind.crest_factor(raw - raw.mean()), "1"
    vals["vib.kurtosis"], units["vib.kurtosis"] = ind.kurtosis(raw), "1"
    z_first = meshes[0][1] if meshes else None
    if z_first is not None and abs(z_first - round(z_first)) < 1e-9:
        zi = int(round(z_first))
        avg = tsa(xa, R)
        d = difference_signal(avg, zi, p.harmonics, p.residual_shaft_orders, 1)
        for name, v in (("fm0", ind.fm0(avg, zi, p.harmonics)), ("fm4", ind.fm4(d)),
                        ("m6a", ind.m6a(d)), ("m8a", ind.m8a(d))):
            vals["vib." + name], units["vib." + name] = v, "1"
        spec = np.fft.rfft(xa)
        ms = float(np.mean((xa - xa.mean()) ** 2))
        for h in range(1, p.harmonics + 1):
            e = ind.order_energy(spec, xa.size, R, h * zi)
            vals[f"vib.mesh{h}_energy"] = 10 * math.log10(max(e / ms, 1e-30))
            units[f"vib.mesh{h}_energy"] = "dB re mean square"
    for name, (v, u) in ind.fault_evidence(xa, R, meshes, shafts, p.sidebands, p.harmonics,
                                           p.residual_shaft_orders, np.fft.rfft(xa)).items():
        vals[name], units[name] = v, u
    vals = {k: v for k, v in vals.items() if math.isfinite(v)}
    return vals, units
