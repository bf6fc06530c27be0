# Held-out: a 30 x 30 m hall, 12 wandering obstacles up to 0.35 m/s, two free-standing walls.
arena: {width: 30, height: 30, boundary_walls: true}
walls:
  - {start: [10, 8], end: [10, 18]}
  - {start: [18, 22], end: [26, 22]}
obstacles:
  - {shape: box, center: [20, 10], size: [2.0, 1.0]}
dynamic:
  random: {count: 12, shapes: [box, cylinder], motion: wander, speed: [0.15, 0.35]}
robot:
  start: {x: 2, y: 2, heading_deg: 45}
missions:
  H: [[15, 3], [27, 15], [22, 27], [5, 25], [15, 15], [3, 12], [24, 5], [28, 28]]
