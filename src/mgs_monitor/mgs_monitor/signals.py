"""Spectra, angle resampling, time-synchronous averaging and line fitting.

Pure signal code (no ROS).  Conventions: time signals are 1-D float arrays
sampled at ``fs`` [Hz]; angle-domain signals are sampled at ``n_per_rev``
points per shaft revolution over a whole number of revolutions; an *order* is
a frequency in cycles per shaft revolution [1/rev].

References
----------
* Randall, R. B., *Vibration-based Condition Monitoring*, Wiley 2011,
  §3.6 (order tracking by resampling), §5.3 (time-synchronous averaging).
* Lebold, McClintic, Campbell, Byington, Maynard, "Review of vibration
  analysis methods for gearbox diagnostics and prognostics", Proc. 54th MFPT,
  2000, §3 (regular, residual and difference signals).
* McFadden, P. D., "A revised model for the extraction of periodic waveforms
  by time domain averaging", MSSP 1 (1987) 83-95 (noise reduction 1/√N).
"""
from __future__ import annotations

from typing import Iterable, Sequence, Tuple

import numpy as np

# scipy.signal is imported where it is used (amplitude_spectrum, welch_psd): it costs
# ~1.1 s (idle) to ~6 s (loaded 2-core machine) to import, and the twin's monitor, which
# imports this module in its worker process at every run, needs neither (its spectra are
# FFTs of the angle-resampled record; amplitude_spectrum only for a report's figure).

__all__ = [
    "amplitude_spectrum",
    "welch_psd",
    "hermite_eval",
    "hermite_crossing",
    "resample_to_angle",
    "order_amplitudes",
    "tsa",
    "remove_orders",
    "residual_signal",
    "difference_signal",
    "fit_lines",
]


def amplitude_spectrum(x: np.ndarray, fs: float, window: str = "hann") -> Tuple[np.ndarray, np.ndarray]:
    """One-sided peak-amplitude spectrum of a windowed FFT.

    A(f_k) = 2 |Σ_n w_n x_n e^{-i2πkn/N}| / Σ_n w_n  (coherent-gain corrected,
    so a tone A·sin(2πf t) on a bin reads A; the DC bin is not doubled).

    Parameters
    ----------
    x : (N,) signal [any unit u]; fs : sample rate [Hz];
    window : scipy.signal.get_window name ("hann", "boxcar", ...).

    Returns
    -------
    f : (N//2+1,) frequencies [Hz]; a : (N//2+1,) amplitudes [u].
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ValueError(f"amplitude_spectrum: x must be 1-D with >= 2 samples, got shape {x.shape}")
    import scipy.signal
    w = scipy.signal.get_window(window, x.size, fftbins=True)
    spec = np.fft.rfft(w * x)
    a = 2.0 * np.abs(spec) / w.sum()
    a[0] *= 0.5
    if x.size % 2 == 0:
        a[-1] *= 0.5
    return np.fft.rfftfreq(x.size, 1.0 / fs), a


def welch_psd(x: np.ndarray, fs: float, nperseg: int = 4096,
              window: str = "hann") -> Tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density [u²/Hz] (scipy.signal.welch, 50 % overlap).

    Welch, P., IEEE Trans. Audio Electroacoust. 15 (1967) 70-73.  The PSD
    integrates to the mean square: Σ P_k Δf ≈ mean(x²) (minus the DC detrend).
    """
    x = np.asarray(x, dtype=float)
    nperseg = int(min(nperseg, x.size))
    import scipy.signal
    return scipy.signal.welch(x, fs=fs, window=window, nperseg=nperseg)


def hermite_eval(tq: np.ndarray, t: np.ndarray, y: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of y(t) with slopes dy at the knots.

    On [t_i, t_{i+1}], h = t_{i+1} - t_i, s = (t - t_i)/h:
    y = h00 y_i + h10 h dy_i + h01 y_{i+1} + h11 h dy_{i+1} with
    h00 = 2s³-3s²+1, h10 = s³-2s²+s, h01 = -2s³+3s², h11 = s³-s²
    (e.g. de Boor, *A Practical Guide to Splines*, 1978, ch. IV).  Used for
    shaft angle [rad] from angle and speed [rad/s] samples; t in seconds.
    ``tq`` outside [t_0, t_-1] is extrapolated from the end interval.
    """
    i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2)
    h = t[i + 1] - t[i]
    s = (tq - t[i]) / h
    s2 = s * s
    s3 = s2 * s
    return ((2 * s3 - 3 * s2 + 1) * y[i] + (s3 - 2 * s2 + s) * h * dy[i]
            + (-2 * s3 + 3 * s2) * y[i + 1] + (s3 - s2) * h * dy[i + 1])


def hermite_crossing(t0: float, t1: float, y0: float, y1: float, dy0: float, dy1: float,
                     target: float) -> float:
    """Time in [t0, t1] [s] where the Hermite interpolant crosses ``target``.

    Requires y0 < target <= y1.  Newton iteration from the linear guess,
    safeguarded by bisection (kept inside a bracket), converged to
    |Δs| < 1e-13 (s = (t - t0)/(t1 - t0)); robust when the cubic is not
    monotone.
    """
    h = t1 - t0
    lo, hi = 0.0, 1.0
    s = (target - y0) / (y1 - y0)
    for _ in range(100):
        s2 = s * s
        s3 = s2 * s
        f = ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * dy0
             + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * dy1) - target
        if f < 0:
            lo = s
        else:
            hi = s
        df = ((6 * s2 - 6 * s) * y0 + (3 * s2 - 4 * s + 1) * h * dy0
              + (-6 * s2 + 6 * s) * y1 + (3 * s2 - 2 * s) * h * dy1)
        s_new = s - f / df if df > 0 else 0.5 * (lo + hi)
        if not lo <= s_new <= hi:
            s_new = 0.5 * (lo + hi)
        if abs(s_new - s) < 1e-13 or hi - lo < 1e-13:
            s = s_new
            break
        s = s_new
    return t0 + s * h


def resample_to_angle(theta: np.ndarray, x: np.ndarray, theta0: float, n_revs: int,
                      n_per_rev: int) -> np.ndarray:
    """Resample x(θ) onto the uniform angle grid θ0 + 2π k/n_per_rev.

    Computed order tracking (Randall 2011, §3.6): the samples x_n at the
    (strictly increasing) shaft angles θ_n [rad] are interpolated by a
    not-a-knot cubic spline at k = 0 .. n_revs·n_per_rev - 1.  The caller
    supplies samples covering [θ0, θ0 + 2π n_revs] with a margin; choose
    n_per_rev >= samples per revolution so nothing aliases.

    Returns (n_revs·n_per_rev,) in the unit of x.
    """
    from scipy.interpolate import CubicSpline

    if n_revs < 1:
        raise ValueError(f"resample_to_angle: n_revs = {n_revs}, need >= 1 whole revolution")
    phi = theta0 + (2.0 * np.pi / n_per_rev) * np.arange(n_revs * n_per_rev)
    if theta[0] > phi[0] or theta[-1] < phi[-1]:
        raise ValueError(f"resample_to_angle: samples cover [{theta[0]:.6g}, {theta[-1]:.6g}] rad, "
                         f"need [{phi[0]:.6g}, {phi[-1]:.6g}] rad")
    return CubicSpline(theta, x)(phi)


def order_amplitudes(x_ang: np.ndarray, n_revs: int, orders: Iterable[float]) -> np.ndarray:
    """Peak amplitudes of an angle-domain signal at the given orders [1/rev].

    x_ang spans exactly n_revs revolutions, so order o sits on DFT bin
    o·n_revs and a rectangular window is leakage-free for any order that is
    a multiple of 1/n_revs:  A(o) = 2|X[o·n_revs]|/N (A(0) = |X[0]|/N, the
    mean).  Orders off the bin grid raise ValueError.
    """
    n = x_ang.size
    spec = np.fft.rfft(x_ang)
    out = []
    for o in orders:
        k = o * n_revs
        kr = int(round(k))
        if abs(k - kr) > 1e-9 or kr < 0 or kr >= spec.size:
            raise ValueError(f"order_amplitudes: order {o} is not on the bin grid of a "
                             f"{n_revs}-revolution record (bins 0..{spec.size - 1})")
        out.append((1.0 if kr == 0 else 2.0) * abs(spec[kr]) / n)
    return np.array(out)


def tsa(x_ang: np.ndarray, n_revs: int) -> np.ndarray:
    """Time-synchronous average over n_revs revolutions of an angle signal.

    TSA(k) = (1/M) Σ_{m=0}^{M-1} x(k + m·N), M = n_revs, N = samples per rev
    (McFadden 1987; Lebold 2000, §3.1).  Non-synchronous noise of variance σ²
    is reduced to σ²/M (amplitude by √M).  Returns (N,).
    """
    if n_revs < 1 or x_ang.size % n_revs:
        raise ValueError(f"tsa: {x_ang.size} samples are not a whole number of {n_revs} revolutions")
    return x_ang.reshape(n_revs, -1).mean(axis=0)


def remove_orders(x_rev: np.ndarray, orders: Iterable[int]) -> np.ndarray:
    """Zero the given integer orders (DFT bins) of a one-revolution signal."""
    spec = np.fft.rfft(x_rev)
    for o in orders:
        if 0 <= o < spec.size:
            spec[o] = 0.0
    return np.fft.irfft(spec, n=x_rev.size)


def _regular_orders(z: int, harmonics: int, n_shaft: int, n_half: int) -> list:
    orders = [0] + list(range(1, n_shaft + 1))
    orders += [k * z for k in range(1, harmonics + 1) if k * z < n_half]
    return orders


def residual_signal(tsa_x: np.ndarray, z: int, harmonics: int, shaft_orders: int = 2) -> np.ndarray:
    """Residual signal r = TSA minus its regular components.

    Lebold 2000, §3.1 (after Zakrajsek 1993): the TSA with the mean, the
    shaft orders 1..shaft_orders and the mesh harmonics k·z (k = 1..harmonics)
    removed.  Sidebands of the mesh harmonics are kept.
    """
    return remove_orders(tsa_x, _regular_orders(z, harmonics, shaft_orders, tsa_x.size // 2 + 1))


def difference_signal(tsa_x: np.ndarray, z: int, harmonics: int, shaft_orders: int = 2,
                      sideband_orders: int = 1) -> np.ndarray:
    """Difference signal d = TSA minus the regular meshing signal.

    Lebold 2000, §3.1: the regular signal is the shaft orders, the mesh
    harmonics k·z and their first-order sidebands k·z ± j, j = 1..sideband_orders;
    d = TSA − regular.  Used by FM4, M6A, M8A.
    """
    n_half = tsa_x.size // 2 + 1
    orders = _regular_orders(z, harmonics, shaft_orders, n_half)
    for k in range(1, harmonics + 1):
        for j in range(1, sideband_orders + 1):
            orders += [k * z - j, k * z + j]
    return remove_orders(tsa_x, orders)


def fit_lines(phase: np.ndarray, y: np.ndarray, orders: Sequence[float],
              weights: np.ndarray | None = None,
              extra_phases: Sequence[np.ndarray] = ()) -> Tuple[np.ndarray, np.ndarray]:
    """Weighted least-squares amplitudes of sinusoids at known orders.

    Model: y_n = Σ_j a_j cos(o_j φ_n) + b_j sin(o_j φ_n) (+ a_0 for order 0),
    φ_n the shaft angle [rad] of sample n; minimise Σ w_n (y_n − model)².
    For lines on the bin grid of a whole-revolution record this equals the
    DFT amplitudes; it also resolves lines at non-integer orders (e.g. the
    gear rate z_p/z_g in pinion orders) exactly when the signal contains only
    the modelled lines (Kay, *Modern Spectral Estimation*, 1988, §4.6).

    Parameters
    ----------
    phase : (N,) shaft angle [rad]; y : (N,) or (N, m) samples;
    orders : distinct orders [1/rev] (>= 0); weights : (N,) or None;
    extra_phases : phases ψ_j (N,) [rad] of further sinusoids fitted jointly (cos ψ_j,
          sin ψ_j: lines that are no order of the shaft, e.g. a frequency fixed in time
          beating with one; mcsa.aliased_mesh_lines), their amplitudes after ``orders``'.

    Returns
    -------
    amp : (len(orders) + len(extra_phases),) or (..., m) peak amplitudes [unit of y]
          (for order 0: |mean|); cond : condition number of the design.
    """
    cols = []
    for o in orders:
        if o == 0:
            cols.append(np.ones_like(phase))
        else:
            cols.append(np.cos(o * phase))
            cols.append(np.sin(o * phase))
    for psi in extra_phases:
        cols.append(np.cos(psi))
        cols.append(np.sin(psi))
    a = np.stack(cols, axis=1)
    yy = y
    if weights is not None:
        sw = np.sqrt(weights)
        a = a * sw[:, None]
        yy = y * (sw[:, None] if y.ndim == 2 else sw)
    # normal equations (the design is well conditioned for lines >= 1/(2R)
    # orders apart over R revolutions); least squares by SVD otherwise
    g = a.T @ a
    sv = np.linalg.svd(g, compute_uv=False)
    cond = float(np.sqrt(sv[0] / sv[-1])) if sv[-1] > 0 else float("inf")
    if cond < 1e4:
        coef = np.linalg.solve(g, a.T @ yy)
    else:
        coef = np.linalg.lstsq(a, yy, rcond=None)[0]
    amps = []
    i = 0
    for o in orders:
        if o == 0:
            amps.append(np.abs(coef[i]))
            i += 1
        else:
            amps.append(np.hypot(coef[i], coef[i + 1]))
            i += 2
    for _ in extra_phases:
        amps.append(np.hypot(coef[i], coef[i + 1]))
        i += 2
    return np.array(amps), cond
