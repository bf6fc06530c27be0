# Validation (tuning only, never reported as held out): a 14 x 14 m room with stubs that
# leave 1.5-1.7 m gaps (to the far wall or to each other) and a column; 4 wanderers.
arena: {width: 14, height: 14, boundary_walls: true}
walls:
  - {start: [4.5, 0], end: [4.5, 12.5]}
  - {start: [9.5, 14], end: [9.5, 1.7]}
  - {start: [9.5, 7], end: [12.4, 7]}
obstacles:
  - {shape: cylinder, center: [2.2, 7], radius: 0.35}
dynamic:
  random: {count: 4, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 1.5, y: 1.5, heading_deg: 90}
missions:
  V: [[2.5, 12], [7, 2.5], [12, 3.5], [12, 12], [7, 11], [2, 4], [1.5, 1.5]]
