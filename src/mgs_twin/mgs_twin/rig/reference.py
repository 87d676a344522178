"""The healthy reference of a rig, learned from its own healthy recordings, and
the diagnosis of a rig bag against it.

Learning (``mgs baseline learn BAG... --rig CONFIG -o FILE``)
-------------------------------------------------------------
Every bag is analysed (analysis.py) into windows; the windows are grouped
into operating points by the recording's nominal load (and the estimated
speed).  Per operating point p and indicator x:

* ``mean``: the mean over the runs (bags) of each run's window mean;
* ``std_window``: the pooled window-to-window standard deviation within runs;
* ``std_run``: the standard deviation of the run means (0 with one run: the
  file then records ``runs: 1`` and the spread has no run-to-run part);

and over the operating points, ``std_op``: the leave-one-out error of
linear interpolation in load at each point (with >= 3 points; with 2 the
half difference of the two; with 1 none).  At a diagnosed window's
operating point the reference is the linear interpolation in load between
the two learned points around it (weight w of the upper one), with
σ² = s_wr² + (4 w (1 − w) s_op)², s_wr the interpolated
sqrt(std_window² + std_run²) and s_op the interpolated std_op: the
error of a linear interpolation is nil at the learned points and largest
midway (``sigma`` in the file is the whole sum, for reading), and σ is
floored by the diagnosis's own floors.

The file (JSON) records the rig's geometry (``RigConfig.geometry``: shafts,
stages and tooth counts, channels with units and positions), the channel,
the analysis settings and the coverage: loads [min, max] ± ``load_tol`` and
speeds [min, max] × (1 ± ``speed_tol_rel``).  Using it with another rig's
geometry, another channel or other analysis settings is refused (the
message names what differs); a window outside the coverage is UNKNOWN with
the reason, never ERROR.

The decision (gear mesh)
------------------------
Only the fault-evidence indicators (indicators.FAULT_PREFIXES: sideband
families, envelope families, NB4, energy ratio, residual statistics) decide
the gear-mesh level; the levels (``vib.rms``, ``vib.peak``,
``vib.mesh{h}_energy``, kurtosis, FM0/FM4/M6A/M8A) are scored and reported
beside it but never decide.  The families are scored two-sided on the cube
root of their energy ratio, the moment ratios one-sided on ln(x)
(:func:`scored_value`); the limits are Student-t prediction limits for a
reference of n windows with the Šidák correction over the scores
(:func:`score_limit`, :func:`diagnose_windows`).  The suspect is named from
the strongest fault indicator: its channel, its stage (a mesh) and its shaft
(the gear on that shaft).  Severity is not calibrated on a rig (no crack
estimate).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from mgs_monitor.diagnosis import ERROR, OK, UNKNOWN, WARN
from mgs_monitor.indicators import FAULT_PREFIXES

from mgs_twin.diagnosis.monitoring import majority_level
from mgs_twin.rig.config import RigConfig
from .analysis import AnalysisParams, RigWindow, analyse, base_name
from .recording import read_rig_bag

__all__ = ["FORMAT", "RigReference", "ReferenceError", "learn_reference", "diagnose_windows", "is_fault",
           "diagnose_rig_bag"]

FORMAT = "mgs_twin.rig_reference/1"


class ReferenceError(ValueError):
    """A reference that cannot be used here (the message names why)."""


def is_fault(name: str) -> bool:
    """True for a fault-evidence indicator (it may decide the gear-mesh verdict);
    a channel prefix ("a2/") is ignored."""
    return base_name(name).startswith(FAULT_PREFIXES)


@dataclass(frozen=True)
class RigReference:
    doc: Dict[str, Any]

    @property
    def points(self) -> List[Dict[str, Any]]:
        return self.doc["points"]

    def save(self, path: Path) -> None:
        Path(path).write_text(json.dumps(self.doc, indent=1, sort_keys=True))

    @classmethod
    def load(cls, path: Path) -> "RigReference":
        p = Path(path)
        try:
            doc = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ReferenceError(f"{p}: not a readable reference file: {exc}") from None
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ReferenceError(f"{p.name}: not a rig reference (format {FORMAT!r}; got "
                                 f"{doc.get('format') if isinstance(doc, dict) else type(doc).__name__!r})")
        return cls(doc)

    def check_rig(self, rig: RigConfig, channel: str, params: AnalysisParams) -> None:
        """Refuse a reference learned on another rig, channel or analysis (names what differs)."""
        mine, theirs = rig.geometry(), self.doc["geometry"]
        diff = [k for k in sorted(set(mine) | set(theirs)) if json.dumps(mine.get(k)) != json.dumps(theirs.get(k))]
        if diff:
            raise ReferenceError(
                f"the reference was learned on rig {theirs.get('rig')!r}, not on this rig {mine.get('rig')!r} "
                f"({rig.source}): {', '.join(f'{k}: {theirs.get(k)} vs {mine.get(k)}' for k in diff)}; "
                f"learn one on this rig (mgs baseline learn)")
        norm = lambda c: ",".join(x.name for x in rig.vibration_channels) if c == "all" else c  # noqa: E731
        if norm(self.doc["channel"]) != norm(channel):
            raise ReferenceError(f"the reference is of channel {self.doc['channel']!r}, not {channel!r}")
        if self.doc["analysis"] != _params_doc(params):
            raise ReferenceError(f"the reference was learned with analysis settings {self.doc['analysis']}, "
                                 f"not {_params_doc(params)}")

    def at(self, speed: float, load: Optional[float]) -> Tuple[Optional[Dict[str, Tuple[float, float]]], str]:
        """(name -> (mean, σ)) at the operating point, or (None, why it is not covered)."""
        cov = self.doc["coverage"]
        loads = [p["load"] for p in self.points]
        unit = self.doc.get("load_unit", "")
        if (load is None) != (loads[0] is None):
            return None, (f"the recording's load is {'unknown' if load is None else f'{load:g} {unit}'}, the "
                          f"reference's is {'unknown' if loads[0] is None else 'known'}: not comparable")
        s_lo, s_hi = cov["speed"]
        tol = self.doc["speed_tol_rel"]
        if not s_lo * (1 - tol) <= speed <= s_hi * (1 + tol):
            return None, (f"speed {speed:.5g} rad/s is outside the reference's coverage {s_lo:.5g}..{s_hi:.5g} "
                          f"rad/s ± {100 * tol:g} %")
        if load is None:
            pts = self.points
            return {k: (v["mean"], v["sigma"]) for k, v in pts[0]["indicators"].items()}, "reference (load unknown)"
        l_lo, l_hi = cov["load"]
        lt = self.doc["load_tol"]
        if not l_lo - lt <= load <= l_hi + lt:
            return None, (f"load {load:g} {unit} is outside the reference's coverage {l_lo:g}..{l_hi:g} {unit} "
                          f"± {lt:g}")
        pts = sorted(self.points, key=lambda p: p["load"])
        ls = np.array([p["load"] for p in pts])
        j = int(np.clip(np.searchsorted(ls, load), 1, max(1, len(pts) - 1)))
        if len(pts) == 1:
            a, b, w = pts[0], pts[0], 0.0
        else:
            a, b = pts[j - 1], pts[j]
            w = float(np.clip((load - a["load"]) / (b["load"] - a["load"]), 0.0, 1.0))
        ref = {}
        for k in a["indicators"]:
            if k not in b["indicators"]:
                continue
            ia, ib = a["indicators"][k], b["indicators"][k]
            mu = (1 - w) * ia["mean"] + w * ib["mean"]
            s_wr = (1 - w) * _s_wr(ia) + w * _s_wr(ib)
            s_op = 4.0 * w * (1.0 - w) * ((1 - w) * ia["std_op"] + w * ib["std_op"])
            ref[k] = (mu, math.hypot(s_wr, s_op))
        note = (f"rig reference at load {load:g} {unit}" if len(pts) == 1 or w in (0.0, 1.0) else
                f"rig reference interpolated between loads {a['load']:g} and {b['load']:g} {unit}")
        return ref, note


def _s_wr(v: Mapping[str, float]) -> float:
    """Window-to-window and run-to-run spread of one point's indicator."""
    return math.hypot(v["std_window"], v["std_run"])


def _params_doc(p: AnalysisParams) -> Dict[str, int]:
    return {"revolutions": p.revolutions, "sidebands": p.sidebands, "harmonics": p.harmonics,
            "min_samples_per_rev": p.min_samples_per_rev, "residual_shaft_orders": p.residual_shaft_orders}


def learn_reference(runs: Sequence[Tuple[str, List[RigWindow]]], rig: RigConfig, channel: str,
                    params: AnalysisParams = AnalysisParams(), load_unit: str = "",
                    speed_tol_rel: float = 0.03, load_tol: Optional[float] = None) -> RigReference:
    """The reference from healthy runs [(run name, its windows)] (module docstring).

    Raises ReferenceError when a run has fewer than 4 windows (no spread)."""
    by_load: Dict[Any, List[Tuple[str, List[RigWindow]]]] = {}
    for name, ws in runs:
        if len(ws) < 4:
            raise ReferenceError(f"{name}: {len(ws)} windows: a reference needs >= 4 healthy windows per run "
                                 f"to have a window-to-window spread")
        key = ws[0].load
        by_load.setdefault(key, []).append((name, ws))
    if None in by_load and len(by_load) > 1:
        raise ReferenceError("some runs have a load and some do not: give --load to every import or to none")
    points = []
    for load, rs in sorted(by_load.items(), key=lambda kv: (kv[0] is not None, kv[0] or 0.0)):
        names = sorted(set().union(*[set(w.indicators) for _, ws in rs for w in ws]))
        ind: Dict[str, Dict[str, float]] = {}
        for k in names:
            run_means, within, n = [], [], 0
            for _, ws in rs:
                v = np.array([scored_value(k, w.indicators[k]) for w in ws if k in w.indicators])
                v = v[np.isfinite(v)]
                if v.size >= 2:
                    run_means.append(float(v.mean()))
                    within.append((float(np.var(v, ddof=1)), v.size - 1))
                    n += v.size
            if not run_means:
                continue
            dof = sum(d for _, d in within)
            s_w = math.sqrt(sum(s * d for s, d in within) / dof) if dof else 0.0
            s_r = float(np.std(run_means, ddof=1)) if len(run_means) > 1 else 0.0
            ind[k] = {"mean": float(np.mean(run_means)), "std_window": s_w, "std_run": s_r, "n": n}
        speeds = [w.speed for _, ws in rs for w in ws]
        points.append({"load": load, "runs": [r for r, _ in rs], "n_windows": sum(len(ws) for _, ws in rs),
                       "speed": [float(min(speeds)), float(max(speeds))], "indicators": ind})
    _between_points(points)
    loads = [p["load"] for p in points]
    if load_tol is None:
        finite = [abs(x) for x in loads if x is not None]
        load_tol = 0.05 * max(finite + [1.0])
    units = {}
    for _, ws in runs:
        for w in ws:
            units.update(w.units)
    doc = {"format": FORMAT, "rig": rig.name, "geometry": rig.geometry(), "channel": channel,
           "analysis": _params_doc(params), "load_unit": load_unit, "units": units,
           "speed_tol_rel": speed_tol_rel, "load_tol": load_tol,
           "coverage": {"speed": [min(p["speed"][0] for p in points), max(p["speed"][1] for p in points)],
                        "load": [None, None] if loads[0] is None else [min(loads), max(loads)]},
           "points": points}
    return RigReference(doc)


def _between_points(points: List[Dict[str, Any]]) -> None:
    """std_op (leave-one-out interpolation error across loads) and the total sigma."""
    known = [p for p in points if p["load"] is not None]
    for i, p in enumerate(known):
        for k, v in p["indicators"].items():
            if len(known) >= 3 and 0 < i < len(known) - 1 and all(k in q["indicators"] for q in known[i - 1:i + 2]):
                a, b = known[i - 1], known[i + 1]
                w = (p["load"] - a["load"]) / (b["load"] - a["load"])
                pred = (1 - w) * a["indicators"][k]["mean"] + w * b["indicators"][k]["mean"]
                v["std_op"] = abs(v["mean"] - pred)
            elif len(known) >= 2:
                nb = known[i + 1] if i + 1 < len(known) else known[i - 1]
                v["std_op"] = 0.5 * abs(v["mean"] - nb["indicators"].get(k, v)["mean"])
            else:
                v["std_op"] = 0.0
    for p in points:
        for v in p["indicators"].values():
            v.setdefault("std_op", 0.0)
            v["sigma"] = math.sqrt(v["std_window"] ** 2 + v["std_run"] ** 2 + v["std_op"] ** 2)


def _suspect(name: str, rig: RigConfig) -> str:
    """Which mesh and shaft an indicator name speaks for, in words."""
    stages = {st.name: st for st in rig.gearbox.stages}
    where = f" (channel {name.split('/', 1)[0]})" if "/" in name else ""
    name = base_name(name)
    parts = name.split("_")
    st = next((stages[x] for x in parts if x in stages), None)
    shaft = next((x for x in rig.gearbox.shafts if name.endswith("_" + x)), None)
    if st is None:
        return "the gear mesh (TSA statistics: the reference shaft's gears)" + where
    if shaft is None:
        return f"stage {st.name} mesh ({st.driver} -> {st.driven})" + where
    return f"a gear on shaft {shaft} (stage {st.name} mesh, {st.driver} -> {st.driven})" + where


@dataclass(frozen=True)
class WindowVerdict:
    t_start_s: float
    t_end_s: float
    level: str
    reason: str
    score: float                 # largest fault-evidence z [σ] (NaN when not scored)
    limit_warn: float            # its WARN limit after the Šidák correction [σ]
    top: str                     # the strongest fault-evidence indicator
    suspect: str
    levels_note: str             # the level indicators' largest score, for the report
    indicators: Dict[str, float]
    units: Dict[str, str]


#: Positive moment ratios learned and scored as ln(x): a kurtosis or an RMS ratio of
#: a few thousand samples has a long upper tail (the window with one large impact)
#: that a normal score reads as an alarm; its logarithm is close to symmetric
#: (measured on the SpectraQuest healthy windows, docs/design.md).
LOG_PREFIXES = ("vib.nb4", "vib.er", "vib.res_")


def scored_value(name: str, x: float) -> float:
    """The value the reference holds for indicator ``name``: ln(x) for LOG_PREFIXES; for
    the families (TWO_SIDED_PREFIXES, in dB) the cube root of the energy ratio,
    10^(x/30): a sum of line energies is close to a scaled χ², whose cube root is close
    to normal (Wilson & Hilferty, PNAS 17 (1931) 684), where its dB value has a long
    lower tail (a family at the noise floor would raise two-sided false alarms); else x."""
    b = base_name(name)
    if b.startswith(LOG_PREFIXES):
        return math.log(x) if x > 0 else float("-inf")
    if b.startswith(TWO_SIDED_PREFIXES):
        return 10.0 ** (x / 30.0)
    return x


#: Fault-evidence families scored two-sided: a broken tooth moves energy among the
#: modulation families (a family's share of the record's energy can fall as well as
#: rise); the moment statistics (NB4, ER, residual) only grow with damage.
TWO_SIDED_PREFIXES = ("vib.sbfam_", "vib.env_")


def score_limit(z1: float, m_eff: int, n: int) -> float:
    """The limit on the largest of m_eff one-sided scores of a reference learned from n
    windows, at the false-alarm probability of one normal score at z1 (Šidák 1967),
    as a Student-t prediction limit with n − 1 degrees of freedom (the reference's mean
    and spread are themselves estimated; the scores use σ·sqrt(1 + 1/n): Hahn & Meeker,
    *Statistical Intervals*, 1991, §4.7) [σ]."""
    from scipy.special import ndtr
    from scipy.stats import t as student_t
    p1 = 1.0 - float(ndtr(z1))
    p = 1.0 - (1.0 - p1) ** (1.0 / max(m_eff, 1))
    return float(student_t.ppf(1.0 - p, max(n - 1, 1)))


def diagnose_windows(windows: List[RigWindow], ref: RigReference, rig: RigConfig,
                     warn_sigma: float = 3.0, error_sigma: float = 6.0, floor_rel: float = 0.05,
                     floor_db: float = 0.5) -> List[WindowVerdict]:
    """The gear-mesh verdict of each window (module docstring, "The decision").

    Score z = (x − μ)/(σ_eff·sqrt(1 + 1/n)), σ_eff = max(σ, floor_rel·|μ|, σ_min)
    (σ_min = floor_db for dB indicators, as diagnosis.py); |z| for the families
    in TWO_SIDED_PREFIXES (counted twice in the Šidák correction), z for the others.
    WARN / ERROR when the largest score passes :func:`score_limit` of warn_sigma /
    error_sigma."""
    out = []
    n_ref = min((p["n_windows"] for p in ref.points), default=2)
    for w in windows:
        r, note = ref.at(w.speed, w.load)
        if r is None:
            out.append(WindowVerdict(w.t_start_s, w.t_end_s, UNKNOWN, f"outside the reference: {note}",
                                     float("nan"), float("nan"), "", "", "", w.indicators, w.units))
            continue
        infl = math.sqrt(1.0 + 1.0 / n_ref)
        scored, lz, m_eff = [], [], 0
        for k, x in w.indicators.items():
            if k not in r:
                continue
            mu, sd = r[k]
            x = scored_value(k, x)
            transformed = base_name(k).startswith(LOG_PREFIXES + TWO_SIDED_PREFIXES)
            fl = floor_db if w.units.get(k, "").startswith("dB") and not transformed else 0.0
            rel = 0.0 if base_name(k).startswith(LOG_PREFIXES) else floor_rel * abs(mu)
            s_eff = max(sd, rel, fl) * infl
            z = (x - mu) / s_eff if s_eff > 0 else 0.0
            if is_fault(k):
                two = base_name(k).startswith(TWO_SIDED_PREFIXES)
                m_eff += 2 if two else 1
                scored.append((abs(z) if two else z, z, k, x, mu, s_eff))
            else:
                lz.append((abs(z), k))
        if not scored:
            out.append(WindowVerdict(w.t_start_s, w.t_end_s, UNKNOWN, "no fault-evidence indicator in the "
                                     "reference", float("nan"), float("nan"), "", "", "", w.indicators, w.units))
            continue
        scored.sort(key=lambda s: -s[0])
        z_warn, z_err = score_limit(warn_sigma, m_eff, n_ref), score_limit(error_sigma, m_eff, n_ref)
        worst = scored[0]
        lvl = ERROR if worst[0] >= z_err else WARN if worst[0] >= z_warn else OK

        def words(sc) -> str:
            _, z, k, x, mu, s = sc
            b = base_name(k)
            if b.startswith(LOG_PREFIXES):
                return f"ln {k} = {x:.4g} vs reference {mu:.4g} ± {s:.4g} ({z:+.1f} σ)"
            if b.startswith(TWO_SIDED_PREFIXES):
                return (f"{k} = {30 * math.log10(x):.4g} dB vs reference {30 * math.log10(mu):.4g} dB "
                        f"(cube root of the energy ratio {x:.4g} vs {mu:.4g} ± {s:.4g}: {z:+.1f} σ)")
            return f"{k} = {x:.4g} {w.units.get(k, '')} vs reference {mu:.4g} ± {s:.4g} ({z:+.1f} σ)"

        if lvl == OK:
            reason = (f"all {len(scored)} fault-evidence indicators within the reference (limit {z_warn:.3g} σ: "
                      f"{warn_sigma:g} σ family-wise, n = {n_ref} reference windows) ({note}); largest: "
                      f"{words(worst)}")
        else:
            lim, nom = (z_err, error_sigma) if lvl == ERROR else (z_warn, warn_sigma)
            bad = [sc for sc in scored if sc[0] >= z_warn][:3]
            reason = (f"{'; '.join(words(sc) for sc in bad)} — beyond the {lvl} limit {lim:.3g} σ ({nom:g} σ "
                      f"family-wise over {len(scored)} fault-evidence indicators, n = {n_ref}) ({note})")
        lz.sort(reverse=True)
        lnote = (f"levels (reported, never decide): largest {lz[0][1]} at {lz[0][0]:.1f} σ" if lz else "")
        suspect = _suspect(worst[2], rig) if lvl in (WARN, ERROR) else ""
        if suspect:
            reason += f"; suspect: {suspect}; severity not calibrated for this rig"
        out.append(WindowVerdict(w.t_start_s, w.t_end_s, lvl, reason, worst[0], z_warn, worst[2], suspect,
                                 lnote, w.indicators, w.units))
    return out


def diagnose_rig_bag(bag_dir: Path, rig: RigConfig, reference: Path, *, channel: Optional[str] = None,
                     t_from: Optional[float] = None, t_to: Optional[float] = None,
                     params: AnalysisParams = AnalysisParams(), out_dir: Optional[Path] = None,
                     figures: bool = True, log=print) -> Dict[str, Any]:
    """``mgs diagnose BAG --rig CONFIG --baseline FILE``: report.json (and report.png)."""
    from ..api import software_version
    ref = RigReference.load(reference)
    ch = channel or ref.doc["channel"]
    from .analysis import channels_of
    channels_of(rig, ch)                          # every channel named in the config (else: which is not)
    ref.check_rig(rig, ch, params)
    if ch == "all":
        ch = ",".join(c.name for c in rig.vibration_channels)
    rec = read_rig_bag(bag_dir)
    if ref.doc.get("load_unit", "") != rec.load_unit and rec.load is not None:
        raise ReferenceError(f"{rec.bag}: load unit {rec.load_unit!r}, the reference's is "
                             f"{ref.doc.get('load_unit')!r}")
    windows, track, notes = analyse(rec, rig, ch, params, t_from, t_to)
    verdicts = diagnose_windows(windows, ref, rig)
    counts = {lv: sum(v.level == lv for v in verdicts) for lv in (OK, WARN, ERROR, UNKNOWN)}
    verdict = majority_level([v.level for v in verdicts])
    tops: Dict[str, int] = {}
    for v in verdicts:
        if v.level in (WARN, ERROR):
            tops[v.top] = tops.get(v.top, 0) + 1
    report = {"bag": rec.bag, "rig": rig.name, "channel": ch, "software_version": software_version(),
              "sample_rate": rec.fs, "sample_rate_source": rec.metadata.get("sample_rate_source", ""),
              "speed": {"method": track.method, "samples_per_rev": track.samples_per_rev,
                        "note": track.note},
              "notes": notes, "verdict": verdict, "counts": counts, "deciding_indicators": tops,
              "windows": [{"t_start_s": v.t_start_s, "t_end_s": v.t_end_s, "level": v.level, "reason": v.reason,
                           "score": v.score, "limit_warn": v.limit_warn, "top": v.top, "suspect": v.suspect, "levels_note": v.levels_note,
                           "indicators": v.indicators} for v in verdicts]}
    out = Path(out_dir) if out_dir is not None else Path(bag_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=1, default=float))
    if figures:
        from mgs_twin.diagnosis.report import write_rig_figure
        write_rig_figure(rec, rig, rig.speed.channel or ch.split(",")[0], track, verdicts, out / "report.png")
    n = len(verdicts)
    flagged = counts[WARN] + counts[ERROR]
    log(f"rig bag {rec.bag} ({rig.name}, channel {ch}): {n} windows of {params.revolutions} revolutions; "
        f"gear mesh OK {counts[OK]}, WARN {counts[WARN]}, ERROR {counts[ERROR]}, UNKNOWN {counts[UNKNOWN]}"
        + (f" ({100 * flagged / n:.0f} % flagged)" if n else ""))
    log(f"  run verdict: gear mesh {verdict} (the level most windows hold: "
        + ", ".join(f"{lv} {c}" for lv, c in counts.items() if c) + ")")
    log(f"  speed: {track.note}")
    for nt in notes[1:]:
        log(f"  not analysed: {nt}")
    if tops:
        log("  deciding indicators: " + ", ".join(f"{k} ({c})" for k, c in sorted(tops.items(), key=lambda kv: -kv[1])))
    if verdicts:
        last = verdicts[-1]
        log(f"  last window {last.t_start_s:.3f}-{last.t_end_s:.3f} s: {last.level}: {last.reason}")
    log(f"report written to {out / 'report.json'}" + (f" and {out / 'report.png'}" if figures else ""))
    return report
