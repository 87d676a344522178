"""The ``mgs paper`` and ``mgs detectability`` verbs: argument parsing over :mod:`.study` and
:mod:`.detectability_map` (thin: every number comes from the api)."""
from __future__ import annotations

import sys
from pathlib import Path


def add_paper_parsers(sub) -> None:
    pp = sub.add_parser("paper", help="run the paper's Section 3-4 study; write its figures and claim page")
    pp.add_argument("--out", type=Path, default=Path("docs/paper"), help="folder (default: docs/paper)")
    pp.add_argument("--quick", action="store_true", help="short runs and two variants (a smoke test)")
    pp.add_argument("--duration", type=float, metavar="S", help="simulated seconds per run (default 4; 2.2 with --quick)")
    dm = sub.add_parser("detectability", help="map what the motor current and the vibration can detect")
    dm.add_argument("--out", type=Path, default=Path("docs"), help="folder of the page and plot (default: docs)")
    dm.add_argument("--quick", action="store_true", help="a small grid with short runs (a smoke test)")
    dm.add_argument("--table", type=Path, help="where to write the package-data table "
                    "(default: the shipped one, ros2_ws/baselines/current_detectability.json; full grid only)")


def main_paper(a) -> int:
    if a.out.exists() and not a.out.is_dir():
        print(f"mgs {a.verb}: --out {a.out}: exists and is not a folder", file=sys.stderr)
        return 2
    if a.verb == "paper":
        from .study import run_paper
        if a.duration is not None and not (a.duration > 1.2):
            print(f"mgs paper: --duration {a.duration}: must be > 1.2 s (the analysis starts at 1 s)",
                  file=sys.stderr)
            return 2
        run_paper(a.out, quick=a.quick, duration_s=a.duration)
        return 0
    from .detectability_map import run_map
    run_map(a.out, quick=a.quick, table=a.table)
    return 0
