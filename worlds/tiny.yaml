# A 6 x 6 m room with two wandering obstacles and a two-waypoint tour: small enough for fast
# learning tests (a few hundred steps per episode at most).
arena: {width: 6, height: 6}
dynamic:
  random:
    count: 2
    speed: [0.1, 0.2]
robot:
  start: {x: 1, y: 1, heading_deg: 45}
missions:
  hop: [[5, 5], [1, 5]]   # 5.66 + 4 = 9.66 m, at least 49 steps of 0.2 m
episode:
  step_cap: 120
train:
  episodes: 100
