"""Motor-current signature analysis (pure, no ROS).

A mechanical fault that modulates the load torque at a shaft rate f_r
modulates the phase currents: lines appear at f_e ± k·f_r around the supply
frequency f_e = n_p·f_r,motor (Benbouzid, "A review of induction motors
signature analysis as a medium for faults detection", IEEE Trans. Ind.
Electron. 47 (2000) 984-993; Kia, Henao & Capolino, "Gear tooth surface
damage fault detection using induction machine stator current space vector
analysis", IEEE TIE 62 (2015) 1866-1878).  Yao et al. 2024, §3.3 / Fig. 17
show the two clusters f_e ± f_r for the cracked pinion.  In the rotor frame
(i_q) the fundamental is DC and the same modulation appears at k·f_r.

Method: the lines are at known orders of the motor (= pinion) shaft angle θ
— f_e is order n_p, the pinion rate order 1, the gear rate order
ρ = z_p/z_g — so their amplitudes are fitted by weighted least squares in
the angle domain (signals.fit_lines) with a Hann weight over the window:
exact for lines on or off the pinion bin grid, insensitive to speed drift.
A lower sideband that falls on or below DC (n_p − k·ρ ≤ 0.5/R for an
R-revolution record) is not resolvable from the mean and is not reported.

Mesh harmonics aliased by the drive's speed sampling
----------------------------------------------------
A drive's speed loop samples the shaft speed at its rate f_s (the twin: once
per exchange step, 1 kHz; the speed is the step mean, DrivetrainState.motor_speed,
as an encoder's Δθ over the period is).  The speed ripple at the mesh
harmonics k·f_m (f_m = z_p·f_r) then reaches i_q at |k·f_m − m·f_s|, a
frequency fixed in neither time nor angle: in pinion orders
a = k·z_p − m·f_s/f_r, sweeping through the shaft-rate lines as the speed
moves (Oppenheim & Schafer, *Discrete-Time Signal Processing*, 3rd ed., §4.2,
aliasing of a sampled sinusoid).  Measured on the healthy twin at 7.3 N·m,
1 ms exchange: iq.fr3_db −94 dB at 1111 rpm (3·f_m − 3·f_s at 2.98 orders),
−95 dB at 1060 rpm (2·f_m − 2·f_s at 3.21), −120 to −128 dB where no alias
is within 0.5 order, against a table interpolating −117 to −126 dB from the
950 and 1200 rpm nodes: the healthy runs between them read WARN.
:func:`aliased_mesh_lines` gives these lines with their phase
ψ = k·z_p·θ − 2π·m·f_s·t; the line fits include them as further sinusoids
(signals.fit_lines ``extra_phases``) so the shaft-rate lines are measured
apart from them, and a shaft-rate line that an alias (or its image
n_p ± a in the phase currents) lies within one bin 1/R of cannot be told from
it and is left out of the window's indicators (the diagnosis scores the
others; ``_separate`` says what was measured).
"""
from __future__ import annotations

import math
from typing import Dict, List, Sequence, Tuple

import numpy as np

from .signals import fit_lines

__all__ = ["aliased_mesh_lines", "current_lines", "iq_lines", "db"]

#: An interference line: (its mean order over the window [1/rev, signed], its phase ψ (N,) [rad]).
Interference = Tuple[float, np.ndarray]


def aliased_mesh_lines(theta: np.ndarray, t: np.ndarray, z_pinion: int, sample_rate_hz: float,
                       harmonics: int, max_order: float) -> List[Interference]:
    """The mesh harmonics k = 1..``harmonics`` that sampling the shaft speed at
    ``sample_rate_hz`` [Hz] aliases to within ``max_order`` pinion orders (module
    docstring): for each (k, m ≥ 1) with |a| ≤ max_order, a = k·z_p − m·f_s/f_r (f_r the
    window's mean shaft rate [Hz]), the pair (a, ψ = k·z_p·θ − 2π·m·f_s·(t − t_0)).

    theta : (N,) pinion angle [rad]; t : (N,) sample times [s]. [] when
    ``sample_rate_hz`` <= 0 (the drive's rate not known) or the shaft does not turn.
    """
    if sample_rate_hz <= 0 or harmonics < 1 or theta.size < 2 or t[-1] <= t[0]:
        return []
    f_r = float(theta[-1] - theta[0]) / (2.0 * math.pi * float(t[-1] - t[0]))
    if f_r <= 0:
        return []
    tt = t - t[0]
    out: List[Interference] = []
    for k in range(1, harmonics + 1):
        f = k * z_pinion * f_r
        for m in range(max(1, math.ceil((f - max_order * f_r) / sample_rate_hz)),
                       math.floor((f + max_order * f_r) / sample_rate_hz) + 1):
            a = (f - m * sample_rate_hz) / f_r
            out.append((a, (k * z_pinion) * theta - (2.0 * math.pi * m * sample_rate_hz) * tt))
    return out


def _separate(lines: List[Tuple[str, float]], interference: Sequence[Interference], n_revs: int,
              not_indicators: Tuple[str, ...]) -> Tuple[List[np.ndarray], set]:
    """Which interference lines to fit beside ``lines`` (name, order) and which lines they hide.

    Measured on the twin (1111 and 1140 rpm, 7.3 N*m): an interference line closer to a line
    than one bin 1/R of the R-revolution record is not measured apart from it, whether fitted
    or not (iq.gfr3_db −107 dB with an alias 0.17 orders off and fitted, against −120 to
    −124 dB at the speeds around), so such a line, if an indicator (not in
    ``not_indicators``: DC, the fundamental and its harmonics, the references of the dB
    levels), is named hidden.  Within half a bin 0.5/R (where signals.fit_lines' design
    degenerates) the interference is left to the line's own regressor, which takes it in:
    fitting both there split a strong line (f_r, −54 dB) between two near-parallel
    regressors and leaked it into its neighbours (iq.gfr_db +33 dB while the speed settled);
    between half a bin and a bin it is fitted.  One within half a bin of an interference
    line already kept is the same line.  Returns (phases to fit, hidden names).
    """
    half, bin_ = 0.5 / n_revs, 1.0 / n_revs
    kept: List[float] = []
    phases: List[np.ndarray] = []
    hidden = set()
    for order, psi in interference:
        o = abs(order)
        hidden.update(name for name, lo in lines if abs(o - lo) < bin_ and name not in not_indicators)
        if any(abs(o - lo) <= half for _, lo in lines) or any(abs(o - k) <= half for k in kept):
            continue
        kept.append(o)
        phases.append(psi)
    return phases, hidden


def db(ratio: float) -> float:
    """20 log10(ratio) [dB] of an amplitude ratio, floored at −300 dB."""
    return 20.0 * math.log10(max(ratio, 1e-15))


def _hann(theta: np.ndarray) -> np.ndarray:
    span = theta[-1] - theta[0]
    return np.sin(np.pi * (theta - theta[0]) / span) ** 2 + 1e-6


def _dedupe(orders: List[Tuple[str, float]], resolution: float) -> List[Tuple[str, float]]:
    out: List[Tuple[str, float]] = []
    for name, o in orders:
        if all(abs(o - p) > resolution for _, p in out):
            out.append((name, o))
    return out


def current_lines(theta: np.ndarray, i_abc: np.ndarray, pole_pairs: int, gear_order: float,
                  sidebands: int, n_revs: int, interference: Sequence[Interference] = ()) -> Dict[str, float]:
    """Phase-current fundamental and shaft-rate sidebands, in dB re the fundamental.

    Parameters
    ----------
    theta : (N,) motor (pinion) shaft angle [rad] at the current samples;
    i_abc : (N, 3) phase currents [A];
    pole_pairs : n_p [1] (Eq. 5: ω_e = n_p ω_m); gear_order : z_p/z_g [1];
    sidebands : k_max; n_revs : revolutions spanned (sets the resolution);
    interference : lines in i_q (:func:`aliased_mesh_lines`), fitted here at their images
        n_p·θ ± ψ; a sideband one hides is left out (module docstring).

    Returns
    -------
    dict with ``fe_amp`` [A] (fundamental peak amplitude, mean over the
    phases), ``sb_lower{k}_db`` / ``sb_upper{k}_db`` at f_e ∓/± k·f_r,pinion
    and ``gsb_lower{k}_db`` / ``gsb_upper{k}_db`` at f_e ∓/± k·f_r,gear:
    20 log10(A_line / A_fe) [dB], line amplitudes averaged over the phases.
    """
    res = 0.5 / n_revs
    cand: List[Tuple[str, float]] = [("dc", 0.0), ("fe", float(pole_pairs))]
    for k in range(1, sidebands + 1):
        cand += [(f"sb_upper{k}", pole_pairs + k), (f"gsb_upper{k}", pole_pairs + k * gear_order)]
        if pole_pairs - k > res:
            cand.append((f"sb_lower{k}", pole_pairs - k))
        if pole_pairs - k * gear_order > res:
            cand.append((f"gsb_lower{k}", pole_pairs - k * gear_order))
    cand += [(f"h{h}", float(h * pole_pairs)) for h in (2, 3, 5, 7)]
    lines = _dedupe(cand, res)
    images = [(pole_pairs + sgn * a, pole_pairs * theta + sgn * psi) for a, psi in interference for sgn in (1, -1)]
    extra, hidden = _separate(lines, images, n_revs, ("dc", "fe", "h2", "h3", "h5", "h7"))
    amps, _ = fit_lines(theta, i_abc, [o for _, o in lines], weights=_hann(theta), extra_phases=extra)
    amp = amps.mean(axis=1)
    a = {name: float(v) for (name, _), v in zip(lines, amp)}
    out = {"fe_amp": a["fe"]}
    for name, v in a.items():
        if name.startswith(("sb_", "gsb_")) and name not in hidden:
            out[name + "_db"] = db(v / a["fe"]) if a["fe"] > 0 else float("nan")
    return out


def iq_lines(theta: np.ndarray, i_q: np.ndarray, gear_order: float, sidebands: int,
             n_revs: int, interference: Sequence[Interference] = ()) -> Dict[str, float]:
    """Shaft-rate lines in i_q [A] in dB re the mean i_q.

    Returns ``mean`` [A] (the fitted DC level) and ``fr_db``, ``fr{k}_db`` (k ≥ 2) at k·f_r,pinion and
    ``gfr_db``, ``gfr{k}_db`` at k·f_r,gear: 20 log10(A_line / |mean i_q|) [dB].
    NaN when |mean i_q| is zero (no load: the ratio is undefined).  ``interference``
    (:func:`aliased_mesh_lines`) is fitted beside them; a line it hides is left out.
    """
    res = 0.5 / n_revs
    cand: List[Tuple[str, float]] = [("mean", 0.0)]
    for k in range(1, sidebands + 1):
        sfx = "" if k == 1 else str(k)
        cand += [(f"fr{sfx}", float(k)), (f"gfr{sfx}", k * gear_order)]
    lines = _dedupe(cand, res)
    extra, hidden = _separate(lines, interference, n_revs, ("mean",))
    amps, _ = fit_lines(theta, i_q, [o for _, o in lines], weights=_hann(theta), extra_phases=extra)
    # the fitted DC term: unlike np.mean it is not biased by lines at
    # non-integer orders (the gear rate) that do not complete whole periods
    mean = math.copysign(float(amps[0]), float(np.mean(i_q)))
    out = {"mean": mean}
    for (name, _), v in zip(lines[1:], amps[1:]):
        if name not in hidden:
            out[name + "_db"] = db(float(v) / abs(mean)) if mean != 0.0 else float("nan")
    return out
