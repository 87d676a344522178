"""How much of a crack the motor current carries: the ideal detector's bound (pure, no ROS).

Two noise-free batch runs of one scenario (mgs_twin.lockstep.schedule.run_batch, the
same models and schedule as a ROS run), healthy and with the pinion crack,
give the crack's exact signature in the phase currents,

    Δi_x[n] = i_x,cracked(t_n) - i_x,healthy(t_n)   [A],   x = a, b, c,

at the drive's samples t_n (DriveFrame, 10 kHz).  The monitor sees the phase
currents plus white Gaussian noise of rms σ on each phase
(monitoring.SensorNoise.current_std).  Between two *known* signals in white
Gaussian noise the best possible test — the matched filter, the
Neyman-Pearson detector (Kay, *Fundamentals of Statistical Signal
Processing*, vol. II, 1998, Sec. 4.3, Eq. 4.14) — has the deflection

    d' = ||Δi|| / σ = sqrt(Σ_x Σ_n Δi_x[n]²) / σ   [1],

and at a false-alarm probability P_FA it detects with probability
P_D = Q(Q⁻¹(P_FA) - d') (Kay Eq. 4.14; Q the standard normal tail).  A real
monitor knows less (not the signature's shape or phase, not the healthy
waveform sample by sample), so d' bounds every current-only detector built on
this measurement.  ``required_deflection(P_FA, P_D)`` = Q⁻¹(P_FA) - Q⁻¹(P_D)
is the d' a detector needs; ``||Δi|| / required_deflection`` is the largest
sensor noise at which even the ideal detector meets it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any, Mapping, Optional
import numpy as np

from mgs_twin.lockstep.participants import build_models
from mgs_twin.scenario import Scenario
from mgs_twin.lockstep.schedule import run_batch

__all__ = ["CurrentSignature", "current_signature", "required_deflection"]


def required_deflection(p_false_alarm: float, p_detect: float) -> float:
    """d' [1] the ideal detector needs for ``p_detect`` at ``p_false_alarm`` (Kay Eq. 4.14)."""
    for name, p in (("p_false_alarm", p_false_alarm), ("p_detect", p_detect)):
        if not 0.0 < p < 1.0:
            raise ValueError(f"{name} = {p!r}: must be a probability in (0, 1)")
    q_inv = NormalDist().inv_cdf
    return q_inv(1.0 - p_false_alarm) - q_inv(1.0 - p_detect)


@dataclass(frozen=True)
class CurrentSignature:
    """The crack's noise-free signature in the phase currents over [t0_s, t1_s].

    Attributes
    ----------
    t_s : (N,) sample times [s]; delta : (3, N) Δi_a, Δi_b, Δi_c [A];
    norm : ||Δi|| [A] (root of the sum of squares over phases and samples);
    rms : ||Δi|| / sqrt(3 N) [A] (per phase and sample).
    """

    t_s: np.ndarray
    delta: np.ndarray

    @property
    def norm(self) -> float:
        return float(np.sqrt(np.sum(self.delta ** 2)))

    @property
    def rms(self) -> float:
        return self.norm / math.sqrt(self.delta.size)

    def deflection(self, noise_std: float) -> float:
        """d' = ||Δi|| / σ [1] with white noise of rms ``noise_std`` [A] on each phase."""
        if not (math.isfinite(noise_std) and noise_std > 0):
            raise ValueError(f"noise_std = {noise_std!r} A: must be a finite number > 0")
        return self.norm / noise_std

    def detection_probability(self, noise_std: float, p_false_alarm: float) -> float:
        """P_D of the ideal detector at ``p_false_alarm`` (Kay Eq. 4.14)."""
        z = NormalDist().inv_cdf(1.0 - p_false_alarm)
        return 1.0 - NormalDist().cdf(z - self.deflection(noise_std))

    def largest_noise(self, p_false_alarm: float, p_detect: float) -> float:
        """The largest noise rms per phase [A] at which the ideal detector still meets
        ``p_detect`` at ``p_false_alarm``."""
        return self.norm / required_deflection(p_false_alarm, p_detect)


def _phase_currents(scenario: Scenario, crack: float, parameters):
    sc = scenario.with_overrides(crack=crack)
    models = build_models(("controller", "motor", "gearbox"), sc, parameters=parameters)
    frames = [v for s, v in run_batch(models, sc, keep=("drive",)).outputs["drive"] if s > 0]
    t = np.concatenate([(f.t0_ns + f.sample_period_ns * np.arange(f.i_a.size)) * 1e-9 for f in frames])
    i = np.vstack([np.concatenate([getattr(f, x) for f in frames]) for x in ("i_a", "i_b", "i_c")])
    return t, i


def current_signature(scenario: Scenario, crack: float, t0_s: float = 0.0,
                      t1_s: Optional[float] = None,
                      parameters: Optional[Mapping[str, Mapping[str, Any]]] = None) -> CurrentSignature:
    """The signature of a pinion crack of depth ratio ``crack`` in ``scenario``'s
    phase currents over [t0_s, t1_s] (default: the whole run).

    Both runs are ``scenario`` with its crack schedule replaced by a constant
    depth (0 and ``crack``), noise-free (the sensor noise is what the bound is
    taken against; the scenario's seed only seeds model noise, which is off by
    default).  ``parameters``: per-participant parameter overrides
    (:mod:`mgs_twin.config`), e.g. ``{"controller": {"bandwidth": 120.0}}``.
    """
    if not 0.0 < crack < 1.0:
        raise ValueError(f"crack = {crack!r}: the depth ratio must be in (0, 1)")
    t_h, i_h = _phase_currents(scenario, 0.0, parameters)
    t_c, i_c = _phase_currents(scenario, crack, parameters)
    if not np.array_equal(t_h, t_c):
        raise RuntimeError("healthy and cracked runs sampled the currents at different times")
    t1 = t_h[-1] if t1_s is None else t1_s
    sel = (t_h >= t0_s) & (t_h <= t1)
    if not sel.any():
        raise ValueError(f"no current samples in [{t0_s}, {t1}] s")
    return CurrentSignature(t_h[sel], i_c[:, sel] - i_h[:, sel])
