"""Optimal tour length over the static geometry: a visibility graph for the robot's centre.

The robot's centre must keep ``robot.radius`` from every static wall, the arena boundary and
every static obstacle (dynamic obstacles are ignored). Each inflated shape is approximated from
outside by a circumscribed polygon (``SIDES`` sides per round end), so a length found here is a
collision-free path and a tight upper bound on the true optimum: at most the optimum around
shapes inflated by ``radius / cos(pi / SIDES)`` (+0.5 % of the arc parts for 32 sides).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from navrl.errors import WorldError
from navrl.kernels import geometry
from navrl.world.layout import StaticLayout, static_layout
from navrl.world.schema import Point, World

SIDES = 32  # a multiple of 4, so polygon edges lie parallel to wall and box sides
NUDGE = 1e-6  # vertices pushed outward so tangent edges clear their own shape
TOL = 1e-9  # slack in the clearance test
# Point pairs x shapes tested at once by visible_lengths: each temporary stays near 16 MB (float64).
CHUNK_TESTS = 2_000_000
_CACHED_GRAPHS = 16  # distinct (layout, radius) graphs kept; a run needs one
_CACHED_TOURS = 64  # (world, mission) tour lengths kept


class VisibilityGraph:
    """A static layout's shapes inflated by r, their polygon vertices and the vertex-to-vertex
    distances.

    The arena bounds the robot's centre as a box (``lo``, ``hi``); the world file's walls and
    the static boxes' edges are the segments it may not cross or come within r of.
    """

    def __init__(self, layout: StaticLayout, r: float):
        self.layout = layout
        self.r = r
        self.lo = np.array([r, r])
        self.hi = np.array([layout.width - r, layout.height - r])
        wall_a, wall_b = layout.wall_a[layout.interior], layout.wall_b[layout.interior]
        box_corners = layout.box_corners
        self.seg_a = np.concatenate([wall_a, box_corners.reshape(-1, 2)])
        self.seg_b = np.concatenate([wall_b, np.roll(box_corners, -1, axis=1).reshape(-1, 2)])
        self.circles = layout.circle_centers
        self.circle_r = layout.circle_radii + r
        self.box_c, self.box_half = layout.box_centers, layout.box_half
        self.box_h = layout.box_headings
        # polygons go round every wall end, box corner and cylinder, each turned to its shape
        wall_angle = [math.atan2(b[1] - a[1], b[0] - a[0])
                      for a, b in zip(wall_a.tolist(), wall_b.tolist())]
        n_walls, n_boxes = len(wall_angle), len(self.box_c)
        corners = np.concatenate([np.stack([wall_a, wall_b], 1).reshape(-1, 2),
                                  box_corners.reshape(-1, 2), self.circles])
        corner_r = np.concatenate([np.full(2 * n_walls + 4 * n_boxes, r), self.circle_r])
        corner_angle = np.concatenate([np.repeat(wall_angle, 2), np.repeat(self.box_h, 4),
                                       np.zeros(len(self.circles))])

        # circumscribed polygons: edges tangent at angle + k 2pi/SIDES, vertices halfway
        k = np.arange(SIDES)
        if len(corners):
            c = corners[:, None, :]
            rad = (corner_r / math.cos(math.pi / SIDES) + NUDGE)[:, None]
            theta = corner_angle[:, None] + (k + 0.5) * 2 * math.pi / SIDES
            verts = (c + rad[..., None] * np.stack([np.cos(theta), np.sin(theta)], -1))
            verts = verts.reshape(-1, 2)
            verts = verts[self.free(verts)]
        else:
            verts = np.zeros((0, 2))
        self.verts = verts
        self.dist = self.visible_lengths(verts, verts)

    def free(self, points: np.ndarray) -> np.ndarray:
        """points (N,2) -> bool (N,): the robot's centre may stand there."""
        ok = np.all((points >= self.lo - TOL) & (points <= self.hi + TOL), axis=-1)
        if len(self.seg_a):
            d = geometry.point_segments(points, self.seg_a, self.seg_b)
            ok &= np.all(d >= self.r - TOL, axis=-1)
        if len(self.circles):
            d = np.linalg.norm(points[:, None, :] - self.circles[None], axis=-1)
            ok &= np.all(d >= self.circle_r - TOL, axis=-1)
        if len(self.box_c):
            n = len(points)
            d = geometry.point_boxes(points, np.broadcast_to(self.box_c, (n, *self.box_c.shape)),
                                     np.broadcast_to(self.box_half, (n, *self.box_half.shape)),
                                     np.broadcast_to(self.box_h, (n, len(self.box_h))))
            ok &= np.all(d >= self.r - TOL, axis=-1)
        return ok

    def visible_lengths(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """p (N,2), q (M,2) of free points -> (N,M): |pq| where segment pq stays clear, else inf.

        Free end points inside the (convex) arena box keep the whole segment inside it; a
        segment with free ends is clear of a wall or box edge when it does not cross it and
        no end point of either lies within r of the other.
        """
        out = np.empty((len(p), len(q)))
        rows = max(1, CHUNK_TESTS // max(1, len(q) * max(1, len(self.seg_a), len(self.circles))))
        for s in range(0, len(p), rows):
            pp = p[s:s + rows, None, :]  # (n,1,2)
            qq = q[None, :, :]  # (1,M,2)
            ok = np.ones((len(pp), len(q)), dtype=bool)
            if len(self.seg_a):
                P, Q = pp[..., None, :], qq[..., None, :]  # (n,M,1,2)
                a, b = self.seg_a, self.seg_b  # (S,2)
                cross = geometry.segments_intersect(P, Q, a, b)
                near = np.minimum(geometry.segment_point_distance(P, Q, a),
                                  geometry.segment_point_distance(P, Q, b))
                ok &= ~np.any(cross | (near < self.r - TOL), axis=-1)
            if len(self.circles):
                d = geometry.segment_point_distance(pp[..., None, :], qq[..., None, :],
                                                    self.circles)
                ok &= np.all(d >= self.circle_r - TOL, axis=-1)
            out[s:s + rows] = np.where(ok, np.linalg.norm(pp - qq, axis=-1), np.inf)
        return out

    def path(self, p: Point, q: Point) -> tuple[float, list[Point]]:
        """Dijkstra over {p, vertices, q}; (inf, []) when q cannot be reached."""
        ends = np.array([p, q], dtype=float)
        if not self.free(ends).all():
            return math.inf, []
        if np.isfinite(self.visible_lengths(ends[:1], ends[1:])[0, 0]):
            return math.dist(p, q), [tuple(p), tuple(q)]
        n = len(self.verts)
        # node 0 = p, 1..n = vertices, n+1 = q
        to_ends = self.visible_lengths(self.verts, ends)  # (n,2)
        dist = np.full(n + 2, np.inf)
        prev = np.full(n + 2, -1)
        done = np.zeros(n + 2, dtype=bool)
        dist[0] = 0.0
        for _ in range(n + 2):
            u = int(np.argmin(np.where(done, np.inf, dist)))
            if not np.isfinite(dist[u]) or u == n + 1:
                break
            done[u] = True
            if u == 0:
                edges = np.concatenate([[np.inf], to_ends[:, 0], [np.inf]])
            else:
                edges = np.concatenate([[np.inf], self.dist[u - 1], [to_ends[u - 1, 1]]])
            better = ~done & (dist[u] + edges < dist)
            dist[better] = dist[u] + edges[better]
            prev[better] = u
        if not np.isfinite(dist[n + 1]):
            return math.inf, []
        points, node = [], n + 1
        while node != -1:
            points.append(tuple(q) if node == n + 1 else tuple(p) if node == 0
                          else tuple(self.verts[node - 1].tolist()))
            node = prev[node]
        return float(dist[n + 1]), points[::-1]


def visibility_graph(world: World) -> VisibilityGraph:
    """The graph the robot's centre moves on among ``world``'s static shapes (built once)."""
    return _graph(static_layout(world), world.robot.radius)


@functools.lru_cache(maxsize=_CACHED_GRAPHS)
def _graph(layout: StaticLayout, r: float) -> VisibilityGraph:
    return VisibilityGraph(layout, r)


def shortest_path(world: World, p: Point, q: Point) -> tuple[float, list[Point]]:
    """Shortest collision-free path [m] for the robot's centre from p to q, and its corners.

    Returns ``(math.inf, [])`` when q cannot be reached (or p or q is not a free position).
    """
    return visibility_graph(world).path(tuple(map(float, p)), tuple(map(float, q)))


@functools.lru_cache(maxsize=_CACHED_TOURS)
def _tour(world: World, name: str | None) -> float:
    try:
        mission = world.mission(name)
    except KeyError:
        names = ", ".join(m.name for m in world.missions)
        raise WorldError(world.source, "missions",
                         f"no mission named {name!r} (missions: {names})") from None
    graph = visibility_graph(world)
    here: Point = (world.robot.start.x, world.robot.start.y)
    total = 0.0
    for i, waypoint in enumerate(mission.waypoints):
        length, _ = graph.path(here, waypoint)
        if not math.isfinite(length):
            why = ("lies within robot.radius of static geometry"
                   if not graph.free(np.array([waypoint]))[0]
                   else "cannot be reached from the previous point without collision")
            raise WorldError(world.source, f"missions.{mission.name}[{i}]",
                             f"{[*waypoint]} {why}")
        total += length
        here = waypoint
    return total


def tour_length(world: World, mission_name: str | None = None) -> float:
    """Optimal length [m] of the mission's tour: start pose, then every waypoint in order."""
    return _tour(world, mission_name)


def step_cap(world: World, mission_name: str | None = None) -> int:
    """The episode's step cap: ``episode.step_cap`` if set, else
    ceil(step_cap_factor x optimal tour length / L)."""
    if world.episode.step_cap is not None:
        return int(world.episode.step_cap)
    length = tour_length(world, mission_name)
    return math.ceil(world.episode.step_cap_factor * length / world.robot.step_length)
