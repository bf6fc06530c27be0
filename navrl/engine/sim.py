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

from navrl.errors import WorldError
from navrl.kernels import geometry as geo
from navrl.kernels import rng as crng
from navrl.kernels.folds import min_last
from navrl.spaces import ACTION_TRAVEL, ACTION_TURN_DEG, GOAL
from navrl.world.layout import static_layout
from navrl.world.schema import World

STATIC, BOUNCE, WANDER, PATROL = 0, 1, 2, 3
_MOTION_IDS = {"static": STATIC, "bounce": BOUNCE, "wander": WANDER, "patrol": PATROL}
_PLACEMENT_CANDIDATES = 16  # positions drawn per world per round; the first valid one is used
_PLACEMENT_ROUNDS = 64
_FIRST_TRIES = 8  # of the first round, tested for every slot at once (about half pass)
# Skipping tests that cannot come true (move_obstacles here, and navrl.engine.single): a gap is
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
    """

    def __init__(self, world: World, layout: Layout, num_worlds: int):
        self.world = world
        self.layout = layout
        self.num_worlds = b = num_worlds
        m = layout.is_circle.size
        self.dt = world.episode.dt
        self.step_length = world.robot.step_length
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
        self._moving = layout.motion != STATIC
        self._any_moving = bool(self._moving.any())
        self._any_bounce = bool((layout.motion == BOUNCE).any())
        # each action's end pose in the robot's frame, from the exact arc (GOAL: straight)
        turn = np.append(np.radians(ACTION_TURN_DEG), 0.0)
        travel = np.append(ACTION_TRAVEL, 1.0) * self.step_length
        self._dx, self._dy, self._dh = geo.arc_endpoint(0.0, 0.0, 0.0, turn, travel)
        limit = world.robot.goal_turn_max_deg
        self._goal_turn_max = None if limit is None else math.radians(limit)
        # the moving slots are the i of the wall and pair tests (static slots are never
        # blocked): slot of each, and the (j, i) of each slot with itself (never a contact)
        self._mv = np.flatnonzero(self._moving)
        self._self_pair = (self._mv, np.arange(self._mv.size))
        self._walls = geo.SegmentSet(layout.wall_a, layout.wall_b)  # contact
        self._inner = geo.SegmentSet(layout.inner_a, layout.inner_b)  # obstacle motion
        self._seek = (layout.motion == WANDER) | (layout.motion == PATROL)
        # move_obstacles' test agendas: the step (``_tick``) from which the wall tests of
        # moving slot i in world b (M_i, B), and the pair test (j, i) (M_j, M_i, B), could come
        # true. None = test everything at the next step.
        self._tick = 0
        self._wall_due: np.ndarray | None = None
        self._pair_due: np.ndarray | None = None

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
        self._refresh_caches(rows)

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
            self._place_random(st, keys)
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
            goal[:, wander] = self._wander_goals(keys, np.zeros((r, wander.sum()), np.int64),
                                                 np.flatnonzero(wander), bound[:, wander])
        st["goal"] = goal
        return st

    def invalidate_caches(self) -> None:
        """After state was set from outside: forget move_obstacles' test agendas, and tell
        the one-world engine (``navrl.engine.single``) to read the state again."""
        self.forget_caches()
        self.epoch += 1

    def forget_caches(self) -> None:
        """Forget move_obstacles' test agendas: every test runs at the next step."""
        self._wall_due = self._pair_due = None

    def _refresh_caches(self, rows: np.ndarray) -> None:
        """Worlds ``rows`` start new episodes: all their tests run at the next step."""
        if self._wall_due is not None:
            self._wall_due[:, rows] = 0
        if self._pair_due is not None:
            self._pair_due[..., rows] = 0
            j, i = self._self_pair
            self._pair_due[j[:, None], i[:, None], rows] = _NEVER

    def _wander_goals(self, keys: np.ndarray, counts: np.ndarray, slots: np.ndarray,
                      bound: np.ndarray) -> np.ndarray:
        """A fresh random-waypoint target per (world, slot): (R, n) -> (R, n, 2)."""
        w, h = self.layout.arena
        ctr = (counts.astype(np.uint64) << np.uint64(20)) + slots.astype(np.uint64)
        ux = crng.uniform(keys, crng.WANDER, ctr * np.uint64(2))
        uy = crng.uniform(keys, crng.WANDER, ctr * np.uint64(2) + np.uint64(1))
        return np.stack([bound + ux * (w - 2 * bound), bound + uy * (h - 2 * bound)], -1)

    def _place_random(self, st: dict[str, np.ndarray], keys: np.ndarray) -> None:
        """Draw sizes, speeds, headings and non-overlapping positions for the random slots of
        the start states ``st`` (E, M, ...) of episodes ``keys`` (E,)."""
        lay, cfg = self.layout, self.world.dynamic.random
        slots = np.flatnonzero(lay.random)
        n, c = slots.size, _PLACEMENT_CANDIDATES
        circ = lay.is_circle[slots]
        r = keys.size
        # fields 0-4 of slot k (counter 8 k + field): radius, length, width, heading, speed
        u = crng.uniform(keys, crng.PLACEMENT, (np.arange(n)[:, None] * 8 + np.arange(5))[None])
        lo, hi = np.array([cfg.radius, cfg.length, cfg.width, (0.0, math.pi), cfg.speed]).T
        u = lo + u * (hi - lo)  # (R, n, 5)
        radius, heading = u[..., 0], u[..., 3]
        half = u[..., 1:3] / 2
        speed = u[..., 4] if cfg.motion != "static" else np.zeros((r, n))
        bound = np.where(circ, radius, np.hypot(half[..., 0], half[..., 1]))  # (R, n)

        fixed = ~lay.random
        others_c = lay.center0[fixed]  # (F, 2) fixed obstacles every layout keeps clear of
        others_b = np.where(lay.is_circle[fixed], lay.radius0[fixed],
                            np.hypot(lay.half0[fixed, 0], lay.half0[fixed, 1]))
        w, h = lay.arena
        gap = cfg.clearance
        keep_r = max(self.world.robot.radius, self.world.thresholds.d_win)

        def candidates(keys: np.ndarray, j: np.ndarray, tries: np.ndarray, bnd: np.ndarray):
            """Candidate centres number ``tries`` (C,) for slots ``j`` (J, 1) of worlds with
            ``keys`` (T,) and bounding radii ``bnd`` (T, J, 1), each checked against what
            never moves (fixed obstacles, walls, keep-out points): pos (T, J, C, 2), ok."""
            ctr = np.uint64(1 << 24) + np.uint64(2) * (
                tries.astype(np.uint64) * np.uint64(n) + j.astype(np.uint64))  # (J, C)
            ux = crng.uniform(keys, crng.PLACEMENT, ctr[None])
            uy = crng.uniform(keys, crng.PLACEMENT, ctr[None] + np.uint64(1))
            pos = np.stack([bnd + ux * (w - 2 * bnd), bnd + uy * (h - 2 * bnd)], -1)
            # distances with the fixed things on a leading axis: folding it is elementwise
            px, py = pos[None, ..., 0], pos[None, ..., 1]
            d = geo.norm2(px - lay.keepout[:, 0, None, None, None],
                         py - lay.keepout[:, 1, None, None, None])  # (Q, T, J, C)
            ok = np.minimum.reduce(d, axis=0) >= bnd + keep_r + gap
            if lay.wall_a.size:
                a, b = lay.wall_a[:, None, None, None], lay.wall_b[:, None, None, None]
                d = geo.segment_point_distance(a, b, pos[None])  # (S, T, J, C)
                ok &= np.minimum.reduce(d, axis=0) >= bnd + gap
            if others_c.size:
                d = geo.norm2(px - others_c[:, 0, None, None, None],
                             py - others_c[:, 1, None, None, None])  # (F, T, J, C)
                ok &= np.logical_and.reduce(d >= bnd + others_b[:, None, None, None] + gap, axis=0)
            return pos, ok

        def apart(ok: np.ndarray, pos: np.ndarray, todo: np.ndarray, j: int) -> np.ndarray:
            """ok (T, C) and clear of the obstacles placed before slot j in worlds ``todo``."""
            if not j:
                return ok
            v = pos[:, :, None] - chosen[todo, None, :j]
            d = geo.norm2(v[..., 0], v[..., 1])
            return ok & (d >= bound[todo, j, None, None] + bound[todo, None, :j] + gap).all(-1)

        # Placement is sequential by nature (each obstacle avoids those placed before it), but
        # try t of a slot is the same whatever came before, so any order of testing that picks
        # the first valid try gives the same layout. The first tries of every slot are checked
        # against the fixed geometry at once (and the rest of the first round for the few
        # worlds where some slot has no valid one yet); then, slot by slot, against the
        # obstacles placed before, with further tries where none fits.
        slot_ids = np.arange(n)[:, None]
        pos0 = np.zeros((r, n, c, 2))
        ok0 = np.zeros((r, n, c), bool)
        pos0[:, :, :_FIRST_TRIES], ok0[:, :, :_FIRST_TRIES] = candidates(
            keys, slot_ids, np.arange(_FIRST_TRIES), bound[..., None])
        needy = np.flatnonzero(~ok0.any(-1).all(-1))
        if needy.size:
            pos0[needy, :, _FIRST_TRIES:], ok0[needy, :, _FIRST_TRIES:] = candidates(
                keys[needy], slot_ids, np.arange(_FIRST_TRIES, c), bound[needy][..., None])
        chosen = np.zeros((r, n, 2))
        total = _PLACEMENT_ROUNDS * c
        everyone = np.arange(r)
        for j in range(n):
            ok = apart(ok0[:, j], pos0[:, j], everyone, j)
            todo = self._pick(chosen, j, everyone, pos0[:, j], ok)
            for lo in range(_FIRST_TRIES, total, c):  # re-testing a failed try changes nothing
                if not todo.size:
                    break
                bnd = bound[todo, j][:, None, None]  # (T, 1, 1)
                tries = np.arange(lo, min(lo + c, total))
                pos, ok = candidates(keys[todo], np.array([[j]]), tries, bnd)
                pos, ok = pos[:, 0], ok[:, 0]
                todo = self._pick(chosen, j, todo, pos, apart(ok, pos, todo, j))
            if todo.size:  # a user's world, not a bug: one line and exit 2, like the loader's
                raise WorldError(self.world.source, "dynamic.random.count",
                                 f"could not place obstacle {j + 1} of {n} without overlap "
                                 f"after {_PLACEMENT_ROUNDS * c} tries; lower "
                                 f"dynamic.random.count or dynamic.random.clearance")
        st["center"][:, slots] = chosen
        st["radius"][:, slots] = np.where(circ, radius, 0.0)
        st["half"][:, slots] = np.where(circ[..., None], 0.0, half)
        st["heading"][:, slots] = np.where(circ, 0.0, heading)
        st["speed"][:, slots] = speed

    @staticmethod
    def _pick(chosen: np.ndarray, j: int, todo: np.ndarray, pos: np.ndarray,
              ok: np.ndarray) -> np.ndarray:
        """Place slot j of worlds ``todo`` (T,) at their first valid candidate of ``pos``
        (T, C, 2) (``ok`` (T, C)); returns the worlds where none was valid."""
        pick = ok.argmax(1)
        got = ok[np.arange(todo.size), pick]
        chosen[todo[got], j] = pos[np.flatnonzero(got), pick[got]]
        return todo[~got]

    # ------------------------------------------------------------------ robot
    def move_robot(self, actions: np.ndarray, target: np.ndarray) -> None:
        """Execute actions (B,) in 0..6; GOAL turns to face ``target`` (B, 2) and steps.

        Each action is the exact arc of ``geometry.arc_endpoint``, tabulated in the robot's
        frame once and rotated into the world here."""
        pose = self.pose
        h = pose[:, 2]
        dx, dy, dh = self._dx[actions], self._dy[actions], self._dh[actions]
        goal = actions == GOAL
        if goal.any():
            bearing = np.arctan2(target[:, 1] - pose[:, 1], target[:, 0] - pose[:, 0])
            if self._goal_turn_max is None:  # face the waypoint at once, then step straight
                h = np.where(goal, bearing, h)
            else:  # an arc turning toward it by at most the limit
                turn = np.clip(geo.wrap_angle(bearing[goal] - h[goal]), -self._goal_turn_max,
                               self._goal_turn_max)
                dx[goal], dy[goal], dh[goal] = geo.arc_endpoint(0.0, 0.0, 0.0, turn,
                                                                self.step_length)
        c, s = np.cos(h), np.sin(h)
        pose[:, 0] += c * dx - s * dy
        pose[:, 1] += s * dx + c * dy
        pose[:, 2] = geo.wrap_angle(h + dh)

    # ------------------------------------------------------------------ obstacles
    def move_obstacles(self) -> None:
        """Advance every moving obstacle by dt; a move that would overlap the arena's edge, a
        wall or another obstacle (by bounding circles) is not made: bounce reflects, wander
        redraws its goal, patrol waits. Only moves that close in are refused, so obstacles that
        start touching can always part."""
        if not self._any_moving:
            return
        lay, dt = self.layout, self.dt
        c, g = self.center, self.goal
        seek = self._seek
        to_goal = g - c
        dist = geo.norm2(to_goal[..., 0], to_goal[..., 1])
        arrive = seek & (dist <= self.speed * dt)
        # static slots have speed 0 and velocity 0: they stay where they are
        vel = to_goal * (self.speed / np.maximum(dist, 1e-12))[..., None]
        if self._any_bounce:  # static slots: speed 0, so vel 0 either way
            vel = np.where(seek[..., None], vel, self.velocity)
        new = c + vel * dt
        new[arrive] = g[arrive]
        bound = self.bound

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
        stride = np.maximum(self.speed, geo.norm2(self.velocity[..., 0], self.velocity[..., 1]))
        stride *= dt * STRIDE_WIDEN
        stride += STRIDE_PAD
        blocked = edge & self._moving
        self._tick += 1
        if lay.inner_a.size:
            self._test_walls(c, new, bound, stride, blocked)
        self._test_pairs(c, new, bound, stride, blocked)

        if blocked.any():
            bw, bm = np.nonzero(blocked & (lay.motion == BOUNCE))
            if bw.size:
                self._reflect(bw, bm, c, new, out_lo_x | out_hi_x, out_lo_y | out_hi_y)
            new = np.where(blocked[..., None], c, new)
            arrive |= blocked & (lay.motion == WANDER)  # a blocked wanderer picks a new goal
        self.center = new

        if arrive.any():
            wander = arrive & (lay.motion == WANDER)
            if wander.any():
                bi, mi = np.nonzero(wander)
                self.goal_count[bi, mi] += 1
                self.goal[bi, mi] = self._wander_goals(
                    self.keys[bi], self.goal_count[bi, mi][:, None], mi[:, None],
                    self.bound[bi, mi][:, None])[:, 0]
            patrol = arrive & (lay.motion == PATROL) & ~blocked
            if patrol.any():
                bi, mi = np.nonzero(patrol)
                nxt = (self.patrol_index[bi, mi] + 1) % lay.patrol_count[mi]
                self.patrol_index[bi, mi] = nxt
                self.goal[bi, mi] = lay.patrol_points[mi, nxt]

    def _next_due(self, gap: np.ndarray, run: np.ndarray) -> np.ndarray:
        """The step a test that measured ``gap`` [m] (already less the kept centre's stride)
        must run again, when both sides move at most ``run`` [m] a step."""
        wait = np.floor(np.minimum(np.maximum(gap, 0.0) / run, 1e15)).astype(np.int64)
        wait += self._tick + 1
        return wait

    def _wall_clearance(self, p: np.ndarray) -> np.ndarray:
        """Clearance of centres p (K, 2) from each interior wall: (S', K)."""
        return self._inner.to_columns(p)

    def _test_walls(self, c, new, bound, stride, blocked) -> None:
        """The interior-wall tests due now (Sim.move_obstacles); marks ``blocked``."""
        m, nb = self._moving.size, self.num_worlds
        if self._wall_due is None:
            self._wall_due = np.zeros((self._mv.size, nb), np.int64)
        due = self._wall_due
        f = np.flatnonzero(due <= self._tick)  # (K,) into (M_i, B)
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
        """The obstacle-pair tests due now (Sim.move_obstacles), by bounding circles:
        squared distances (x_i - x_j)^2 + (y_i - y_j)^2; marks ``blocked``."""
        m, mi_n, nb = self._moving.size, self._mv.size, self.num_worlds
        if self._pair_due is None:
            self._pair_due = np.zeros((m, mi_n, nb), np.int64)
            self._pair_due[self._self_pair] = _NEVER
        due = self._pair_due
        f = np.flatnonzero(due <= self._tick)  # (K,) into (M_j, M_i, B)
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
            blocked.reshape(-1)[at_i[k[dx[k] < ox]]] = True
        run = stride.take(at_i) + stride.take(at_j)
        due.reshape(-1)[f] = self._next_due(np.sqrt(dx) - bb - SKIP_MARGIN - run, run)

    def _reflect(self, bw: np.ndarray, bm: np.ndarray, c: np.ndarray, new: np.ndarray,
                 edge_x: np.ndarray, edge_y: np.ndarray) -> None:
        """Bouncing obstacles (worlds bw, slots bm) that were blocked at their proposed
        centres ``new``: mirror the velocity off the arena's edge, or off the nearest
        blocking wall or obstacle (about the contact normal). The blocking walls and
        obstacles are those of the tests in move_obstacles, computed again for these few."""
        lay, bound = self.layout, self.bound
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
        o_hit = (og2 < reach * reach) & (og2 < (was * was).sum(-1))
        o_hit[np.arange(b.size), bm] = False  # a slot and itself
        og2 = np.where(o_hit, og2, np.inf)
        oi = og2.argmin(-1)
        ogap = np.sqrt(og2[np.arange(b.size), oi]) - b - bound[bw, oi]
        n_obst = p - new[bw, oi]
        normal = np.where((ogap < gap)[:, None], n_obst, normal)
        normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-12)[:, None]
        v = self.velocity[bw, bm]
        vn = (v * normal).sum(-1)
        refl = v - 2 * np.minimum(vn, 0.0)[:, None] * normal
        refl[:, 0] = np.where(edge_x[bw, bm], -v[:, 0], refl[:, 0])  # the arena edge wins
        refl[:, 1] = np.where(edge_y[bw, bm], -v[:, 1], refl[:, 1])
        self.velocity[bw, bm] = refl

    # ------------------------------------------------------------------ contact
    def contact(self, rows=slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact distances from the robot's centre to every surface, all around, in worlds
        ``rows`` (a slice or index array; R of them).

        Returns ``(clearance (R,), walls (R, S), circles (R, Mc), boxes (R, Mb))``: signed
        (negative inside an obstacle); clearance is their minimum (inf when there is nothing).
        """
        p = self.pose[rows, :2]
        lay, b = self.layout, p.shape[0]
        walls = self._walls.to_points(p) if lay.wall_a.size else np.zeros((b, 0))
        center = self.center[rows]
        ci, bi = self._ci, self._bi
        circles = geo.point_circles(p, center[:, ci], self.radius[rows, ci])
        boxes = geo.point_boxes(p, center[:, bi], self.half[rows, bi], self.heading[rows, bi])
        d = np.full(b, np.inf)
        for part in (walls, circles, boxes):
            if part.shape[1]:
                np.minimum(d, min_last(part), out=d)
        return d, walls, circles, boxes
