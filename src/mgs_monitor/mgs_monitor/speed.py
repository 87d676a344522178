"""Shaft speed and angle without an encoder (pure, no ROS).

A rig's recording may carry its shaft speed as a stamped encoder, as tacho
pulses, as a nominal constant, or not at all.  Order tracking and the
time-synchronous average need the shaft *angle* at every vibration sample;
this module gives it, as an :class:`AngleTrack`, from whichever is there:

* :func:`angle_from_tacho` — pulses at known angles (k·2π/pulses_per_rev),
  a monotone cubic (PCHIP) through them;
* :func:`angle_from_nominal` — θ = ω t (a constant speed);
* :func:`angle_from_vibration` — from the vibration itself: a known mesh
  order (z teeth on the tracked shaft) is a line at z·f_r whose phase is
  z·θ(t) (Bonnardot, El Badaoui, Randall, Danière & Guillet, "Use of the
  acceleration signal of a gearbox in order to perform angular resampling
  (with limited speed fluctuation)", MSSP 19 (2005) 766-785; Randall 2011,
  §3.6.3).  The line is found in cycles per *sample* (no sample rate
  needed): the harmonic family with the largest summed log spectrum
  (a harmonic-sum pitch detector, Schroeder 1968), refined by a parabolic
  fit of the log peak; a band of ± ``half_band_orders`` shaft orders around
  it is demodulated (the analytic signal by FFT), the unwrapped phase
  divided by z is the angle, and the phase is low-passed below
  ``smooth_orders`` shaft orders so the modulation of a damaged tooth
  (at shaft orders >= 1) stays in the signal instead of being tracked out.

Everything is computed on the sample index; a sample rate only converts
cycles/sample to Hz at the end.  A wrong nominal rate therefore scales the
reported speed [rad/s] but never the angle of a sample, so order-domain
indicators do not depend on it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
import scipy.signal

__all__ = ["AngleTrack", "SpeedEstimateError", "find_harmonic_family", "refine_line",
           "angle_from_vibration", "angle_from_tacho", "angle_from_nominal"]

TWO_PI = 2.0 * math.pi


class SpeedEstimateError(ValueError):
    """The shaft speed cannot be estimated from what was given (the message says why)."""


@dataclass(frozen=True)
class AngleTrack:
    """The tracked shaft's angle at every sample of a uniformly sampled record.

    Attributes
    ----------
    theta : (N,) unwrapped shaft angle [rad] at sample n (theta[0] is 0 mod 2π
        only by chance; windows are cut at multiples of 2π).
    samples_per_rev : mean samples per shaft revolution [1].
    method : "vibration" | "tacho" | "nominal".
    line_cycles_per_sample : the tracked line [cycles/sample] ("vibration" only,
        else NaN).
    valid : (N,) bool, False within the demodulation's edge margins.
    note : how the track was made, in words.
    """

    theta: np.ndarray
    samples_per_rev: float
    method: str
    line_cycles_per_sample: float
    valid: np.ndarray
    note: str

    def speed(self, fs: float) -> np.ndarray:
        """Shaft speed [rad/s] at each sample for a sample rate ``fs`` [Hz]."""
        return np.gradient(self.theta) * fs

    def mean_speed(self, fs: float) -> float:
        """Mean shaft speed over the valid samples [rad/s] for sample rate ``fs`` [Hz]."""
        i = np.flatnonzero(self.valid)
        if i.size < 2:
            return float("nan")
        return float((self.theta[i[-1]] - self.theta[i[0]]) / (i[-1] - i[0]) * fs)


def _log_psd(x: np.ndarray, nperseg: int) -> Tuple[np.ndarray, np.ndarray]:
    f, p = scipy.signal.welch(x - np.mean(x), nperseg=nperseg)      # f in cycles/sample
    lp = np.log10(np.maximum(p, 1e-300))
    return f, lp - np.median(lp)


def find_harmonic_family(x: np.ndarray, n_harmonics: int = 5,
                         band: Tuple[float, float] = (0.002, 0.5), nperseg: int = 8192) -> float:
    """The fundamental [cycles/sample] of the strongest harmonic line family of x.

    Harmonic sum of the Welch log spectrum (median removed):
    S(f0) = Σ_{k=1}^{K} L(k f0), maximised over f0 in ``band`` with
    K f0 < 0.5 (Schroeder, "Period histogram and product spectrum",
    JASA 43 (1968) 829).  Log levels make each harmonic count by its
    prominence, not its power, so one resonance does not outvote a family.

    Parameters
    ----------
    x : (N,) record; n_harmonics : K [1];
    band : (lo, hi) search range of f0 [cycles/sample]; nperseg : Welch segment.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 64:
        raise SpeedEstimateError(f"find_harmonic_family: need a 1-D record of >= 64 samples, got {x.shape}")
    nperseg = int(min(nperseg, 1 << int(math.log2(x.size))))
    f, lp = _log_psd(x, nperseg)
    lo, hi = band[0], min(band[1], 0.5 / n_harmonics)
    if not 0 < lo < hi:
        raise SpeedEstimateError(f"find_harmonic_family: empty search band {band} cycles/sample "
                                 f"for {n_harmonics} harmonics below 0.5")
    df = 1.0 / nperseg
    f0 = np.arange(lo, hi, df / (4 * n_harmonics))
    s = np.zeros_like(f0)
    for k in range(1, n_harmonics + 1):
        s += np.interp(k * f0, f, lp)
    return float(f0[int(np.argmax(s))])


def refine_line(x: np.ndarray, guess: float, rel_band: float = 0.02) -> float:
    """Frequency [cycles/sample] of the largest line within ± rel_band·guess of
    ``guess``: peak of the Hann-windowed FFT of the whole record, refined by a
    parabola through the log magnitudes of the peak bin and its neighbours
    (Smith & Serra 1987; error < 0.05 bin for a Hann window)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n)))
    f = np.fft.rfftfreq(n)
    m = np.flatnonzero((f >= guess * (1 - rel_band)) & (f <= guess * (1 + rel_band)))
    if m.size < 3:
        raise SpeedEstimateError(f"refine_line: the record ({n} samples) is too short to resolve a line "
                                 f"near {guess:.5g} cycles/sample")
    k = int(m[np.argmax(spec[m])])
    if 0 < k < spec.size - 1:
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
        den = a - 2 * b + c
        d = 0.5 * (a - c) / den if den < 0 else 0.0
        return float((k + d) / n)
    return float(f[k])


def angle_from_vibration(x: np.ndarray, mesh_order: int, line_cycles_per_sample: Optional[float] = None,
                         search: Optional[Tuple[float, float]] = None, harmonic: int = 1,
                         half_band_orders: float = 2.0, smooth_orders: float = 0.5,
                         n_harmonics: int = 5) -> AngleTrack:
    """Shaft angle at every sample from a mesh line of the vibration (module docstring).

    Parameters
    ----------
    x : (N,) vibration record, uniformly sampled [any unit].
    mesh_order : teeth of the gear on the tracked shaft whose mesh is tracked,
        z [1/rev] (the line sits at z·f_r).
    line_cycles_per_sample : the line's frequency if known [cycles/sample]
        (e.g. mesh frequency / sample rate); refined on the record.
    search : (lo, hi) [cycles/sample] for the harmonic-family search when the
        line is not given (default: the whole band).
    harmonic : which mesh harmonic h to demodulate (h·z·θ is its phase).
    half_band_orders : half width of the demodulated band [shaft orders].
    smooth_orders : low-pass cut-off of the phase [shaft orders] (< 1).
    n_harmonics : harmonics in the family search.

    Returns
    -------
    AngleTrack with method "vibration"; samples within 4 revolutions of
    either end are marked invalid (filter and band-pass edge effects).

    Raises
    ------
    SpeedEstimateError : the record is too short (< 16 revolutions) or no
        line is found.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise SpeedEstimateError("angle_from_vibration: the record must be 1-D and finite "
                                 "(NaN or missing samples: fill or cut them first)")
    if not (isinstance(mesh_order, (int, np.integer)) and mesh_order >= 1):
        raise SpeedEstimateError(f"angle_from_vibration: mesh_order = {mesh_order!r}: teeth, an integer >= 1")
    if not 0 < smooth_orders < 1:
        raise SpeedEstimateError(f"angle_from_vibration: smooth_orders = {smooth_orders}: must be in (0, 1)")
    if line_cycles_per_sample is None:
        lo, hi = search if search is not None else (0.002, 0.5)
        guess = harmonic * find_harmonic_family(x, n_harmonics, (lo, hi))
        how = f"strongest harmonic family found at {guess / harmonic:.6g} cycles/sample"
    else:
        guess = harmonic * float(line_cycles_per_sample)
        how = f"line given at {guess / harmonic:.6g} cycles/sample"
    order = harmonic * int(mesh_order)
    line = refine_line(x, guess)
    f_sh = line / order                              # shaft rate [cycles/sample]
    n = x.size
    spr = 1.0 / f_sh
    if n < 16 * spr:
        raise SpeedEstimateError(f"angle_from_vibration: {n} samples are {n / spr:.1f} shaft revolutions "
                                 f"({spr:.1f} samples/rev): need >= 16 to track the mesh line")
    X = np.fft.fft(x - x.mean())
    ff = np.fft.fftfreq(n)
    band = (ff > line - half_band_orders * f_sh) & (ff < line + half_band_orders * f_sh)
    z = np.fft.ifft(np.where(band, 2.0 * X, 0.0))
    phase = np.unwrap(np.angle(z))
    k = np.arange(n)
    trend = TWO_PI * line * k
    b, a = scipy.signal.butter(2, 2.0 * smooth_orders * f_sh)     # cut-off [cycles/sample] / Nyquist
    dev = scipy.signal.filtfilt(b, a, phase - trend, padlen=min(n - 1, int(3 * spr)))
    theta = (trend + dev) / order
    valid = np.zeros(n, dtype=bool)
    margin = int(math.ceil(4 * spr))
    valid[margin:n - margin] = True
    if np.any(np.diff(theta[valid]) <= 0):
        raise SpeedEstimateError("angle_from_vibration: the demodulated angle is not increasing: the "
                                 "tracked line is too weak or the speed varies too much")
    spr_mean = float(TWO_PI * (np.count_nonzero(valid) - 1)
                     / (theta[valid][-1] - theta[valid][0])) if valid.any() else spr
    note = (f"angle from the vibration: {how}; mesh harmonic {harmonic} of {mesh_order} teeth "
            f"at {line:.6g} cycles/sample, demodulated over ±{half_band_orders:g} shaft orders, "
            f"phase low-passed at {smooth_orders:g} orders; {spr_mean:.2f} samples/rev")
    return AngleTrack(theta, spr_mean, "vibration", line / harmonic, valid, note)


def angle_from_tacho(pulse_samples: Sequence[float], n: int, pulses_per_rev: int = 1) -> AngleTrack:
    """Shaft angle at samples 0..n-1 from tacho pulses at (fractional) sample
    positions; pulse k is at angle 2π k / pulses_per_rev [rad].  PCHIP
    (Fritsch & Carlson 1980) keeps the angle monotone between pulses;
    samples outside the first and last pulse are invalid."""
    from scipy.interpolate import PchipInterpolator
    p = np.asarray(pulse_samples, dtype=float)
    if p.size < 3 or np.any(np.diff(p) <= 0):
        raise SpeedEstimateError(f"angle_from_tacho: need >= 3 strictly increasing pulses, got {p.size}")
    th = TWO_PI * np.arange(p.size) / pulses_per_rev
    k = np.arange(n, dtype=float)
    theta = PchipInterpolator(p, th, extrapolate=True)(k)
    valid = (k >= p[0]) & (k <= p[-1])
    spr = float((p[-1] - p[0]) / ((p.size - 1) / pulses_per_rev))
    return AngleTrack(theta, spr, "tacho", float("nan"), valid,
                      f"angle from {p.size} tacho pulses ({pulses_per_rev}/rev)")


def angle_from_nominal(speed_rad_s: float, fs: float, n: int) -> AngleTrack:
    """θ_n = ω n / fs: a constant nominal speed [rad/s] at sample rate fs [Hz]."""
    if not (speed_rad_s > 0 and fs > 0):
        raise SpeedEstimateError(f"angle_from_nominal: speed {speed_rad_s} rad/s and sample rate {fs} Hz "
                                 f"must be > 0")
    theta = speed_rad_s / fs * np.arange(n)
    return AngleTrack(theta, TWO_PI * fs / speed_rad_s, "nominal", float("nan"), np.ones(n, dtype=bool),
                      f"nominal constant speed {speed_rad_s:.6g} rad/s at {fs:g} Hz")
