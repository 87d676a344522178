"""Studies at scale: designs of batch-twin runs on a Dask cluster (issue 17).

* :mod:`.design`   study files: full grid, random or Latin hypercube designs over speed,
  load, crack depth and position, controller and any model parameter, validated
  against the models before anything runs;
* :mod:`.runner`   one run: the batch twin (``lockstep.schedule.run_batch``, no ROS)
  with the condition monitor, one table row per window (optionally its bag, :mod:`.bags`);
* :mod:`.execute`  the runs on a local Dask cluster (default), any Dask cluster
  (``--scheduler``) or in this process; progress on stderr;
* :mod:`.store`    the output folder: manifest with the design's hash, one Parquet
  part per finished run (resumable), the sorted table;
* :mod:`.baseline` the shipped baseline and crack calibration from a study's table
  (``mgs sweep`` runs ``ros2_ws/studies/baseline.yaml``); :mod:`.plot` PNG plots;
* :mod:`.api`, :mod:`.cli`  ``mgs study``.
"""
from .design import RunSpec, Study, StudyError, load_study, parse_study

__all__ = ["RunSpec", "Study", "StudyError", "load_study", "parse_study"]
