# Validation (tuning only, never reported as held out): an 18 x 16 m room split in three by
# two partitions, each with two doorways (1.4 and 1.8 m; 1.6 and 2.0 m); 5 wanderers and a
# patrol along the middle band.
arena: {width: 18, height: 16, boundary_walls: true}
walls:
  - {start: [0, 5.5], end: [3, 5.5]}
  - {start: [4.4, 5.5], end: [12, 5.5]}
  - {start: [13.8, 5.5], end: [18, 5.5]}
  - {start: [0, 10.5], end: [6, 10.5]}
  - {start: [7.6, 10.5], end: [14, 10.5]}
  - {start: [16, 10.5], end: [18, 10.5]}
obstacles:
  - {shape: box, center: [9, 2.5], size: [1.2, 0.8], heading_deg: 30}
dynamic:
  obstacles:
    - {shape: cylinder, center: [2, 8], radius: 0.3,
       motion: {kind: patrol, speed: 0.25, points: [[2, 8], [16, 8]]}}
  random: {count: 5, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 1.5, y: 1.5, heading_deg: 0}
missions:
  V: [[15, 2.5], [3, 8.5], [10, 13.5], [16, 13], [12, 8], [6, 3], [2, 14], [1.5, 1.5]]
