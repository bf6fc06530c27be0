# Held-out: a dense crowd: 12 wanderers (0.1-0.3 m/s) in a 14 x 14 m room, 0.061 per m^2
# (a.yaml: 0.0175; the generator draws at most 0.045).
arena: {width: 14, height: 14, boundary_walls: true}
dynamic:
  random: {count: 12, shapes: [cylinder, box], motion: wander, speed: [0.1, 0.3]}
robot:
  start: {x: 1, y: 1, heading_deg: 45}
missions:
  H: [[12, 12], [2, 12], [12, 2], [7, 7], [2, 2], [12, 7], [7, 12], [1, 7]]
