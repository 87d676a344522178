# A 5 x 5 healthy reference with one crack ladder (for `mgs diagnose --baseline FILE`), an example
# of a baseline study; denser than the 3 x 3 grid shipped until 2026-12, coarser than today's shipped
# 8 x 9 grid with ladders at 9 points (ros2_ws/studies/baseline.yaml):
# 5 speeds x 5 loads x 3 noise seeds plus the crack ladder, 87 runs of 3 s
# (~1-2 min on 2 free cores: 0.5 s of CPU per simulated second; bench/study.py).
#   mgs study ros2_ws/studies/baseline_dense.yaml --out build/studies/baseline_dense
#   mgs study baselines build/studies/baseline_dense --out build/baselines_dense
name: baseline_dense
description: healthy 5 x 5 speed x load grid over three noise seeds, and a crack ladder at 1500 rpm, 5 N*m
duration_s: 3.0
step_us: 1000
settle_s: 0.8
diagnosis: none
designs:
  - name: healthy
    kind: grid
    factors:
      speed_rpm: [300.0, 600.0, 900.0, 1200.0, 1500.0]
      load_nm: [1.0, 3.0, 5.0, 7.0, 9.0]
      crack: [0.0]
      seed: [0, 1, 2]
  - name: crack
    kind: grid
    factors:
      speed_rpm: [1500.0]
      load_nm: [5.0]
      crack: [0.0, 0.25, 0.5, 0.75]
      seed: [0, 1, 2]
