# A 10 x 10 m room crowded with 15 small, slow obstacles drawn anew every episode.
arena: {width: 10, height: 10}
dynamic:
  random:
    count: 15
    shapes: [cylinder, box]
    radius: [0.15, 0.3]
    length: [0.3, 0.6]
    width: [0.2, 0.4]
    speed: [0.05, 0.15]       # m/s, slower than in worlds/a.yaml
    motion: wander
    clearance: 0.3
robot:
  start: {x: 1, y: 1, heading_deg: 45}
missions:
  zigzag: [[9, 9], [1, 9], [9, 1]]
train:
  episodes: 300
