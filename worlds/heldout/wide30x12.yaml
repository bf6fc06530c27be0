# Held-out: a 30 x 12 m hall with a row of free-standing partitions, bouncing obstacles.
arena: {width: 30, height: 12, boundary_walls: true}
walls:
  - {start: [8, 4], end: [8, 8]}
  - {start: [15, 0], end: [15, 4.5]}
  - {start: [15, 7.5], end: [15, 12]}
  - {start: [22, 4], end: [22, 8]}
obstacles:
  - {shape: cylinder, center: [4, 6], radius: 0.6}
dynamic:
  random: {count: 8, shapes: [cylinder, box], motion: bounce, speed: [0.1, 0.3]}
robot:
  start: {x: 1.5, y: 6, heading_deg: 0}
missions:
  H: [[28, 6], [27, 2], [3, 10], [18, 10], [12, 2], [28, 10], [2, 2]]
