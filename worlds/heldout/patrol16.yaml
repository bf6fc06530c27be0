# Held-out: patrols: 5 obstacles patrolling fixed loops across the room's lanes, 3 wanderers.
arena: {width: 16, height: 16, boundary_walls: true}
dynamic:
  obstacles:
    - {shape: cylinder, center: [4, 2], radius: 0.35,
       motion: {kind: patrol, speed: 0.3, points: [[4, 2], [4, 14]]}}
    - {shape: box, center: [12, 14], size: [0.8, 0.5],
       motion: {kind: patrol, speed: 0.25, points: [[12, 14], [12, 2]]}}
    - {shape: cylinder, center: [2, 8], radius: 0.3,
       motion: {kind: patrol, speed: 0.35, points: [[2, 8], [14, 8]]}}
    - {shape: box, center: [6, 6], size: [0.6, 0.6],
       motion: {kind: patrol, speed: 0.2, points: [[6, 6], [10, 6], [10, 10], [6, 10]]}}
    - {shape: cylinder, center: [14, 12], radius: 0.4,
       motion: {kind: patrol, speed: 0.3, points: [[14, 12], [8, 14], [2, 12]]}}
  random: {count: 3, shapes: [cylinder], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 1, y: 1, heading_deg: 0}
missions:
  H: [[14, 2], [14, 14], [2, 14], [8, 4], [8, 12], [2, 4], [13, 9], [1, 1]]
