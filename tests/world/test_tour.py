"""Optimal tour lengths: closed forms around walls, circles and boxes; slow clearance references."""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import WORLDS

from navrl.errors import WorldError
from navrl.world import tour
from navrl.world.loader import load_world, parse_world
from navrl.world.schema import World

R = 0.2  # default robot radius
# The polygon of a round end of radius rho has its vertices at rho' = rho / cos(pi/32) + 1e-6,
# so the visibility-graph path lies between the exact taut path around radius rho (it never
# enters the inflated shape) and the exact taut path around radius rho' (the polygon lies inside
# that larger shape, and taut paths around nested convex shapes are ordered).
SCALE = 1 / math.cos(math.pi / tour.SIDES)


def outer(rho: float) -> float:
    return rho * SCALE + tour.NUDGE


def world(**sections) -> World:
    data = {"arena": {"width": 20, "height": 20}, "missions": {"A": [[19, 19]]}}
    data.update(sections)
    return parse_world(data, "<test>")


# --------------------------------------------------------------------------- slow references
def seg_point(p, q, c) -> float:
    (px, py), (qx, qy), (cx, cy) = p, q, c
    dx, dy = qx - px, qy - py
    n = dx * dx + dy * dy
    u = 0.0 if n == 0 else max(0.0, min(1.0, ((cx - px) * dx + (cy - py) * dy) / n))
    return math.hypot(px + u * dx - cx, py + u * dy - cy)


def seg_seg(p, q, a, b) -> float:
    def orient(o, s, t):
        return (s[0] - o[0]) * (t[1] - o[1]) - (s[1] - o[1]) * (t[0] - o[0])

    if (orient(p, q, a) * orient(p, q, b) < 0) and (orient(a, b, p) * orient(a, b, q) < 0):
        return 0.0
    return min(seg_point(p, q, a), seg_point(p, q, b), seg_point(a, b, p), seg_point(a, b, q))


def box_edges(o):
    h = math.radians(o.heading_deg)
    ux, uy = math.cos(h) * o.size[0] / 2, math.sin(h) * o.size[0] / 2
    vx, vy = -math.sin(h) * o.size[1] / 2, math.cos(h) * o.size[1] / 2
    cx, cy = o.center
    pts = [(cx + ux + vx, cy + uy + vy), (cx - ux + vx, cy - uy + vy),
           (cx - ux - vx, cy - uy - vy), (cx + ux - vx, cy + uy - vy)]
    return [(pts[i], pts[(i + 1) % 4]) for i in range(4)]


def inside_box(o, p) -> bool:
    h = math.radians(o.heading_deg)
    dx, dy = p[0] - o.center[0], p[1] - o.center[1]
    along = dx * math.cos(h) + dy * math.sin(h)
    across = -dx * math.sin(h) + dy * math.cos(h)
    return abs(along) < o.size[0] / 2 and abs(across) < o.size[1] / 2


def clearance(w: World, p, q) -> float:
    """Distance from segment pq to the nearest static wall, boundary or obstacle surface."""
    W, H = w.arena.width, w.arena.height
    segs = [((0, 0), (W, 0)), ((W, 0), (W, H)), ((W, H), (0, H)), ((0, H), (0, 0))]
    segs += [(x.start, x.end) for x in w.walls]
    best = min(seg_seg(p, q, a, b) for a, b in segs)
    for o in w.obstacles:
        if o.shape == "cylinder":
            best = min(best, seg_point(p, q, o.center) - o.radius)
        else:
            if inside_box(o, p) or inside_box(o, q):
                return -1.0
            best = min(best, *(seg_seg(p, q, a, b) for a, b in box_edges(o)))
    return best


# --------------------------------------------------------------------------- the paper's tours
@pytest.mark.parametrize("name, length", [("A", 204.0), ("B", 166.0)])
def test_paper_world_tours_have_the_papers_lengths(name, length):
    w = load_world(WORLDS / "a.yaml")
    assert tour.tour_length(w, name) == pytest.approx(length, abs=1e-6)


@pytest.mark.parametrize("name", ["A", "B"])
def test_paper_world_legs_are_straight_with_margin(name):
    # the spec's reason the optimum is the plain sum: each leg clears static geometry by r + 0.5
    w = load_world(WORLDS / "a.yaml")
    pts = [(w.robot.start.x, w.robot.start.y), *w.mission(name).waypoints]
    for p, q in zip(pts, pts[1:]):
        assert clearance(w, p, q) >= w.robot.radius + 0.5, (p, q)
        assert math.dist(p, q) == round(math.dist(p, q))  # whole metres, as the file says


def test_default_mission_is_the_first():
    b = load_world(WORLDS / "b.yaml")
    assert tour.tour_length(b) == pytest.approx(166.0, abs=1e-6)


# --------------------------------------------------------------------------- closed forms
@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0.5, 19.5), st.floats(0.5, 19.5)), min_size=1, max_size=8))
def test_empty_arena_tour_is_sum_of_straight_legs(points):
    w = world(missions={"A": [list(p) for p in points]})
    pts = [(1.0, 1.0), *points]
    expected = sum(math.dist(p, q) for p, q in zip(pts, pts[1:]))
    assert tour.tour_length(w) == pytest.approx(expected, abs=1e-9)


def around_disc(d: float, rho: float, apart: float) -> float:
    """Taut path between two points at distance d from a disc's centre, ``apart`` radians apart
    as seen from the centre, going round the disc of radius rho: two tangents plus the arc.
    Each tangent touches acos(rho/d) away from its point's direction."""
    return 2 * math.sqrt(d * d - rho * rho) + rho * (apart - 2 * math.acos(rho / d))


def test_wall_detour_goes_round_its_free_end():
    # A wall from the bottom boundary up to (10, 10) separates (5, 5) from (15, 5); the only
    # way is over its top end, a disc of radius r. Seen from the end, the two points are at
    # 225 and 315 deg, so going over the top sweeps 270 deg = 3 pi / 2.
    w = world(walls=[{"start": [10, 0], "end": [10, 10]}])
    length, points = tour.shortest_path(w, (5, 5), (15, 5))
    d = math.hypot(5, 5)
    lo, hi = around_disc(d, R, 1.5 * math.pi), around_disc(d, outer(R), 1.5 * math.pi)
    assert lo - 1e-9 <= length <= hi
    assert hi - lo < 2e-3  # the bound is tight, so this really is the detour, not another way
    assert points[0] == (5.0, 5.0) and points[-1] == (15.0, 5.0)
    assert all(p[1] > 10 for p in points[1:-1])  # over the top


def test_circle_detour_matches_tangent_arc_length():
    # Cylinder radius 1 at (10, 10) between (5, 10) and (15, 10): inflated radius 1.2, the two
    # points 180 deg apart seen from the centre.
    w = world(obstacles=[{"shape": "cylinder", "center": [10, 10], "radius": 1.0}])
    length, _ = tour.shortest_path(w, (5, 10), (15, 10))
    exact = around_disc(5.0, 1.0 + R, math.pi)
    assert exact - 1e-9 <= length <= exact * 1.005
    assert length <= around_disc(5.0, outer(1.0 + R), math.pi)


def taut_over_box(d: float, rho: float, top: float) -> float:
    """Taut path from (5, 10) to (15, 10) over an axis-aligned box centred at (10, 10) whose top
    corners are at distance d and 45 deg from the end points: the tangent leaves at
    45 deg + asin(rho/d), the arc turns that back to horizontal, then ``top`` metres along the
    top side; symmetric on the other side."""
    return 2 * (math.sqrt(d * d - rho * rho) + rho * (math.pi / 4 + math.asin(rho / d))) + top


@pytest.mark.parametrize("size, heading, d, top", [
    ([2, 8], 0, math.sqrt(32), 2),   # tall box: corners (9, 14), (11, 14)
    ([8, 2], 90, math.sqrt(32), 2),  # the same box given lying down and turned by 90 deg
    ([8, 2], 0, math.sqrt(2), 8),    # lying down: corners (6, 11), (14, 11)
], ids=["tall", "turned", "flat"])
def test_box_detour_goes_round_two_corners(size, heading, d, top):
    w = world(obstacles=[{"shape": "box", "center": [10, 10], "size": size,
                          "heading_deg": heading}])
    length, _ = tour.shortest_path(w, (5, 10), (15, 10))
    assert taut_over_box(d, R, top) - 1e-9 <= length <= taut_over_box(d, outer(R), top)


# --------------------------------------------------------------------------- random worlds
def random_world(rng: np.random.Generator) -> World:
    walls, obstacles = [], []
    for _ in range(rng.integers(0, 4)):
        a = rng.uniform(3, 17, 2)
        b = np.clip(a + rng.uniform(-6, 6, 2), 0, 20)
        if np.linalg.norm(b - a) > 0.5:
            walls.append({"start": a.tolist(), "end": b.tolist()})
    for _ in range(rng.integers(0, 4)):
        c = rng.uniform(3, 17, 2).tolist()
        if rng.random() < 0.5:
            obstacles.append({"shape": "cylinder", "center": c, "radius": rng.uniform(0.2, 2)})
        else:
            obstacles.append({"shape": "box", "center": c, "size": rng.uniform(0.3, 4, 2).tolist(),
                              "heading_deg": rng.uniform(-180, 180)})
    return world(walls=walls, obstacles=obstacles)


@pytest.mark.parametrize("seed", range(12))
def test_found_paths_are_collision_free_and_add_up(seed):
    rng = np.random.default_rng(seed)
    w = random_world(rng)
    found = 0
    for _ in range(8):
        p, q = tuple(rng.uniform(0.3, 19.7, 2)), tuple(rng.uniform(0.3, 19.7, 2))
        length, points = tour.shortest_path(w, p, q)
        if not math.isfinite(length):
            assert points == []
            continue
        found += 1
        assert length >= math.dist(p, q) - 1e-12
        assert length == pytest.approx(sum(math.dist(a, b) for a, b in zip(points, points[1:])))
        for a, b in zip(points, points[1:]):
            assert clearance(w, a, b) >= w.robot.radius - 1e-7
        if clearance(w, p, q) >= w.robot.radius:  # straight line free: it is the answer
            assert length == pytest.approx(math.dist(p, q), abs=1e-12)
    assert found > 0


@pytest.mark.parametrize("seed", range(8))
def test_paths_by_the_targets_tree_have_the_forward_dijkstras_lengths(seed):
    # path_to reuses one Dijkstra from q for every start: the same shortest lengths as path's
    # Dijkstra from p, and its corners are a clear path of that length
    rng = np.random.default_rng(200 + seed)
    w = random_world(rng)
    graph = tour.visibility_graph(w)
    q = tuple(rng.uniform(0.3, 19.7, 2))
    for _ in range(6):
        p = tuple(rng.uniform(0.3, 19.7, 2))
        length, _ = graph.path(p, q)
        again, points = graph.path_to(p, q)
        if not math.isfinite(length):
            assert again == math.inf and points == []
            continue
        assert again == pytest.approx(length, rel=1e-12)
        assert again == pytest.approx(sum(math.dist(a, b) for a, b in zip(points, points[1:])))
        assert points[0] == p and points[-1] == q
        for a, b in zip(points, points[1:]):
            assert clearance(w, a, b) >= w.robot.radius - 1e-7


# --------------------------------------------------------------------------- errors
def test_unreachable_waypoint_names_mission_key():
    # waypoint 1 sits in a closed square room of walls
    box = [[12, 12], [16, 12], [16, 16], [12, 16]]
    walls = [{"start": box[i], "end": box[(i + 1) % 4]} for i in range(4)]
    w = world(walls=walls, missions={"tour": [[5, 5], [14, 14]]})
    with pytest.raises(WorldError) as info:
        tour.tour_length(w)
    assert info.value.key == "missions.tour[1]"
    assert "cannot be reached" in info.value.message


def test_waypoint_too_close_to_a_wall_is_reported():
    w = world(walls=[{"start": [5, 2], "end": [5, 18]}], missions={"A": [[5.1, 10]]})
    with pytest.raises(WorldError, match=r"within robot.radius") as info:
        tour.tour_length(w)
    assert info.value.key == "missions.A[0]"


def test_unknown_mission_name():
    with pytest.raises(WorldError, match="no mission named 'Z'"):
        tour.tour_length(world(), "Z")


def test_shortest_path_reports_unreachable_as_inf():
    w = world(walls=[{"start": [10, 0], "end": [10, 20]}])
    assert tour.shortest_path(w, (5, 5), (15, 5)) == (math.inf, [])


# --------------------------------------------------------------------------- the graph's cost
def dense_path_length(graph, p, q) -> float:
    """A slow reference: Dijkstra over every clear vertex pair (no tangent pruning)."""
    pts = np.concatenate([[p], graph.verts, [q]])
    dist = graph.visible_lengths(pts, pts)
    best = np.full(len(pts), np.inf)
    best[0] = 0.0
    done = np.zeros(len(pts), bool)
    for _ in range(len(pts)):
        u = int(np.argmin(np.where(done, np.inf, best)))
        if not np.isfinite(best[u]):
            break
        done[u] = True
        best = np.minimum(best, best[u] + dist[u])
    return float(best[-1])


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_the_pruned_graph_finds_the_dense_graphs_lengths(seed):
    # only edges tangent to their end vertices' polygons are kept: a shortest path turns
    # round a shape, so the lengths equal those over every clear pair
    rng = np.random.default_rng(100 + seed)
    w = random_world(rng)
    graph = tour.visibility_graph(w)
    for _ in range(6):
        p, q = tuple(rng.uniform(0.3, 19.7, 2)), tuple(rng.uniform(0.3, 19.7, 2))
        length, _ = graph.path(p, q)
        if graph.free(np.array([p, q])).all():
            assert length == pytest.approx(dense_path_length(graph, p, q), rel=1e-12)


def many_obstacles(n: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    obstacles = [{"shape": "cylinder" if i % 2 else "box",
                  "center": [float(v) for v in rng.uniform(1.5, 18.5, 2)], "radius": 0.2,
                  "size": [0.4, 0.3], "heading_deg": float(rng.uniform(0, 90))}
                 for i in range(n)]
    return {"obstacles": obstacles, "robot": {"start": {"x": 0.5, "y": 0.5, "heading_deg": 0}},
            "missions": {"A": [[19.5, 19.5]]}}


@pytest.mark.slow
def test_a_hundred_static_obstacles_build_in_bounded_work_and_memory():
    # before: ~32 vertices a shape, every vertex pair tested against every shape (100
    # obstacles: over 2 minutes; 1,000: 8.8 GB). Work is counted as clearance tests.
    import tracemalloc

    w = parse_world(many_obstacles(100), "<test>")
    tested = []
    real_clear = tour.VisibilityGraph.clear

    def counted(self, P, Q):
        tested.append(len(P))
        return real_clear(self, P, Q)

    tracemalloc.start()
    try:
        with mock.patch.object(tour.VisibilityGraph, "clear", counted):
            length = tour.tour_length(w)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    n = len(tour.visibility_graph(w).verts)
    assert math.isfinite(length) and length >= math.dist((0.5, 0.5), (19.5, 19.5))
    assert sum(tested) < n * n / 20, f"{sum(tested)} segments tested for {n} vertices"
    assert peak < 150e6, f"{peak / 1e6:.0f} MB"


@pytest.mark.parametrize("n, key", [(1000, "obstacles"),
                                    pytest.param(10000, "obstacles", marks=pytest.mark.slow)])
def test_too_many_static_obstacles_are_refused_at_load_in_one_line(n, key):
    data = many_obstacles(n)
    with mock.patch.object(tour.VisibilityGraph, "__init__",
                           side_effect=AssertionError("the graph was built")):
        with pytest.raises(WorldError, match=r"optimal-tour graph .* the limit is 1e\+09") as e:
            parse_world(data, "<test>")
    assert e.value.key == key and "\n" not in str(e.value)


def test_too_many_walls_are_refused_at_load():
    walls = [{"start": [1 + (i % 90) * 0.2, 1 + (i // 90) * 0.5],
              "end": [1.1 + (i % 90) * 0.2, 1 + (i // 90) * 0.5]} for i in range(3000)]
    with pytest.raises(WorldError, match="3000 walls") as e:
        parse_world({"walls": walls, "missions": {"A": [[19.5, 19.5]]}}, "<test>")
    assert e.value.key == "walls"


def test_the_limit_admits_the_documented_sizes():
    assert tour.graph_work(parse_world(many_obstacles(150), "<t>"))[1] <= tour.MAX_TOUR_WORK
