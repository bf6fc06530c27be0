# Held-out: worlds/a.yaml's room and obstacles, a new 12-waypoint tour (whole metres, each
# >= 0.75 m from static geometry).
arena: {width: 20, height: 20, boundary_walls: true}
walls:
  - {start: [7, 0], end: [7, 4]}
  - {start: [20, 7], end: [16, 7]}
  - {start: [13, 20], end: [13, 16]}
  - {start: [0, 13], end: [4, 13]}
obstacles:
  - {shape: cylinder, center: [10, 10], radius: 0.5}
  - {shape: box, center: [15, 12.5], size: [1.0, 0.6]}
dynamic:
  random: {count: 7, shapes: [box, cylinder], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 2, y: 2, heading_deg: 45}
missions:
  H: [[9, 2], [18, 4], [18, 10], [2, 15], [12, 18], [17, 17], [6, 6], [14, 14], [3, 18], [10, 7], [18, 15], [2, 5]]
