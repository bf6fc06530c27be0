# An empty 10 x 10 m room: no obstacles at all, so the Safe-State rule alone should finish it.
# A baseline and a smoke test.
arena: {width: 10, height: 10}
robot:
  start: {x: 1, y: 1, heading_deg: 0}
missions:
  main: [[5, 4], [8, 8], [2, 8]]   # 5 + 5 + 6 = 16 m
train:
  episodes: 50
