"""Diagnosis on a real rig's recordings: the SpectraQuest gearbox files (issue 12, must show).

For each load L: import ``h30hz{L}`` and ``b30hz{L}`` (``mgs bag import``
with ``ros2_ws/rigs/spectraquest.yaml``), learn a healthy reference from the
first 60 % of the healthy file (``mgs baseline learn --to``), diagnose the
last 40 % of it (``mgs diagnose --from``: the false-alarm share) and the whole
broken-tooth file at the same load (the detected share); print the shares
per load, which indicators decided, and the ROC of the gear-mesh verdict's
score (the largest fault-evidence z of a window) pooled over the loads.

Nothing is tuned per file: the rig description, the window (4 revolutions),
S = 3 sidebands, H = 3 harmonics and the 3 σ / 6 σ family-wise limits are the
defaults of the project.  The sample rate is the config's unconfirmed
5 kHz unless ``--sample-rate`` is given; the verdicts do not depend on it.

    python studies/real_gearbox.py [--data DIR] [--loads 0 30 60 90] [--channel all a1 ...]
                                   [--roc docs/roc_real_gearbox.png] [--sample-rate HZ]

Data: ``../shared/data/spectraquest-gearbox`` beside the repository (its
README; Pandya & Parey, OpenEI submission 623, CC BY 4.0).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO / ".." / "shared" / "data" / "spectraquest-gearbox"
LOADS = (0, 30, 60, 90)
TRAIN_SHARE = 0.6


@dataclass
class LoadResult:
    load: int
    train_windows: int
    healthy_windows: int
    false_alarms: int
    broken_windows: int
    detected: int
    deciding: Dict[str, int]
    healthy_scores: List[float]
    broken_scores: List[float]
    warn_limit: float

    @property
    def false_alarm_share(self) -> float:
        return self.false_alarms / self.healthy_windows if self.healthy_windows else float("nan")

    @property
    def detected_share(self) -> float:
        return self.detected / self.broken_windows if self.broken_windows else float("nan")


def run_load(data: Path, load: int, work: Path, channel: str = "all", sample_rate: Optional[float] = None,
             rig_name: str = "spectraquest", log=lambda s: None) -> LoadResult:
    """One load: import, learn on the first 60 % of the healthy file, diagnose (module docstring)."""
    from mgs_twin.rig.cli import learn
    from mgs_twin.rig.importer import import_files
    from mgs_twin.rig.recording import read_rig_bag
    from mgs_twin.rig.reference import diagnose_rig_bag
    from mgs_twin.rig.config import load_rig_config

    rig = load_rig_config(rig_name)
    bags = {}
    for kind in ("h", "b"):
        f = data / f"{kind}30hz{load}.csv.gz"
        bags[kind] = work / f"{kind}30hz{load}"
        import_files([f], rig, bags[kind], sample_rate=sample_rate, load=float(load), log=log)
    dur = read_rig_bag(bags["h"]).duration_s
    split = TRAIN_SHARE * dur
    ref_path = work / f"ref{load}.json"
    ref = learn([bags["h"]], rig_name, ref_path, channel, t_to=split, log=log)
    rh = diagnose_rig_bag(bags["h"], rig, ref_path, channel=channel, t_from=split, out_dir=work / f"dh{load}",
                          figures=False, log=log)
    rb = diagnose_rig_bag(bags["b"], rig, ref_path, channel=channel, out_dir=work / f"db{load}",
                          figures=False, log=log)
    flagged = ("WARN", "ERROR")
    deciding: Dict[str, int] = {}
    for w in rb["windows"]:
        if w["level"] in flagged:
            deciding[w["top"]] = deciding.get(w["top"], 0) + 1
    return LoadResult(load, ref.points[0]["n_windows"], len(rh["windows"]),
                      sum(w["level"] in flagged for w in rh["windows"]), len(rb["windows"]),
                      sum(w["level"] in flagged for w in rb["windows"]), deciding,
                      [w["score"] for w in rh["windows"]], [w["score"] for w in rb["windows"]],
                      rb["windows"][0]["limit_warn"])


def run_held_out(data: Path, held: int, work: Path, loads: Sequence[int] = LOADS, channel: str = "all",
                 sample_rate: Optional[float] = None, rig_name: str = "spectraquest") -> Dict[str, int]:
    """Between operating points: a reference from the first 60 % of the healthy files at
    the other loads (interpolated in load, its spread with the leave-one-out error),
    the held-out load's healthy last 40 % and its broken-tooth file diagnosed."""
    from mgs_twin.rig.analysis import AnalysisParams, analyse, channels_of
    from mgs_twin.rig.importer import import_files
    from mgs_twin.rig.recording import read_rig_bag
    from mgs_twin.rig.reference import diagnose_windows, learn_reference
    from mgs_twin.rig.config import load_rig_config
    rig = load_rig_config(rig_name)
    chs = ",".join(channels_of(rig, channel))
    runs = []
    for L in loads:
        for kind in ("h", "b"):
            bag = work / f"{kind}{L}"
            if not bag.exists():
                import_files([data / f"{kind}30hz{L}.csv.gz"], rig, bag, sample_rate=sample_rate, load=float(L),
                             log=lambda s: None)
        if L != held:
            rec = read_rig_bag(work / f"h{L}")
            runs.append((f"h{L}", analyse(rec, rig, chs, AnalysisParams(), None, TRAIN_SHARE * rec.duration_s)[0]))
    ref = learn_reference(runs, rig, chs, load_unit="%")
    out = {}
    for kind in ("h", "b"):
        rec = read_rig_bag(work / f"{kind}{held}")
        ws = analyse(rec, rig, chs, AnalysisParams(), TRAIN_SHARE * rec.duration_s if kind == "h" else None)[0]
        v = diagnose_windows(ws, ref, rig)
        out[kind + "_windows"] = len(v)
        out[kind + "_flagged"] = sum(x.level in ("WARN", "ERROR") for x in v)
        out[kind + "_unknown"] = sum(x.level == "UNKNOWN" for x in v)
    return out


def roc(healthy: Sequence[float], broken: Sequence[float]) -> np.ndarray:
    """(threshold [σ], false-alarm rate, detection rate) rows, thresholds at every score."""
    h, b = np.asarray(healthy, float), np.asarray(broken, float)
    t = np.unique(np.concatenate([h, b, [-np.inf, np.inf]]))[::-1]
    return np.array([(x, np.mean(h >= x), np.mean(b >= x)) for x in t])


def write_roc(results: List[LoadResult], png: Path, md: Path, channel: str, command: str,
              extra: Sequence[str] = ()) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 5.5))
    rows = []
    for r in results:
        c = roc(r.healthy_scores, r.broken_scores)
        ax.plot(c[:, 1], c[:, 2], lw=1, label=f"load {r.load} %")
    allh = [s for r in results for s in r.healthy_scores]
    allb = [s for r in results for s in r.broken_scores]
    c = roc(allh, allb)
    ax.plot(c[:, 1], c[:, 2], "k", lw=2, label="all loads")
    lim = results[0].warn_limit
    fa, dr = float(np.mean(np.array(allh) >= lim)), float(np.mean(np.array(allb) >= lim))
    ax.plot([fa], [dr], "ro", label=f"WARN limit {lim:.2f} σ")
    ax.set_xlabel("false-alarm rate (healthy windows, last 40 %)")
    ax.set_ylabel("detection rate (broken-tooth windows)")
    ax.set_title(f"SpectraQuest gearbox, channel {channel}: gear-mesh score ROC", fontsize=9)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)
    lines = [f"# ROC of the gear-mesh verdict on the SpectraQuest recordings (channel {channel})", "",
             f"Made by `{command}` (studies/real_gearbox.py); figure `{png.name}`.",
             "Score of a window: its largest fault-evidence z against the reference learned on the first "
             "60 % of the healthy file at the same load; healthy windows: the last 40 % of that file; "
             "broken: the whole broken-tooth file.", "",
             "| load | reference windows | healthy windows | false alarms (WARN/ERROR) | broken windows | "
             "detected | deciding indicators |", "|---|---|---|---|---|---|---|"]
    for r in results:
        dec = ", ".join(f"{k} ({v})" for k, v in sorted(r.deciding.items(), key=lambda kv: -kv[1])) or "-"
        lines.append(f"| {r.load} % | {r.train_windows} | {r.healthy_windows} | {r.false_alarms} "
                     f"({100 * r.false_alarm_share:.1f} %) | {r.broken_windows} | {r.detected} "
                     f"({100 * r.detected_share:.1f} %) | {dec} |")
    lines += ["", "Pooled over the loads (threshold on the score, σ):", "",
              "| threshold [σ] | false-alarm rate | detection rate |", "|---|---|---|"]
    for x in sorted((2.0, 3.0, lim, 4.0, 5.0, 6.0, 8.0, 10.0)):
        lines.append(f"| {x:.2f} | {np.mean(np.array(allh) >= x):.3f} | {np.mean(np.array(allb) >= x):.3f} |")
    md.write_text("\n".join(lines + list(extra)) + "\n")


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--loads", type=int, nargs="+", default=list(LOADS))
    ap.add_argument("--channel", nargs="+", default=["all"],
                    help="channel specs, each studied on its own: a name, names joined by ',', or 'all' "
                         "(one verdict over every channel; the default); the ROC is of the first")
    ap.add_argument("--sample-rate", type=float)
    ap.add_argument("--roc", type=Path, help="write the ROC PNG here (and its table beside it, .md)")
    a = ap.parse_args(argv)
    if not a.data.is_dir():
        print(f"real_gearbox: no data folder {a.data} (see ../shared/data/README.md)", file=sys.stderr)
        return 2
    summary = []
    first: List[LoadResult] = []
    with tempfile.TemporaryDirectory() as tmp:
        for ch in a.channel:
            results = []
            for load in a.loads:
                work = Path(tmp) / ch
                work.mkdir(exist_ok=True)
                r = run_load(a.data, load, work, ch, a.sample_rate)
                results.append(r)
                dec = ", ".join(f"{k} ({v})" for k, v in sorted(r.deciding.items(), key=lambda kv: -kv[1])) or "none"
                print(f"channel {ch}, load {load:2d} %: reference {r.train_windows} windows; healthy last 40 %: "
                      f"{r.false_alarms}/{r.healthy_windows} false alarms ({100 * r.false_alarm_share:.1f} %); "
                      f"broken tooth: {r.detected}/{r.broken_windows} detected ({100 * r.detected_share:.1f} %); "
                      f"deciding: {dec}", flush=True)
            fa = sum(r.false_alarms for r in results) / sum(r.healthy_windows for r in results)
            det = float(np.mean([r.detected_share for r in results]))
            print(f"channel {ch}, all loads: false alarms {100 * fa:.1f} % of healthy windows (limit 5 %); "
                  f"detected share averaged over loads {100 * det:.1f} % (aim >= 50 %); WARN limit "
                  f"{results[0].warn_limit:.2f} σ (3 σ family-wise)")
            summary.append(f"| {ch} | " + " | ".join(
                f"{100 * r.false_alarm_share:.1f} / {100 * r.detected_share:.1f}" for r in results)
                + f" | {100 * fa:.1f} / {100 * det:.1f} |")
            if not first:
                first = results
        held_lines = []
        hw = Path(tmp) / "held_out"
        hw.mkdir()
        for held in a.loads[1:-1]:
            o = run_held_out(a.data, held, hw, a.loads, a.channel[0], a.sample_rate)
            line = (f"held-out load {held} % (reference from the other loads, interpolated): healthy last 40 %: "
                    f"{o['h_flagged']}/{o['h_windows']} false alarms, {o['h_unknown']} UNKNOWN; broken tooth: "
                    f"{o['b_flagged']}/{o['b_windows']} detected")
            print(f"channel {a.channel[0]}, {line}", flush=True)
            held_lines.append(f"- {line}")
    if a.roc:
        cmd = "python studies/real_gearbox.py " + " ".join(argv if argv is not None else sys.argv[1:])
        extra = ["", f"Between operating points (channel {a.channel[0]}; the reference interpolated in load, "
                 "its spread with the leave-one-out interpolation error):", ""] + held_lines + [
                 "", "Per channel spec (false-alarm % / detected %, same procedure; 'all' is one verdict over "
                 "the four channels; the angle track is from channel a1's mesh line, speed.channel of the "
                 "rig config):", "",
                 "| channel | " + " | ".join(f"load {x} %" for x in a.loads) + " | all loads |",
                 "|---|" + "---|" * (len(a.loads) + 1)] + summary
        write_roc(first, a.roc, a.roc.with_suffix(".md"), a.channel[0], cmd.strip(), extra)
        print(f"ROC written to {a.roc} and {a.roc.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
