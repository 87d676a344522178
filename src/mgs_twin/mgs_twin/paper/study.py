"""``mgs paper``: the paper's Section 3-4 study with the batch twin, its figures and its page.

The paper's operating point.  Section 3.1 gives the rig's ranges (motor 0-1500
rpm, rated 1.5 kW; powder brake 0-10 N*m) but Section 4 does not say at which
speed and load Figs. 13-17 were computed, nor the speed-loop gains, the gear
eccentricities or the transmission error.  Where it is silent this study takes
the project's defaults: the default scenario's mid operating point, 1000 rpm
and 5 N*m (``ros2_ws/scenarios/default.yaml``), the PI speed loop of
``mgs_controller`` (25 rad/s crossover), and physics.md's eccentricity
(10 µm) and once-per-revolution transmission error (e_r = 5 µm); the
variants (:data:`VARIANTS`) change one assumption at a time (and two
together) to find which one decides the crack's signature.

:func:`run_paper` runs every case once (cached by its spec), computes the
claims (:mod:`.claims`), writes the PNGs (:mod:`.figures`) and ``README.md``
into ``out``, and returns a :class:`PaperResult`.  ``quick=True`` shortens
every run (2.2 s) and keeps two variants (the test's setting).
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np

from . import figures
from .cases import CaseSignals, CaseSpec, amplitude_spectrum, line_amplitude, run_case, summary_numbers
from .claims import Claim, db, evaluate_claims, pct, tvms_numbers

DEPTHS = (0.0, 0.25, 0.5, 0.75)
PAPER_POINT = CaseSpec(speed_rpm=1000.0, load_nm=5.0, controller="pi")

#: (name, what changes, CaseSpec changes, parameter overrides): one assumption at a time.
_NO_ECC = {"pinion": {"eccentricity": 0.0}, "gear": {"eccentricity": 0.0}}
_NO_TE = {"mesh": {"ste_amplitude": 0.0}}
VARIANTS: Tuple[Tuple[str, str, Dict[str, Any], Dict[str, Dict[str, Any]]], ...] = (
    ("paper point", "1000 rpm, 5 N*m, PI 25 rad/s, e = 10 µm, e_r = 5 µm (the defaults)", {}, {}),
    ("load 10 N*m", "brake at its 10 N*m maximum (Sec. 3.1)", {"load_nm": 10.0}, {}),
    ("load 1 N*m", "light load", {"load_nm": 1.0}, {}),
    ("1500 rpm", "the motor's top speed (Sec. 3.1)", {"speed_rpm": 1500.0}, {}),
    ("speed loop 120 rad/s", "PI crossover 120 rad/s (49° phase margin with the 1 ms delay)", {},
     {"controller": {"bandwidth": 120.0}}),
    ("SMC", "sliding-mode speed loop (Eqs. 13-21)", {"controller": "smc"}, {}),
    ("no eccentricity", "e1 = e2 = 0 (Eqs. 23-24)", {}, {"gearbox": dict(_NO_ECC)}),
    ("no TE", "static transmission error e_r = 0", {}, {"gearbox": dict(_NO_TE)}),
    ("ideal gears", "e1 = e2 = 0 and e_r = 0", {}, {"gearbox": {**_NO_ECC, **_NO_TE}}),
    ("ideal gears, 10 N*m", "e1 = e2 = e_r = 0 at 10 N*m", {"load_nm": 10.0},
     {"gearbox": {**_NO_ECC, **_NO_TE}}),
    ("ideal gears, 10 N*m, 120 rad/s", "e1 = e2 = e_r = 0 at 10 N*m with the 120 rad/s speed loop: every "
     "change towards a larger current signature at once", {"load_nm": 10.0},
     {"gearbox": {**_NO_ECC, **_NO_TE}, "controller": {"bandwidth": 120.0}}),
)
#: Variants that change more than one assumption (left out when naming the deciding one).
COMBINED = ("ideal gears", "ideal gears, 10 N*m", "ideal gears, 10 N*m, 120 rad/s")
QUICK_VARIANTS = ("paper point", "ideal gears")


@dataclass
class VariantRow:
    """Healthy and 50 % crack at one variant: the numbers of the variants table."""

    name: str
    what: str
    healthy: Dict[str, float]
    cracked: Dict[str, float]

    @property
    def fr_acc_rel(self) -> float:
        """Healthy f_r line over the f_m line of the gear-centre acceleration [%]."""
        return 100.0 * self.healthy["acc_fr"] / self.healthy["acc_fm"]

    @property
    def d_fr_acc(self) -> float:
        return pct(self.cracked["acc_fr"], self.healthy["acc_fr"])

    @property
    def d_rms(self) -> float:
        return pct(self.cracked["acc_rms"], self.healthy["acc_rms"])

    @property
    def d_sideband_db(self) -> float:
        """Mean change of the i_a lines f_e ∓ f_r [dB]."""
        return 0.5 * (db(self.cracked["ia_sb_lo"], self.healthy["ia_sb_lo"])
                      + db(self.cracked["ia_sb_hi"], self.healthy["ia_sb_hi"]))

    @property
    def d_speed_fr(self) -> float:
        return pct(self.cracked["speed_fr"], self.healthy["speed_fr"])

    @property
    def d_iq_fr(self) -> float:
        return pct(self.cracked["iq_fr"], self.healthy["iq_fr"])


@dataclass
class PaperResult:
    claims: List[Claim]
    variants: List[VariantRow]
    figures: Dict[str, Path]
    page: Path
    tvms: Dict[float, Dict[str, float]]
    depth: Dict[float, Dict[str, float]]
    wall_s: float = 0.0
    sim_s: float = 0.0
    point: CaseSpec = PAPER_POINT


def tvms_curves(parameters: Optional[Mapping[str, Mapping[str, Any]]] = None,
                depths=DEPTHS) -> Tuple[Dict[float, np.ndarray], int]:
    """The twin's TVMS over one pinion revolution per crack depth [N/m] (the table the
    drivetrain integrates with, ``Drivetrain.table``; Fig. 8/9) and the pinion's z_1."""
    from mgs_twin.physics import build
    from .cases import scenario_for
    gb = build("gearbox", scenario_for(PAPER_POINT), (parameters or {}).get("gearbox"))
    return {d: np.array(gb.table(d)[:, 0]) for d in depths}, int(gb._pair.z_pinion)


def _extra(depth_cases: Mapping[float, CaseSignals]) -> Dict[str, float]:
    h, c = depth_cases[0.0], depth_cases[0.5]
    out: Dict[str, float] = {}
    n = min(h.dte.size, c.dte.size)
    diff = c.dte[:n] - h.dte[:n]
    out["impact_rel"] = float(np.ptp(diff) / np.ptp(h.dte[:n]))
    f, a = amplitude_spectrum(diff, h.fs_vib)
    sel = f >= 0.5 * h.f_r
    out["impact_period_s"] = float(1.0 / f[sel][np.argmax(a[sel])])
    out["period_fr_s"] = 1.0 / h.f_r
    for d, cs in depth_cases.items():
        ref = line_amplitude(cs.dte, cs.fs_vib, cs.f_m)
        freqs = [j * cs.f_r for j in range(1, 11)]
        freqs += [k * cs.f_m + s * j * cs.f_r for k in (1, 2) for j in range(1, 11) for s in (-1, 1)]
        out[f"fault_lines_{d}"] = float(sum(line_amplitude(cs.dte, cs.fs_vib, fr) >= 0.01 * ref for fr in freqs))
    # the crack's change in speed and in torque, torque averaged over each 1 ms step
    m = min(h.speed.size, c.speed.size)
    dsp = c.speed[:m] - h.speed[:m]
    per = int(round(h.fs_drive / h.fs_state))
    k = min(h.torque.size, c.torque.size) // per
    dtq = (c.torque[:k * per] - h.torque[:k * per]).reshape(k, per).mean(axis=1)
    k = min(k, m)
    out["speed_torque_corr"] = float(np.corrcoef(dsp[:k], dtq[:k])[0, 1])
    return out


def run_paper(out: Path, quick: bool = False, log: Callable[[str], None] = print,
              duration_s: Optional[float] = None, settle_s: Optional[float] = None) -> PaperResult:
    """Run the study, write the figures and ``out/README.md`` (module docstring)."""
    t0 = time.monotonic()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # quick: 1.2 s analysed after the 1 s settling = 20 pinion revolutions at 1000 rpm, the shortest
    # span over which the healthy f_r line is resolved (0.6 s gave a leakage-dominated 0.014 % of f_m
    # at the paper point against 0.05-0.07 % over 1.2-1.8 s)
    dur = duration_s if duration_s is not None else (2.2 if quick else 4.0)
    settle = settle_s if settle_s is not None else 1.0
    base = replace(PAPER_POINT, duration_s=dur, settle_s=settle)
    cache: Dict[tuple, CaseSignals] = {}
    sim = [0.0]

    def case(spec: CaseSpec) -> CaseSignals:
        k = spec.key()
        if k not in cache:
            t1 = time.monotonic()
            cache[k] = run_case(spec)
            sim[0] += spec.duration_s
            log(f"  {spec.speed_rpm:g} rpm, {spec.load_nm:g} N*m, {spec.controller}, crack {spec.crack:.0%}, "
                f"{dict(spec.parameters) or 'defaults'}: {spec.duration_s:g} s simulated in "
                f"{time.monotonic() - t1:.1f} s")
        return cache[k]

    log(f"mgs paper: the paper's cases at {base.speed_rpm:g} rpm, {base.load_nm:g} N*m, {dur:g} s per run "
        f"(analysed from {settle:g} s)")
    k_curves, z = tvms_curves()
    tv = tvms_numbers(k_curves)
    depth_cases = {d: case(replace(base, crack=d)) for d in DEPTHS}
    depth = {d: summary_numbers(c) for d, c in depth_cases.items()}
    smc_cases = {kind: {d: case(replace(base, crack=d, controller=kind)) for d in (0.0, 0.5)}
                 for kind in ("pi", "smc")}
    smc = {kind: {"std_h": float(np.std(v[0.0].speed)), "std_c": float(np.std(v[0.5].speed)),
                  "err_h": summary_numbers(v[0.0])["speed_err"], "err_c": summary_numbers(v[0.5])["speed_err"]}
           for kind, v in smc_cases.items()}
    smc["ref"] = base.speed_rpm * 2 * math.pi / 60.0
    claims = evaluate_claims(tv, depth, _extra(depth_cases), smc)

    rows: List[VariantRow] = []
    for name, what, changes, params in VARIANTS:
        if quick and name not in QUICK_VARIANTS:
            continue
        spec = replace(base, **changes, parameters=params)
        rows.append(VariantRow(name, what, summary_numbers(case(replace(spec, crack=0.0))),
                               summary_numbers(case(replace(spec, crack=0.5)))))

    figs = {"fig08": figures.fig8(k_curves, z, out)}
    figs.update(figures.depth_figures(depth_cases, out))
    figs["pi_smc"] = figures.pi_smc_figure(smc_cases, out)
    res = PaperResult(claims, rows, figs, out / "README.md", tv, depth, point=base)
    res.wall_s = time.monotonic() - t0
    res.sim_s = sim[0]
    res.page.write_text(render_page(res, quick))
    log(f"mgs paper: {len(cache)} runs, {res.sim_s:.1f} s simulated in {res.wall_s:.1f} s wall; "
        f"{len(claims)} claims ({', '.join(f'{v}: {sum(c.verdict == v for c in claims)}' for v in ('AGREES', 'PARTLY', 'DISAGREES'))}); "
        f"wrote {res.page} and {len(figs)} figures")
    return res


def deciding_assumption(rows: List[VariantRow]) -> str:
    """Words: which single assumption moves the crack's f_r line and current sidebands most
    against the paper point, and the largest current-sideband change of any variant."""
    if len(rows) < 2:
        return ""
    base = rows[0]
    single = [r for r in rows[1:] if r.name not in COMBINED] or rows[1:]
    by_fr = max(single, key=lambda r: abs(r.d_fr_acc - base.d_fr_acc))
    by_sb = max(single, key=lambda r: abs(r.d_sideband_db - base.d_sideband_db))
    top = max(rows, key=lambda r: r.d_sideband_db)
    return (f"One assumption at a time, the crack's change of the f_r line moves most with **{by_fr.name}** "
            f"({base.d_fr_acc:+.1f} % at the paper point -> {by_fr.d_fr_acc:+.1f} %; healthy f_r line "
            f"{base.fr_acc_rel:.2f} % -> {by_fr.fr_acc_rel:.2f} % of f_m), the current sidebands' with "
            f"**{by_sb.name}** ({base.d_sideband_db:+.2f} dB -> {by_sb.d_sideband_db:+.2f} dB). The largest "
            f"current-sideband change of any variant is {top.d_sideband_db:+.2f} dB (**{top.name}**), against the "
            f">= 3 dB that claim 12's rule asks for.")


def render_page(res: PaperResult, quick: bool = False) -> str:
    p = res.point
    L: List[str] = []
    L.append("# The paper's study, reproduced by the twin\n")
    L.append("Generated by `mgs paper --out docs/paper` (`mgs_twin/paper/`); do not edit by hand — rerun it after a "
             "change of the physics (it regenerates this page and every figure).\n")
    if quick:
        L.append("**Quick run (short durations, two variants): numbers are not the study's.**\n")
    L.append(f"Paper: Yao, Lin, Chen & Ren, *Dynamic Response of Electromechanical Coupled Motor Gear System with Gear "
             f"Tooth Crack*, Machines 2024, 12, 918, Sections 2.5, 3.2 and 4.\n")
    L.append("## Operating point and assumptions\n")
    L.append(f"The paper's Section 3.1 gives the rig's ranges (motor 0-1500 rpm, 1.5 kW; brake 0-10 N·m), but Section 4 "
             f"does not state the speed and load of Figs. 13-17, the speed-loop gains, the eccentricities or the "
             f"transmission error. **Where the paper is silent the twin's defaults are used**: {p.speed_rpm:g} rpm, "
             f"{p.load_nm:g} N·m (the default scenario's mid operating point; notes/physics.md gives no operating "
             f"point), PI speed loop with 25 rad/s crossover (`mgs_controller`), α = 1500 rad/s current loop (the "
             f"paper's), eccentricities e1 = e2 = 10 µm and static TE e_r = 5 µm once per pinion revolution "
             f"(physics.md), crack angle 45° (physics.md), depth ratio over the full root thickness. Each run: "
             f"{p.duration_s:g} s simulated from rest with a 1 ms exchange, analysed over [{p.settle_s:g}, "
             f"{p.duration_s:g}] s; signals are noise-free (the paper's simulation has no sensor). The paper's "
             f"figures are not available as data and its text gives no numbers, so each verdict tests the direction "
             f"the paper states, with the margin written in its rule.\n")
    L.append(f"Run: {res.sim_s:.0f} s simulated in {res.wall_s:.0f} s wall (load average "
             f"{os.getloadavg()[0]:.1f} at the end, 2 cores).\n")
    L.append("## Claims\n")
    L.append("| # | paper (figure) | the paper says | the twin measured | rule | verdict |")
    L.append("|---|---|---|---|---|---|")
    for i, c in enumerate(res.claims, 1):
        L.append(f"| {i} | {c.figure} | \"{c.quote}\" | {c.measured} | {c.rule} | **{c.verdict}** |")
    L.append("")
    L.append("## Which assumption decides the crack's signature\n")
    L.append("Healthy and 50 % crack at each variant (one change against the paper point unless named). Gear-centre "
             "lateral acceleration: its f_r line (healthy, as % of the f_m line) and the crack's change of it and of "
             "its rms; motor speed: the crack's change of its f_r line; phase current: the crack's change of the "
             "lines f_e ∓ f_r (mean of both, dB) and of i_q's f_r line.\n")
    L.append("| variant | what | healthy f_r / f_m (acc) | Δ f_r line (acc) | Δ rms (acc) | Δ speed f_r | "
             "Δ i_a f_e∓f_r | Δ i_q f_r |")
    L.append("|---|---|---|---|---|---|---|---|")
    for r in res.variants:
        L.append(f"| {r.name} | {r.what} | {r.fr_acc_rel:.2f} % | {r.d_fr_acc:+.1f} % | {r.d_rms:+.2f} % | "
                 f"{r.d_speed_fr:+.1f} % | {r.d_sideband_db:+.2f} dB | {r.d_iq_fr:+.1f} % |")
    L.append("")
    L.append(deciding_assumption(res.variants) + "\n")
    L.append("## Figures\n")
    for key, path in res.figures.items():
        L.append(f"![{key}]({path.name})\n")
    return "\n".join(L) + "\n"
