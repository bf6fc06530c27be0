# The ir-sim anchor scenario (docs/speed.md, "The simulator") in navrl's terms, for
# like-for-like speed comparisons (benchmarks/sim_speed.py): a 10 x 10 m room with only its
# boundary walls, 7 wandering obstacles (4 cylinders r 0.4 m, 3 boxes 0.6 x 0.4 m, 0.5 m/s),
# one 7-ray scan over 180 deg with a 3 m range, a robot of radius 0.2 m at (1, 1), dt 0.1 s.
# navrl still computes its whole step (state, class, reward, mission, line of sight) on it.
arena: {width: 10, height: 10}
dynamic:
  random:
    count: 7
    shapes: [cylinder, box]
    radius: [0.4, 0.4]
    length: [0.6, 0.6]
    width: [0.4, 0.4]
    motion: wander
    speed: [0.5, 0.5]
robot:
  radius: 0.2
  step_length: 0.05
  start: {x: 1, y: 1, heading_deg: 0}
sensors:
  rays_per_sector: 1
  range: 3.0
episode:
  dt: 0.1
missions:
  goal: [[9, 9]]
