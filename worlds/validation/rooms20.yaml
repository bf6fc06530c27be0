# Validation (tuning only, never reported as held out): a 20 x 14 m floor, a 3 m corridor
# between two rows of rooms with 1.5 m doorways, a box in one room; 6 wanderers and a patrol
# in the corridor.
arena: {width: 20, height: 14, boundary_walls: true}
walls:
  - {start: [0, 5.5], end: [2.5, 5.5]}
  - {start: [4, 5.5], end: [9, 5.5]}
  - {start: [10.5, 5.5], end: [16, 5.5]}
  - {start: [17.5, 5.5], end: [20, 5.5]}
  - {start: [0, 8.5], end: [5, 8.5]}
  - {start: [6.5, 8.5], end: [13, 8.5]}
  - {start: [14.5, 8.5], end: [20, 8.5]}
  - {start: [7, 0], end: [7, 5.5]}
  - {start: [13.5, 0], end: [13.5, 5.5]}
  - {start: [10, 8.5], end: [10, 14]}
obstacles:
  - {shape: box, center: [16.5, 2.5], size: [1.0, 1.0], heading_deg: 15}
dynamic:
  obstacles:
    - {shape: box, center: [2, 7], size: [0.5, 0.5],
       motion: {kind: patrol, speed: 0.25, points: [[2, 7], [18, 7]]}}
  random: {count: 6, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 1, y: 7, heading_deg: 0}
missions:
  V: [[4, 2.5], [11, 3], [18, 2], [15, 11.5], [4, 11.5], [8, 11], [12, 7], [1, 7]]
