# Held-out: staggered partitions: a 16 x 16 m room crossed by three walls open at
# alternate ends and a stub with a gap under it, so most legs wind round one or two wall
# ends; 5 obstacles, two bouncing fast.
arena: {width: 16, height: 16, boundary_walls: true}
walls:
  - {start: [0, 4], end: [12.5, 4]}
  - {start: [3.5, 8], end: [16, 8]}
  - {start: [0, 12], end: [12.5, 12]}
  - {start: [8, 13.6], end: [8, 16]}
obstacles:
  - {shape: cylinder, center: [10, 6], radius: 0.4}
dynamic:
  obstacles:
    - {shape: cylinder, center: [3, 2], radius: 0.3,
       motion: {kind: bounce, speed: 0.35, heading_deg: 20}}
    - {shape: box, center: [12, 10], size: [0.6, 0.6],
       motion: {kind: bounce, speed: 0.35, heading_deg: 160}}
  random: {count: 3, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.25]}
robot:
  start: {x: 1.5, y: 1.5, heading_deg: 0}
missions:
  H: [[14, 2], [2, 6], [14, 10], [4, 14], [13, 14], [2, 10], [14, 6], [1.5, 1.5]]
