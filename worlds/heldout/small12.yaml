# Held-out (never trained or tuned on): a 12 x 12 m room, 4 wandering obstacles, one stub wall.
arena: {width: 12, height: 12, boundary_walls: true}
walls:
  - {start: [6, 0], end: [6, 3]}
dynamic:
  random: {count: 4, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 1, y: 1, heading_deg: 0}
missions:
  H: [[10, 2], [10, 10], [2, 10], [6, 6], [2, 4], [10, 6], [6, 10], [2, 2]]
