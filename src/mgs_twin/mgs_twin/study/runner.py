"""One run of a study: the batch twin, the monitor, one table row per window.

:func:`execute` is what a Dask worker (or the serial loop) calls: it runs
the batch twin (``lockstep.schedule.run_batch``, no ROS: the models and
schedule of a ROS run) for the run's duration, feeds the condition monitor
as the monitor node does (``diagnosis.baselines.monitored_batch_run``, the
sensor model seeded with the run's ``seed``), and returns the run's rows as
Parquet bytes. It reads no clock and no global state: the same run gives
the same bytes on any worker, in any order.

Columns, in order (:data:`META_COLUMNS`, then the parameters, then):

* ``run`` (index in the design), ``run_key`` (the run's hash), ``design``;
* the run's parameters: ``speed_rpm``, ``load_nm``, ``crack``, ``controller``,
  ``seed`` (always, defaults where the design does not set them), one column
  per model parameter of the design (factor or fixed), plus
  ``duration_s`` [s], ``step_us`` [us], ``settle_s`` [s] and ``parameters``
  (the model overrides as JSON, the effective set being the software
  version's defaults with them; the manifest names that version);
* ``window`` (0, 1, ... in time order; -1: the run had no complete window),
  ``t_start_s``, ``t_end_s`` [s], ``valid``, ``steady`` (valid and not
  transient: what a baseline takes), ``level.<subsystem>`` (``level.gear mesh``,
  ``level.shafts``, ``level.motor current``),
  ``crack_estimate`` [1];
* summary figures of the run, the same on each of its rows: ``run.windows``,
  ``run.steady_windows``, ``run.gear_mesh_alarms`` (steady windows with gear
  mesh WARN or ERROR), ``run.steps`` (exchange steps run);
* every indicator the monitor gave, under its own name (``vib.fm4``,
  ``gear.ser_mesh2``, ``op.fr_hz``, ...; null where a window has none), in
  the order the monitor gives them, its unit in the column's field
  metadata (``unit``).
"""
from __future__ import annotations

import io
import json
import os
from typing import Any, Dict, List, Optional, Tuple

from mgs_twin.diagnosis.monitoring import is_steady

from .design import RunSpec, monitor_params, scenario_of

#: Environment variable: a file to which every run appends "started <index> <key> <pid>"
#: when it starts (tests count executions with it; unset: nothing is written).
RUN_LOG_ENV = "MGS_STUDY_RUN_LOG"
META_COLUMNS = ("run", "run_key", "design")
RUN_COLUMNS = ("duration_s", "step_us", "settle_s", "parameters")
WINDOW_COLUMNS = ("window", "t_start_s", "t_end_s", "valid", "steady")
SUMMARY_COLUMNS = ("run.windows", "run.steady_windows", "run.gear_mesh_alarms", "run.steps")
ALARM = ("WARN", "ERROR")
GEAR_MESH = "gear mesh"           # mgs_monitor.diagnosis.SUBSYSTEMS[0]


def _log_start(run: RunSpec) -> None:
    path = os.environ.get(RUN_LOG_ENV)
    if path:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, f"started {run.index} {run.key} {os.getpid()}\n".encode())
        finally:
            os.close(fd)


def simulate(run: RunSpec, bag_dir: Optional[str] = None) -> Tuple[List[Any], int]:
    """Run the batch twin with the monitor; returns (window results, exchange steps).

    bag_dir : write the run's bag there (the batch run's port messages, stamped with
        simulated time), None: no bag.
    """
    from mgs_monitor.monitor import ConditionMonitor
    from ..diagnosis.baselines import load_shipped, monitored_batch_run
    scenario = scenario_of(run)
    mp = monitor_params(run)
    if run.diagnosis == "table":
        table, cals = load_shipped()
        monitor = ConditionMonitor(mp, baseline=table, calibrations=cals)
    else:
        monitor = ConditionMonitor(mp)
    params = {k: v for k, v in run.parameters().items() if k != "monitor"}
    if bag_dir is None:
        results = monitored_batch_run(scenario, monitor, run.settle_s, parameters=params)
    else:
        from .bags import recorded_batch_run
        results = recorded_batch_run(scenario, monitor, run.settle_s, params, bag_dir)
    return results, scenario.n_steps


def rows_of(run: RunSpec, results: List[Any], steps: int) -> Tuple[List[Dict[str, Any]], Dict[str, str]]:
    """The run's table rows (module docstring) and the indicators' units."""
    base: Dict[str, Any] = {"run": run.index, "run_key": run.key, "design": run.design}
    base.update(dict(run.values))
    base.update({"duration_s": run.duration_s, "step_us": run.step_us, "settle_s": run.settle_s,
                 "parameters": json.dumps(run.parameters(), sort_keys=True)})
    steady = [is_steady(r) for r in results]
    alarms = sum(1 for r, s in zip(results, steady) if s and r.diagnosis.levels.get(GEAR_MESH) in ALARM)
    base.update({"run.windows": len(results), "run.steady_windows": int(sum(steady)),
                 "run.gear_mesh_alarms": alarms, "run.steps": steps})
    units: Dict[str, str] = {}
    rows = []
    for i, (r, s) in enumerate(zip(results, steady)):
        row = dict(base)
        row.update({"window": i, "t_start_s": r.t_start_ns * 1e-9, "t_end_s": r.t_end_ns * 1e-9,
                    "valid": bool(r.valid), "steady": s,
                    "crack_estimate": None if r.diagnosis.crack_estimate is None
                    else float(r.diagnosis.crack_estimate)})
        for sub, level in sorted(r.diagnosis.levels.items()):
            row[f"level.{sub}"] = level
        for name, v in r.indicators.items():
            row[name] = float(v)
        units.update(r.units)
        rows.append(row)
    if not rows:
        row = dict(base)
        row.update({"window": -1, "t_start_s": None, "t_end_s": None, "valid": False, "steady": False,
                    "crack_estimate": None})
        rows.append(row)
    return rows, units


def to_parquet(rows: List[Dict[str, Any]], units: Dict[str, str]) -> bytes:
    """Rows as one Parquet file's bytes (indicator units as field metadata)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pa.Table.from_pylist(rows)
    fields = [f.with_metadata({"unit": units[f.name]}) if f.name in units else f for f in table.schema]
    table = table.cast(pa.schema(fields))
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def execute(run: RunSpec, bag_root: Optional[str] = None) -> bytes:
    """Compute one run (what a worker runs): its rows as Parquet bytes.

    bag_root : folder for the run's bag (``<bag_root>/run-<index>-<key>``) when the
        study records bags; the bag is written where this runs.
    """
    _log_start(run)
    bag_dir = None
    if run.bag and bag_root is not None:
        bag_dir = os.path.join(bag_root, f"run-{run.index:06d}-{run.key}")
    results, steps = simulate(run, bag_dir)
    rows, units = rows_of(run, results, steps)
    return to_parquet(rows, units)
