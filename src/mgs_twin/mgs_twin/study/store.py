"""A study's output folder: manifest, one Parquet part per finished run, the table.

Layout of ``OUT``::

    manifest.json               the study (name, source, text), its design hash, run count,
                                software version of the first session
    parts/run-000012-<key>.parquet   one run's rows, written when it finishes (atomically:
                                a temporary file renamed), so a killed study loses only
                                the runs in flight
    errors/run-000012-<key>.txt one failed run's error (retried on resume)
    table.parquet               every part, sorted by (run, window), columns in a fixed
                                order (indicators in the monitor's order): written when every run is done

A folder whose manifest holds another design hash is refused
(:class:`StudyFolderError`), so results of two designs never mix; a run is
done when its part exists under its index and key.
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Dict, Iterable

from .design import Study, StudyError
from .runner import META_COLUMNS, RUN_COLUMNS, SUMMARY_COLUMNS, WINDOW_COLUMNS

MANIFEST = "manifest.json"
TABLE = "table.parquet"
_PART = re.compile(r"^run-(\d{6})-([0-9a-f]{16})\.parquet$")


class StudyFolderError(StudyError):
    """An output folder that holds another study (or is not a folder)."""


def part_name(index: int, key: str) -> str:
    return f"run-{index:06d}-{key}.parquet"


class StudyStore:
    """The output folder of one study (module docstring)."""

    def __init__(self, out_dir: Path, study: Study):
        self.dir = Path(out_dir)
        self.study = study
        self.parts = self.dir / "parts"
        self.errors = self.dir / "errors"
        self.bags = self.dir / "bags"

    def check(self) -> bool:
        """Raise StudyFolderError unless the folder is new, empty or holds this study (writes
        nothing); returns True when it holds this study (a resume)."""
        if self.dir.exists() and not self.dir.is_dir():
            raise StudyFolderError(f"--out {self.dir}: exists and is not a folder")
        manifest = self.dir / MANIFEST
        want = self.study.design_hash
        if manifest.is_file():
            try:
                have = json.loads(manifest.read_text())
            except (OSError, ValueError) as exc:
                raise StudyFolderError(f"{manifest}: unreadable manifest ({exc}); use another --out") from None
            if have.get("design_hash") != want:
                raise StudyFolderError(
                    f"--out {self.dir}: holds another design (study {have.get('name')!r} from "
                    f"{have.get('source')!r}, design hash {str(have.get('design_hash'))[:12]}, this one "
                    f"{want[:12]}); its results are kept: use another --out for this design")
            return True
        if self.dir.is_dir() and any(self.dir.iterdir()):
            raise StudyFolderError(f"--out {self.dir}: a non-empty folder without a study manifest; "
                                   f"use an empty or new folder")
        return False

    def open(self, software_version: str = "") -> bool:
        """Create the folder or check that it holds this study; returns True when resuming."""
        manifest = self.dir / MANIFEST
        if self.check():
            self.parts.mkdir(exist_ok=True)
            have = json.loads(manifest.read_text())
            if software_version and have.get("software_version") not in ("", software_version):
                import sys
                print(f"note: {self.dir} was started with software {have.get('software_version')}, "
                      f"now {software_version}: runs done then are kept", file=sys.stderr)
            return True
        want = self.study.design_hash
        self.dir.mkdir(parents=True, exist_ok=True)
        _atomic_write(manifest, json.dumps({        # first: a folder with anything in it has its manifest
            "name": self.study.name, "source": self.study.source, "design_hash": want,
            "runs": len(self.study.runs), "columns": list(self.study.columns),
            "software_version": software_version, "study": self.study.text}, indent=1).encode())
        self.parts.mkdir(exist_ok=True)
        return False

    def done(self) -> Dict[int, Path]:
        """Finished runs: index -> part file (only parts matching this study's keys)."""
        keys = {r.index: r.key for r in self.study.runs}
        out = {}
        if self.parts.is_dir():
            for p in self.parts.iterdir():
                m = _PART.match(p.name)
                if m and keys.get(int(m.group(1))) == m.group(2):
                    out[int(m.group(1))] = p
        return out

    def write_part(self, index: int, key: str, data: bytes) -> Path:
        path = self.parts / part_name(index, key)
        _atomic_write(path, data)
        err = self.errors / f"run-{index:06d}-{key}.txt"
        if err.exists():
            err.unlink()
        return path

    def write_error(self, index: int, key: str, message: str) -> Path:
        self.errors.mkdir(exist_ok=True)
        path = self.errors / f"run-{index:06d}-{key}.txt"
        _atomic_write(path, message.encode())
        return path

    def assemble(self) -> Path:
        """Write ``table.parquet`` from every part (all runs must be done)."""
        done = self.done()
        missing = [r.index for r in self.study.runs if r.index not in done]
        if missing:
            raise StudyError(f"{self.dir}: {len(missing)} runs not done yet (first: {missing[:5]})")
        table = combine(done[r.index] for r in self.study.runs)
        table = order_columns(table, self.study.columns)
        import pyarrow.parquet as pq
        tmp = self.dir / (TABLE + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, self.dir / TABLE)
        return self.dir / TABLE


def combine(paths: Iterable[Path]):
    """The parts' rows in one table, sorted by (run, window); units kept as field metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    tables, units = [], {}
    for p in paths:
        t = pq.read_table(p)
        for f in t.schema:
            if f.metadata and b"unit" in f.metadata:
                units.setdefault(f.name, f.metadata[b"unit"].decode())
        tables.append(t.replace_schema_metadata(None).cast(pa.schema([f.remove_metadata() for f in t.schema])))
    table = pa.concat_tables(tables, promote_options="permissive")
    table = table.sort_by([("run", "ascending"), ("window", "ascending")])
    fields = [f.with_metadata({"unit": units[f.name]}) if f.name in units else f for f in table.schema]
    return table.cast(pa.schema(fields))


def order_columns(table, parameter_columns: Iterable[str]):
    """Columns in the documented order (runner module docstring); the indicators after them
    in the order the monitor first gives them (over the runs in order)."""
    params = list(parameter_columns)
    fixed = list(META_COLUMNS) + params + list(RUN_COLUMNS) + list(WINDOW_COLUMNS)
    names = table.column_names
    levels = sorted(n for n in names if n.startswith("level.")) + [n for n in ("crack_estimate",) if n in names]
    summary = [n for n in SUMMARY_COLUMNS if n in names]
    head = [n for n in fixed if n in names] + levels + summary
    rest = [n for n in names if n not in head]
    return table.select(head + rest)


def read_table(path: Path):
    """A study table (``table.parquet``, or a study folder: its table, else its parts so far)."""
    import pyarrow.parquet as pq
    path = Path(path)
    if path.is_dir():
        if (path / TABLE).is_file():
            path = path / TABLE
        else:
            parts = sorted((path / "parts").glob("run-*.parquet")) if (path / "parts").is_dir() else []
            if not parts:
                raise StudyError(f"{path}: neither {TABLE} nor finished runs (parts/) in this folder")
            return combine(parts)
    if not path.is_file():
        raise StudyError(f"{path}: no such study table")
    try:
        return pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several types for a bad file
        raise StudyError(f"{path}: not a Parquet table ({type(exc).__name__}: {exc})") from None


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
