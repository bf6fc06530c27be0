# Held-out: interior walls: two long partitions with doorways split a 20 x 20 m room in three,
# plus stubs; 6 wanderers.
arena: {width: 20, height: 20, boundary_walls: true}
walls:
  - {start: [0, 7], end: [8, 7]}
  - {start: [10, 7], end: [20, 7]}
  - {start: [0, 13], end: [11, 13]}
  - {start: [13, 13], end: [20, 13]}
  - {start: [5, 17], end: [5, 20]}
  - {start: [15, 0], end: [15, 3]}
dynamic:
  random: {count: 6, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 2, y: 2, heading_deg: 0}
missions:
  H: [[18, 4], [3, 10], [17, 10], [9, 17], [18, 17], [2, 16], [4, 4]]
