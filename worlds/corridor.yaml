# A 2 m wide corridor between two 14 m walls, with three obstacles moving inside it:
# two gates patrolling across it and a cylinder bouncing along it.
arena: {width: 20, height: 8}
walls:
  - {start: [3, 3], end: [17, 3]}
  - {start: [3, 5], end: [17, 5]}
dynamic:
  obstacles:
    - shape: cylinder
      center: [7, 3.6]
      radius: 0.25
      motion: {kind: patrol, speed: 0.2, points: [[7, 3.6], [7, 4.4]]}
    - shape: box
      center: [12, 4.5]
      size: [0.5, 0.3]
      motion: {kind: patrol, speed: 0.3, points: [[12, 4.5], [12, 3.5]]}
    - shape: cylinder
      center: [15, 4]
      radius: 0.3
      motion: {kind: bounce, speed: 0.25, heading_deg: 180}
robot:
  start: {x: 1.5, y: 4, heading_deg: 0}
missions:
  through: [[10, 4], [18.5, 4]]   # straight down the middle: 17 m
train:
  episodes: 200
