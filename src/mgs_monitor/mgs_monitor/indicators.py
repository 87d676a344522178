"""Vibration condition indicators (pure, no ROS).

Definitions follow Lebold, McClintic, Campbell, Byington & Maynard, "Review
of vibration analysis methods for gearbox diagnostics and prognostics",
Proc. 54th MFPT Society meeting, 2000 (below "Lebold 2000"), and Zakrajsek,
Townsend & Decker, "An analysis of gear fault detection methods as applied
to pitting fatigue failure data", NASA TM-105950, 1993 ("Zakrajsek 1993").
The sideband energy ratio follows Hanna, Hatch, Kalb, Weiss & Luo,
"Detection of wind turbine gear tooth defects using sideband energy ratio",
China Wind Power 2011 (GE / Bently Nevada), ("Hanna 2011").

Notation: x_i, i = 1..N a record; x̄ its mean; d the difference signal and
r the residual signal (signals.difference_signal / residual_signal); A(o)
the peak amplitude at order o of a whole-revolution record.  All moment
ratios are dimensionless; kurtosis is the non-excess (Pearson) kurtosis.
"""
from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple

import numpy as np

__all__ = [
    "rms", "peak", "crest_factor", "kurtosis", "normalized_moment",
    "fm0", "fm4", "m6a", "m8a", "NA4Baseline",
    "sideband_energy_ratio", "sideband_level_db", "line_energy",
    "order_energy", "energy_ratio", "envelope", "band_envelope", "fault_evidence", "FAULT_PREFIXES",
]

#: Name prefixes of the fault-evidence indicators (what a damaged tooth does), as
#: against the mesh-line levels (``vib.mesh{k}_energy``, ``vib.rms``, ...), which
#: move with load and speed and never decide a gear-mesh verdict alone.
FAULT_PREFIXES = ("vib.sbfam_", "vib.env_", "vib.nb4", "vib.er", "vib.res_")


def rms(x: np.ndarray) -> float:
    """RMS = sqrt((1/N) Σ x_i²)  [unit of x] (Lebold 2000, §4.1)."""
    return float(np.sqrt(np.mean(np.square(x))))


def peak(x: np.ndarray) -> float:
    """Peak = max_i |x_i|  [unit of x] (Lebold 2000, §4.1)."""
    return float(np.max(np.abs(x)))


def crest_factor(x: np.ndarray) -> float:
    """CF = peak / RMS  [1] (Lebold 2000, §4.1); √2 for a sine."""
    return peak(x) / rms(x)


def normalized_moment(x: np.ndarray, k: int) -> float:
    """N^{k/2-1} Σ (x_i − x̄)^k / [Σ (x_i − x̄)²]^{k/2}  [1].

    k = 4: kurtosis (FM4 on d); k = 6: M6A; k = 8: M8A (Zakrajsek 1993).
    Returns NaN for a constant record (the moment ratio is undefined).
    """
    x = np.asarray(x, dtype=float)
    dev = x - x.mean()
    d2 = np.mean(dev * dev)
    if d2 <= 0.0:
        return float("nan")
    return float(np.mean(dev ** k) / d2 ** (k / 2))


def kurtosis(x: np.ndarray) -> float:
    """K = N Σ (x_i − x̄)⁴ / [Σ (x_i − x̄)²]²  [1] (Lebold 2000, §4.1).

    1.5 for a sine, 3 for Gaussian noise.
    """
    return normalized_moment(x, 4)


def fm0(tsa_x: np.ndarray, z: int, harmonics: int) -> float:
    """FM0 = PP_x / Σ_{n=1}^{H} P_n  [1] (Zakrajsek 1993; Lebold 2000, §4.2).

    PP_x = max(TSA) − min(TSA), P_n the peak amplitude of mesh harmonic n·z
    in the one-revolution TSA.  A pure mesh tone A sin(zθ) gives 2A/A = 2.
    """
    spec = np.fft.rfft(tsa_x)
    n = tsa_x.size
    amp = sum(2.0 * abs(spec[k * z]) / n for k in range(1, harmonics + 1) if k * z < spec.size)
    if amp <= 0.0:
        return float("nan")
    return float((np.max(tsa_x) - np.min(tsa_x)) / amp)


def fm4(d: np.ndarray) -> float:
    """FM4 = N Σ (d_i − d̄)⁴ / [Σ (d_i − d̄)²]²  [1] (Zakrajsek 1993), d the difference signal."""
    return normalized_moment(d, 4)


def m6a(d: np.ndarray) -> float:
    """M6A = N² Σ (d_i − d̄)⁶ / [Σ (d_i − d̄)²]³  [1] (Zakrajsek 1993; 15 for Gaussian d)."""
    return normalized_moment(d, 6)


def m8a(d: np.ndarray) -> float:
    """M8A = N³ Σ (d_i − d̄)⁸ / [Σ (d_i − d̄)²]⁴  [1] (Zakrajsek 1993; 105 for Gaussian d)."""
    return normalized_moment(d, 8)


class NA4Baseline:
    """Running denominator of NA4 (Zakrajsek 1993; Lebold 2000, §4.2).

    NA4(M) = N Σ_i (r_Mi − r̄_M)⁴ / { (1/M) Σ_{m=1}^{M} Σ_i (r_mi − r̄_m)² }²
           = m4(r_M) / [ (1/M) Σ_m var(r_m) ]²,

    r_m the residual signal of the m-th (valid) record, M the current record.
    The running mean of the variances is the "baseline": a growing fault
    raises the current fourth moment faster than the average variance, so
    NA4 grows where the kurtosis of one record saturates.  For a stationary
    residual NA4 → kurtosis.  Only records passed to :meth:`update` count
    (the monitor never passes a record containing bad data).
    """

    def __init__(self) -> None:
        self._sum_var = 0.0
        self._m = 0

    @property
    def count(self) -> int:
        """Number of records averaged into the baseline."""
        return self._m

    def update(self, r: np.ndarray) -> float:
        """Add record r (residual) to the baseline and return its NA4 [1]."""
        dev = np.asarray(r, dtype=float) - np.mean(r)
        var = float(np.mean(dev * dev))
        self._sum_var += var
        self._m += 1
        mean_var = self._sum_var / self._m
        if mean_var <= 0.0:
            return float("nan")
        return float(np.mean(dev ** 4) / mean_var ** 2)


def _amp(spec: np.ndarray, n: int, bin_: int) -> float:
    if bin_ <= 0 or bin_ >= spec.size:
        return float("nan")
    return 2.0 * abs(spec[bin_]) / n


def sideband_energy_ratio(spec: np.ndarray, n: int, n_revs: int, centre_order: int,
                          sidebands: int) -> float:
    """SER = Σ_{j=1}^{S} [A(o_c − j) + A(o_c + j)] / A(o_c)  [1] (Hanna 2011).

    ``spec`` is the rfft of an n-sample record of n_revs whole revolutions,
    so order o sits on bin o·n_revs; o_c a mesh harmonic order, S sidebands
    per side at the shaft order spacing (Hanna 2011 use S = 6).  For
    amplitude modulation A(1 + m cos θ) sin(o_c θ): SER = m.
    """
    c = centre_order * n_revs
    a_c = _amp(spec, n, c)
    s = sum(_amp(spec, n, c - j * n_revs) + _amp(spec, n, c + j * n_revs)
            for j in range(1, sidebands + 1))
    return float(s / a_c) if a_c > 0 else float("nan")


def sideband_level_db(spec: np.ndarray, n: int, n_revs: int, centre_order: int,
                      sidebands: int) -> float:
    """L_sb = 10 log10( Σ_{j=1}^{S} [A(o_c−j)² + A(o_c+j)²] / A(o_c)² )  [dB].

    Power of the shaft-rate sidebands relative to the mesh line (Randall
    2011, §5.4).  For amplitude modulation with index m: 10 log10(m²/2).
    """
    c = centre_order * n_revs
    a_c = _amp(spec, n, c)
    s = sum(_amp(spec, n, c - j * n_revs) ** 2 + _amp(spec, n, c + j * n_revs) ** 2
            for j in range(1, sidebands + 1))
    if not a_c > 0:
        return float("nan")
    return 10.0 * math.log10(max(s / a_c ** 2, 1e-30))


def line_energy(spec: np.ndarray, n: int, n_revs: int, order: int) -> float:
    """E(o) = A(o)²/2  [unit²]: the mean square of the line at order o (Parseval)."""
    a = _amp(spec, n, order * n_revs)
    return 0.5 * a * a


def order_energy(spec: np.ndarray, n: int, n_revs: int, order: float) -> float:
    """Mean square [unit²] of the line at order ``order`` (may be non-integer)
    of an n-sample record of n_revs whole revolutions (rfft ``spec``).

    On the bin grid (order·n_revs an integer within 1e-6) this is A²/2 of
    that bin (Parseval); off the grid (a shaft whose order is not a multiple
    of 1/n_revs, e.g. the gear at z_p/z_g pinion orders) the line leaks into
    the two neighbouring bins of the rectangular window and their energies
    are summed (≥ 81 % of the line's energy is in those two bins; Harris,
    Proc. IEEE 66 (1978) 51, the rectangular window's scalloping).  NaN
    outside the spectrum.
    """
    b = order * n_revs
    lo = int(math.floor(b + 1e-6))
    bins = (lo,) if abs(b - round(b)) < 1e-6 else (lo, lo + 1)
    e = 0.0
    for k in bins:
        if k <= 0 or k >= spec.size:
            return float("nan")
        a = 2.0 * abs(spec[k]) / n
        e += 0.5 * a * a
    return e


def energy_ratio(tsa_x: np.ndarray, mesh_orders: Sequence[int], harmonics: int,
                 shaft_orders: int = 2, sideband_orders: int = 1) -> float:
    """ER = RMS(d) / RMS(y_regular)  [1] (Swansson 1980; Lebold 2000, §4.2).

    y_regular: the TSA's shaft orders 1..shaft_orders, the mesh harmonics
    h·z (every mesh order z in ``mesh_orders``, h = 1..harmonics) and their
    first ``sideband_orders`` sidebands; d = TSA − mean − y_regular.  Heavy
    wear or several damaged teeth move energy from the regular meshing into
    d.  NaN when y_regular vanishes.
    """
    spec = np.fft.rfft(tsa_x)
    keep = np.zeros(spec.size, dtype=bool)
    keep[1:shaft_orders + 1] = True
    for z in mesh_orders:
        for h in range(1, harmonics + 1):
            for j in range(-sideband_orders, sideband_orders + 1):
                o = int(round(h * z)) + j
                if 0 < o < spec.size:
                    keep[o] = True
    reg = np.where(keep, spec, 0.0)
    d = spec.copy()
    d[keep] = 0.0
    d[0] = 0.0
    r_reg = rms(np.fft.irfft(reg, n=tsa_x.size))
    return float(rms(np.fft.irfft(d, n=tsa_x.size)) / r_reg) if r_reg > 0 else float("nan")


def envelope(spec: np.ndarray, n: int, lo_bin: int, hi_bin: int) -> np.ndarray:
    """|analytic signal| of the band [lo_bin, hi_bin) of an rfft ``spec`` of n
    samples (Hilbert transform by FFT: the band's positive frequencies doubled;
    Randall 2011, §3.3.2) [unit of the record], shape (n,)."""
    full = np.zeros(n, dtype=complex)
    lo, hi = max(lo_bin, 1), min(hi_bin, spec.size)
    full[lo:hi] = 2.0 * spec[lo:hi]
    return np.abs(np.fft.ifft(full))


def band_envelope(spec: np.ndarray, lo_bin: int, hi_bin: int) -> np.ndarray:
    """|analytic signal| of the band [lo_bin, hi_bin) of an rfft ``spec``, shifted to
    base band and sampled at m points over the same record (m the power of two
    >= 2 × the band's bins, >= 8): the magnitude of an analytic signal does not
    change when the band is shifted in frequency, so this is the envelope of
    :func:`envelope` at a lower rate, up to the scale n/m (ratios of its energies
    are unchanged), for a fraction of the cost.  Shape (m,)."""
    lo, hi = max(lo_bin, 1), min(hi_bin, spec.size)
    band = spec[lo:hi]
    m = 1 << max(3, int(math.ceil(math.log2(max(2 * band.size, 1)))))
    full = np.zeros(m, dtype=complex)
    full[:band.size] = 2.0 * band
    return np.abs(np.fft.ifft(full))


def fault_evidence(x_ang: np.ndarray, n_revs: int, meshes: Sequence[Tuple[str, float]],
                   shafts: Sequence[Tuple[str, float]], sidebands: int, harmonics: int,
                   shaft_orders: int = 2, spec: np.ndarray = None) -> Dict[str, Tuple[float, str]]:
    """What a damaged tooth does, per mesh and per suspect shaft (pure).

    ``x_ang`` is an angle-domain record of the reference shaft over n_revs
    whole revolutions; ``meshes`` (name, order) are the mesh frequencies in
    reference-shaft orders (teeth × the driving shaft's order), ``shafts``
    (name, order) the shaft rates in reference-shaft orders.  A tooth fault
    on a gear of shaft s modulates every mesh that gear takes part in once
    per revolution of s: sidebands at h·z ± k·o_s and an envelope with lines
    at k·o_s (McFadden 1986; Randall 2011, §5.4).

    Returns name -> (value, unit):

    ``vib.sbfam_{mesh}_h{h}_{shaft}``  sideband family Σ_{k=1}^{S} E(h z ± k o_s)
        over the record's mean square [dB]: unit-free, so it holds for a
        channel of unknown unit; it does not divide by the mesh line (which a
        broken tooth can raise or lower).
    ``vib.env_{mesh}_h{h}_{shaft}``  envelope of the band h z ± z/2 (Hilbert):
        Σ_{k=1}^{S} E_env(k o_s) over the envelope's mean square [dB].
    ``vib.nb4_{mesh}_h{h}``  kurtosis of that envelope computed on the TSA (at base band)
        (NB4 of Zakrajsek 1993 with the record's own variance, M = 1) [1].
    ``vib.er``  energy ratio of the TSA (:func:`energy_ratio`) [1].
    ``vib.res_rms``  RMS(residual)/RMS(TSA) [1], ``vib.res_kurt`` kurtosis of the
        residual [1] (residual: TSA minus shaft orders 1..shaft_orders and the
        mesh harmonics; Zakrajsek 1993).
    """
    x = np.asarray(x_ang, dtype=float)
    n = x.size
    R = int(n_revs)
    if spec is None:                  # the caller's rfft of x_ang, when it has one
        spec = np.fft.rfft(x)
    ms = float(np.mean((x - x.mean()) ** 2))
    out: Dict[str, Tuple[float, str]] = {}
    if not ms > 0:
        return out
    n_rev = n // R
    avg = x.reshape(R, n_rev).mean(axis=0)
    tspec = np.fft.rfft(avg)
    db = "dB"
    for mname, z in meshes:
        for h in range(1, harmonics + 1):
            c = h * z
            if (c + sidebands * max((o for _, o in shafts), default=1.0)) * R >= spec.size - 1:
                continue
            half = 0.5 * z
            env = band_envelope(spec, int(round((c - half) * R)), int(round((c + half) * R)))
            m = env.size
            espec = np.fft.rfft(env)
            ems = float(np.mean((env - env.mean()) ** 2))
            for sname, o in shafts:
                e = sum(order_energy(spec, n, R, c - k * o) + order_energy(spec, n, R, c + k * o)
                        for k in range(1, sidebands + 1) if c - k * o > 0)
                out[f"vib.sbfam_{mname}_h{h}_{sname}"] = (10.0 * math.log10(max(e / ms, 1e-30)), db)
                if ems > 0:
                    ee = sum(order_energy(espec, m, R, k * o) for k in range(1, sidebands + 1))
                    out[f"vib.env_{mname}_h{h}_{sname}"] = (10.0 * math.log10(max(ee / ems, 1e-30)), db)
            tenv = band_envelope(tspec, int(round(c - half)), int(round(c + half)))
            out[f"vib.nb4_{mname}_h{h}"] = (kurtosis(tenv), "1")
    mesh_int = [int(round(z)) for _, z in meshes if abs(z - round(z)) < 1e-9]
    out["vib.er"] = (energy_ratio(avg, mesh_int, harmonics, shaft_orders), "1")
    keep = [0] + list(range(1, shaft_orders + 1)) + [h * z for z in mesh_int for h in range(1, harmonics + 1)]
    r = tspec.copy()
    for k in keep:
        if k < r.size:
            r[k] = 0.0
    res = np.fft.irfft(r, n=n_rev)
    t_rms = rms(avg - avg.mean())
    out["vib.res_rms"] = (rms(res) / t_rms if t_rms > 0 else float("nan"), "1")
    out["vib.res_kurt"] = (kurtosis(res), "1")
    return out
