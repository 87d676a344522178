"""The diagnosis's ROS side and its references.

* :mod:`.monitoring` — feeding the condition monitor port values, the sensor
  model at its input; :mod:`.monitor_node` — the monitor as a lock-step
  listener publishing indicators and ``/diagnostics``; :mod:`.report` — the
  report figure; :mod:`.baselines` — the shipped table and ``mgs sweep``;
  :mod:`.detectability` — the ideal-detector bound of the current signature.
* :mod:`.reference` — :class:`~.reference.TwinReference`: the batch twin run
  healthy at a measured operating point over a few noise seeds, the spread
  of its windows, what it covers; a local crack calibration at that point;
  :class:`~.reference.ReferenceSet`, the monitor's reference source.
* :mod:`.twin_bag` — ``mgs diagnose BAG`` for a bag the twin recorded: the
  steady operating points as the monitor measures them, a reference at each,
  every window scored against the one that covers it, the report.
* :mod:`.live_reference` — the live twin's own recent steady windows as the
  reference of the rig's monitor in ``mgs live``.
* :mod:`.heldout` — the shipped diagnosis on held-out operating points (a seeded
  Latin hypercube over the envelope): false alarms, detection, crack estimate.
"""
