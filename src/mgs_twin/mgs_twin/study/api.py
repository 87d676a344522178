"""The library behind ``mgs study`` (the CLI in :mod:`.cli` is thin over it)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Optional, TextIO, Tuple

import yaml

from .design import DEFAULT_MAX_RUNS, Study, StudyError, load_study, parse_study
from .execute import DEFAULT_CONNECT_TIMEOUT_S, Outcome, run_study
from .store import StudyStore


def default_out(study: Study) -> Path:
    """``build/studies/<name>`` under the current folder (build/ is not committed)."""
    return Path("build") / "studies" / study.name


def baseline_study_file() -> Path:
    """The shipped baseline study (``ros2_ws/studies/baseline.yaml``): what ``mgs sweep`` runs."""
    from ..shipped import shipped_path
    return shipped_path("studies") / "baseline.yaml"


def check_size(study: Study, max_runs: int = DEFAULT_MAX_RUNS, yes: bool = False) -> None:
    """Refuse a study of more than ``max_runs`` runs unless ``yes`` (StudyError)."""
    if len(study.runs) > max_runs and not yes:
        raise StudyError(f"{study.source}: the design has {len(study.runs)} runs, more than the limit of "
                         f"{max_runs} (--max-runs): pass --yes to run it anyway")


def run_study_file(path: Path, out: Optional[Path] = None, *, serial: bool = False,
                   scheduler: Optional[str] = None, workers: Optional[int] = None,
                   connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S, min_workers: int = 1,
                   max_runs: int = DEFAULT_MAX_RUNS, yes: bool = False, study: Optional[Study] = None,
                   stream: Optional[TextIO] = None,
                   log: Callable[[str], None] = lambda s: print(s, file=sys.stderr)
                   ) -> Tuple[StudyStore, Outcome, Optional[Path]]:
    """Validate, run (or resume) and assemble a study; returns (store, outcome, table path or
    None when some runs failed). Everything that can be refused is refused before a run starts."""
    study = study if study is not None else load_study(path)
    check_size(study, max_runs, yes)
    store = StudyStore(out if out is not None else default_out(study), study)
    outcome = run_study(store, serial=serial, scheduler=scheduler, workers=workers,
                        connect_timeout_s=connect_timeout_s, min_workers=min_workers, stream=stream, log=log)
    if outcome.failed:
        return store, outcome, None
    return store, outcome, store.assemble()


def with_duration(study_file: Path, duration_s: float) -> Study:
    """The study of ``study_file`` with every run ``duration_s`` long."""
    from ..guard.inputs import read_text_file
    raw = yaml.safe_load(read_text_file(Path(study_file), "study file", StudyError))
    raw["duration_s"] = float(duration_s)
    return parse_study(yaml.safe_dump(raw, sort_keys=False), source=f"{study_file} (duration {duration_s:g} s)")


def sweep(out_dir: Path, duration_s: float = 3.0, work: Optional[Path] = None, serial: bool = False,
          workers: Optional[int] = None, study_file: Optional[Path] = None, stream: Optional[TextIO] = None,
          log=print) -> Tuple[Path, Path]:
    """``mgs sweep``: the baseline study (``study_file``, default the shipped
    ``ros2_ws/studies/baseline.yaml``) at ``duration_s`` per run (in ``work``, resumable;
    default ``build/studies/baseline_<duration>s``), then the two baseline files into
    ``out_dir`` (mgs_twin.study.baseline)."""
    from .baseline import tables_from_study
    from .store import read_table
    study_file = Path(study_file) if study_file is not None else baseline_study_file()
    study = with_duration(study_file, duration_s)
    work = Path(work) if work is not None else Path("build") / "studies" / f"{study.name}_{duration_s:g}s"
    store, outcome, table = run_study_file(study_file, work, serial=serial, workers=workers, study=study,
                                           stream=stream)
    if table is None:
        raise StudyError(f"{len(outcome.failed)} runs of the baseline study failed (see {store.errors}); "
                         f"nothing written to {out_dir}")
    return tables_from_study(read_table(table), out_dir, log=log)
