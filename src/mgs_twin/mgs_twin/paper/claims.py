"""The paper's claims of Sections 2.5, 3.2, 4.1 and 4.2, each measured on the twin and given a verdict.

Every claim quotes the paper's text (Yao et al., Machines 2024, 12, 918),
names the figure, the signal and the number measured, and states the rule that
turns the number into AGREES / PARTLY / DISAGREES, so the verdict can be
checked by hand from the page.  The paper's figures are not available as
data (the text gives no numbers), so "the paper's number" is its qualitative
statement; where the paper gives a direction, the rule asks for that
direction with a stated margin.

Notation: f_r the pinion (motor) rotational frequency, f_m = z_1 f_r the mesh
frequency, f_e = n_p f_r the electrical frequency of the phase current;
Δ(50 %) the change from the healthy case to the 50 % crack at the same
operating point.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Mapping, Sequence

import numpy as np

AGREES, PARTLY, DISAGREES = "AGREES", "PARTLY", "DISAGREES"
VERDICTS = (AGREES, PARTLY, DISAGREES)

__all__ = ["Claim", "evaluate_claims", "VERDICTS", "tvms_numbers", "pct", "db"]


@dataclass(frozen=True)
class Claim:
    """One claim: ``key``, the paper's ``quote`` and where (``figure``), what the twin
    measured (``measured``, words with numbers), the ``rule`` and the ``verdict``."""

    key: str
    figure: str
    quote: str
    measured: str
    rule: str
    verdict: str


def pct(new: float, old: float) -> float:
    """Relative change (new - old) / |old| [%]."""
    return 100.0 * (new - old) / abs(old) if old else float("inf")


def db(new: float, old: float) -> float:
    """Level change 20 log10(new / old) [dB]."""
    return 20.0 * float(np.log10(new / old))


def _rising(values: Sequence[float]) -> bool:
    return bool(np.all(np.diff(values) > 0))


def tvms_numbers(k: Mapping[float, np.ndarray]) -> Dict[float, Dict[str, float]]:
    """Per depth: mean stiffness [N/m], its minimum [N/m], the drop of the minimum
    against the healthy one [%] (``k``: depth -> TVMS over one pinion revolution)."""
    k0 = k[0.0]
    return {d: {"mean": float(np.mean(v)), "min": float(np.min(v)),
                "min_drop_pct": -pct(float(np.min(v)), float(np.min(k0))),
                "mean_drop_pct": -pct(float(np.mean(v)), float(np.mean(k0)))} for d, v in k.items()}


def evaluate_claims(tvms: Mapping[float, Dict[str, float]], depth: Mapping[float, Dict[str, float]],
                    extra: Mapping[str, float], smc: Mapping[str, Dict[str, float]]) -> List[Claim]:
    """The claims' verdicts.

    tvms : :func:`tvms_numbers`; depth : crack depth -> ``cases.summary_numbers`` at the
    paper's point (PI); extra : numbers from signal pairs (``impact_rel``: peak-to-peak of
    DTE_cracked - DTE_healthy at 50 % over the healthy DTE's peak-to-peak [-];
    ``impact_period_s`` the dominant period of that difference [s], ``period_fr_s`` = 1/f_r;
    ``fault_lines_<d>``: lines k f_m ± j f_r and j f_r in the DTE above -40 dB re f_m;
    ``speed_torque_corr``: correlation of the cracked-minus-healthy speed and torque);
    smc : "pi"/"smc" -> {"std_h", "std_c", "err_h", "err_c"} (speed std [rad/s], mean error [rad/s]).
    """
    ds = sorted(depth)
    h, c = depth[0.0], depth[0.5]
    out: List[Claim] = []

    # Fig. 8: the TVMS against crack depth
    mins = [tvms[d]["min"] for d in sorted(tvms)]
    means = [tvms[d]["mean"] for d in sorted(tvms)]
    v = AGREES if (_rising(mins[::-1]) and _rising(means[::-1])) else DISAGREES
    out.append(Claim(
        "tvms", "Fig. 8, Sec. 2.5",
        "the computed meshing stiffness for various depths of tooth root cracks, compared with normal gears "
        "(the cracked tooth lowers the TVMS during its double-single-double engagement)",
        "minimum TVMS " + ", ".join(f"{d:.0%}: {tvms[d]['min'] / 1e8:.3f}e8 N/m ({-tvms[d]['min_drop_pct']:+.1f} %)"
                                    for d in sorted(tvms))
        + "; mean over a revolution " + ", ".join(f"{d:.0%}: {-tvms[d]['mean_drop_pct']:+.2f} %" for d in sorted(tvms)),
        "AGREES if the minimum and the mean fall strictly with depth", v))

    # Sec. 3.2, Figs. 11-12: three primary lines
    ratio_fr = h["acc_fr"] / h["acc_fm"]
    strong = lambda n: n["acc_fm"] > 10 * n["acc_fr"] and n["acc_2fm"] > n["acc_fr"]  # noqa: E731
    v = AGREES if (strong(h) and strong(c) and h["acc_fr"] > 0) else PARTLY
    out.append(Claim(
        "primary_lines", "Figs. 11-12, Sec. 3.2",
        "the frequency spectrum indicates three primary frequencies: rotational frequency (fr), meshing "
        "frequency (fm), and twice of meshing frequency (2fm)",
        f"gear-centre lateral acceleration, healthy: f_r {h['acc_fr']:.3g}, f_m {h['acc_fm']:.3g}, 2f_m "
        f"{h['acc_2fm']:.3g} m/s^2; 50 %: f_r {c['acc_fr']:.3g}, f_m {c['acc_fm']:.3g}, 2f_m {c['acc_2fm']:.3g} m/s^2",
        "AGREES if f_m > 10 x f_r and 2f_m > f_r, healthy and cracked, with a non-zero f_r line", v))

    # Sec. 3.2: f_r minimal when healthy, more pronounced with a crack
    d_fr = pct(c["acc_fr"], h["acc_fr"])
    minimal = ratio_fr < 0.01
    v = AGREES if (minimal and d_fr >= 10) else PARTLY if (minimal or d_fr >= 10) else DISAGREES
    out.append(Claim(
        "fr_pronounced", "Figs. 11-12, Sec. 3.2",
        "In a healthy system, the rotational frequency components are minimal. However, with a tooth root "
        "crack, ... the rotational frequency becomes more pronounced in the frequency spectrum",
        f"gear-centre lateral acceleration: healthy f_r line {h['acc_fr']:.3g} m/s^2 = {100 * ratio_fr:.2f} % of "
        f"the f_m line; 50 % crack changes it by {d_fr:+.1f} % ("
        + ", ".join(f"{d:.0%}: {pct(depth[d]['acc_fr'], h['acc_fr']):+.1f} %" for d in ds[1:]) + ")",
        "AGREES if healthy f_r < 1 % of f_m and the 50 % crack raises it by >= 10 %; PARTLY if one holds", v))

    # Sec. 4.1, Fig. 13: vibrations intensified with depth
    rms = [depth[d]["yp_rms"] for d in ds]
    d75 = pct(rms[-1], rms[0])
    v = AGREES if (_rising(rms) and d75 >= 5) else PARTLY if d75 >= 0.1 else DISAGREES
    out.append(Claim(
        "vibration_intensified", "Fig. 13, Sec. 4.1",
        "gear vibrations are intensified with increasing crack depth",
        "rms of y_p (AC) " + ", ".join(f"{d:.0%}: {r * 1e6:.4f} µm" for d, r in zip(ds, rms))
        + f" ({d75:+.2f} % at 75 %)",
        "AGREES if it rises strictly with depth and by >= 5 % at 75 %; PARTLY if by >= 0.1 % at 75 %", v))

    # Fig. 13b: f_r sidebands around the mesh line
    sb = [depth[d]["yp_sb"] for d in ds]
    g = db(sb[2], sb[0])
    v = AGREES if (_rising(sb) and g >= 6) else PARTLY if g > 0.5 else DISAGREES
    out.append(Claim(
        "mesh_sidebands", "Fig. 13b, Sec. 4.1",
        "the frequency spectrum exhibits sidebands associated with the rotational frequency near the natural "
        "frequency ... deeper cracks result in ... more distinct fault frequencies",
        "sum of the lines f_m ± j f_r (j = 1..3) of y_p: " + ", ".join(f"{d:.0%}: {s * 1e9:.3g} nm" for d, s in zip(ds, sb))
        + f" ({g:+.1f} dB at 50 %)",
        "AGREES if they rise strictly with depth and by >= 6 dB at 50 %; PARTLY if > 0.5 dB at 50 %", v))

    # Sec. 4.1: mean values and amplitudes of gear-centre vibration and DTE
    parts = {"|mean y_p|": [abs(depth[d]["yp_mean"]) for d in ds], "p-p y_p": [depth[d]["yp_pp"] for d in ds],
             "mean DTE": [depth[d]["dte_mean"] for d in ds], "p-p DTE": [depth[d]["dte_pp"] for d in ds]}
    ok = [k for k, vals in parts.items() if _rising(vals)]
    v = AGREES if len(ok) == 4 else PARTLY if ok else DISAGREES
    out.append(Claim(
        "mean_and_amplitude", "Figs. 13-14, Sec. 4.1",
        "An increase in crack depth results in elevated mean values and amplitudes of gear center vibrations and DTE",
        "; ".join(f"{k} " + "/".join(f"{x * 1e6:.4f}" for x in vals) + " µm" for k, vals in parts.items())
        + f" (0/25/50/75 %); rising strictly: {', '.join(ok) or 'none'}",
        "AGREES if all four rise strictly with depth; PARTLY if some do", v))

    # Fig. 14: periodic impacts in the DTE
    imp = extra["impact_rel"]
    per_ok = abs(extra["impact_period_s"] - extra["period_fr_s"]) <= 0.05 * extra["period_fr_s"]
    v = AGREES if (imp >= 0.05 and per_ok) else PARTLY if imp >= 0.01 else DISAGREES
    out.append(Claim(
        "dte_impacts", "Fig. 14, Sec. 4.1",
        "The presence of the tooth root crack is observed to introduce noticeable periodic impact vibrations into the DTE",
        f"DTE(50 %) - DTE(healthy): peak-to-peak {100 * imp:.1f} % of the healthy DTE's, dominant period "
        f"{extra['impact_period_s'] * 1e3:.1f} ms (1/f_r = {extra['period_fr_s'] * 1e3:.1f} ms)",
        "AGREES if >= 5 % and once per revolution (±5 %); PARTLY if >= 1 %", v))

    # Figs. 13-14: more fault frequencies with depth
    n = [int(extra[f"fault_lines_{d}"]) for d in ds]
    v = AGREES if (n[-1] > n[0] and all(b >= a for a, b in zip(n, n[1:]))) else \
        PARTLY if n[-1] > n[0] else DISAGREES
    out.append(Claim(
        "more_fault_lines", "Figs. 13-14, Sec. 4.1",
        "deeper cracks introduce more fault frequencies",
        "lines j f_r and k f_m ± j f_r (k = 1, 2; j = 1..10) of the DTE above -40 dB re its f_m line: "
        + ", ".join(f"{d:.0%}: {x}" for d, x in zip(ds, n)),
        "AGREES if the count never falls with depth and is larger at 75 % than healthy; PARTLY if only larger", v))

    # Fig. 15: motor speed
    d_sp = pct(c["speed_fr"], h["speed_fr"])
    v = AGREES if d_sp >= 10 else PARTLY if d_sp >= 1 else DISAGREES
    out.append(Claim(
        "speed_fluctuation", "Fig. 15, Sec. 4.2",
        "the presence of tooth root cracks results in fluctuations in the motor output speed, with frequencies "
        "corresponding to the fluctuations observed in the DTE response",
        f"motor speed f_r line healthy {h['speed_fr'] * 1e3:.3f} mrad/s, 50 %: {c['speed_fr'] * 1e3:.3f} mrad/s "
        f"({d_sp:+.1f} %); speed std {h['speed_std'] * 1e3:.3f} -> {c['speed_std'] * 1e3:.3f} mrad/s",
        "AGREES if the crack raises the speed's f_r line by >= 10 %; PARTLY if by >= 1 %", v))

    # Fig. 16: torque mirrors speed
    d_tq = pct(c["torque_fr"], h["torque_fr"])
    corr = extra["speed_torque_corr"]
    v = AGREES if (d_tq >= 10 and abs(corr) >= 0.5) else PARTLY if (d_tq >= 1 or abs(corr) >= 0.5) else DISAGREES
    out.append(Claim(
        "torque_mirrors_speed", "Fig. 16, Sec. 4.2",
        "The torque fluctuations are observed to mirror those in speed, both exhibiting impact effects",
        f"T_e f_r line healthy {h['torque_fr'] * 1e3:.3f} mN*m, 50 %: {c['torque_fr'] * 1e3:.3f} mN*m ({d_tq:+.1f} %); "
        f"correlation of the crack's change in speed and in torque (1 ms means) {corr:+.2f}",
        "AGREES if the f_r line rises >= 10 % and |correlation| >= 0.5; PARTLY if one holds", v))

    # Fig. 17a: current amplitude
    d_i = pct(c["ia_rms"], h["ia_rms"])
    v = AGREES if d_i >= 1 else PARTLY if d_i >= 0.1 else DISAGREES
    out.append(Claim(
        "current_amplitude", "Fig. 17a, Sec. 4.2",
        "The amplitude of motor current is observed to be increased due to the presence of tooth root cracks",
        f"phase current i_a rms {h['ia_rms']:.5f} A healthy, {c['ia_rms']:.5f} A at 50 % ({d_i:+.3f} %); "
        + ", ".join(f"{d:.0%}: {pct(depth[d]['ia_rms'], h['ia_rms']):+.3f} %" for d in ds[1:]),
        "AGREES if the 50 % crack raises it by >= 1 %; PARTLY if by >= 0.1 %", v))

    # Fig. 17b: the two clusters f_e ± f_r
    lo, hi = db(c["ia_sb_lo"], h["ia_sb_lo"]), db(c["ia_sb_hi"], h["ia_sb_hi"])
    rel = db(max(c["ia_sb_lo"], c["ia_sb_hi"]), c["ia_main"])
    g = min(lo, hi)
    v = AGREES if (g >= 3 and rel >= -60) else PARTLY if max(lo, hi) >= 0.5 else DISAGREES
    out.append(Claim(
        "current_sidebands", "Fig. 17b, Sec. 4.2",
        "the current spectrum with cracks shows two frequency clusters around the main frequency. The frequency "
        "difference between these clusters equals the rotational frequency",
        f"i_a lines at f_e ∓ f_r: healthy {h['ia_sb_lo'] * 1e3:.4f} / {h['ia_sb_hi'] * 1e3:.4f} mA, 50 % "
        f"{c['ia_sb_lo'] * 1e3:.4f} / {c['ia_sb_hi'] * 1e3:.4f} mA ({lo:+.2f} / {hi:+.2f} dB); the larger at "
        f"{rel:.0f} dB re the f_e line",
        "AGREES if both rise >= 3 dB and stand >= -60 dB re f_e; PARTLY if one rises >= 0.5 dB", v))

    # Sec. 2.2 (Eqs. 13-21): SMC against PI
    if smc:
        p, s = smc["pi"], smc["smc"]
        better_std = s["std_h"] < p["std_h"] and s["std_c"] < p["std_c"]
        small_err = max(abs(s["err_h"]), abs(s["err_c"])) <= 1e-3 * smc["ref"]
        v = AGREES if (better_std and small_err) else PARTLY if (better_std or small_err) else DISAGREES
        out.append(Claim(
            "smc_vs_pi", "Sec. 2.2, Eqs. 13-21 (no PI/SMC result figure in the text)",
            "The inclusion of an integral term in controller serves not only to attenuate oscillations but also "
            "eliminate steady-state errors, thereby enhancing the overall control quality",
            f"motor speed std PI {p['std_h'] * 1e3:.3f} / {p['std_c'] * 1e3:.3f}, SMC {s['std_h'] * 1e3:.3f} / "
            f"{s['std_c'] * 1e3:.3f} mrad/s (healthy / 50 %); mean error PI {p['err_h'] * 1e3:+.2f} / "
            f"{p['err_c'] * 1e3:+.2f}, SMC {s['err_h'] * 1e3:+.2f} / {s['err_c'] * 1e3:+.2f} mrad/s",
            "AGREES if SMC fluctuates less than PI (both cases) and its mean error is <= 0.1 % of the "
            "reference; PARTLY if one holds", v))
    return out
