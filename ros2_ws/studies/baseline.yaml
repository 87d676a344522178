# The shipped healthy baseline table and crack calibration (ros2_ws/baselines/), as a study.
# `mgs sweep --duration 3` runs it and writes the two files (mgs_twin/study/baseline.py);
# by hand: `mgs study ros2_ws/studies/baseline.yaml --out DIR` then
# `mgs study baselines DIR --out ros2_ws/baselines`. The design is the serial sweep's
# (mgs_twin.diagnosis.baselines.sweep, GRID_RPM x GRID_NM, LADDER_RPM x LADDER_NM): the files
# are byte-identical to what it writes. 216 healthy + 81 cracked runs of 3 s.
name: baseline
description: >-
  healthy grid over the envelope (8 speeds geometric 300-1500 rpm x 9 loads 0.5-10 N*m x three
  noise seeds) and crack ladders (25/50/75 %) on a 3 x 3 sub-grid; depth 0 of a ladder is the
  healthy grid's runs at that point
duration_s: 3.0        # simulated seconds per run (the shipped files: 3 s)
step_us: 1000
settle_s: 0.8          # the start-up transient (baselines.SETTLE_S): windows before are not fed
diagnosis: none        # indicators only: these runs make the table the diagnosis uses
designs:
  - name: healthy
    kind: grid
    factors:
      speed_rpm: [300.0, 380.0, 475.0, 600.0, 750.0, 950.0, 1200.0, 1500.0]
      load_nm: [0.5, 1.25, 2.5, 3.75, 5.0, 6.25, 7.5, 8.75, 10.0]
      crack: [0.0]
      seed: [0, 1, 2]       # noise seeds (baselines.SWEEP_SEEDS), innermost as in the sweep
  - name: crack
    kind: grid
    factors:
      speed_rpm: [300.0, 600.0, 1500.0]
      load_nm: [1.25, 5.0, 8.75]
      crack: [0.25, 0.5, 0.75]
      seed: [0, 1, 2]
