"""The monitor's sensor model (mgs_twin.diagnosis.monitoring.SensorNoise) on the currents.

The i_q the monitor reads is what a drive computes from its measured phase currents: the
Park transform of the noisy phases at the drive's angle, so i_q carries sqrt(2/3) of the
per-phase noise, the same draws as the phases, and none when the sensor is exact.
"""
from __future__ import annotations

import numpy as np
import pytest

from mgs_controller.transforms import abc_to_dq, dq_to_abc
from mgs_twin.diagnosis.monitoring import NO_NOISE, SensorNoise


def _drive_frame(n=20000):
    theta = np.linspace(0.0, 400.0, n)                      # electrical angle [rad]
    i_d = 0.1 * np.sin(theta)
    i_q = 5.0 + 0.2 * np.cos(0.3 * theta)
    return theta, i_d, i_q, dq_to_abc(i_d, i_q, theta)


def test_iq_is_the_park_transform_of_the_noisy_phases_at_the_drives_angle():
    theta, i_d, i_q, (a, b, c) = _drive_frame()
    na, nb, nc, nq = SensorNoise(seed=3).currents(123, a, b, c, i_d, i_q)
    assert np.max(np.abs(nq - abc_to_dq(na, nb, nc, theta)[1])) < 1e-12       # [A]
    # q-axis part of independent 0.01 A phase noise: sqrt(2/3) x 0.01 A, within 3 % (n = 20000)
    assert np.std(nq - i_q) == pytest.approx(0.01 * np.sqrt(2 / 3), rel=0.03)
    # a function of the seed and the frame's first stamp only (node and bag analysis agree)
    again = SensorNoise(seed=3).currents(123, a, b, c, i_d, i_q)
    assert all(np.array_equal(x, y) for x, y in zip((na, nb, nc, nq), again))
    assert not np.array_equal(nq, SensorNoise(seed=4).currents(123, a, b, c, i_d, i_q)[3])


def test_exact_sensor_passes_the_drives_values_and_zero_current_still_gets_its_noise():
    theta, i_d, i_q, (a, b, c) = _drive_frame(100)
    out = NO_NOISE.currents(0, a, b, c, i_d, i_q)
    assert out[0] is a and out[3] is i_q
    z = np.zeros(5000)
    q = SensorNoise(seed=1).currents(0, z, z, z, z, z)[3]   # angle undefined: noise isotropic in α-β
    assert np.std(q) == pytest.approx(0.01 * np.sqrt(2 / 3), rel=0.05)
