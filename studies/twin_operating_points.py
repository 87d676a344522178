"""Issue 12, part B: the gear-mesh diagnosis of the twin's own recordings at random operating points.

    python studies/twin_operating_points.py [--points 20] [--seed 12] [--windows 12]
        [--reference twin|table] [--cracks 0.1 0.25 0.5 0.75] [--out DIR] [--point RPM NM ...]

Draws ``--points`` operating points at random (seeded) over 300-1800 rpm ×
1-9 N*m, none on the shipped grid (500/1000/1500 rpm × 2/5/8 N*m), runs the
batch twin at each healthy and with each crack depth, diagnoses every run as
``mgs diagnose BAG`` does (mgs_twin.diagnosis.study), and prints:

* the false alarms: gear-mesh WARN/ERROR windows among the healthy steady windows;
* the detection: points whose 50 % crack run has a majority of WARN/ERROR windows;
* the crack estimate at 50 % and 75 % against the truth (within ±0.15);
* ROC curves of the gear-mesh statistic (largest fault score) per crack depth,
  as a markdown table and, with ``--out``, a PNG ``twin_roc.png`` and ``twin_roc.md``.

``--reference table`` scores against the shipped table instead (the problem
this replaces: interpolation error read as a fault).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=20)
    ap.add_argument("--seed", type=int, default=12, help="seed of the operating points")
    ap.add_argument("--windows", type=int, default=12, help="steady windows per run")
    ap.add_argument("--reference", choices=("twin", "table"), default="twin")
    ap.add_argument("--cracks", type=float, nargs="+", default=[0.1, 0.25, 0.5, 0.75])
    ap.add_argument("--out", type=Path, help="folder for twin_roc.png and twin_roc.md")
    ap.add_argument("--point", type=float, nargs=2, action="append", metavar=("RPM", "NM"),
                    help="this operating point instead of random ones (repeatable)")
    ap.add_argument("--part", metavar="I/N", help="run only the I-th of N shares of the points (1-based) and "
                    "write the per-window results to --save (merge the shares with --merge)")
    ap.add_argument("--save", type=Path, help="JSON file of the per-window results")
    ap.add_argument("--merge", type=Path, nargs="+", help="print the figures of saved shares, run nothing")
    a = ap.parse_args(argv)

    from mgs_twin.diagnosis.baselines import load_shipped
    from mgs_twin.diagnosis.study import draw_points, roc, run_study, verdict_rates

    load = os.getloadavg()[0]
    pts = [tuple(p) for p in a.point] if a.point else draw_points(a.points, a.seed)
    table = load_shipped()[0] if a.reference == "table" else None
    print(f"{len(pts)} operating points (seed {a.seed}), reference: "
          f"{'the shipped table' if table is not None else 'the twin at the measured point'}; "
          f"load average {load:.1f} at the start")
    cracks = [0.0] + [c for c in a.cracks if c > 0]
    from mgs_twin.diagnosis.study import StudyResult, load_result, save_result
    if a.merge:
        res = StudyResult()
        for f in a.merge:
            part = load_result(f)
            res.runs += part.runs
            res.wall_s += part.wall_s
            res.bag_sim_s += part.bag_sim_s
            res.costs += part.costs
        pts = sorted({(r.rpm, r.load) for r in res.runs})
        cracks = sorted({r.crack for r in res.runs})
    else:
        if a.part:
            i, n = (int(x) for x in a.part.split("/"))
            pts = pts[i - 1::n]
        res = run_study(pts, cracks=cracks, windows=a.windows, table=table, save=a.save)
        if a.save:
            save_result(res, a.save)
            print(f"saved {a.save}")
    healthy = res.at(0.0)
    n_h = sum(l != "UNKNOWN" for r in healthy for l in r.levels)     # diagnosed steady windows
    fa = sum(l in ("WARN", "ERROR") for r in healthy for l in r.levels)
    print(f"\nhealthy: {fa} false-alarm windows (gear mesh WARN/ERROR) of {n_h} steady windows "
          f"at {len(healthy)} points diagnosed; UNKNOWN (settling, not diagnosed) "
          f"{sum(l == 'UNKNOWN' for r in healthy for l in r.levels)}")
    for c in cracks[1:]:
        runs = res.at(c)
        det = [r for r in runs if r.levels and sum(l in ("WARN", "ERROR") for l in r.levels)
               > sum(l != "UNKNOWN" for l in r.levels) / 2]
        fa_w, det_w = verdict_rates(res, c)
        est = [(r, r.summary["crack_estimate"]) for r in runs]
        ok = [e for _, e in est if e is not None and abs(e - c) <= 0.15]
        print(f"crack {c:.2f}: detected (majority of windows WARN/ERROR) at {len(det)}/{len(runs)} points "
              f"({100 * len(det) / max(len(runs), 1):.0f} %), {100 * det_w:.1f} % of windows; crack estimate within "
              f"±0.15 at {len(ok)}/{len(runs)} points; estimates "
              + ", ".join("-" if e is None else f"{e:.2f}" for _, e in est))
    # ROC: the statistic is the largest fault score; the verdict's WARN limit is the Šidák-corrected 3 σ
    from mgs_monitor.diagnosis import family_limit
    m = int(np.median([s[1] for r in res.runs for s in r.scores if s[1] > 0] or [1]))
    z_warn = family_limit(3.0, m)
    grid = np.array(sorted({*np.linspace(-2, 12, 29), z_warn}, reverse=True) + [-np.inf])
    lines = ["| threshold z | false-alarm rate | " + " | ".join(f"detection at {c:g}" for c in cracks[1:]) + " |",
             "|---|---|" + "---|" * len(cracks[1:])]
    curves = {}
    for c in cracks[1:]:
        _, f, d = roc(res, c, grid)
        curves[c] = (f, d)
    for i, t in enumerate(grid):
        tag = f"{t:.2f}" + (" (WARN limit)" if t == z_warn else "")
        lines.append(f"| {tag} | {curves[cracks[1]][0][i]:.4f} | "
                     + " | ".join(f"{curves[c][1][i]:.3f}" for c in cracks[1:]) + " |")
    table_md = "\n".join(lines)
    print(f"\nROC of the gear-mesh statistic (largest one-sided fault score over {m} fault indicators; "
          f"verdict WARN at z >= {z_warn:.2f}), {n_h} healthy windows:\n" + table_md)
    costs = res.costs or [(r.sim_s, r.wall_s) for r in res.references]
    sim = sum(c[0] for c in costs)
    print(f"\ncost: {len(costs)} references, {sim:.0f} s of batch twin in {sum(c[1] for c in costs):.0f} s wall "
          f"({sim / max(res.bag_sim_s, 1e-9):.2f} s of batch twin per s of recording, all depths); study wall "
          f"{res.wall_s:.0f} s; load average {os.getloadavg()[0]:.1f} at the end")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        md = (f"# ROC of the gear-mesh verdict on twin data (issue 12)\n\n"
              f"`python studies/twin_operating_points.py --points {a.points} --seed {a.seed} --windows {a.windows} "
              f"--out {a.out}` (or its --part shares merged): {len(pts)} random operating points over 300-1800 rpm × 1-9 N*m (none on the "
              f"grid), reference: the twin's healthy prediction at the measured point, {n_h} healthy steady "
              f"windows.  Statistic: the largest one-sided score of the gear-mesh fault indicators; the "
              f"verdict is WARN at z >= {z_warn:.2f} (3 σ Šidák-corrected over {m}).\n\n{table_md}\n")
        (a.out / "twin_roc.md").write_text(md)
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        for c in cracks[1:]:
            _, f, d = roc(res, c)
            ax.step(f, d, where="post", label=f"crack {c:g}")
            fv, dv = verdict_rates(res, c)
            ax.plot([fv], [dv], "o", color=ax.lines[-1].get_color())
        ax.set_xscale("symlog", linthresh=1e-3)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("false-alarm rate (healthy windows)")
        ax.set_ylabel("detection rate (cracked windows)")
        ax.set_title(f"gear-mesh verdict, twin at {len(pts)} random points\n(dots: the WARN verdict)", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(a.out / "twin_roc.png", dpi=120)
        print(f"wrote {a.out / 'twin_roc.png'} and {a.out / 'twin_roc.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
