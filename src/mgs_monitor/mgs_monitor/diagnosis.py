"""Diagnosis: indicators against a healthy baseline, per subsystem (pure).

Each indicator x with baseline mean μ and spread σ at the window's operating
point gets the score z = (x − μ)/σ_eff, σ_eff = max(σ, f_rel·|μ|, σ_min)
(the floor keeps a near-constant baseline indicator — e.g. a synthetic or
very short healthy run — from turning round-off into alarms; σ_min = the dB
floor for indicators in dB, 0 otherwise).  The score is one-sided by
default — every indicator here grows with gear or shaft damage (Lebold
2000; Zakrajsek 1993; sideband levels and line energies rise with the
modulation) — so a quieter-than-baseline window is not an alarm;
``two_sided=True`` scores |z|.  A subsystem's level is the worst of its
indicators: z ≥ error_sigma → ERROR, ≥ warn_sigma → WARN, else OK
(Shewhart control limits; Montgomery, *Introduction to Statistical Quality
Control*, 2009, ch. 6), with the limits corrected for the number m of
indicators the subsystem has in the window (Šidák 1967): a subsystem looks
at the largest of m scores, so each limit z_1 is raised to z_m with
1 − Φ(z_m) = 1 − Φ(z_1)^(1/m), keeping the family-wise false-alarm rate of
one indicator at z_1 (m = 19 current indicators: 3 σ → 3.80 σ, 6 σ → 6.46 σ).
Measured: without it a healthy 2 s run of the default scenario raised a
motor-current WARN in one window out of seven (the largest of 19 scores
near 3 σ).  "UNKNOWN" is reported when a subsystem could not be
evaluated (no baseline, learning, or bad/missing data in the window); on
``/diagnostics`` the monitor node reports it as WARN "not evaluated: ..."
(``evaluated: false``), never STALE, which the diagnostic aggregator keeps for
a status that stopped arriving (mgs_twin.diagnosis.monitor_node).

Fault evidence, not level drift (:func:`role_of`)
-------------------------------------------------
An indicator is either *fault* evidence — a statistic of what a damaged
tooth does to the signal, normalised so that it does not follow the
operating point: the synchronous-average residual and difference-signal
moments FM4, NA4, M6A, M8A (Zakrajsek 1993; Lebold 2000), NB4 of the
envelope, the energy ratio, the sideband families at ± k·f of a shaft
around the mesh harmonics relative to their carrier (SER, Hanna 2011;
``sb_db``), the envelope spectrum at the shaft orders — or a *level*: line
energies (``vib.mesh{k}_energy``), RMS, peak, crest factor, raw kurtosis,
FM0, the TSA's RMS.  Levels move by decibels with load and speed (mesh
harmonics crossing structural resonances); on their own they never decide
the gear-mesh verdict: they are scored and reported ("levels, not
deciding") but the gear-mesh level is the worst *fault* score.  Names are
classified by their stem after the first dot (``vib.``, ``gear.`` or a rig's
``s{n}.``), so ``vib.sbfam_*``, ``vib.env_*``, ``vib.nb4*``, ``vib.er*``,
``vib.res_*`` (the rig description's indicators) and their ``gear.`` /
``s{n}.`` variants are fault evidence by prefix.  The shafts and motor
current subsystems keep all their indicators (their faults are line levels
by nature: unbalance, misalignment, current sidebands re f_e).

The suspect (:func:`suspect_of`): the pinion-angle record (``vib.``: TSA,
residual, difference signal, pinion-rate sidebands) speaks for the pinion
on the input shaft, the gear-angle record (``gear.``) for the gear on the
output shaft, ``s{n}.`` for shaft n; the gear-mesh reason names the suspect
whose fault indicators score highest.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Tuple


__all__ = ["Diagnosis", "SUBSYSTEMS", "subsystem_of", "role_of", "suspect_of", "diagnose", "OK", "WARN",
           "ERROR", "UNKNOWN", "LEVEL_CODES", "FAULT", "LEVEL", "fault_score", "family_limit"]

OK, WARN, ERROR, UNKNOWN = "OK", "WARN", "ERROR", "UNKNOWN"
#: Level codes of ``mgs_interfaces/ConditionIndicators.levels`` (OK=0, WARN=1, ERROR=2 as
#: diagnostic_msgs; 3 = UNKNOWN, not evaluated). /diagnostics itself never says STALE for it.
LEVEL_CODES = {OK: 0, WARN: 1, ERROR: 2, UNKNOWN: 3}
SUBSYSTEMS = ("gear mesh", "shafts", "motor current")
_SHAFT_INDICATORS = ("vib.fr_energy", "vib.fr2_energy", "gear.fr_energy", "gear.fr2_energy")


FAULT, LEVEL = "fault", "level"
#: Stems (the name after its first dot) of fault evidence (module docstring, "Fault evidence").
FAULT_STEMS = ("fm4", "na4", "m6a", "m8a", "nb4", "er", "res_", "sbfam_", "env_", "ser_mesh", "sb_db_mesh")
_SHAFT_PREFIX = re.compile(r"^s(\d+)\.")
_SHAFT_TOKEN = re.compile(r"(?:^|_)s(\d+)(?:_|$)")
#: indicators.py's sideband-family names ``sbfam_<mesh>_h<h>_<shaft>``, ``env_<mesh>_h<h>_<shaft>``
_FAMILY = re.compile(r"^(?:sbfam|env)_.+_h\d+_([^_]+)$")
#: indicators.py's per-mesh names ``nb4_<mesh>_h<h>`` (no shaft in them)
_MESH_ONLY = re.compile(r"^nb4_.+_h\d+$")


def subsystem_of(name: str) -> Optional[str]:
    """The subsystem an indicator speaks for, or None (informational "op.*")."""
    if name.startswith(("cur.", "iq.")):
        return "motor current"
    if name in _SHAFT_INDICATORS or (_SHAFT_PREFIX.match(name) and name.endswith(("fr_energy", "fr2_energy"))):
        return "shafts"
    if name.startswith(("vib.", "gear.")) or _SHAFT_PREFIX.match(name):
        return "gear mesh"
    return None


def role_of(name: str) -> str:
    """``"fault"`` when the indicator is fault evidence, ``"level"`` otherwise.

    By the stem after the first dot (module docstring, "Fault evidence"):
    ``vib.fm4``, ``gear.ser_mesh2``, ``vib.sbfam_...``, ``s2.env_...`` are
    "fault"; ``vib.mesh1_energy``, ``vib.rms``, ``vib.kurtosis``,
    ``vib.fm0``, ``cur.fe_amp`` are "level".  Current lines in dB re the
    supply line (``cur.sb_*``, ``cur.gsb_*``, ``iq.*fr*_db``) are sideband
    ratios, "fault" too.
    """
    head, _, stem = name.partition(".")
    if head in ("cur", "iq"):
        return FAULT if ("sb_" in stem or "fr" in stem) else LEVEL
    if stem.startswith(FAULT_STEMS):
        return FAULT
    return LEVEL


def suspect_of(name: str) -> str:
    """The shaft or gear an indicator's record belongs to (module docstring)."""
    m = _SHAFT_PREFIX.match(name)
    if m:
        return f"shaft {m.group(1)}"
    head, _, stem = name.partition(".")
    fam = _FAMILY.match(stem)
    if fam:   # sbfam_/env_<mesh>_h<h>_<shaft>: the shaft is the last token, not the mesh name
        sh = fam.group(1)
        if head == "gear" or sh == "gear":
            return "gear (output shaft)"
        if sh == "pinion":
            return "pinion (input shaft)"
        m = re.fullmatch(r"s(\d+)", sh)
        return f"shaft {m.group(1) if m else sh}"
    if head == "gear" or "_gear" in stem:
        return "gear (output shaft)"
    if _MESH_ONLY.match(stem):   # nb4_<mesh>_h<h>: the record (vib. = pinion) decides
        return "pinion (input shaft)"
    m = _SHAFT_TOKEN.search(stem)
    if m:
        return f"shaft {m.group(1)}"
    return "pinion (input shaft)"


@dataclass(frozen=True)
class Diagnosis:
    """The state of each subsystem for one window.

    Attributes
    ----------
    levels : subsystem -> "OK" | "WARN" | "ERROR" (| "UNKNOWN": not evaluated).
    reasons : subsystem -> the reason in words (indicator, value, baseline,
        sigmas, ratio), plus "data" when the window's input had problems.
    crack_estimate : crack depth ratio [1] from the calibration curves, or None.
    counters : the data-quality counters as of the poll that evaluated the window (monitor.py, "Counters").
    suspect : subsystem -> the shaft or gear whose fault evidence scores highest
        (:func:`suspect_of`), for a WARN or ERROR.
    crack_interval : (low, high) crack depth ratio [1] around ``crack_estimate``,
        or None.
    severity : words on the severity: the calibration used, or why the severity
        is not calibrated.
    reference : words naming the reference the window was scored against.
    """

    levels: Dict[str, str]
    reasons: Dict[str, str]
    crack_estimate: Optional[float]
    counters: Dict[str, int] = field(default_factory=dict)
    suspect: Dict[str, str] = field(default_factory=dict)
    crack_interval: Optional[Tuple[float, float]] = None
    severity: str = ""
    reference: str = ""


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def family_limit(z1: float, m: int) -> float:
    """The one-sided limit on the largest of ``m`` independent standard-normal
    scores whose false-alarm probability equals that of one score at ``z1``
    (Šidák 1967) [1]; ``z1`` itself for m <= 1."""
    if m <= 1:
        return z1
    from scipy.special import ndtr, ndtri
    p_family = 1.0 - ndtr(z1)
    return float(ndtri((1.0 - p_family) ** (1.0 / m)))


def fault_score(indicators: Mapping[str, float], units: Mapping[str, str],
                reference: Mapping[str, Tuple[float, float]], floor_rel: float, floor_db: float,
                subsystem: str = "gear mesh") -> Tuple[float, int, str]:
    """(largest one-sided score z [1], number m of fault indicators scored, its name) of a
    subsystem's fault indicators against ``reference`` — the statistic the verdict
    compares with the family limits (for ROC curves); (-inf, 0, "") when none is scored."""
    best, m, name = -math.inf, 0, ""
    for k, x in indicators.items():
        if subsystem_of(k) != subsystem or k not in reference or (subsystem == "gear mesh" and role_of(k) != FAULT):
            continue
        mu, sd = reference[k]
        floor = floor_db if units.get(k, "").startswith("dB") else 0.0
        s_eff = max(sd, floor_rel * abs(mu), floor)
        z = (x - mu) / s_eff if s_eff > 0 else (0.0 if x == mu else math.copysign(math.inf, x - mu))
        m += 1
        if z > best:
            best, name = z, k
    return best, m, name


def diagnose(indicators: Mapping[str, float], units: Mapping[str, str],
             reference: Optional[Mapping[str, Tuple[float, float]]], reference_note: str,
             warn_sigma: float, error_sigma: float, floor_rel: float, floor_db: float,
             unavailable: Mapping[str, str], crack_estimate: Optional[float],
             counters: Mapping[str, int], data_note: str = "", two_sided: bool = False) -> Diagnosis:
    """Compare indicators with the reference and give a level per subsystem.

    Parameters
    ----------
    indicators, units : this window's values and their units.
    reference : name -> (mean, std) at this operating point, or None.
    reference_note : words naming the reference ("table at 157 rad/s, 5 N*m").
    warn_sigma, error_sigma : thresholds on |z| [1].
    floor_rel [1], floor_db [dB] : spread floors (module docstring).
    unavailable : subsystem -> why it was not evaluated in this window.
    two_sided : score |z| instead of z (module docstring).

    The gear-mesh level rests on its fault indicators only (:func:`role_of`);
    its level indicators are scored and named in the reason, not deciding.
    """
    levels: Dict[str, str] = {}
    reasons: Dict[str, str] = {}
    suspects: Dict[str, str] = {}
    for sub in SUBSYSTEMS:
        if sub in unavailable:
            levels[sub], reasons[sub] = UNKNOWN, unavailable[sub]
            continue
        names = [k for k in indicators if subsystem_of(k) == sub]
        if not names:
            levels[sub], reasons[sub] = UNKNOWN, "no indicator computed"
            continue
        if reference is None:
            levels[sub], reasons[sub] = UNKNOWN, f"no baseline ({reference_note})"
            continue
        scored, levels_only = [], []
        for k in names:
            if k not in reference:
                continue
            mu, sd = reference[k]
            floor = floor_db if units.get(k, "").startswith("dB") else 0.0
            s_eff = max(sd, floor_rel * abs(mu), floor)
            x = indicators[k]
            z = (x - mu) / s_eff if s_eff > 0 else (0.0 if x == mu else math.copysign(math.inf, x - mu))
            entry = (abs(z) if two_sided else z, z, k, x, mu, sd)
            (levels_only if sub == "gear mesh" and role_of(k) == LEVEL else scored).append(entry)
        if not scored:
            what = "fault indicators" if sub == "gear mesh" else "indicators"
            levels[sub], reasons[sub] = UNKNOWN, (f"the reference ({reference_note}) has none of the {what} "
                                                  f"of this window {sorted(k for k in names if sub != 'gear mesh' or role_of(k) == FAULT)}")
            continue
        scored.sort(key=lambda s: -s[0])
        levels_only.sort(key=lambda s: -s[0])
        worst = scored[0][0]
        z_warn, z_error = family_limit(warn_sigma, len(scored)), family_limit(error_sigma, len(scored))
        level = ERROR if worst >= z_error else WARN if worst >= z_warn else OK
        levels[sub] = level

        def words(s) -> str:
            _, z, k, x, mu, sd = s
            u = units.get(k, "")
            ratio = f", ratio {_fmt(x / mu)}" if mu != 0 and not u.startswith("dB") else ""
            return (f"{k} = {_fmt(x)} {u} vs baseline {_fmt(mu)} ± {_fmt(sd)} "
                    f"({z:+.1f} σ{ratio})").replace("  ", " ")

        kind = "fault indicators" if sub == "gear mesh" else "indicators"
        if level == OK:
            reasons[sub] = (f"all {len(scored)} {kind} below baseline + {z_warn:.3g} σ "
                            f"({warn_sigma:g} σ family-wise) ({reference_note}); "
                            f"largest: {words(scored[0])}")
        else:
            bad = [s for s in scored if s[0] >= z_warn][:3]
            limit, nominal = (z_error, error_sigma) if level == ERROR else (z_warn, warn_sigma)
            reasons[sub] = (f"{'; '.join(words(s) for s in bad)} — beyond the {level} limit "
                            f"{limit:.3g} σ ({nominal:g} σ family-wise over {len(scored)} "
                            f"{kind}) ({reference_note})")
            if sub == "gear mesh":
                # the suspect: the shaft or gear whose fault evidence scores highest in all
                best: Dict[str, float] = {}
                for s in bad:
                    best[suspect_of(s[2])] = max(best.get(suspect_of(s[2]), -math.inf), s[0])
                suspects[sub] = max(best, key=best.get)
                reasons[sub] += f"; suspect: {suspects[sub]}"
        if levels_only:
            lv = levels_only[0]
            reasons[sub] += (f"; levels (move with load and speed, not deciding): largest "
                             f"{words(lv)}")
    if data_note:
        reasons["data"] = data_note
    return Diagnosis(levels=levels, reasons=reasons, crack_estimate=crack_estimate,
                     counters=dict(counters), suspect=suspects, reference=reference_note)
