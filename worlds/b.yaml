# The paper's second phase on its own: the room of worlds/a.yaml (keep the two in step) with
# tour B (optimal length 166 m) listed first, so it is the default mission, for 200 episodes.
# Tour A (204 m) is kept so `--mission A` still works.
#
# Waypoints sit on whole metres and every leg is a whole number of metres long (axis-aligned or
# a 3-4-5, 6-8-10, 5-12-13, 8-15-17, 9-12-15 or 12-16-20 triangle), each leg staying at least
# 0.75 m from every static wall and obstacle, so the optimal tour is the plain sum of the legs.

arena: {width: 20, height: 20, boundary_walls: true}

# Four stubs sticking out of the boundary, like doorways into the corners (pinwheel layout).
walls:
  - {start: [7, 0], end: [7, 4]}
  - {start: [20, 7], end: [16, 7]}
  - {start: [13, 20], end: [13, 16]}
  - {start: [0, 13], end: [4, 13]}

obstacles:
  - {shape: cylinder, center: [10, 10], radius: 0.5}
  - {shape: box, center: [15, 12.5], size: [1.0, 0.6]}

dynamic:
  random:
    count: 7                  # shapes alternate: 4 boxes and 3 cylinders
    shapes: [box, cylinder]
    motion: wander
    speed: [0.1, 0.3]         # m/s; with L = 0.2 m and dt = 0.5 s nothing tunnels

robot:
  start: {x: 2, y: 2, heading_deg: 45}

missions:
  B:   # legs 10+10+10+15+17+15+10+10+17+13+13+10+10+6 = 166 m
    - [10, 8]
    - [18, 2]
    - [8, 2]
    - [8, 17]
    - [16, 2]
    - [4, 11]
    - [12, 17]
    - [2, 17]
    - [17, 9]
    - [5, 4]
    - [10, 16]
    - [2, 10]
    - [10, 4]
    - [16, 4]
  A:   # legs 17+13+12+13+13+11+13+10+13+14+13+10+13+15+17+7 = 204 m
    - [10, 17]
    - [15, 5]
    - [3, 5]
    - [15, 10]
    - [3, 15]
    - [14, 15]
    - [2, 10]
    - [10, 4]
    - [5, 16]
    - [5, 2]
    - [10, 14]
    - [2, 8]
    - [15, 8]
    - [3, 17]
    - [11, 2]
    - [18, 2]

train:
  episodes: 200
  schedule: []
