"""Batched physical state of B worlds: robot arcs, obstacle motion, placement, exact contact.

Every array carries a leading axis of B worlds. Obstacles occupy M fixed slots per world: the
static obstacles, then the listed dynamic ones, then the randomly drawn ones; slot i's shape
(cylinder or box) and motion model are the same in every world, so circles and boxes are two
fixed index sets and no step needs a Python loop over worlds, rays or obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navrl.engine.placement import place_random
from navrl.kernels import geometry as geo
from navrl.kernels import rng as crng
from navrl.kernels.folds import min_last
from navrl.spaces import ACTION_TRAVEL, ACTION_TURN_DEG, GOAL
from navrl.world.layout import static_layout
from navrl.world.schema import World

STATIC, BOUNCE, WANDER, PATROL = 0, 1, 2, 3
_MOTION_IDS = {"static": STATIC, "bounce": BOUNCE, "wander": WANDER, "patrol": PATROL}
# Skipping tests that cannot come true (ObstacleMotion here, and navrl.engine.single): a gap is
# trusted less SKIP_MARGIN [m] (far more than rounding, far less than any distance that
# matters), and a move's nominal length is widened to STRIDE_WIDEN x it + STRIDE_PAD [m].
SKIP_MARGIN = 1e-9
STRIDE_WIDEN, STRIDE_PAD = 1.0 + 1e-9, 1e-12
_NEVER = 1 << 62  # the step a slot's test with itself is due


@dataclass(frozen=True)
class Layout:
    """What a world file fixes for every world and episode (no B axis)."""

    wall_a: np.ndarray  # (S, 2) the static layout's wall starts [m]: file walls, then boundary
    wall_b: np.ndarray  # (S, 2) wall segment ends [m]
    inner_a: np.ndarray  # (S', 2) the walls of the world file (no boundary): obstacle motion
    inner_b: np.ndarray
    arena: tuple[float, float]  # (width, height) [m]
    is_circle: np.ndarray  # (M,) bool, slot shape
    motion: np.ndarray  # (M,) int, STATIC / BOUNCE / WANDER / PATROL
    random: np.ndarray  # (M,) bool, drawn anew each episode
    center0: np.ndarray  # (M, 2) start centres of the non-random slots
    radius0: np.ndarray  # (M,) cylinder radii of the non-random slots
    half0: np.ndarray  # (M, 2) box half extents of the non-random slots
    heading0: np.ndarray  # (M,) box headings [rad]
    speed0: np.ndarray  # (M,) speeds [m/s]
    bounce_heading0: np.ndarray  # (M,) bounce direction [rad]; nan = draw at random
    patrol_points: np.ndarray  # (M, P, 2) patrol loops, padded
    patrol_count: np.ndarray  # (M,) points per loop (0 = none)
    start: np.ndarray  # (3,) robot start pose x, y, heading [m, m, rad]
    keepout: np.ndarray  # (Q, 2) points random obstacles keep clear of (start, waypoints)

    @property
    def circle_slots(self) -> slice:
        """The circle slots as a slice: indexing with it is a view, never a copy."""
        return slice(0, int(self.is_circle.sum()))

    @property
    def box_slots(self) -> slice:
        return slice(int(self.is_circle.sum()), self.is_circle.size)


def build_layout(world: World) -> Layout:
    """Flatten a World into the fixed arrays every batched step uses; the walls are the
    world's static layout's (its order is this simulator's)."""
    static = static_layout(world)
    w, h = world.arena.width, world.arena.height
    wall_a, wall_b = static.wall_a, static.wall_b
    inner_a, inner_b = wall_a[static.interior], wall_b[static.interior]

    listed = list(world.obstacles) + list(world.dynamic.obstacles)
    rnd = world.dynamic.random
    n_fixed, n_rand = len(listed), rnd.count
    m = n_fixed + n_rand
    is_circle = np.zeros(m, bool)
    motion = np.zeros(m, int)
    center0 = np.zeros((m, 2))
    radius0 = np.zeros(m)
    half0 = np.zeros((m, 2))
    heading0 = np.zeros(m)
    speed0 = np.zeros(m)
    bounce0 = np.full(m, np.nan)
    p_max = max([len(o.motion.points) for o in listed] + [1])
    patrol_points = np.zeros((m, p_max, 2))
    patrol_count = np.zeros(m, int)
    for i, o in enumerate(listed):
        is_circle[i] = o.shape == "cylinder"
        motion[i] = _MOTION_IDS[o.motion.kind]
        center0[i] = o.center
        radius0[i] = o.radius
        half0[i] = (o.size[0] / 2, o.size[1] / 2)
        heading0[i] = math.radians(o.heading_deg)
        speed0[i] = o.motion.speed
        if o.motion.heading_deg is not None:
            bounce0[i] = math.radians(o.motion.heading_deg)
        if o.motion.points:
            patrol_count[i] = len(o.motion.points)
            patrol_points[i, : len(o.motion.points)] = o.motion.points
    for j in range(n_rand):
        i = n_fixed + j
        is_circle[i] = rnd.shapes[j % len(rnd.shapes)] == "cylinder"
        motion[i] = _MOTION_IDS[rnd.motion]
    random = np.arange(m) >= n_fixed
    # circles first: the circle and box sets become slices (views, never copies)
    perm = np.argsort(~is_circle, kind="stable")
    is_circle, motion, random, center0, radius0, half0, heading0, speed0, bounce0, \
        patrol_points, patrol_count = (a[perm] for a in (
            is_circle, motion, random, center0, radius0, half0, heading0, speed0, bounce0,
            patrol_points, patrol_count))
    s = world.robot.start
    start = np.array([s.x, s.y, math.radians(s.heading_deg)])
    keep = [start[:2]] + [np.asarray(p, float) for ms in world.missions for p in ms.waypoints]
    return Layout(wall_a, wall_b, inner_a, inner_b, (w, h), is_circle, motion, random, center0,
                  radius0, half0, heading0, speed0, bounce0, patrol_points, patrol_count, start,
                  np.array(keep).reshape(-1, 2))


class Sim:
    """Physical state of B worlds.

    Arrays (B worlds, M obstacle slots): ``pose (B, 3)``; ``center (B, M, 2)``, ``velocity
    (B, M, 2)``, ``speed (B, M)``, ``bound (B, M)`` (bounding radius used for obstacle-obstacle
    and obstacle-wall motion), ``radius (B, M)`` (cylinders), ``half (B, M, 2)`` and ``heading
    (B, M)`` (boxes), ``goal (B, M, 2)`` (wander / patrol target), ``goal_count (B, M)``,
    ``patrol_index (B, M)``.

    Read-only tables: ``moves`` (each action's arc, ``ActionMoves``), ``walls`` (every wall
    segment, the boundary included: contact and rays) and ``inner_walls`` (the world file's
    walls: obstacle motion), both ``geometry.SegmentSet``; ``obstacles`` moves the obstacles.
    """

    def __init__(self, world: World, layout: Layout, num_worlds: int):
        self.world = world
        self.layout = layout
        self.num_worlds = b = num_worlds
        m = layout.is_circle.size
        self.dt = world.episode.dt
        self.step_length = world.robot.step_length
        self.wheel_base = world.robot.wheel_base
        self.pose = np.zeros((b, 3))
        self.center = np.zeros((b, m, 2))
        self.velocity = np.zeros((b, m, 2))
        self.speed = np.zeros((b, m))
        self.bound = np.zeros((b, m))
        self.radius = np.zeros((b, m))
        self.half = np.zeros((b, m, 2))
        self.heading = np.zeros((b, m))
        self.goal = np.zeros((b, m, 2))
        self.goal_count = np.zeros((b, m), np.int64)
        self.patrol_index = np.zeros((b, m), np.int64)
        self.keys = np.zeros(b, np.uint64)
        self.epoch = 0  # counts resets and state set from outside (see invalidate_caches)
        self._ci = layout.circle_slots
        self._bi = layout.box_slots
        self.moves = ActionMoves.of(world.robot)
        self.walls = geo.SegmentSet(layout.wall_a, layout.wall_b)
        self.inner_walls = geo.SegmentSet(layout.inner_a, layout.inner_b)
        self.obstacles = ObstacleMotion(layout, self.inner_walls, b)

    # ------------------------------------------------------------------ reset
    # the obstacle arrays an episode starts from (pure functions of its key), in reset order
    _START = ("center", "radius", "half", "heading", "speed", "bound", "velocity", "goal")

    def reset_rows(self, rows: np.ndarray, keys: np.ndarray, start: dict[str, np.ndarray]
                   ) -> None:
        """Start new episodes in worlds ``rows`` (R,) with episode ``keys`` (R,) from their
        ``start_state(keys)``."""
        self.epoch += 1
        self.keys[rows] = keys
        self.pose[rows] = self.layout.start
        self.goal_count[rows] = 0
        self.patrol_index[rows] = 0
        for name in self._START:
            getattr(self, name)[rows] = start[name]
        self.obstacles.restart(rows)

    def start_state(self, keys: np.ndarray) -> dict[str, np.ndarray]:
        """The obstacle arrays (E, M, ...) that episodes with ``keys`` (E,) start from."""
        lay = self.layout
        r = keys.size
        st = {"center": np.repeat(lay.center0[None], r, 0),
              "radius": np.repeat(lay.radius0[None], r, 0),
              "half": np.repeat(lay.half0[None], r, 0),
              "heading": np.repeat(lay.heading0[None], r, 0),
              "speed": np.repeat(lay.speed0[None], r, 0)}
        if lay.random.any():
            place_random(self.world, lay, st, keys)
        bound = np.where(lay.is_circle, st["radius"], np.hypot(*np.moveaxis(st["half"], -1, 0)))
        st["bound"] = bound
        # initial velocities and goals
        u = crng.uniform(keys, crng.HEADING, np.arange(lay.motion.size)[None])
        direction = np.where(np.isnan(lay.bounce_heading0), 2 * np.pi * u, lay.bounce_heading0)
        vel = st["speed"][..., None] * np.stack([np.cos(direction), np.sin(direction)], -1)
        vel[:, lay.motion != BOUNCE] = 0.0
        st["velocity"] = vel
        goal = np.broadcast_to(lay.patrol_points[:, 0], (r,) + lay.patrol_points[:, 0].shape).copy()
        wander = lay.motion == WANDER
        if wander.any():
            goal[:, wander] = wander_goals(lay, keys, np.zeros((r, wander.sum()), np.int64),
                                           np.flatnonzero(wander), bound[:, wander])
        st["goal"] = goal
        return st

    def invalidate_caches(self) -> None:
        """After state was set from outside: forget the obstacles' test agendas, and tell
        the one-world engine (``navrl.engine.single``) to read the state again."""
        self.forget_caches()
        self.epoch += 1

    def forget_caches(self) -> None:
        """Forget the obstacles' test agendas: every test runs at the next step."""
        self.obstacles.forget()

    # ------------------------------------------------------------------ robot
    def move_robot(self, actions: np.ndarray, target: np.ndarray) -> None:
        """Execute actions (B,) in 0..6; GOAL turns to face ``target`` (B, 2) and steps.

        Each action is the exact arc of ``geometry.arc_endpoint``, tabulated in the robot's
        frame once (``moves``) and rotated into the world here."""
        pose, mv = self.pose, self.moves
        h = pose[:, 2]
        dx, dy, dh = mv.dx[actions], mv.dy[actions], mv.dh[actions]
        goal = actions == GOAL
        if goal.any():
            bearing = np.arctan2(target[:, 1] - pose[:, 1], target[:, 0] - pose[:, 0])
            if mv.goal_turn_max is None:  # face the waypoint at once, then step straight
                h = np.where(goal, bearing, h)
            else:  # an arc turning toward it by at most the limit
                dx[goal], dy[goal], dh[goal] = geo.arc_endpoint(
                    0.0, 0.0, 0.0, mv.goal_turn(bearing[goal], h[goal]), self.step_length)
        c, s = np.cos(h), np.sin(h)
        pose[:, 0] += c * dx - s * dy
        pose[:, 1] += s * dx + c * dy
        pose[:, 2] = geo.wrap_angle(h + dh)

    def wheel_speeds(self, actions: np.ndarray, target: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """The wheel speeds (v_left, v_right) (B,) [m/s] of actions (B,) taken now (before
        ``move_robot``), for the robot's ``wheel_base``: the constant speeds that make each
        step's heading change and travel in dt (``geometry.wheel_speeds``). That is each
        action's arc exactly; GOAL without a turn limit turns in place before stepping, and its
        speeds are the arc with the same heading change. Nothing simulated reads them."""
        mv, pose = self.moves, self.pose
        turn, travel = mv.turn[actions], mv.travel[actions]
        goal = actions == GOAL
        if goal.any():
            bearing = np.arctan2(target[goal, 1] - pose[goal, 1], target[goal, 0] - pose[goal, 0])
            turn[goal] = mv.goal_turn(bearing, pose[goal, 2])
        return geo.wheel_speeds(turn, travel, self.wheel_base, self.dt)

    # ------------------------------------------------------------------ obstacles
    def move_obstacles(self) -> None:
        """Advance every moving obstacle by dt (``ObstacleMotion.step``)."""
        self.obstacles.step(self)

    # ------------------------------------------------------------------ contact
    def contact(self, rows=slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact distances from the robot's centre to every surface, all around, in worlds
        ``rows`` (a slice or index array; R of them).

        Returns ``(clearance (R,), walls (R, S), circles (R, Mc), boxes (R, Mb))``: signed
        (negative inside an obstacle); clearance is their minimum (inf when there is nothing).
        """
        p = self.pose[rows, :2]
        lay, b = self.layout, p.shape[0]
        walls = self.walls.to_points(p) if lay.wall_a.size else np.zeros((b, 0))
        center = self.center[rows]
        ci, bi = self._ci, self._bi
        circles = geo.point_circles(p, center[:, ci], self.radius[rows, ci])
        boxes = geo.point_boxes(p, center[:, bi], self.half[rows, bi], self.heading[rows, bi])
        d = np.full(b, np.inf)
        for part in (walls, circles, boxes):
            if part.shape[1]:
                np.minimum(d, min_last(part), out=d)
        return d, walls, circles, boxes


@dataclass(frozen=True)
class ActionMoves:
    """Each action's step in the robot's frame, rows in action order then GOAL (A + 1,);
    every array read-only."""

    turn: np.ndarray  # heading change [rad]; GOAL's row is 0 (it turns toward the waypoint)
    travel: np.ndarray  # signed arc length of the axle midpoint [m]
    dx: np.ndarray  # end position ahead [m] ...
    dy: np.ndarray  # ... and to the left [m], from the exact arc
    dh: np.ndarray  # end heading change, wrapped [rad]
    goal_turn_max: float | None  # GOAL's largest turn [rad]; None: it faces the waypoint

    @classmethod
    def of(cls, robot) -> ActionMoves:
        """The moves of ``robot`` (``config.Robot``): its step length and GOAL's turn limit."""
        turn = np.append(np.radians(ACTION_TURN_DEG), 0.0)
        travel = np.append(ACTION_TRAVEL, 1.0) * robot.step_length
        dx, dy, dh = geo.arc_endpoint(0.0, 0.0, 0.0, turn, travel)
        for a in (turn, travel, dx, dy, dh):
            a.setflags(write=False)
        limit = robot.goal_turn_max_deg
        return cls(turn, travel, dx, dy, dh, None if limit is None else math.radians(limit))

    def goal_turn(self, bearing: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """GOAL's heading change toward world bearings (K,) from headings (K,) [rad]."""
        turn = geo.wrap_angle(bearing - heading)
        if self.goal_turn_max is None:
            return turn
        return np.clip(turn, -self.goal_turn_max, self.goal_turn_max)

    def goal_turn1(self, bearing: float, heading: float) -> float:
        """``goal_turn`` for one world."""
        turn = geo.wrap_angle1(bearing - heading)
        m = self.goal_turn_max
        if m is None:
            return turn
        return -m if turn < -m else (m if turn > m else turn)


def wander_goals(lay: Layout, keys: np.ndarray, counts: np.ndarray, slots: np.ndarray,
                 bound: np.ndarray) -> np.ndarray:
    """A fresh random-waypoint target per (world, slot): keys (R,), goal counts (R, n), slots
    (n,) or (R, n), bounding radii (R, n) -> (R, n, 2), inside the arena by the bound."""
    w, h = lay.arena
    ctr = (counts.astype(np.uint64) << np.uint64(20)) + slots.astype(np.uint64)
    ux = crng.uniform(keys, crng.WANDER, ctr * np.uint64(2))
    uy = crng.uniform(keys, crng.WANDER, ctr * np.uint64(2) + np.uint64(1))
    return np.stack([bound + ux * (w - 2 * bound), bound + uy * (h - 2 * bound)], -1)


def wander_goal1(arena: tuple[float, float], key: int, count: int, slot: int, bound: float
                 ) -> tuple[float, float]:
    """``wander_goals`` for one world and slot, by ``rng.uniform1``."""
    w, h = arena
    ctr = (count << 20) + slot
    ux = crng.uniform1(key, crng.WANDER, ctr * 2)
    uy = crng.uniform1(key, crng.WANDER, ctr * 2 + 1)
    return bound + ux * (w - 2 * bound), bound + uy * (h - 2 * bound)


class ObstacleMotion:
    """Moves the obstacles of B worlds one step, and keeps the agendas of the tests that can
    refuse a move (wall tests of each moving slot, pair tests of each pair with a mover).

    An agenda entry is the step (``tick``) from which a test could come true: the wall tests of
    moving slot i in world b (M_i, B), the pair test (j, i) (M_j, M_i, B). None: test
    everything at the next step.
    """

    def __init__(self, layout: Layout, inner_walls: geo.SegmentSet, num_worlds: int):
        self.layout = layout
        self.inner_walls = inner_walls
        self.num_worlds = num_worlds
        self.moving = layout.motion != STATIC
        self.any_moving = bool(self.moving.any())
        self._any_bounce = bool((layout.motion == BOUNCE).any())
        self._seek = (layout.motion == WANDER) | (layout.motion == PATROL)
        self._patrol = layout.motion == PATROL
        self._any_patrol = bool(self._patrol.any())
        # the moving slots are the i of the wall and pair tests (static slots are never
        # blocked): slot of each, and the (j, i) of each slot with itself (never a contact)
        self._mv = np.flatnonzero(self.moving)
        self._self_pair = (self._mv, np.arange(self._mv.size))
        self.tick = 0
        self._wall_due: np.ndarray | None = None
        self._pair_due: np.ndarray | None = None

    @property
    def has_agenda(self) -> bool:
        """Whether any test's next step is known (False: every test runs at the next step)."""
        return self._wall_due is not None or self._pair_due is not None

    def forget(self) -> None:
        """Every test runs at the next step."""
        self._wall_due = self._pair_due = None

    def restart(self, rows: np.ndarray) -> None:
        """Worlds ``rows`` start new episodes: all their tests run at the next step."""
        if self._wall_due is not None:
            self._wall_due[:, rows] = 0
        if self._pair_due is not None:
            self._pair_due[..., rows] = 0
            j, i = self._self_pair
            self._pair_due[j[:, None], i[:, None], rows] = _NEVER

    def step(self, sim: Sim) -> None:
        """Advance every moving obstacle of ``sim`` by dt; a move that would overlap the
        arena's edge, a wall or another obstacle (by bounding circles) is not made: bounce
        reflects, wander redraws its goal, patrol waits. Only moves that close in are refused,
        so obstacles that start touching can always part. Of two obstacles, one of them a
        patrol, whose proposed centres close in below their bounding distance, each is held
        only if its own move also closes in on the other's present centre: the one moving
        away goes (a patrol behind a slower wanderer follows it instead of holding both for
        good; without a patrol both are held, and turn away or redraw). So a patrol
        waits for good only where its way stays barred: a static shape on its route, or
        another patrol coming head-on along the same line."""
        if not self.any_moving:
            return
        lay, dt = self.layout, sim.dt
        c, g = sim.center, sim.goal
        seek = self._seek
        to_goal = g - c
        dist = geo.norm2(to_goal[..., 0], to_goal[..., 1])
        arrive = seek & (dist <= sim.speed * dt)
        # static slots have speed 0 and velocity 0: they stay where they are
        vel = to_goal * (sim.speed / np.maximum(dist, 1e-12))[..., None]
        if self._any_bounce:  # static slots: speed 0, so vel 0 either way
            vel = np.where(seek[..., None], vel, sim.velocity)
        new = c + vel * dt
        new[arrive] = g[arrive]
        bound = sim.bound

        # the arena's edge (always a wall for obstacles)
        w, h = lay.arena
        nx, ny = new[..., 0], new[..., 1]
        # below the bounding radius from an edge and closer to it than before (x < a and
        # x < b is x < min(a, b), exactly)
        cx, cy = c[..., 0], c[..., 1]
        out_lo_x = nx < np.minimum(bound, cx)
        out_hi_x = nx > np.maximum(w - bound, cx)
        out_lo_y = ny < np.minimum(bound, cy)
        out_hi_y = ny > np.maximum(h - bound, cy)
        edge = out_lo_x | out_hi_x | out_lo_y | out_hi_y
        # Interior walls: blocked when the new clearance is below the bounding radius and
        # shrinking; other obstacles: when the bounding circles overlap and close in. Each
        # test runs only when due: after a test at gap g it cannot come true for the next
        # g / (the strides) steps (the centre kept after a step is within a stride of the
        # one proposed, each later proposal within a stride of the last).
        stride = np.maximum(sim.speed, geo.norm2(sim.velocity[..., 0], sim.velocity[..., 1]))
        stride *= dt * STRIDE_WIDEN
        stride += STRIDE_PAD
        blocked = edge & self.moving
        self.tick += 1
        if lay.inner_a.size:
            self._test_walls(c, new, bound, stride, blocked)
        self._test_pairs(c, new, bound, stride, blocked)

        if blocked.any():
            bw, bm = np.nonzero(blocked & (lay.motion == BOUNCE))
            if bw.size:
                self._reflect(sim, bw, bm, c, new, out_lo_x | out_hi_x, out_lo_y | out_hi_y)
            new = np.where(blocked[..., None], c, new)
            arrive |= blocked & (lay.motion == WANDER)  # a blocked wanderer picks a new goal
        sim.center = new
        if arrive.any():
            self._next_goals(sim, arrive, blocked)

    def _next_goals(self, sim: Sim, arrive: np.ndarray, blocked: np.ndarray) -> None:
        """Obstacles that reached their goal (or, wandering, were blocked) take the next."""
        lay = self.layout
        wander = arrive & (lay.motion == WANDER)
        if wander.any():
            bi, mi = np.nonzero(wander)
            sim.goal_count[bi, mi] += 1
            sim.goal[bi, mi] = wander_goals(
                lay, sim.keys[bi], sim.goal_count[bi, mi][:, None], mi[:, None],
                sim.bound[bi, mi][:, None])[:, 0]
        patrol = arrive & (lay.motion == PATROL) & ~blocked
        if patrol.any():
            bi, mi = np.nonzero(patrol)
            nxt = (sim.patrol_index[bi, mi] + 1) % lay.patrol_count[mi]
            sim.patrol_index[bi, mi] = nxt
            sim.goal[bi, mi] = lay.patrol_points[mi, nxt]

    def _next_due(self, gap: np.ndarray, run: np.ndarray) -> np.ndarray:
        """The step a test that measured ``gap`` [m] (already less the kept centre's stride)
        must run again, when both sides move at most ``run`` [m] a step."""
        wait = np.floor(np.minimum(np.maximum(gap, 0.0) / run, 1e15)).astype(np.int64)
        wait += self.tick + 1
        return wait

    def _wall_clearance(self, p: np.ndarray) -> np.ndarray:
        """Clearance of centres p (K, 2) from each interior wall: (S', K)."""
        return self.inner_walls.to_columns(p)

    def _test_walls(self, c, new, bound, stride, blocked) -> None:
        """The interior-wall tests due now (``step``); marks ``blocked``."""
        m, nb = self.moving.size, self.num_worlds
        if self._wall_due is None:
            self._wall_due = np.zeros((self._mv.size, nb), np.int64)
        due = self._wall_due
        f = np.flatnonzero(due <= self.tick)  # (K,) into (M_i, B)
        if not f.size:
            return
        bi = f % nb
        at = bi * m + self._mv[f // nb]  # into (B, M), flat
        b = bound.take(at)
        p = new.reshape(-1, 2).take(at, 0)
        wd = self._wall_clearance(p)  # (S', K)
        below = wd < b
        close = below.any(0)
        if close.any():
            k = np.flatnonzero(close)
            hit = below[:, k] & (wd[:, k] < self._wall_clearance(c.reshape(-1, 2).take(at[k], 0)))
            blocked.reshape(-1)[at[k[hit.any(0)]]] = True
        st = stride.take(at)
        due.reshape(-1)[f] = self._next_due(wd.min(0) - b - SKIP_MARGIN - st, st)

    def _test_pairs(self, c, new, bound, stride, blocked) -> None:
        """The obstacle-pair tests due now (``step``), by bounding circles: squared distances
        (x_i - x_j)^2 + (y_i - y_j)^2; marks ``blocked``."""
        m, mi_n, nb = self.moving.size, self._mv.size, self.num_worlds
        if self._pair_due is None:
            self._pair_due = np.zeros((m, mi_n, nb), np.int64)
            self._pair_due[self._self_pair] = _NEVER
        due = self._pair_due
        f = np.flatnonzero(due <= self.tick)  # (K,) into (M_j, M_i, B)
        if not f.size:
            return
        j, rest = np.divmod(f, mi_n * nb)
        mi, bi = np.divmod(rest, nb)
        at_i = bi * m + self._mv[mi]  # into (B, M), flat
        at_j = bi * m + j
        x, y = new[..., 0].ravel(), new[..., 1].ravel()
        dx = x.take(at_i) - x.take(at_j)
        dy = y.take(at_i) - y.take(at_j)
        dx *= dx
        dy *= dy
        dx += dy  # (K,)
        bb = bound.take(at_i) + bound.take(at_j)
        close = dx < bb * bb
        if close.any():
            k = np.flatnonzero(close)
            x, y = c[..., 0].ravel(), c[..., 1].ravel()
            ox = x.take(at_i[k]) - x.take(at_j[k])
            oy = y.take(at_i[k]) - y.take(at_j[k])
            ox *= ox
            oy *= oy
            ox += oy
            hold = dx[k] < ox
            if self._any_patrol:
                # with a patrol in the pair, i is held only when its own move closes in on j
                # where j stands now, too: the one moving away goes (else a patrol pushing a
                # slower wanderer from behind held both for good, as a patrol never turns)
                patrol = self._patrol
                with_patrol = patrol[j[k]] | patrol[self._mv[mi[k]]]
                ux = new[..., 0].ravel().take(at_i[k]) - x.take(at_j[k])
                uy = new[..., 1].ravel().take(at_i[k]) - y.take(at_j[k])
                ux *= ux
                uy *= uy
                ux += uy
                hold &= (ux < ox) | ~with_patrol
            blocked.reshape(-1)[at_i[k[hold]]] = True
        run = stride.take(at_i) + stride.take(at_j)
        due.reshape(-1)[f] = self._next_due(np.sqrt(dx) - bb - SKIP_MARGIN - run, run)

    def _reflect(self, sim: Sim, bw: np.ndarray, bm: np.ndarray, c: np.ndarray,
                 new: np.ndarray, edge_x: np.ndarray, edge_y: np.ndarray) -> None:
        """Bouncing obstacles (worlds bw, slots bm) that were blocked at their proposed
        centres ``new``: mirror the velocity off the arena's edge, or off the nearest
        blocking wall or obstacle (about the contact normal). The blocking walls and
        obstacles are those of the tests in ``step``, computed again for these few."""
        lay, bound = self.layout, sim.bound
        p = new[bw, bm]  # (K, 2)
        b = bound[bw, bm]
        normal = np.zeros_like(p)
        gap = np.full(b.shape, np.inf)
        if lay.inner_a.size:
            wd = self._wall_clearance(p)  # (S', K)
            w_hit = (wd < b) & (wd < self._wall_clearance(c[bw, bm]))
            wgap = np.where(w_hit, wd - b, np.inf)
            wi = wgap.argmin(0)
            gap = wgap[wi, np.arange(b.size)]
            # the nearest blocking wall's normal; none where no wall blocks (an edge or an
            # obstacle did)
            normal = np.where(np.isfinite(gap)[:, None],
                              p - geo.closest_on_segments(p, lay.inner_a[wi], lay.inner_b[wi]),
                              0.0)
        diff = p[:, None] - new[bw]  # (K, M, 2): to every slot of the same world
        og2 = (diff * diff).sum(-1)
        was = c[bw, bm][:, None] - c[bw]  # the same at the old centres
        reach = b[:, None] + bound[bw]
        was2 = (was * was).sum(-1)
        o_hit = (og2 < reach * reach) & (og2 < was2)
        if self._any_patrol:  # a patrol holds it only if it closes in on the patrol's centre
            own = p[:, None] - c[bw]  # the proposed centre to the others' old ones
            o_hit &= ((own * own).sum(-1) < was2) | ~self._patrol
        o_hit[np.arange(b.size), bm] = False  # a slot and itself
        og2 = np.where(o_hit, og2, np.inf)
        oi = og2.argmin(-1)
        ogap = np.sqrt(og2[np.arange(b.size), oi]) - b - bound[bw, oi]
        n_obst = p - new[bw, oi]
        normal = np.where((ogap < gap)[:, None], n_obst, normal)
        normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-12)[:, None]
        v = sim.velocity[bw, bm]
        vn = (v * normal).sum(-1)
        refl = v - 2 * np.minimum(vn, 0.0)[:, None] * normal
        refl[:, 0] = np.where(edge_x[bw, bm], -v[:, 0], refl[:, 0])  # the arena edge wins
        refl[:, 1] = np.where(edge_y[bw, bm], -v[:, 1], refl[:, 1])
        sim.velocity[bw, bm] = refl
