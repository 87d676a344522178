# The shipped healthy baseline table and crack calibration (ros2_ws/baselines/), as a study.
# `mgs sweep --duration 3` runs it and writes the two files (mgs_twin/study/baseline.py);
# by hand: `mgs study ros2_ws/studies/baseline.yaml --out DIR` then
# `mgs study baselines DIR --out ros2_ws/baselines`. The design is the serial sweep's
# (mgs_twin.diagnosis.baselines.sweep): the files are byte-identical to what it writes.
name: baseline
description: healthy speed x load grid over three noise seeds, and a crack ladder at 1500 rpm, 5 N*m
duration_s: 3.0        # simulated seconds per run (the shipped files: 3 s)
step_us: 1000
settle_s: 0.8          # the start-up transient (baselines.SETTLE_S): windows before are not fed
diagnosis: none        # indicators only: these runs make the table the diagnosis uses
designs:
  - name: healthy
    kind: grid
    factors:
      speed_rpm: [500.0, 1000.0, 1500.0]
      load_nm: [2.0, 5.0, 8.0]
      crack: [0.0]
      seed: [0, 1, 2]       # noise seeds (baselines.SWEEP_SEEDS), innermost as in the sweep
  - name: crack
    kind: grid
    factors:
      speed_rpm: [1500.0]
      load_nm: [5.0]
      crack: [0.0, 0.25, 0.5, 0.75]
      seed: [0, 1, 2]
