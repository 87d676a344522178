"""Shaft angle without an encoder (mgs_monitor.speed): synthetic gear signals with a known angle."""
import math

import numpy as np
import pytest

from mgs_monitor.speed import (SpeedEstimateError, angle_from_nominal, angle_from_tacho, angle_from_vibration,
                               find_harmonic_family)

TWO_PI = 2 * math.pi


def _gear_signal(n, spr, z, seed, wobble=0.01, fault=0.0):
    """Mesh harmonics of z teeth on a shaft at ~spr samples/rev whose speed wobbles by
    ±wobble (slowly, 0.05 orders), plus noise; a fault modulates the mesh once per rev."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    w0 = TWO_PI / spr
    theta = w0 * k + wobble * w0 * spr / (TWO_PI * 0.05) * np.sin(TWO_PI * 0.05 * w0 * k / TWO_PI)
    mod = 1 + fault * np.cos(theta)
    x = mod * (np.sin(z * theta) + 0.6 * np.sin(2 * z * theta + 0.3) + 0.3 * np.sin(3 * z * theta + 1.0))
    return x + 0.3 * rng.standard_normal(n), theta


@pytest.mark.parametrize("spr, z", [(430.2, 32), (1000.0, 55), (257.3, 19)])
def test_the_angle_follows_a_wobbling_shaft_from_the_mesh_phase(spr, z):
    x, theta = _gear_signal(120_000, spr, z, seed=1)
    tr = angle_from_vibration(x, z)
    v = tr.valid
    err = (tr.theta - theta)[v]
    err -= err.mean()                          # the angle's origin is arbitrary
    assert np.max(np.abs(err)) < 0.025         # rad (< 0.4 % of a revolution)
    assert abs(tr.samples_per_rev / spr - 1) < 1e-3


def test_the_angle_does_not_depend_on_a_sample_rate():
    x, _ = _gear_signal(60_000, 430.2, 32, seed=2)
    tr = angle_from_vibration(x, 32)
    # the same samples said to be at 5 kHz or at 12.9 kHz: the same angle per sample,
    # the speed scales with the rate
    assert tr.mean_speed(12_900.0) / tr.mean_speed(5_000.0) == pytest.approx(12_900 / 5_000, rel=1e-12)
    assert tr.mean_speed(5_000.0) == pytest.approx(TWO_PI * 5_000 / 430.2, rel=2e-3)


def test_a_once_per_rev_fault_modulation_is_not_tracked_out():
    x, theta = _gear_signal(120_000, 430.2, 32, seed=3, wobble=0.0, fault=0.5)
    tr = angle_from_vibration(x, 32)
    # the angle stays the shaft's: the modulation at order 1 remains in the signal
    err = (tr.theta - theta)[tr.valid]
    assert np.max(np.abs(err - err.mean())) < 0.01


def test_the_strongest_harmonic_family_is_the_mesh_not_its_half_or_double():
    x, _ = _gear_signal(80_000, 430.2, 32, seed=4)
    f0 = find_harmonic_family(x)
    # coarse (a Welch bin of 1/8192 cycles/sample, the wobble spreads the line by ±1 %):
    # within the ±2 % that refine_line searches, and neither the half nor the double
    assert f0 == pytest.approx(32 / 430.2, rel=0.015)


def test_too_short_or_broken_records_are_refused_with_the_reason():
    x, _ = _gear_signal(3000, 430.2, 32, seed=5)
    with pytest.raises(SpeedEstimateError, match="revolutions"):
        angle_from_vibration(x, 32)
    y, _ = _gear_signal(60_000, 430.2, 32, seed=5)
    y[100] = np.nan
    with pytest.raises(SpeedEstimateError, match="NaN"):
        angle_from_vibration(y, 32)


def test_tacho_and_nominal_tracks():
    spr = 400.0
    pulses = spr * np.arange(20) + 3.25
    tr = angle_from_tacho(pulses, 8000, pulses_per_rev=1)
    assert tr.samples_per_rev == pytest.approx(spr)
    assert tr.theta[int(pulses[5])] == pytest.approx(TWO_PI * (5 - 0.25 / spr), abs=1e-9)
    nom = angle_from_nominal(TWO_PI * 30.0, 5000.0, 1000)
    assert nom.samples_per_rev == pytest.approx(5000 / 30)
    with pytest.raises(SpeedEstimateError):
        angle_from_nominal(0.0, 5000.0, 10)
