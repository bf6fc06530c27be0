"""A safety shield over the navigator's seven actions (F, L30, L60, R30, R60, B, GOAL).

For each action the robot's pose after the step (and halfway along its arc) is predicted in
the robot's frame, as ``Sim`` moves it; the action is allowed when both points keep more than
``d_col + margin`` from every sensed ray endpoint (rays that hit something within range).
``margin`` covers the obstacles' own motion during the step (speed x dt). Directions no ray
covers are unknown: an action heading more than ``blind_deg`` away from every ray is refused
(without rear rays, B is). Depth 2 keeps an escape: where possible, only actions after which
some second action still keeps ``d_col + 2 margin``; ``escape_prefer`` asks that much more of
the escape while some action has it, so the robot stays out of places a moving obstacle can
close (an escape with room to spare, not a last one). ``prefer`` keeps a buffer while one can:
where some action keeps ``margin + prefer``, only those. When every action is refused, the one
whose predicted points keep the largest clearance is allowed: the mask always allows one.

With ``static_margin``, the static map (walls, static cylinders and boxes) is a shape the
shield knows: the predicted points' distance to it is measured on the map at the robot's pose,
so a wall seen end-on (it drops out of every ray) is kept from as well, and it needs only
``d_col + static_margin``, since it does not move. Ray hits on the map then count for nothing;
only the hits off the map (moving obstacles) need ``d_col + margin``. In a 1.6 m doorway a
0.25 m margin leaves the robot's centre 0.6 m; a 0.05 m static margin leaves 1.0 m.

With ``predict``, each hit is first moved by its surface's motion over the last step
(``agent/navigator/motion.py``, measured by the sensor): to where it will be at the end point's time (one
step), the midpoint's (half a step) and the escape's (two steps). The margin then covers only
what that misses (motion along a surface, a change of course, the outline between rays), and
an obstacle that closes in from the side is refused a step earlier than its distance alone says.
"""

from __future__ import annotations

import math

import numpy as np

from navrl.agent.navigator.observation import GOAL_OUTPUT, HIT_EPS, N_NAV_ACTIONS, map_hits
from navrl.kernels import geometry as geo
from navrl.spaces import ACTION_TRAVEL, ACTION_TURN_DEG, NUM_ACTIONS, nearest_forward_action
from navrl.world.layout import MAP_DISTANCE_CAP, StaticLayout, static_layout
from navrl.world.schema import Navigator, World


#: Where a ray hit nothing, the escape measures to a point this far off in x and y [m]: no
#: second end point comes near it, and the static map is nearer still.
NO_HIT = 1e6


def _row_min(values: np.ndarray, row: np.ndarray, b: int) -> np.ndarray:
    """(b, ...) for each of b rows the least of ``values`` (P, ...) over the entries of that
    row (``row`` (P,), sorted), inf where a row has none."""
    out = np.full((b,) + values.shape[1:], np.inf)
    if row.size:
        starts = np.flatnonzero(np.concatenate(([True], row[1:] != row[:-1])))
        out[row[starts]] = np.minimum.reduceat(values, starts, axis=0)
    return out


#: [m] added to the bound on which static shapes can be a point's nearest: far above the
#: rounding of the distances it compares.
CULL_SLACK = 1e-6


class NearMap:
    """A static layout's distance (``StaticLayout.distance``'s values, bit for bit) at points
    near the robots, measured only to the shapes that can be nearest: a point within ``reach``
    of its robot is at least D - reach from a shape D from the robot (distances are
    1-Lipschitz), so a shape farther than the robot's nearest + 2 reach cannot be its nearest,
    and the least of the others is the least of all."""

    def __init__(self, layout: StaticLayout):
        self.layout = layout
        self.wall_a, self.wall_b = layout.wall_a, layout.wall_b
        self.circle_c, self.circle_r = layout.circle_centers, layout.circle_radii
        self.box_c, self.box_half = layout.box_centers, layout.box_half
        self.box_h = layout.box_headings

    def to_shapes(self, origin: np.ndarray) -> list[np.ndarray]:
        """The distances (B, S) from ``origin`` (B, 2) to the walls, circles and boxes, and
        (B, 1) to the map's blocked cells (up to twice MAP_DISTANCE_CAP, where the layout's
        distance stops: a point within that cap of its robot can be nearer than the cap to
        the cells)."""
        out = []
        if self.layout.grid is not None:  # a lower bound past the cap, for the culling
            out.append(self.layout.grid.distance(origin, 2 * MAP_DISTANCE_CAP)[:, None])
        if self.wall_a.size:
            out.append(geo.point_segments(origin, self.wall_a, self.wall_b))
        if self.circle_r.size:
            out.append(geo.point_circles(origin, self.circle_c[None], self.circle_r[None]))
        if self.box_h.size:
            out.append(geo.point_boxes(origin, self.box_c[None], self.box_half[None],
                                       self.box_h[None]))
        return out

    def distance(self, pts: np.ndarray, origin: np.ndarray, reach: np.ndarray,
                 shapes: list | None = None) -> np.ndarray:
        """(B, N): the distance of each of ``pts`` (B, N, 2), all within ``reach`` (B,) of
        their row's ``origin`` (B, 2), to the nearest static surface (inf when none);
        ``shapes``: ``to_shapes(origin)``, when known."""
        b, n = pts.shape[:2]
        out = np.full((b, n), np.inf)
        parts = self.to_shapes(origin) if shapes is None else shapes
        kinds = self._kinds()
        if self.layout.grid is not None:
            # the cells count only up to the cap, so they bound none of the other shapes:
            # measured on their own, in the rows whose points can come under the cap
            (cells, *parts), (grid, *kinds) = parts, kinds
            row = np.flatnonzero(cells[:, 0] <= MAP_DISTANCE_CAP + reach)
            if row.size:
                out[row] = grid(pts[row], None)
        if parts:
            bound = np.min([d.min(1) for d in parts], 0) + 2 * reach + CULL_SLACK
            for kind, d in zip(kinds, parts):
                row, shape = np.nonzero(d <= bound[:, None])
                if row.size:
                    np.minimum(out, _row_min(kind(pts[row], shape), row, b), out=out)
        return out

    def _grid(self, points: np.ndarray) -> np.ndarray:
        """(N,) the distance of ``points`` (N, 2) to the map's blocked cells, as
        ``StaticLayout.distance`` counts it (inf from MAP_DISTANCE_CAP on)."""
        d = self.layout.grid.distance(points, MAP_DISTANCE_CAP)
        d[d >= MAP_DISTANCE_CAP] = np.inf
        return d

    def _kinds(self):
        """The distance of (P, N, 2) points to shape i (P,) of a kind, one function a kind
        present (in ``to_shapes``'s order): the layout's kernels, pair by pair."""
        kinds = []
        if self.layout.grid is not None:  # one shape: its blocked cells
            kinds.append(lambda p, i: self._grid(p.reshape(-1, 2)).reshape(p.shape[:-1]))
        if self.wall_a.size:
            kinds.append(lambda p, i: geo.segment_point_distance(
                self.wall_a[i][:, None], self.wall_b[i][:, None], p))
        if self.circle_r.size:
            kinds.append(lambda p, i: geo.point_circles(
                p, self.circle_c[i][:, None, None], self.circle_r[i][:, None, None])[..., 0])
        if self.box_h.size:
            kinds.append(lambda p, i: geo.point_boxes(
                p, self.box_c[i][:, None, None], self.box_half[i][:, None, None],
                self.box_h[i][:, None, None])[..., 0])
        return kinds


class Shield:
    """``mask(rays, bearing) -> (B, 7)`` allowed actions, from the rays at ``angles``."""

    def __init__(self, world: World, angles: np.ndarray, cfg: Navigator):
        self.cfg = cfg
        self.on = cfg.shield
        self.range = world.sensors.range
        self.d_col = world.thresholds.d_col
        self.d_safe = world.thresholds.d_col + cfg.margin
        self.L = world.robot.step_length
        lim = world.robot.goal_turn_max_deg
        self.goal_turn_max = None if lim is None else math.radians(lim)
        turn = np.radians(ACTION_TURN_DEG)
        travel = ACTION_TRAVEL * self.L
        ex, ey, _ = geo.arc_endpoint(0.0, 0.0, 0.0, turn, travel)
        mx, my, _ = geo.arc_endpoint(0.0, 0.0, 0.0, turn / 2, travel / 2)
        self.pts = np.stack([np.stack([ex, ey], -1), np.stack([mx, my], -1)], 1)  # (6, 2, 2)
        self.end_h = turn  # heading change of each fixed action
        self.ex, self.ey = ex, ey
        # the second end points after each fixed first action (6, 6): the same for every robot
        c, s = np.cos(turn)[:, None], np.sin(turn)[:, None]
        self.x2_fixed = ex[:, None] + c * ex - s * ey
        self.y2_fixed = ey[:, None] + s * ex + c * ey
        fx, fy = self.x2_fixed - NO_HIT, self.y2_fixed - NO_HIT
        self.far_fixed = np.sqrt(fx * fx + fy * fy)  # their distance to a miss
        self.angles = np.asarray(angles, float)
        self.ca, self.sa = np.cos(self.angles), np.sin(self.angles)
        # which fixed actions head into a blind spot (by their end point's direction)
        self.fixed_blind = np.array([self._blind(math.atan2(ey[i], ex[i]))
                                     for i in range(NUM_ACTIONS)])
        self.static = None if cfg.static_margin is None else static_layout(world)
        self.near_map = None if self.static is None else NearMap(self.static)
        # a map distance counts as this much more clearance: it needs static_margin, not margin
        self.credit = 0.0 if self.static is None else cfg.margin - cfg.static_margin

    def _blind(self, phi: float) -> bool:
        gap = np.abs((self.angles - phi + math.pi) % (2 * math.pi) - math.pi)
        return bool(gap.min() > math.radians(self.cfg.blind_deg))

    def _goal_turn(self, bearing: np.ndarray) -> np.ndarray:
        if self.goal_turn_max is None:
            return bearing
        return np.clip(bearing, -self.goal_turn_max, self.goal_turn_max)

    def goal_points(self, bearing: np.ndarray) -> np.ndarray:
        """(B, 2, 2): GOAL's end point and midpoint in the robot's frame."""
        if self.goal_turn_max is None:  # face the waypoint, then step straight
            c, s = np.cos(bearing), np.sin(bearing)
            return np.stack([np.stack([c * self.L, s * self.L], -1),
                             np.stack([c * self.L / 2, s * self.L / 2], -1)], 1)
        turn = self._goal_turn(bearing)
        ex, ey, _ = geo.arc_endpoint(0.0, 0.0, 0.0, turn, self.L)
        mx, my, _ = geo.arc_endpoint(0.0, 0.0, 0.0, turn / 2, self.L / 2)
        return np.stack([np.stack([ex, ey], -1), np.stack([mx, my], -1)], 1)

    def _hit_list(self, rays: np.ndarray, off_map: np.ndarray | None
                  ) -> tuple[np.ndarray, np.ndarray]:
        """(row, ray) of the sensed hits, by row: the rays within range (and, with the static
        map, off it: ``off_map``), the only ones a clearance can be short to."""
        hit = rays < self.range - HIT_EPS
        if off_map is not None:
            hit &= off_map
        return np.nonzero(hit)

    def _moved(self, rays: np.ndarray, row: np.ndarray, ray: np.ndarray,
               motion: np.ndarray | None, ahead: tuple[float, ...]
               ) -> tuple[np.ndarray, np.ndarray]:
        """(P, T): the hits (row, ray) in the robot's frame ``ahead`` steps from now (moved by
        ``motion`` (B, K, 2) per step; without it T = 1, they stand)."""
        r = rays[row, ray]
        x, y = (r * self.ca[ray])[:, None], (r * self.sa[ray])[:, None]
        if motion is not None:
            k = np.asarray(ahead)[None, :]
            m = motion[row, ray]
            x, y = x + k * m[:, None, 0], y + k * m[:, None, 1]
        return x, y

    def _off_map(self, rays: np.ndarray, pose: np.ndarray | None,
                 off_map: np.ndarray | None) -> np.ndarray | None:
        """(B, K) the hits the map does not explain (None without the static map)."""
        if self.static is None:
            return None
        if off_map is None:
            off_map = ~map_hits(self.static, rays, self.angles, pose, self.range)
        return off_map

    @staticmethod
    def _to_map(x: np.ndarray, y: np.ndarray, pose: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Robot-frame points (B, ...) at the robots' poses (B, 3) -> map coordinates."""
        shape = (-1,) + (1,) * (x.ndim - 1)
        c, s = np.cos(pose[:, 2]).reshape(shape), np.sin(pose[:, 2]).reshape(shape)
        return pose[:, 0].reshape(shape) + c * x - s * y, pose[:, 1].reshape(shape) + s * x + c * y

    def _on_map(self, x: np.ndarray, y: np.ndarray, pose: np.ndarray, credit: float,
                shapes: list | None = None) -> np.ndarray:
        """Robot-frame points (B, ...) -> their distance to the static map plus ``credit``."""
        wx, wy = self._to_map(x, y, pose)
        b = pose.shape[0]
        reach = np.sqrt(x * x + y * y).reshape(b, -1).max(1, initial=0.0)
        pts = np.stack([wx, wy], -1).reshape(b, -1, 2)
        return (self.near_map.distance(pts, pose[:, :2], reach, shapes).reshape(x.shape)
                + credit)

    def clearance(self, rays: np.ndarray, bearing: np.ndarray,
                  pose: np.ndarray | None = None, off_map: np.ndarray | None = None,
                  motion: np.ndarray | None = None,
                  map_shapes: list | None = None) -> np.ndarray:
        """rays (B, K), bearing (B,) -> (B, 7) the smallest distance from each action's
        predicted points to a sensed hit (inf when none), each hit moved by ``motion`` (B, K, 2)
        to the point's time (end point: one step, midpoint: half) when given; with the static
        map (at the robots' poses (B, 3)), to the map plus margin - static_margin where that is
        smaller (``map_shapes``: the robots' ``NearMap.to_shapes``, when known)."""
        b = rays.shape[0]
        row, ray = self._hit_list(rays, self._off_map(rays, pose, off_map))
        hx, hy = self._moved(rays, row, ray, motion, (1.0, 0.5))  # (P, 2 or 1)
        pts = np.concatenate([np.broadcast_to(self.pts, (b, NUM_ACTIONS, 2, 2)),
                              self.goal_points(bearing)[:, None]], 1)  # (B, 7, 2, 2)
        dx = pts[row, ..., 0] - hx[:, None]  # (P, 7, 2): each hit's row's points
        dy = pts[row, ..., 1] - hy[:, None]
        d = np.sqrt(dx * dx + dy * dy)
        d = _row_min(np.where(np.isnan(d), np.inf, d), row, b)
        if self.static is not None:
            d = np.minimum(d, self._on_map(pts[..., 0], pts[..., 1], pose, self.credit,
                                           map_shapes))
        return d.min(-1)

    def escape(self, rays: np.ndarray, bearing: np.ndarray,
               pose: np.ndarray | None = None, off_map: np.ndarray | None = None,
               motion: np.ndarray | None = None,
               map_shapes: list | None = None) -> np.ndarray:
        """(B, 7): for each first action, the best clearance over the six second actions of
        the second end point from the hits (two steps' ``motion`` on, when given; and the map,
        as in ``clearance``, with twice the credit: the escape needs two margins)."""
        b = rays.shape[0]
        off = self._off_map(rays, pose, off_map)
        row, ray = self._hit_list(rays, off)
        hx, hy = self._moved(rays, row, ray, motion, (2.0,))
        gh = self._goal_turn(bearing)
        if self.goal_turn_max is None:
            gx, gy = np.cos(bearing) * self.L, np.sin(bearing) * self.L
        else:
            gx, gy, _ = geo.arc_endpoint(0.0, 0.0, 0.0, gh, self.L)
        c, s = np.cos(gh)[:, None], np.sin(gh)[:, None]
        x2 = np.concatenate([np.broadcast_to(self.x2_fixed, (b, NUM_ACTIONS, NUM_ACTIONS)),
                             (gx[:, None] + c * self.ex - s * self.ey)[:, None]], 1)  # (B, 7, 6)
        y2 = np.concatenate([np.broadcast_to(self.y2_fixed, (b, NUM_ACTIONS, NUM_ACTIONS)),
                             (gy[:, None] + s * self.ex + c * self.ey)[:, None]], 1)
        dx = x2[row] - hx[:, :, None]  # (P, 7, 6): each hit's row's points
        dy = y2[row] - hy[:, :, None]
        d = _row_min(np.sqrt(dx * dx + dy * dy), row, b)
        # a ray that hit nothing stands for a point NO_HIT off in x and y
        miss = np.flatnonzero(np.bincount(row, minlength=b) < rays.shape[1])
        if miss.size:
            fx, fy = x2[miss, NUM_ACTIONS] - NO_HIT, y2[miss, NUM_ACTIONS] - NO_HIT
            d[miss, :NUM_ACTIONS] = np.minimum(d[miss, :NUM_ACTIONS], self.far_fixed)
            d[miss, NUM_ACTIONS] = np.minimum(d[miss, NUM_ACTIONS], np.sqrt(fx * fx + fy * fy))
        if self.static is not None:
            d = np.minimum(d, self._on_map(x2, y2, pose, 2 * self.credit, map_shapes))
        return d.max(-1)

    def mask_for(self, sensor) -> np.ndarray:
        """(B, 7) the allowed actions after ``sensor``'s last observation. Where it heads for
        a sub-goal, GOAL is executed as the forward action nearest it (NavSensor.executed),
        so GOAL is allowed where that action is."""
        on_map = sensor.on_map if sensor.uses_map else None
        ok = self.mask(sensor.rays, sensor.goal_bearing, sensor.pose,
                       None if on_map is None else ~on_map,
                       sensor.motion if self.cfg.predict else None)
        rows = np.flatnonzero(sensor.sub_goal)
        if rows.size:
            ok[rows, GOAL_OUTPUT] = ok[rows, nearest_forward_action(sensor.goal_bearing[rows])]
            none = ~ok[rows].any(1)
            if none.any():  # only GOAL was allowed: keep the one allowed
                ok[rows[none], nearest_forward_action(sensor.goal_bearing[rows[none]])] = True
        return ok

    def mask(self, rays: np.ndarray, bearing: np.ndarray, pose: np.ndarray | None = None,
             off_map: np.ndarray | None = None, motion: np.ndarray | None = None
             ) -> np.ndarray:
        """(B, 7) bool: the allowed actions (at least one per row); ``pose`` (B, 3), the
        robots' poses, is needed with the static map (``off_map`` (B, K), the rays whose hits
        the map does not explain, when known); ``motion`` (B, K, 2), each hit's motion per
        step in the robot's frame, extrapolates the hits (``navigator.predict``)."""
        if self.static is not None and pose is None:
            raise ValueError("a shield with the static map (static_margin) needs the poses")
        b = rays.shape[0]
        if not self.on:
            return np.ones((b, N_NAV_ACTIONS), bool)
        cfg = self.cfg
        clear = np.full((b, N_NAV_ACTIONS), np.inf)
        reach = self.L + self.d_safe + cfg.prefer
        if cfg.depth >= 2:
            reach = max(reach, 2 * self.L + self.d_safe + cfg.margin + cfg.escape_prefer)
        ahead = rays if motion is None else rays - 2 * np.linalg.norm(motion, axis=-1)
        close = ahead.min(1) < reach + 1e-6  # only these can refuse anything
        if self.static is not None:  # a wall seen end-on is in no ray
            shapes = self.near_map.to_shapes(pose[:, :2])  # shared with the two below
            d_map = np.min([d.min(1) for d in shapes], 0) if shapes else np.full(b, np.inf)
            close |= d_map < reach + 1e-6
        near = np.flatnonzero(close)
        at = None if pose is None else pose[near]
        off = self._off_map(rays[near], at, None if off_map is None else off_map[near])
        moved = None if motion is None else motion[near]
        if near.size:
            near_shapes = None if self.static is None else [d[near] for d in shapes]
            clear[near] = self.clearance(rays[near], bearing[near], at, off, moved,
                                         map_shapes=near_shapes)
        ok = clear > self.d_safe
        ok[:, :NUM_ACTIONS] &= ~self.fixed_blind
        if cfg.depth >= 2 and near.size:
            esc = np.full((b, N_NAV_ACTIONS), np.inf)
            esc[near] = self.escape(rays[near], bearing[near], at, off, moved,
                                    map_shapes=near_shapes)
            keep = ok & (esc > self.d_safe + cfg.margin)
            ok = np.where(keep.any(1, keepdims=True), keep, ok)
            if cfg.escape_prefer > 0:  # room to escape two steps on, while some action has it
                roomy = ok & (esc > self.d_safe + cfg.margin + cfg.escape_prefer)
                prefer = roomy.any(1)
                if cfg.escape_prefer_range is not None:
                    # only where something that may move is near: without the static map,
                    # any hit may
                    close_by = rays[near] < cfg.escape_prefer_range
                    moving = np.zeros(b, bool)
                    moving[near] = (close_by if off is None else off & close_by).any(1)
                    prefer &= moving
                ok = np.where(prefer[:, None], roomy, ok)
        if cfg.prefer > 0:
            roomy = ok & (clear > self.d_safe + cfg.prefer)
            ok = np.where(roomy.any(1, keepdims=True), roomy, ok)
        # GOAL into a blind spot (its end point's direction)
        gp = self.goal_points(bearing)[:, 0]
        phi = np.arctan2(gp[:, 1], gp[:, 0])
        gap = np.abs((self.angles[None] - phi[:, None] + math.pi) % (2 * math.pi) - math.pi)
        ok[:, GOAL_OUTPUT] &= gap.min(1) <= math.radians(cfg.blind_deg)
        none = ~ok.any(1)
        if none.any():
            c = np.where(np.concatenate([np.broadcast_to(self.fixed_blind, (b, NUM_ACTIONS)),
                                         np.zeros((b, 1), bool)], 1), -1.0, clear)
            ok[np.flatnonzero(none), c[none].argmax(1)] = True
        return ok
