"""One world stepped in plain Python floats: ``VecEnv.step`` for B = 1, bit for bit.

At B = 1 the batched step is a few hundred NumPy calls on arrays of a few dozen numbers, and
each call costs about a microsecond whatever its size. ``OneWorld`` runs the same step in
Python floats, operation for operation: the robot's arc, the obstacles' moves, contact, the
rays, perception, Table 1 and the missions. Its results are the batched engine's bits: +, -,
*, / and sqrt are IEEE in both, min and max are exact, Python's float % is np.remainder's, and
math.cos / math.sin give np.cos / np.sin's values on this platform (``trig_agrees``; where they
do not, VecEnv keeps the batched engine). arctan2, hypot and the range noise, where NumPy has
its own implementation, are called through NumPy. ``tests/test_single.py`` holds the two
engines together step by step.

Work that cannot change a result is skipped, with bounds that hold in floating point: a wall
or obstacle is not measured while it cannot have come within sensor range of the robot (nor
nearer than the nearest thing measured), and an obstacle's wall and pair tests wait while the
distance travelled since the last test cannot have closed the gap (``SKIP_MARGIN`` covers
rounding). Conditional expressions stand in for min() and max(): the same values, without a
function call each.

The state lives here between steps and is written back to the VecEnv's arrays after each one;
it is read from them again whenever ``Sim.epoch`` changes (a reset, or state set from outside
followed by ``Sim.invalidate_caches``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from navrl.engine.perception import FRONT_EDGE, LEVEL_EPS, SECTOR, UNIFORM
from navrl.engine.reward import (
    APPROACH,
    APPROACH_VALUE,
    EVADE,
    EVADE_VALUE,
    FAILURE,
    NONE,
    TERMS,
    WINNING,
    ZONE_RULE,
    rule_values,
)
from navrl.engine.sensors import Scan
from navrl.engine.sim import (
    BOUNCE,
    PATROL,
    SKIP_MARGIN,
    STATIC,
    STRIDE_PAD,
    STRIDE_WIDEN,
    WANDER,
)
from navrl.kernels import rng as crng
from navrl.kernels.geometry import BOX_WIDEN, TINY, U_TOL
from navrl.spaces import CS, DS, FS, GOAL, SS, WS

_INF = math.inf
_PI = math.pi
_TWO_PI = 2 * math.pi
_cos, _sin, _sqrt, _floor, _copysign = math.cos, math.sin, math.sqrt, math.floor, math.copysign
_arctan2, _hypot = np.arctan2, np.hypot


@functools.cache
def trig_agrees() -> bool:
    """Whether math.cos and math.sin return np.cos and np.sin's bits here, on 20,000 angles
    over the range headings and ray directions take (and beyond)."""
    x = np.concatenate([np.random.default_rng(0).uniform(-7.0, 7.0, 20_000),
                        np.arange(-8, 9) * (math.pi / 4)])
    xs = x.tolist()
    return (np.cos(x).tolist() == [math.cos(v) for v in xs]
            and np.sin(x).tolist() == [math.sin(v) for v in xs])


def _wrap(a: float) -> float:
    """geometry.wrap_angle for one float."""
    r = a - _TWO_PI * float(_floor((a + _PI) / _TWO_PI))
    return -_PI if (r < -_PI or r >= _PI) else r


def _arc(turn: float, travel: float) -> tuple[float, float, float]:
    """geometry.arc_endpoint(0, 0, 0, turn, travel) for floats (np.sinc's own formula)."""
    half = 0.5 * turn
    x = half / _PI
    y = _PI * (1.0e-20 if x == 0 else x)
    chord = travel * (_sin(y) / y)
    return 0.0 + chord * _cos(half), 0.0 + chord * _sin(half), _wrap(0.0 + 2.0 * half)


def _seg_distance(px: float, py: float, ax: float, ay: float, ex: float, ey: float,
                  den: float) -> float:
    """geometry.SegmentSet's distance from (px, py) to the segment a + u e."""
    wx = px - ax
    wy = py - ay
    u = (wx * ex + wy * ey) / den
    u = u if u >= 0.0 else 0.0
    u = u if u <= 1.0 else 1.0
    x = wx - u * ex
    y = wy - u * ey
    return _sqrt(x * x + y * y)


class OneWorld:
    """The scalar engine behind a one-world VecEnv (see the module docstring)."""

    def __init__(self, env):
        self.env = env  # a VecEnv of one world (this module does not import navrl.engine.env)
        sim, lay, world = env.sim, env.layout, env.world
        self.sim = sim
        self._epoch = -1
        th = world.thresholds
        self.d_col, self.d_warn, self.d_cozy, self.d_win = th.d_col, th.d_warn, th.d_cozy, th.d_win
        self.q, self.n = th.level_width, env.n_levels
        self.d_bou = world.sensors.range
        # robot
        self.act = list(zip(sim._dx.tolist(), sim._dy.tolist(), sim._dh.tolist()))
        self.goal_turn_max = sim._goal_turn_max
        self.step_length = sim.step_length
        self.robot_step = sim.step_length * STRIDE_WIDEN + STRIDE_PAD
        # walls: (ax, ay, ex, ey, den) for contact and the rays, and the interior ones
        w = sim._walls
        self.walls = list(zip(w.ax.tolist(), w.ay.tolist(), w.ex.tolist(), w.ey.tolist(),
                              w.den.tolist()))
        self.n_walls = len(self.walls)
        w = sim._inner
        self.inner = list(zip(w.ax.tolist(), w.ay.tolist(), w.ex.tolist(), w.ey.tolist(),
                              w.den.tolist()))
        # obstacle slots
        self.m = lay.is_circle.size
        self.nc = int(lay.is_circle.sum())
        self.motion = lay.motion.tolist()
        self.moving = [i for i, k in enumerate(self.motion) if k != STATIC]
        self.pairs = [(i, j) for i in range(self.m) for j in range(i + 1, self.m)
                      if self.motion[i] != STATIC or self.motion[j] != STATIC]
        self.all_walls, self.all_circles = range(len(self.walls)), range(self.nc)
        self.all_boxes = range(self.nc, self.m)
        self.patrol_points = lay.patrol_points.tolist()
        self.patrol_count = lay.patrol_count.tolist()
        self.arena = lay.arena
        self.dt = sim.dt
        # sensors
        sc = env.scanner
        self.ray_cs = list(zip(sc._cos.tolist(), sc._sin.tolist()))
        self.k = sc.n_rays
        self.misses = [_INF] * (self.k + 1)
        self.sectors, self.per = sc.cfg.sectors, sc.cfg.rays_per_sector
        self.noise_std = sc.cfg.noise_std
        # perception and reward
        per = world.perception
        self.uniform9 = per.target_regions == "uniform9"
        self.line_of_sight = per.target_detection == "line_of_sight"
        self.onehot = env.encoding == "onehot"
        opts = world.reward
        self.values = rule_values(opts).tolist()
        self.zone_rule = ZONE_RULE.tolist()
        self.approach_value, self.evade_value = APPROACH_VALUE.tolist(), EVADE_VALUE.tolist()
        self.step_cost, self.progress = opts.step_cost, opts.progress
        self.waypoints = env.waypoints.tolist()
        self.n_waypoints = env.n_waypoints.tolist()
        self.step_cap = env.step_cap.tolist()

    # ------------------------------------------------------------------ state
    def _sync(self) -> None:
        """Read world 0's state from the VecEnv's arrays."""
        env, sim = self.env, self.sim
        self._epoch = sim.epoch
        self.x, self.y, self.h = sim.pose[0].tolist()
        self.cx, self.cy = sim.center[0, :, 0].tolist(), sim.center[0, :, 1].tolist()
        self.vx, self.vy = sim.velocity[0, :, 0].tolist(), sim.velocity[0, :, 1].tolist()
        self.gx, self.gy = sim.goal[0, :, 0].tolist(), sim.goal[0, :, 1].tolist()
        self.speed = sim.speed[0].tolist()
        self.bound = sim.bound[0].tolist()
        self.radius = sim.radius[0].tolist()
        self.hx = (sim.half[0, :, 0] * BOX_WIDEN).tolist()  # ray_boxes' widened faces
        self.hy = (sim.half[0, :, 1] * BOX_WIDEN).tolist()
        self.half_x, self.half_y = sim.half[0, :, 0].tolist(), sim.half[0, :, 1].tolist()
        self.hcos = np.cos(sim.heading[0]).tolist()  # NumPy's own: computed once an episode
        self.hsin = np.sin(sim.heading[0]).tolist()
        self.goal_count = sim.goal_count[0].tolist()
        self.patrol_index = sim.patrol_index[0].tolist()
        self.key = int(sim.keys[0])
        self.tx, self.ty = env.target[0].tolist()
        self.mission = int(env.mission[0])
        self.wp, self.steps = int(env.wp[0]), int(env.steps[0])
        self.zone, self.level, self.dmin = int(env.zone[0]), int(env.level[0]), float(env.dmin[0])
        self.ret = float(env._ret[0])
        self.terms = env._terms[:, 0].tolist()
        self.min_clear, self.near = float(env._min_clear[0]), int(env._near[0])
        self.t_dist = float(_hypot(self.tx - self.x, self.ty - self.y))
        # the obstacles' wall and pair tests: each slot's displacement bound per step, and an
        # agenda of the tests due at each step (test ids: pairs, then (slot, wall))
        self.stride = [self._stride(i) for i in range(self.m)]
        self.tick = 0
        n_tests = len(self.pairs) + self.m * len(self.inner)
        self.due_at = [1] * n_tests
        self.agenda = {1: list(range(len(self.pairs)))
                       + [len(self.pairs) + i * len(self.inner) + s
                          for i in self.moving for s in range(len(self.inner))]}
        # contact's lower bounds: per shape (walls, then slots) base - tick * rate
        self.ctick = 0
        self.rate = [self.robot_step] * self.n_walls \
            + [self.robot_step + self.stride[i] for i in range(self.m)]
        self.base = [-_INF] * (self.n_walls + self.m)

    def _write_back(self) -> None:
        sim = self.sim
        sim.pose[0] = (self.x, self.y, self.h)
        if self.moving:
            c = sim.center[0]
            c[:, 0] = self.cx
            c[:, 1] = self.cy

    # ------------------------------------------------------------------ robot
    def _move_robot(self, a: int) -> None:
        x, y, h = self.x, self.y, self.h
        dx, dy, dh = self.act[a]
        if a == GOAL:
            bearing = float(_arctan2(self.ty - y, self.tx - x))
            if self.goal_turn_max is None:
                h = bearing
            else:
                m = self.goal_turn_max
                turn = _wrap(bearing - h)
                turn = -m if turn < -m else (m if turn > m else turn)
                dx, dy, dh = _arc(turn, self.step_length)
        c, s = _cos(h), _sin(h)
        self.x = x + (c * dx - s * dy)
        self.y = y + (s * dx + c * dy)
        self.h = _wrap(h + dh)

    # ------------------------------------------------------------------ obstacles
    def _move_obstacles(self) -> None:
        """Sim.move_obstacles for world 0."""
        cx, cy, gx, gy, vx, vy = self.cx, self.cy, self.gx, self.gy, self.vx, self.vy
        bound, speed, motion, dt = self.bound, self.speed, self.motion, self.dt
        w, h = self.arena
        m = self.m
        nx, ny = cx[:], cy[:]
        arrive = [False] * m
        blocked = [False] * m
        edge_x = [False] * m
        edge_y = [False] * m
        for i in self.moving:
            x, y, b = cx[i], cy[i], bound[i]
            if motion[i] == BOUNCE:
                px = x + vx[i] * dt
                py = y + vy[i] * dt
            else:
                tgx = gx[i] - x
                tgy = gy[i] - y
                dist = _sqrt(tgx * tgx + tgy * tgy)
                sp = speed[i]
                q = sp / (dist if dist >= 1e-12 else 1e-12)
                px = x + (tgx * q) * dt
                py = y + (tgy * q) * dt
                if dist <= sp * dt:
                    arrive[i] = True
                    px, py = gx[i], gy[i]
            nx[i], ny[i] = px, py
            ex = px < (b if b <= x else x) or px > (w - b if w - b >= x else x)
            ey = py < (b if b <= y else y) or py > (h - b if h - b >= y else y)
            if ex or ey:
                edge_x[i], edge_y[i], blocked[i] = ex, ey, True
        # The wall and pair tests due now (Sim._test_walls / _test_pairs, with the same
        # agenda: after a test at a gap g, none can come true for the next g / (the strides)
        # steps, as the centre kept after this step is within a stride of the one tested, and
        # each later proposal within a stride of the last).
        hits_w = hits_o = None  # slot -> [(wall, clearance)] / [(slot, squared distance)]
        self.tick = tick = self.tick + 1
        due, due_at, agenda = self.agenda.pop(tick, ()), self.due_at, self.agenda
        stride, pairs, inner, n_pairs = self.stride, self.pairs, self.inner, len(self.pairs)
        n_inner = len(inner)
        for test in due:
            if due_at[test] != tick:  # rescheduled since (see _reflect)
                continue
            if test < n_pairs:
                i, j = pairs[test]
                dx = nx[i] - nx[j]
                dy = ny[i] - ny[j]
                d2 = dx * dx + dy * dy
                bb = bound[i] + bound[j]
                run = stride[i] + stride[j]
                gap = _sqrt(d2) - bb - SKIP_MARGIN - run
                if d2 < bb * bb:
                    ox = cx[i] - cx[j]
                    oy = cy[i] - cy[j]
                    if d2 < ox * ox + oy * oy:
                        if hits_o is None:
                            hits_o = {}
                        for a, o in ((i, j), (j, i)):
                            if motion[a] != STATIC:
                                blocked[a] = True
                                hits_o.setdefault(a, []).append((o, d2))
            else:
                i, s = divmod(test - n_pairs, n_inner)
                b, seg = bound[i], inner[s]
                d = _seg_distance(nx[i], ny[i], *seg)
                run = stride[i]
                gap = d - b - SKIP_MARGIN - run
                if d < b and d < _seg_distance(cx[i], cy[i], *seg):
                    blocked[i] = True
                    if hits_w is None:
                        hits_w = {}
                    hits_w.setdefault(i, []).append((s, d))
            nxt = tick + 1 + (int(gap / run) if gap > 0.0 else 0)
            due_at[test] = nxt
            if nxt in agenda:
                agenda[nxt].append(test)
            else:
                agenda[nxt] = [test]
        stay = [i for i in self.moving if blocked[i]]
        for i in stay:  # every reflection sees the proposed centres, so all before any stays
            if motion[i] == BOUNCE:
                self._reflect(i, nx, ny, edge_x[i], edge_y[i],
                              hits_w.get(i, ()) if hits_w else (),
                              hits_o.get(i, ()) if hits_o else ())
            elif motion[i] == WANDER:
                arrive[i] = True  # a blocked wanderer picks a new goal
        for i in stay:
            nx[i], ny[i] = cx[i], cy[i]
        self.cx, self.cy = nx, ny
        for i in self.moving:
            if not arrive[i]:
                continue
            if motion[i] == WANDER:
                self.goal_count[i] += 1
                self.gx[i], self.gy[i] = self._wander_goal(i)
                self.sim.goal[0, i] = (self.gx[i], self.gy[i])
                self.sim.goal_count[0, i] = self.goal_count[i]
            elif motion[i] == PATROL and not blocked[i]:
                nxt = (self.patrol_index[i] + 1) % self.patrol_count[i]
                self.patrol_index[i] = nxt
                self.gx[i], self.gy[i] = self.patrol_points[i][nxt]
                self.sim.goal[0, i] = (self.gx[i], self.gy[i])
                self.sim.patrol_index[0, i] = nxt

    def _wander_goal(self, i: int) -> tuple[float, float]:
        """Sim._wander_goals for slot i of world 0, by rng.uniform1."""
        w, h = self.arena
        b = self.bound[i]
        ctr = (self.goal_count[i] << 20) + i
        ux = crng.uniform1(self.key, crng.WANDER, ctr * 2)
        uy = crng.uniform1(self.key, crng.WANDER, ctr * 2 + 1)
        return b + ux * (w - 2 * b), b + uy * (h - 2 * b)

    def _reflect(self, i: int, nx: list, ny: list, edge_x: bool, edge_y: bool,
                 walls, others) -> None:
        """Sim._reflect for bouncing slot i, blocked at its proposed centre (nx[i], ny[i]):
        ``walls`` [(wall, clearance)] and ``others`` [(slot, squared distance)] that block it."""
        px, py, b = nx[i], ny[i], self.bound[i]
        vx, vy = self.vx[i], self.vy[i]
        gap, nrx, nry = _INF, 0.0, 0.0
        if walls:
            s, d = min(walls, key=lambda sd: (sd[1] - b, sd[0]))
            gap = d - b
            ax, ay, ex, ey, den = self.inner[s]
            u = ((px - ax) * ex + (py - ay) * ey) / den
            u = u if u >= 0.0 else 0.0
            u = u if u <= 1.0 else 1.0
            nrx, nry = px - (ax + u * ex), py - (ay + u * ey)
        if others:
            j, d2 = min(others, key=lambda jd: (jd[1], jd[0]))
            if _sqrt(d2) - b - self.bound[j] < gap:
                nrx, nry = px - nx[j], py - ny[j]
        norm = float(_hypot(nrx, nry))
        norm = norm if norm >= 1e-12 else 1e-12
        nrx, nry = nrx / norm, nry / norm
        vn = vx * nrx + vy * nry
        k = 2 * (vn if vn <= 0.0 else 0.0)
        rx, ry = vx - k * nrx, vy - k * nry
        self.vx[i] = -vx if edge_x else rx
        self.vy[i] = -vy if edge_y else ry
        self.sim.velocity[0, i] = (self.vx[i], self.vy[i])
        # its speed is kept up to rounding; still, a new stride, and its tests at the next step
        self.stride[i] = self._stride(i)
        self.rate[self.n_walls + i] = self.robot_step + self.stride[i]
        self.base[self.n_walls + i] = -_INF
        nxt = self.tick + 1
        n_pairs, n_inner = len(self.pairs), len(self.inner)
        tests = [p for p, (a, o) in enumerate(self.pairs) if i in (a, o)] \
            + [n_pairs + i * n_inner + s for s in range(n_inner)]
        for test in tests:
            self.due_at[test] = nxt
        self.agenda.setdefault(nxt, []).extend(tests)

    def _stride(self, i: int) -> float:
        """A bound on how far slot i moves in one step [m]."""
        if self.motion[i] == STATIC:
            return 0.0
        return (max(self.speed[i], math.hypot(self.vx[i], self.vy[i])) * self.dt * STRIDE_WIDEN
                + STRIDE_PAD)

    # ------------------------------------------------------------------ contact and rays
    def _contact(self) -> tuple[float, list, list, list]:
        """Sim.contact for world 0: the clearance, and the walls, circles and boxes within the
        sensor range (the ones the scanner casts at).

        A shape's distance changes by at most ``rate`` a step (the robot's stride, plus the
        obstacle's), so ``base - tick * rate`` bounds it from below: a shape is measured when
        that bound is within range, or (nearest bound first) below the nearest distance
        measured; the others can be neither culled in nor the minimum.
        """
        x, y, d_bou = self.x, self.y, self.d_bou
        self.ctick = t = self.ctick + 1
        base, rate = self.base, self.rate
        best = _INF
        near_w, near_c, near_b, skipped = [], [], [], []
        walls = self.walls
        for s, seg in enumerate(walls):
            if base[s] - t * rate[s] > d_bou:
                skipped.append(s)
                continue
            d = _seg_distance(x, y, *seg)
            base[s] = d + t * rate[s] - SKIP_MARGIN
            if d < best:
                best = d
            if d <= d_bou:
                near_w.append(s)
        o = self.n_walls  # slot i is shape o + i
        cx, cy, radius = self.cx, self.cy, self.radius
        for i in range(self.nc):
            if base[o + i] - t * rate[o + i] > d_bou:
                skipped.append(o + i)
                continue
            d = self._circle_distance(i, x, y, cx, cy, radius)
            base[o + i] = d + t * rate[o + i] - SKIP_MARGIN
            if d < best:
                best = d
            if d <= d_bou:
                near_c.append(i)
        for i in range(self.nc, self.m):
            if base[o + i] - t * rate[o + i] > d_bou:
                skipped.append(o + i)
                continue
            d = self._box_distance(i, x, y, cx, cy)
            base[o + i] = d + t * rate[o + i] - SKIP_MARGIN
            if d < best:
                best = d
            if d <= d_bou:
                near_b.append(i)
        if skipped and best > d_bou:  # beyond range, a skipped shape may still be nearest
            for s in sorted(skipped, key=lambda s: base[s] - t * rate[s]):
                if base[s] - t * rate[s] > best:
                    break
                if s < o:
                    d = _seg_distance(x, y, *walls[s])
                elif s - o < self.nc:
                    d = self._circle_distance(s - o, x, y, cx, cy, radius)
                else:
                    d = self._box_distance(s - o, x, y, cx, cy)
                base[s] = d + t * rate[s] - SKIP_MARGIN
                if d < best:
                    best = d
        return best, near_w, near_c, near_b

    @staticmethod
    def _circle_distance(i: int, x: float, y: float, cx: list, cy: list, radius: list) -> float:
        """geometry.point_circles for slot i."""
        rx = cx[i] - x
        ry = cy[i] - y
        return _sqrt(rx * rx + ry * ry) - radius[i]

    def _box_distance(self, i: int, x: float, y: float, cx: list, cy: list) -> float:
        """geometry.point_boxes for slot i."""
        rx = x - cx[i]
        ry = y - cy[i]
        c, s = self.hcos[i], self.hsin[i]
        qx = abs(rx * c + ry * s) - self.half_x[i]
        qy = abs(ry * c - rx * s) - self.half_y[i]
        ox = qx if qx >= 0.0 else 0.0
        oy = qy if qy >= 0.0 else 0.0
        inside = qx if qx >= qy else qy
        return _sqrt(ox * ox + oy * oy) + (inside if inside <= 0.0 else 0.0)

    def _cast(self, dxs: list, dys: list, walls, circles, boxes) -> tuple[list, list]:
        """Per ray direction, the nearest wall hit and the nearest obstacle hit (inf: none),
        by geometry.ray_segments / ray_circles / ray_boxes' arithmetic."""
        x, y = self.x, self.y
        nr = len(dxs)
        wall_hit = [_INF] * nr
        lo, hi = -U_TOL, 1.0 + U_TOL
        for s in walls:
            ax, ay, ex, ey, _ = self.walls[s]
            wx = ax - x
            wy = ay - y
            num = wx * ey - wy * ex
            for r in range(nr):
                dx, dy = dxs[r], dys[r]
                den = dx * ey - dy * ex
                if den != 0.0:
                    t = num / den
                    if t >= 0.0 and t < wall_hit[r]:
                        u = (wx * dy - wy * dx) / den
                        if lo <= u <= hi:
                            wall_hit[r] = t
        obst_hit = [_INF] * nr
        cx, cy, radius = self.cx, self.cy, self.radius
        for i in circles:
            rx = cx[i] - x
            ry = cy[i] - y
            rr = radius[i]
            c2 = rx * rx + ry * ry - rr * rr
            for r in range(nr):
                b = rx * dxs[r] + ry * dys[r]
                disc = b * b - c2
                if disc >= 0.0:
                    root = _sqrt(disc)
                    if b + root >= 0.0:
                        t = b - root
                        t = t if t >= 0.0 else 0.0
                        if t < obst_hit[r]:
                            obst_hit[r] = t
        hcos, hsin, hx, hy = self.hcos, self.hsin, self.hx, self.hy
        for i in boxes:
            c, s = hcos[i], hsin[i]
            rx = x - cx[i]
            ry = y - cy[i]
            px = rx * c + ry * s
            py = ry * c - rx * s
            ax1, ax2 = -hx[i] - px, hx[i] - px
            ay1, ay2 = -hy[i] - py, hy[i] - py
            for r in range(nr):
                dx, dy = dxs[r], dys[r]
                lx = dx * c + dy * s
                ly = dy * c - dx * s
                lx += _copysign(TINY, lx)
                ly += _copysign(TINY, ly)
                t1, t2 = ax1 / lx, ax2 / lx
                t3, t4 = ay1 / ly, ay2 / ly
                if t1 > t2:
                    t1, t2 = t2, t1
                if t3 > t4:
                    t3, t4 = t4, t3
                near = t1 if t1 >= t3 else t3
                far = t2 if t2 <= t4 else t4
                if near <= far and far >= 0.0:
                    near = near if near >= 0.0 else 0.0
                    if near < obst_hit[r]:
                        obst_hit[r] = near
        return wall_hit, obst_hit

    def _line_of_sight(self) -> tuple[float, float, float, list]:
        """Distance and angle to the target, and the unit direction of the ray toward it."""
        tox, toy = self.tx - self.x, self.ty - self.y
        t_dist = float(_hypot(tox, toy))
        t_angle = float(_arctan2(toy, tox))
        there = 1.0 if t_dist == 0.0 else 0.0
        den = t_dist + there
        return t_dist, t_angle, tox / den + there, toy / den

    def _sense(self, near_w: list, near_c: list, near_b: list) -> tuple:
        """Scanner.scan for world 0 toward the current waypoint: (sector ranges, wall flags,
        target visible, its distance, its bearing, a function giving the per-ray ranges)."""
        t_dist, t_angle, lx, ly = self._line_of_sight()
        h, rng_, k, per = self.h, self.d_bou, self.k, self.per
        if near_w or near_c or near_b:
            ch, sh = _cos(h), _sin(h)
            dxs = [ch * c - sh * s for c, s in self.ray_cs]
            dys = [sh * c + ch * s for c, s in self.ray_cs]
            dxs.append(lx)
            dys.append(ly)
            wall_hit, obst_hit = self._cast(dxs, dys, near_w, near_c, near_b)
        else:  # nothing within range: every ray misses (never written to)
            wall_hit = obst_hit = self.misses
        v = wall_hit[k] if wall_hit[k] <= obst_hit[k] else obst_hit[k]
        visible = (v if v <= rng_ else rng_) >= (t_dist if t_dist <= rng_ else rng_)

        def ray_ranges() -> list:
            out = []
            for w, o in zip(wall_hit[:k], obst_hit[:k]):
                v = w if w <= o else o
                out.append(v if v <= rng_ else rng_)
            return out

        sector, wall = [], []
        if self.noise_std > 0:
            ctr = np.uint64(self.steps) * np.uint64(k) + np.arange(k, dtype=np.uint64)
            noise = (self.noise_std * crng.normal(np.array([self.key], np.uint64), crng.NOISE,
                                                  ctr[None]))[0].tolist()
            noisy = [min(max(r + e, 0.0), rng_) for r, e in zip(ray_ranges(), noise)]
            for g in range(0, k, per):
                sector.append(min(noisy[g:g + per]))
                nw = min(wall_hit[g:g + per])
                wall.append(nw <= min(obst_hit[g:g + per]) and nw < rng_)
            rays = noisy.copy
        elif wall_hit is self.misses:
            sector, wall, rays = [rng_] * self.sectors, [False] * self.sectors, ray_ranges
        else:  # the sector's minimum over its rays of min(wall, obstacle, range), regrouped
            for g in range(0, k, per):
                nw = min(wall_hit[g:g + per])
                no = min(obst_hit[g:g + per])
                v = nw if nw <= no else no
                sector.append(v if v <= rng_ else rng_)
                wall.append(nw <= no and nw < rng_)
            rays = ray_ranges
        bearing = (t_angle - h + _PI) % _TWO_PI - _PI
        return sector, wall, visible, t_dist, bearing, rays

    def _reward(self, cls: int, z: int, level: int, d_min: float, progress_m: float) -> list:
        """reward.reward_table for one transition: the terms, in TERMS order."""
        table = [0.0] * len(TERMS)
        fail = cls == FS
        delta = self.level - level
        same = self.zone == z and z != SS
        if fail:
            table[FAILURE] = self.values[FAILURE]
        elif cls == WS:
            table[WINNING] = self.values[WINNING]
        elif same and z == DS and delta >= 1:
            table[APPROACH] = self.approach_value[d_min < self.d_warn][min(delta, 3)]
        elif same and delta <= -1:
            table[EVADE] = self.evade_value[self.dmin < self.d_warn][d_min < self.d_warn]
        else:
            rule = self.zone_rule[self.zone][z]
            if rule != NONE:
                table[rule] = self.values[rule]
        if self.step_cost:
            table[NONE] = -self.step_cost if (not fail and z != SS) else 0.0
        if self.progress:
            table[NONE + 1] = 0.0 if fail else self.progress * progress_m
        return table

    def flush(self) -> None:
        """Write the episode sums kept here back to the VecEnv (before anything reads them)."""
        if self.sim.epoch != self._epoch:
            return  # the arrays are newer (a reset or a load since the last step)
        env = self.env
        env._ret[0] = self.ret
        env._terms[:, 0] = self.terms
        env._min_clear[0], env._near[0] = self.min_clear, self.near

    # ------------------------------------------------------------------ step
    def step(self, action: int) -> tuple:
        """VecEnv.step for world 0 up to the episode's end, which VecEnv handles: returns
        ``(obs (1, D), reward, terms (T,) list, terminated, truncated, state class, zone (1,),
        success, collision)``, with the batched engine's bits."""
        env = self.env
        if self.sim.epoch != self._epoch:
            self._sync()
        prev_dist = self.t_dist
        self._move_robot(action)
        if self.moving:
            self._move_obstacles()
        clear, near_w, near_c, near_b = self._contact()
        sector, wall, visible, t_dist, bearing, rays = self._sense(near_w, near_c, near_b)
        rng_, n, q = self.d_bou, self.n, self.q
        d_min = min(sector)
        level = int(_floor(d_min / q + LEVEL_EPS))
        level = level if level <= n else n
        z = SS if d_min >= rng_ else (CS if d_min >= self.d_cozy else DS)
        cls = FS if clear <= self.d_col else (WS if t_dist <= self.d_win else z)
        table = self._reward(cls, z, level, d_min, prev_dist - t_dist)
        # NumPy's sum of the 9 terms (reward_table's caller): pairwise in blocks of 8
        t0, t1, t2, t3, t4, t5, t6, t7, t8 = table
        reward = (((t0 + t1) + (t2 + t3)) + ((t4 + t5) + (t6 + t7))) + t8

        # missions and episode ends
        self.steps += 1
        mission = self.mission
        win = cls == WS
        if win:
            self.wp += 1
        success = win and self.wp >= self.n_waypoints[mission]
        collision = cls == FS
        terminated = success or collision
        truncated = not terminated and self.steps >= self.step_cap[mission]
        if win and not success:  # the next waypoint: its line of sight, past every shape
            self.tx, self.ty = self.waypoints[mission][self.wp]
            env.target[0] = (self.tx, self.ty)
            t_dist, t_angle, lx, ly = self._line_of_sight()
            wh, oh = self._cast([lx], [ly], self.all_walls, self.all_circles, self.all_boxes)
            v = wh[0] if wh[0] <= oh[0] else oh[0]
            visible = (v if v <= rng_ else rng_) >= (t_dist if t_dist <= rng_ else rng_)
            bearing = (t_angle - self.h + _PI) % _TWO_PI - _PI
        self.t_dist = t_dist

        # observation (VecEnv._observe)
        detected = t_dist <= rng_ and (visible or not self.line_of_sight)
        if self.uniform9:
            region = int(_floor((bearing + _PI) / UNIFORM)) + 1
            region = 1 if region < 1 else (9 if region > 9 else region)
        elif bearing > FRONT_EDGE:
            region = 8
        elif bearing < -FRONT_EDGE:
            region = 9
        else:
            region = int(_floor((bearing + FRONT_EDGE) / SECTOR)) + 1
            region = 1 if region < 1 else (7 if region > 7 else region)
        inv = 1.0 / n
        obs = []
        for d in sector:
            lv = int(_floor(d / q + LEVEL_EPS))
            obs.append((n - (lv if lv <= n else n)) * inv)
        if self.onehot:
            onehot = [0.0] * 9
            onehot[region - 1] = 1.0
            obs += onehot
        else:
            obs.append(region * (1.0 / 9.0))
        obs.append(1.0 if detected else 0.0)
        for u in wall:
            obs.append(1.0 if u else 0.0)
        obs = np.array([obs])

        # episode sums (kept here: see flush), then the state back into the VecEnv's arrays
        self.ret += reward
        terms = self.terms
        for i, v in enumerate(table):
            if v:
                terms[i] += v
        if clear < self.min_clear:
            self.min_clear = clear
        if clear < self.d_warn:
            self.near += 1
        self.zone, self.level, self.dmin = z, level, d_min
        self._write_back()
        env.steps[0], env.wp[0] = self.steps, self.wp
        env.obs = obs
        env.zone = z_arr = np.array([z])
        env.level[0], env.dmin[0], env.clearance[0] = level, d_min, clear
        env.sector_range[0] = sector
        env.wall[0] = wall
        env.target_bearing[0], env.target_distance[0] = bearing, t_dist
        env._last_scan = lambda: Scan(np.array([rays()]), np.array([sector]), np.array([wall]),
                                      np.array([visible]), np.array([t_dist]),
                                      np.array([bearing]))
        return obs, reward, table, terminated, truncated, cls, z_arr, success, collision
