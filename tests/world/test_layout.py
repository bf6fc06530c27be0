"""The static layout: one flattening of the world's walls and static shapes, where the YAML puts
them, read by the checks, the tour graph and the simulator alike."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from navrl.engine.env import VecEnv
from navrl.errors import WorldError
from navrl.world import tour
from navrl.world.layout import BOUNDARY_KEY, static_layout
from navrl.world.loader import parse_world

# An interior wall from the floor up to y = 6, and a 2 x 1 m box turned upright (heading 90 deg:
# its length runs along y), so it covers x in [7.5, 8.5], y in [4, 6].
ROOM = """
arena: {width: 12, height: 10}
walls:
  - {start: [3, 0], end: [3, 6]}
obstacles:
  - {shape: box, center: [8, 5], size: [2, 1], heading_deg: 90}
  - {shape: cylinder, center: [5, 8], radius: 0.5}
dynamic:
  obstacles:
    - {shape: cylinder, center: [10, 2], radius: 0.3, motion: {kind: bounce, speed: 0.2}}
robot: {start: {x: 1.5, y: 3.5}}
missions: {A: [[4, 2], [11, 9]]}
"""


def room(text: str = ROOM, **changes):
    data = yaml.safe_load(text)
    for key, value in changes.items():
        section, _, name = key.partition("__")
        data.setdefault(section, {})[name] = value
    return parse_world(data, "<room>")


def test_an_interior_wall_and_a_box_are_where_the_yaml_says():
    lay = static_layout(room())
    inner = np.concatenate([lay.wall_a[lay.interior], lay.wall_b[lay.interior]], axis=1)
    assert inner.tolist() == [[3.0, 0.0, 3.0, 6.0]]
    assert lay.wall_keys[lay.interior] == ("walls[0]",)
    assert lay.box_centers.tolist() == [[8.0, 5.0]] and lay.box_half.tolist() == [[1.0, 0.5]]
    assert lay.box_headings.tolist() == [math.pi / 2]
    # (+length, +width) first, counter-clockwise: with the length along +y that is (7.5, 6)
    np.testing.assert_allclose(lay.box_corners[0], [[7.5, 6], [7.5, 4], [8.5, 4], [8.5, 6]],
                               atol=1e-12)
    assert lay.circle_centers.tolist() == [[5.0, 8.0]] and lay.circle_radii.tolist() == [0.5]
    assert lay.box_keys == ("obstacles[0]",) and lay.circle_keys == ("obstacles[1]",)


def test_boundary_walls_follow_the_file_walls_counter_clockwise_from_the_origin():
    lay = static_layout(room())
    assert lay.wall_a[lay.boundary].tolist() == [[0, 0], [12, 0], [12, 10], [0, 10]]
    assert lay.wall_b[lay.boundary].tolist() == [[12, 0], [12, 10], [0, 10], [0, 0]]
    assert lay.wall_keys[lay.boundary] == (BOUNDARY_KEY,) * 4
    off = static_layout(room(arena__boundary_walls=False))
    assert len(off.wall_a) == 1 and off.wall_a[off.boundary].shape == (0, 2)


def test_equal_worlds_share_one_read_only_layout():
    a, b = room(), room()
    assert a is not b and static_layout(a) is static_layout(b)
    with pytest.raises(ValueError, match="read-only"):
        static_layout(a).wall_a[0, 0] = 1.0


def test_the_simulator_reads_the_layouts_walls_in_its_order():
    world = room()
    lay = static_layout(world)
    env = VecEnv(world, 2, engine="batched")
    assert env.layout.wall_a is lay.wall_a and env.layout.wall_b is lay.wall_b
    assert env.scanner.caster.wall_a is lay.wall_a
    assert np.shares_memory(env.layout.inner_a, lay.wall_a)
    assert env.layout.inner_a.tolist() == lay.wall_a[lay.interior].tolist()
    # the static obstacle slots hold the layout's shapes; the moving one is not in the layout
    sim = env.layout
    static = (sim.motion == "static") & ~sim.random
    circles, boxes = static & sim.is_circle, static & ~sim.is_circle
    assert sim.center0[circles].tolist() == lay.circle_centers.tolist()
    assert sim.radius0[circles].tolist() == lay.circle_radii.tolist()
    assert sim.center0[boxes].tolist() == lay.box_centers.tolist()
    assert sim.half0[boxes].tolist() == lay.box_half.tolist()
    assert sim.heading0[boxes].tolist() == lay.box_headings.tolist()


def test_the_simulator_measures_the_wall_and_the_box_where_the_yaml_says():
    env = VecEnv(room(), 1, engine="batched")
    env.reset()
    clearance, walls, circles, boxes = env.sim.contact()
    lay = env.layout
    assert walls[0, 0] == pytest.approx(1.5)  # (1.5, 3.5) to the wall x = 3
    assert boxes[0, 0] == pytest.approx(math.hypot(7.5 - 1.5, 4 - 3.5))  # its nearest corner
    assert lay.wall_a.shape == (5, 2) and walls.shape == (1, 5)


def test_the_tour_graph_reads_the_layout():
    world = room()
    lay = static_layout(world)
    graph = tour.visibility_graph(world)
    assert graph.layout is lay
    n = lay.interior.stop
    assert graph.seg_a[:n].tolist() == lay.wall_a[lay.interior].tolist()
    assert graph.seg_a[n:].tolist() == lay.box_corners.reshape(-1, 2).tolist()
    assert graph.seg_b[n:].tolist() == np.roll(lay.box_corners, -1, axis=1).reshape(-1, 2).tolist()


def taut_round(p, q, e, rho: float) -> float:
    """Shortest path from p to q round the far side of the disc (e, rho): two tangents and the
    arc between them (p and q on either side of a wall that ends at e)."""
    dp, dq = math.dist(p, e), math.dist(q, e)
    between = abs(math.atan2(p[1] - e[1], p[0] - e[0]) - math.atan2(q[1] - e[1], q[0] - e[0]))
    arc = 2 * math.pi - between - math.acos(rho / dp) - math.acos(rho / dq)
    return math.sqrt(dp * dp - rho * rho) + math.sqrt(dq * dq - rho * rho) + rho * arc


def test_the_tour_goes_round_the_wall_where_the_yaml_puts_it():
    # from (1.5, 3.5) to (4, 2) the wall x = 3, floor to y = 6, is in the way: the path climbs
    # over its free end (3, 6), inflated by the robot's radius r (and by at most the graph's
    # polygon around it, as in test_tour)
    world = room()
    r = world.robot.radius
    p, q, end = (1.5, 3.5), (4.0, 2.0), (3.0, 6.0)
    length, _ = tour.shortest_path(world, p, q)
    polygon = r / math.cos(math.pi / tour.SIDES) + tour.NUDGE
    assert taut_round(p, q, end, r) - 1e-9 <= length <= taut_round(p, q, end, polygon) + 1e-9


@pytest.mark.parametrize("start, message", [
    ((2.9, 3.5), "0.1 m from walls[0]"),
    ((7.9, 6.1), "0.1 m from obstacles[0]"),
    ((1.5, 0.1), f"0.1 m from {BOUNDARY_KEY}"),
    # as near the boundary as the wall: the arena is named, as the world file reads
    ((3.1, 0.1), f"0.1 m from {BOUNDARY_KEY}"),
], ids=["wall", "box", "boundary", "wall-and-boundary"])
def test_the_checks_see_the_same_shapes(start, message):
    with pytest.raises(WorldError, match="robot.start") as info:
        room(robot__start={"x": start[0], "y": start[1]})
    assert message in str(info.value)
