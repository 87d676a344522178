"""The shipped healthy baseline and crack calibration, from a study's table.

``ros2_ws/studies/baseline.yaml`` is what ``mgs sweep`` runs: design
``healthy`` (speed x load x noise seed, crack 0) and design ``crack`` (ladder
speed x ladder load x crack depth x noise seed; depth 0 may be left out at a
point of the healthy grid: its healthy runs are used), 3 s per run, windows before
0.8 s not fed, no diagnosis. :func:`tables_from_study` gathers the steady
windows' indicators from the study's table (``steady``: valid and not
transient, the sweep's rule), per operating point in run order, and writes
the two files with :func:`mgs_twin.diagnosis.baselines.write_tables`, the
same code and the same inputs in the same order as the serial sweep: the
files are byte-identical to what ``baselines.sweep`` writes for the same
grid (``tests/test_study_baseline.py``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Tuple

from .design import StudyError

HEALTHY, CRACK = "healthy", "crack"


def indicator_columns(table) -> List[str]:
    """The indicator columns of a study table (those with a ``unit`` in their metadata)."""
    return [f.name for f in table.schema if f.metadata and b"unit" in f.metadata]


def tables_from_study(table, out_dir: Path, healthy: str = HEALTHY, crack: str = CRACK,
                      log=print) -> Tuple[Path, Path]:
    """Write ``healthy_baseline.json`` and ``crack_calibration.json`` into ``out_dir``
    from a study table with a healthy grid design and a crack-ladder design.

    Raises
    ------
    StudyError
        A design missing, crack ladders that are not a full speed x load grid or not
        at the same depths, or a healthy design that is not a full speed x load grid.
    """
    from ..diagnosis.baselines import write_tables
    from ..scenario import RPM_TO_RAD_S
    designs = set(table.column("design").to_pylist())
    for d in (healthy, crack):
        if d not in designs:
            raise StudyError(f"the study has no design {d!r} (designs: {sorted(designs)}); a baseline "
                             f"study has a healthy grid and a crack ladder (ros2_ws/studies/baseline.yaml)")
    names = indicator_columns(table)
    units_all = {f.name: f.metadata[b"unit"].decode() for f in table.schema if f.name in names}
    samples: Dict[Tuple[float, float], List[Dict[str, float]]] = {}
    units: Dict[str, str] = {}
    rows = table.to_pylist()
    for r in (r for r in rows if r["design"] == healthy and r["steady"]):
        if r.get("crack", 0.0):
            raise StudyError(f"design {healthy!r}: run {r['run']} has crack {r['crack']!r}; healthy runs only")
        ind = {k: r[k] for k in names if r[k] is not None}
        samples.setdefault((float(r["speed_rpm"]) * RPM_TO_RAD_S, float(r["load_nm"])), []).append(ind)
        for k in ind:
            units.setdefault(k, units_all[k])
    ladders: Dict[Tuple[float, float], Dict[float, List[Dict[str, float]]]] = {}
    seeds: List[int] = []
    durations = set()
    for r in rows:
        if r["design"] == crack:
            by_depth = ladders.setdefault((float(r["speed_rpm"]), float(r["load_nm"])), {})
            by_depth.setdefault(float(r["crack"]), [])
            if r["seed"] not in seeds:
                seeds.append(r["seed"])
            durations.add(r["duration_s"])
            if r["steady"]:
                by_depth[float(r["crack"])].append({k: r[k] for k in names if r[k] is not None})
    for pt, by_depth in ladders.items():
        if list(by_depth) != sorted(by_depth):
            raise StudyError(f"design {crack!r}: crack depths at {pt[0]:g} rpm, {pt[1]:g} N*m must increase, "
                             f"got {list(by_depth)}")
    for sp_ld, s in samples.items():
        log(f"healthy {sp_ld[0] / RPM_TO_RAD_S:g} rpm, {sp_ld[1]:g} N*m: {len(s)} steady windows")
    for pt, by_depth in ladders.items():
        for d, s in by_depth.items():
            log(f"crack {d:g} at {pt[0]:g} rpm, {pt[1]:g} N*m: {len(s)} windows")
    try:
        return write_tables(Path(out_dir), samples, units, ladders, seeds, float(next(iter(durations))), log)
    except ValueError as exc:
        raise StudyError(f"baseline study (designs {healthy!r}, {crack!r}): {exc}") from None
