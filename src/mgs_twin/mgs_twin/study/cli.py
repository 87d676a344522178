"""``mgs study``: studies of the batch twin at scale on Dask (thin over :mod:`.api`).

    mgs study FILE.yaml [--out DIR] [--workers N | --scheduler ADDRESS | --serial]
                        [--connect-timeout S] [--min-workers N] [--max-runs N] [--yes]
    mgs study plot TABLE --x PARAM --y INDICATOR [--color PARAM] [-o PNG] [--all-windows]
    mgs study baselines TABLE [--out DIR]     # the baseline files from a baseline study's table

Exit codes as every ``mgs`` verb: 0 done, 1 some runs failed (named; a second
``mgs study`` retries them), 2 bad input or refused before anything ran (the
study file's field and value, a design over ``--max-runs`` without ``--yes``,
an unreachable scheduler, an output folder of another design).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List

from .design import DEFAULT_MAX_RUNS, StudyError
from .execute import DEFAULT_CONNECT_TIMEOUT_S


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not 0 < v < 1e6:
        raise argparse.ArgumentTypeError(f"must be positive (and below 10^6 s), got {text!r}")
    return v


def _run_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mgs study", description="run a study file's design of batch-twin "
                                "runs on Dask; one Parquet table, one row per run and window "
                                "(mgs study plot ..., mgs study baselines ...: see their --help)")
    p.add_argument("file", type=Path, help="study YAML (mgs_twin/study/design.py documents it; "
                   "ros2_ws/studies/ has examples)")
    p.add_argument("--out", type=Path, help="output folder (default build/studies/<name>); a study "
                   "killed or failed half-way resumes in it")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, metavar="N",
                       help="local Dask cluster of N worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (dask scheduler; dask worker ADDRESS)")
    where.add_argument("--serial", action="store_true", help="every run in this process, no Dask")
    p.add_argument("--connect-timeout", type=_positive_float, default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                   help=f"seconds to reach --scheduler and see --min-workers (default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    p.add_argument("--min-workers", type=_positive_int, default=1, metavar="N",
                   help="with --scheduler: wait for N workers before submitting (default 1)")
    p.add_argument("--max-runs", type=_positive_int, default=DEFAULT_MAX_RUNS, metavar="N",
                   help=f"refuse a design of more runs without --yes (default {DEFAULT_MAX_RUNS})")
    p.add_argument("--yes", action="store_true", help="run a design larger than --max-runs")
    return p


def _plot_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mgs study plot", description="an indicator of a study's table "
                                "against a parameter, coloured by another, as PNG")
    p.add_argument("table", type=Path, help="table.parquet, or a study's output folder")
    p.add_argument("--x", required=True, metavar="PARAM", help="column on the x axis (e.g. speed_rpm)")
    p.add_argument("--y", required=True, metavar="INDICATOR", help="column on the y axis (e.g. vib.fm4)")
    p.add_argument("--color", metavar="PARAM", help="column that colours the points (e.g. crack)")
    p.add_argument("-o", "--out", type=Path, help="PNG file (default: <y>_vs_<x>.png beside the table)")
    p.add_argument("--all-windows", action="store_true", help="every valid window, not only the steady ones")
    return p


def _baselines_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mgs study baselines", description="healthy_baseline.json and "
                                "crack_calibration.json from a baseline study's table (designs "
                                "'healthy' and 'crack', ros2_ws/studies/baseline.yaml)")
    p.add_argument("table", type=Path, help="table.parquet, or the study's output folder")
    p.add_argument("--out", type=Path, required=True, help="folder for the two files")
    return p


def _parse(parser: argparse.ArgumentParser, argv: List[str]):
    try:
        return parser.parse_args(argv), None
    except SystemExit as exc:
        return None, (exc.code if isinstance(exc.code, int) else 2)


def main_study(argv: List[str]) -> int:
    """``mgs study ...``: returns the exit code (module docstring)."""
    argv = list(argv)
    if argv and argv[0] == "--":        # mgs_twin.cli passes the verb's arguments after "--"
        argv = argv[1:]
    if argv and argv[0] == "plot":
        a, rc = _parse(_plot_parser(), argv[1:])
        if a is None:
            return rc
        from .plot import plot_table
        from .store import read_table
        try:
            table = read_table(a.table)
            base = a.table if a.table.is_dir() else a.table.parent
            out = a.out or base / f"{a.y}_vs_{a.x}{'_by_' + a.color if a.color else ''}.png"
            print(plot_table(table, a.x, a.y, a.color, out, all_windows=a.all_windows))
        except StudyError as exc:
            print(f"mgs study plot: {exc}", file=sys.stderr)
            return 2
        return 0
    if argv and argv[0] == "baselines":
        a, rc = _parse(_baselines_parser(), argv[1:])
        if a is None:
            return rc
        from .baseline import tables_from_study
        from .store import read_table
        try:
            tables_from_study(read_table(a.table), a.out)
        except StudyError as exc:
            print(f"mgs study baselines: {exc}", file=sys.stderr)
            return 2
        return 0
    a, rc = _parse(_run_parser(), argv)
    if a is None:
        return rc
    from .api import run_study_file
    try:
        store, outcome, table = run_study_file(
            a.file, a.out, serial=a.serial, scheduler=a.scheduler, workers=a.workers,
            connect_timeout_s=a.connect_timeout, min_workers=a.min_workers, max_runs=a.max_runs, yes=a.yes)
    except StudyError as exc:
        print(f"mgs study: {exc}", file=sys.stderr)
        return 2
    n = len(store.study.runs)
    rate = len(outcome.computed) / outcome.wall_s if outcome.wall_s > 0 else 0.0
    where = "in this process" if a.serial else f"on {outcome.workers} Dask workers"
    print(f"study {store.study.name!r}: {n} runs ({len(outcome.computed)} computed now {where}, "
          f"{outcome.skipped} already done) in {outcome.wall_s:.1f} s wall ({rate:.2f} runs/s)")
    if outcome.failed:
        first = sorted(outcome.failed.items())[:5]
        for i, msg in first:
            print(f"  run {i} ({store.study.runs[i].label()}) failed: {msg}", file=sys.stderr)
        print(f"mgs study: {len(outcome.failed)} of {n} runs failed (errors in {store.errors}); "
              f"running the same command again retries them", file=sys.stderr)
        return 1
    import pyarrow.parquet as pq
    rows = pq.ParquetFile(table).metadata.num_rows
    print(f"table: {table} ({rows} rows: one per run and window)")
    return 0
