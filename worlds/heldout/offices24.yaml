# Held-out: offices: a 24 x 18 m floor, a corridor between two rows of rooms, each room's
# doorway 1.6 m wide; 7 wanderers and two patrols along the corridor.
arena: {width: 24, height: 18, boundary_walls: true}
walls:
  - {start: [0, 7], end: [3, 7]}
  - {start: [4.6, 7], end: [11, 7]}
  - {start: [12.6, 7], end: [19, 7]}
  - {start: [20.6, 7], end: [24, 7]}
  - {start: [0, 11], end: [5, 11]}
  - {start: [6.6, 11], end: [14, 11]}
  - {start: [15.6, 11], end: [20, 11]}
  - {start: [21.6, 11], end: [24, 11]}
  - {start: [8, 0], end: [8, 7]}
  - {start: [16, 0], end: [16, 7]}
  - {start: [10, 11], end: [10, 18]}
  - {start: [18, 11], end: [18, 18]}
obstacles:
  - {shape: box, center: [4, 3], size: [1.6, 0.8], heading_deg: 0}
  - {shape: box, center: [14, 15], size: [1.2, 1.2], heading_deg: 20}
dynamic:
  obstacles:
    - {shape: cylinder, center: [6, 9], radius: 0.3,
       motion: {kind: patrol, speed: 0.3, points: [[6, 9], [22, 9]]}}
    - {shape: box, center: [21, 9.5], size: [0.6, 0.5],
       motion: {kind: patrol, speed: 0.2, points: [[21, 9.5], [3, 8.5]]}}
  random: {count: 7, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 1.5, y: 9, heading_deg: 0}
missions:
  H: [[6, 3], [12, 4], [20, 3], [22, 15], [14, 13], [4, 15], [12, 9], [1.5, 9]]
