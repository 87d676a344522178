"""Closed-form checks of the signal functions and vibration indicators."""
import math

import numpy as np
import pytest

from mgs_monitor import indicators as ind
from mgs_monitor import signals as sg

N_REV = 512            # samples per revolution of the angle-domain test records
Z = 55                 # pinion teeth (Table 1)


def angle_grid(n_revs):
    """Angles [rad] of n_revs whole revolutions at N_REV samples per rev."""
    return 2 * np.pi * np.arange(n_revs * N_REV) / N_REV


def test_rms_peak_crest_of_sine():
    # A sin over whole periods, sampled off the peaks by at most 1/2048 cycle:
    # RMS = A/√2 exactly (discrete orthogonality), peak within 1 - cos(π/1024) ~ 5e-6.
    a = 2.5
    x = a * np.sin(2 * np.pi * 7 * np.arange(4096) / 4096 + 0.1)
    assert ind.rms(x) == pytest.approx(a / math.sqrt(2), rel=1e-12)
    assert ind.peak(x) == pytest.approx(a, rel=1e-5)
    assert ind.crest_factor(x) == pytest.approx(math.sqrt(2), rel=1e-5)


def test_kurtosis_sine_and_gaussian():
    # sine over whole periods: m4/m2² = (3/8)/(1/4) = 1.5 exactly (discrete sums of cos^k)
    x = np.sin(2 * np.pi * 5 * np.arange(1000) / 1000 + 0.3)
    assert ind.kurtosis(x) == pytest.approx(1.5, rel=1e-12)
    # Gaussian: 3; the standard error of the sample kurtosis is sqrt(24/N) = 0.011 for
    # N = 2e5, so ±0.1 is a 9σ band (seeded, deterministic anyway)
    g = np.random.default_rng(7).standard_normal(200_000)
    assert ind.kurtosis(g) == pytest.approx(3.0, abs=0.1)
    assert ind.m6a(g) == pytest.approx(15.0, rel=0.05)     # E z^6 = 15, SE ≈ 1 %
    assert math.isnan(ind.kurtosis(np.ones(10)))           # undefined, never a number


def test_fm0_of_pure_mesh_tone():
    # TSA = A sin(zθ): PP = 2A (gcd(55, 512) = 1 puts a sample within 1/1024 cycle of
    # each peak: error ≤ 1 - cos(2π/1024) = 2e-5), mesh amplitude A -> FM0 = 2
    th = angle_grid(1)
    x = 0.7 * np.sin(Z * th + 0.2)
    assert ind.fm0(x, Z, harmonics=3) == pytest.approx(2.0, rel=1e-4)


def test_am_sidebands_ser_and_level():
    # A(1 + m cos θ) sin(zθ): sidebands at z ± 1 of amplitude m·A/2 each.
    # The record is whole revolutions, so every line is on a bin: exact to round-off.
    m, a, revs = 0.3, 1.2, 4
    th = angle_grid(revs)
    x = a * (1 + m * np.cos(th)) * np.sin(Z * th)
    spec = np.fft.rfft(x)
    amps = sg.order_amplitudes(x, revs, [Z - 1, Z, Z + 1])
    assert amps == pytest.approx([m * a / 2, a, m * a / 2], rel=1e-10)
    assert ind.sideband_energy_ratio(spec, x.size, revs, Z, 3) == pytest.approx(m, rel=1e-10)
    assert ind.sideband_level_db(spec, x.size, revs, Z, 3) == pytest.approx(
        10 * math.log10(m * m / 2), abs=1e-9)
    assert ind.line_energy(spec, x.size, revs, Z) == pytest.approx(a * a / 2, rel=1e-10)


def test_tsa_reduces_noise_by_sqrt_revs():
    # periodic signal + white noise σ over M = 64 revolutions: TSA error std = σ/√M = σ/8.
    # The std of 512 error samples is itself uncertain by 1/sqrt(2·512) = 3 %; ±10 % is 3σ.
    rng = np.random.default_rng(3)
    revs, sigma = 64, 0.5
    th = angle_grid(revs)
    clean = np.sin(Z * th) + 0.3 * np.sin(3 * th)
    avg = sg.tsa(clean + sigma * rng.standard_normal(th.size), revs)
    err = avg - clean[:N_REV]
    assert np.std(err) == pytest.approx(sigma / 8, rel=0.10)


def test_residual_and_difference_remove_regular_components():
    th = angle_grid(1)
    regular = 1.0 + 0.4 * np.sin(th) + 0.2 * np.cos(2 * th) + np.sin(Z * th) + 0.5 * np.sin(2 * Z * th)
    sb = 0.1 * np.sin((Z + 1) * th)
    other = 0.05 * np.sin(17 * th)
    r = sg.residual_signal(regular + sb + other, Z, harmonics=3, shaft_orders=2)
    assert np.max(np.abs(r - (sb + other))) < 1e-12      # sidebands stay in the residual
    d = sg.difference_signal(regular + sb + other, Z, harmonics=3, shaft_orders=2, sideband_orders=1)
    assert np.max(np.abs(d - other)) < 1e-12             # ... and leave the difference signal


def test_na4_equals_kurtosis_for_stationary_residual_and_grows_with_damage():
    rng = np.random.default_rng(11)
    base = ind.NA4Baseline()
    vals = [base.update(rng.standard_normal(4096)) for _ in range(20)]
    # stationary: the running variance equals each record's variance to ~2 %/√20 -> NA4 = K ± 3 %
    r = rng.standard_normal(4096)
    k = ind.kurtosis(r)
    assert base.update(r) == pytest.approx(k, rel=0.03)
    assert vals[0] == pytest.approx(ind.kurtosis(np.random.default_rng(11).standard_normal(4096)), rel=1e-12)
    # a record with twice the variance of the baseline: NA4 ≈ 4·K/(1 + 3/22)² ≈ 3.1·K
    grown = base.update(2.0 * rng.standard_normal(4096))
    assert grown > 2.5 * 3.0


def test_hann_spectrum_and_welch_parseval():
    fs, n = 1000.0, 1000
    t = np.arange(n) / fs
    f, a = sg.amplitude_spectrum(0.8 * np.sin(2 * np.pi * 50 * t) + 0.1, fs)
    assert a[50] == pytest.approx(0.8, rel=1e-9)         # on-bin tone, coherent gain corrected
    assert a[0] == pytest.approx(0.1, rel=1e-9)
    g = np.random.default_rng(2).standard_normal(100_000)
    f, p = sg.welch_psd(g, fs, nperseg=1024)
    # white noise: the PSD integrates to the variance 1 (±2 %: ~200 averaged segments)
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(1.0, rel=0.02)


def test_fit_lines_resolves_non_integer_orders():
    # lines at orders 3, 3 ± 1 and 3 ± 55/75 over 4 revolutions: exact for a signal made of them
    th = np.sort(np.random.default_rng(5).uniform(0, 8 * np.pi, 3000))
    rho = 55 / 75
    orders = [0, 3, 2, 4, 3 - rho, 3 + rho]
    true = [0.2, 5.0, 0.01, 0.02, 0.003, 0.004]
    y = sum(a * np.cos(o * th + 0.1 * i) for i, (o, a) in enumerate(zip(orders, true)))
    amps, cond = sg.fit_lines(th, y, orders)
    assert cond < 1e4
    assert amps == pytest.approx(true, rel=1e-8)


def test_resample_to_angle_of_a_chirp():
    # speed ramps 20 -> 30 rev/s over 4 revolutions; x = sin(20 θ) sampled at 20 kHz.
    # After resampling on the angle the tone is exactly order 20 (spline error < 1e-4).
    fs = 20000.0
    t = np.arange(int(0.2 * fs)) / fs
    th = 2 * np.pi * (20 * t + 25 * t * t)
    x = np.sin(20 * th)
    xa = sg.resample_to_angle(th, x, 0.0, 4, 512)
    assert sg.order_amplitudes(xa, 4, [20])[0] == pytest.approx(1.0, abs=1e-4)
    with pytest.raises(ValueError, match="n_revs"):
        sg.resample_to_angle(th, x, 0.0, 0, 512)
    with pytest.raises(ValueError, match="cover"):
        sg.resample_to_angle(th, x, 0.0, 40, 512)


def test_hermite_crossing_exact_for_cubic():
    # θ(t) = t³ on [1, 2] is reproduced exactly by the Hermite cubic; crossing of 3.375 at 1.5
    tc = sg.hermite_crossing(1.0, 2.0, 1.0, 8.0, 3.0, 12.0, 3.375)
    assert tc == pytest.approx(1.5, abs=1e-12)


def test_fault_evidence_of_a_once_per_revolution_amplitude_modulation():
    """A(1 + m cos θ) sin(z θ): sidebands z ± 1 of A m/2 each, an envelope A(1 + m cos θ)."""
    import math as _m

    import numpy as _np

    from mgs_monitor.indicators import fault_evidence, order_energy
    R, n_rev, z, A, m = 4, 512, 20, 2.0, 0.4
    th = 2 * _np.pi * _np.arange(R * n_rev) / n_rev
    x = A * (1 + m * _np.cos(th)) * _np.sin(z * th)
    ev = fault_evidence(x, R, [("s1", float(z))], [("in", 1.0), ("out", 0.5)], sidebands=3, harmonics=1)
    ratio = (m * m / 2) / (1 + m * m / 2)            # sideband energy over the record's mean square
    assert ev["vib.sbfam_s1_h1_in"][0] == _approx(10 * _m.log10(ratio), abs=1e-9)
    assert ev["vib.sbfam_s1_h1_in"][1] == "dB"
    assert ev["vib.env_s1_h1_in"][0] == _approx(0.0, abs=1e-6)     # all envelope energy at order 1
    # a shaft at half the rate: its family k = 1..3 holds order 1 (k = 2), the same energy
    assert ev["vib.env_s1_h1_out"][0] == _approx(0.0, abs=1e-6)
    assert ev["vib.nb4_s1_h1"][0] == _approx(1.5, rel=1e-6)          # kurtosis of a cosine envelope
    assert ev["vib.er"][0] < 1e-9                                     # all of it is regular meshing
    spec = _np.fft.rfft(_np.cos(0.75 * th[: 4 * n_rev]))              # order 0.75 on a 4-rev grid: bin 3
    assert order_energy(spec, 4 * n_rev, 4, 0.75) == _approx(0.5, rel=1e-9)


def _approx(v, **kw):
    import pytest as _pytest
    return _pytest.approx(v, **kw)
