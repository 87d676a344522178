"""The ideal-detector bound of mgs_twin.diagnosis.detectability against a Monte-Carlo matched filter."""
import math

import numpy as np
import pytest

from mgs_twin.diagnosis.detectability import CurrentSignature, required_deflection


def _signature(norm: float) -> CurrentSignature:
    t = np.arange(2000) * 1e-4
    d = np.vstack([np.sin(2 * np.pi * 25 * t + ph) for ph in (0.0, 2.1, 4.2)])
    d *= norm / np.sqrt(np.sum(d ** 2))
    return CurrentSignature(t, d)


@pytest.mark.parametrize("d_prime", [1.0, 3.0, 4.5])
def test_detection_probability_matches_a_monte_carlo_matched_filter(d_prime):
    # known signal Δ in white noise σ: T = <x, Δ>/(σ ||Δ||) is N(0, 1) healthy, N(d', 1) cracked
    sigma, p_fa, trials = 0.01, 1e-2, 4000
    sig = _signature(d_prime * sigma)
    assert sig.deflection(sigma) == pytest.approx(d_prime, rel=1e-12)
    rng = np.random.default_rng(7)
    u = sig.delta / sig.norm
    noise = sigma * rng.standard_normal((trials,) + sig.delta.shape)
    t_healthy = np.einsum("kij,ij->k", noise, u) / sigma
    t_cracked = np.einsum("kij,ij->k", noise + sig.delta, u) / sigma
    threshold = np.quantile(t_healthy, 1.0 - p_fa)
    p_d = float(np.mean(t_cracked > threshold))
    # binomial standard error at 4000 trials <= 0.008; the threshold's own scatter adds ~0.01
    assert p_d == pytest.approx(sig.detection_probability(sigma, p_fa), abs=0.04)


def test_required_deflection_and_largest_noise():
    # Q^-1(1e-3) = 3.0902, Q^-1(0.9) = -1.2816 (standard normal tables)
    assert required_deflection(1e-3, 0.9) == pytest.approx(3.0902 + 1.2816, abs=1e-4)
    sig = _signature(0.05)
    s_max = sig.largest_noise(1e-3, 0.9)
    assert sig.detection_probability(s_max, 1e-3) == pytest.approx(0.9, abs=1e-9)
    assert sig.rms == pytest.approx(0.05 / math.sqrt(sig.delta.size), rel=1e-12)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, float("nan")])
def test_bad_probabilities_are_named(bad):
    with pytest.raises(ValueError, match="p_false_alarm"):
        required_deflection(bad, 0.9)
    with pytest.raises(ValueError, match="noise_std"):
        _signature(1.0).deflection(bad if bad <= 0 or math.isnan(bad) else -bad)
