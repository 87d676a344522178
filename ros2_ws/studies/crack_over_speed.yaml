# How a tooth-root crack shows over speed x load x controller: a Latin hypercube
# over the operating range, healthy and cracked, both speed loops.
#   mgs study ros2_ws/studies/crack_over_speed.yaml --out build/studies/crack_over_speed
#   mgs study plot build/studies/crack_over_speed --x speed_rpm --y vib.fm4 --color crack
name: crack_over_speed
description: Latin hypercube over speed and load, crack 0 / 0.5, PI and SMC speed loops
duration_s: 2.0
settle_s: 0.8
diagnosis: table       # each window scored against the shipped healthy table
designs:
  - name: lhs
    kind: lhs
    n: 24
    seed: 17
    factors:
      speed_rpm: {min: 400, max: 1500}
      load_nm: {min: 1, max: 9}
      crack: [0.0, 0.5]
      controller: [pi, smc]
      seed: {min: 0, max: 999}
