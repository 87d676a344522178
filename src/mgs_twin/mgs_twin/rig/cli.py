"""The rig verbs of ``mgs`` (thin over importer / reference; added to cli.py's parser).

    mgs bag import FILE... --rig CONFIG -o BAG [--sample-rate HZ] [--load L]
    mgs baseline learn BAG... [--rig CONFIG] -o FILE [--channel NAME] [--from S] [--to S]
    mgs diagnose BAG [--rig CONFIG] --baseline FILE [--channel NAME] [--from S] [--to S]

Without --rig the description ``mgs bag import`` stored in the (first) bag is used.

Exit codes as cli.py: 0 success, 2 bad input (named).
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional


def add_import_parser(bag_sub) -> None:
    bi = bag_sub.add_parser("import", help="DAQ files (CSV, gzip'd CSV, WAV, .mat) -> a bag of the rig's topics")
    bi.add_argument("files", nargs="+", type=Path, metavar="FILE")
    bi.add_argument("--rig", required=True, metavar="CONFIG", help="rig description (YAML or shipped name)")
    bi.add_argument("-o", "--out", required=True, type=Path, metavar="BAG", help="new bag folder")
    bi.add_argument("--sample-rate", type=float, metavar="HZ", help="sample rate [Hz] (default: the file's, else the config's)")
    bi.add_argument("--load", type=float, metavar="L", help="nominal load, in the config's recording.load_unit (default: none)")


def add_baseline_parser(sub) -> None:
    b = sub.add_parser("baseline", help="healthy references from a rig's own recordings")
    bs = b.add_subparsers(dest="baseline_verb", required=True)
    bl = bs.add_parser("learn", help="learn a healthy reference from healthy rig bags")
    bl.add_argument("bags", nargs="+", type=Path, metavar="BAG")
    bl.add_argument("--rig", metavar="CONFIG", help="rig description (default: the one stored in the bag at import)")
    bl.add_argument("-o", "--out", required=True, type=Path, metavar="FILE")
    bl.add_argument("--channel", metavar="NAME", help="vibration channel, several joined by ',', or 'all' "
                    "(default: all, one verdict over every channel)")
    bl.add_argument("--from", dest="t_from", type=float, metavar="S", help="use windows from S s on (default: the start)")
    bl.add_argument("--to", dest="t_to", type=float, metavar="S", help="use windows up to S s (default: the end)")


def add_diagnose_options(d) -> None:
    d.add_argument("--rig", metavar="CONFIG", help="a rig bag: the rig's description (default: the one the bag stores)")
    d.add_argument("--baseline", type=Path, metavar="FILE",
                   help="a rig bag: its learned healthy reference (mgs baseline learn); a twin bag: a reference "
                        "table instead of the twin's healthy prediction at each measured operating point "
                        "(default: that prediction)")
    d.add_argument("--channel", metavar="NAME", help="a rig bag: the vibration channel(s) (default: the "
                   "reference's)")
    d.add_argument("--from", dest="t_from", type=float, metavar="S", help="from S s after the first sample (default: the start)")
    d.add_argument("--to", dest="t_to", type=float, metavar="S", help="up to S s after the first sample (default: the end)")


def _errors():
    from ..bag import BagError
    from mgs_twin.rig.config import RigConfigError
    from .importer import ImportError_
    from .recording import RecordingError
    from .reference import ReferenceError
    from mgs_monitor.speed import SpeedEstimateError
    return (BagError, RigConfigError, ImportError_, RecordingError, ReferenceError, SpeedEstimateError,
            FileNotFoundError, ValueError)


def rig_of(rig_name: Optional[str], bag: Path):
    """The rig config named, or the one ``mgs bag import`` stored in the bag."""
    from ..bag import info
    from mgs_twin.rig.config import load_rig_config, parse_rig_config
    from .importer import METADATA_NAME
    if rig_name is not None:
        return load_rig_config(rig_name)
    text = info(bag).metadata.get(METADATA_NAME, {}).get("rig_config")
    if not text:
        raise ValueError(f"{Path(bag).name}: the bag stores no rig description: give --rig CONFIG")
    return parse_rig_config(text, source=f"{Path(bag).name} (the rig config stored at import)")


def learn(bags: List[Path], rig_name: Optional[str], out: Path, channel: Optional[str] = None,
          t_from: Optional[float] = None, t_to: Optional[float] = None, log=print):
    """``mgs baseline learn`` as a function: analyse each bag, learn, save; returns the reference."""
    from .analysis import AnalysisParams, analyse
    from .recording import read_rig_bag
    from .reference import learn_reference
    rig = rig_of(rig_name, bags[0])
    ch = channel or "all"
    if ch == "all":
        ch = ",".join(c.name for c in rig.vibration_channels)
    runs, unit = [], None
    for b in bags:
        rec = read_rig_bag(b)
        if unit is not None and rec.load_unit != unit:
            raise ValueError(f"{rec.bag}: load unit {rec.load_unit!r}, the other bags' is {unit!r}")
        unit = rec.load_unit
        ws, track, _ = analyse(rec, rig, ch, AnalysisParams(), t_from, t_to)
        log(f"  {rec.bag}: {len(ws)} windows, load {rec.load} {rec.load_unit}, {track.samples_per_rev:.2f} samples/rev")
        runs.append((rec.bag, ws))
    ref = learn_reference(runs, rig, ch, AnalysisParams(), load_unit=unit or "")
    ref.save(out)
    log(f"reference of rig {rig.name!r} channel {ch} ({len(ref.points)} operating point(s), "
        f"{sum(p['n_windows'] for p in ref.points)} windows) written to {out}")
    return ref


def main_rig(a) -> int:
    """Run a rig verb; returns the exit code (bad input: a message on stderr, 2)."""
    try:
        if a.verb == "bag" and a.bag_verb == "import":
            from mgs_twin.rig.config import load_rig_config
            from .importer import import_files
            import_files(a.files, load_rig_config(a.rig), a.out, sample_rate=a.sample_rate, load=a.load)
            return 0
        if a.verb == "baseline":
            learn(a.bags, a.rig, a.out, a.channel, a.t_from, a.t_to)
            return 0
        if a.verb == "diagnose":
            if a.baseline is None:
                raise ValueError(f"{a.bag}: a rig bag is diagnosed against its own healthy reference: give "
                                 f"--baseline FILE (mgs baseline learn makes one) and --rig CONFIG unless the "
                                 f"bag stores it")
            from .reference import diagnose_rig_bag
            diagnose_rig_bag(a.bag, rig_of(a.rig, a.bag), a.baseline, channel=a.channel, t_from=a.t_from,
                             t_to=a.t_to, out_dir=a.out, figures=not a.no_figures)
            return 0
    except _errors() as exc:
        print(f"mgs {a.verb}: {exc}", file=sys.stderr)
        return 2
    return 1
