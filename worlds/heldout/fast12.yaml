# Held-out: 12 obstacles at 0.2-0.35 m/s in a 20 x 20 m room (a.yaml's stubs).
arena: {width: 20, height: 20, boundary_walls: true}
walls:
  - {start: [7, 0], end: [7, 4]}
  - {start: [20, 7], end: [16, 7]}
  - {start: [13, 20], end: [13, 16]}
  - {start: [0, 13], end: [4, 13]}
dynamic:
  random: {count: 12, shapes: [box, cylinder], motion: wander, speed: [0.2, 0.35]}
robot:
  start: {x: 2, y: 2, heading_deg: 45}
missions:
  H: [[10, 17], [17, 3], [3, 6], [17, 12], [2, 17], [10, 10], [18, 18], [2, 2]]
