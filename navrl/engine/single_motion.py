"""One world's motion in Python floats: the robot's arc and the obstacles' moves, with the
batched engine's bits (``Sim.move_robot``, ``ObstacleMotion.step``).

``OneMotion`` is the motion half of ``single.OneWorld`` and acts on its state (declared and
read in ``OneWorld``): the robot pose ``x, y, h``, the obstacle lists ``cx, cy, vx, vy, gx,
gy`` ... and the agenda of the wall and pair tests.
"""

from __future__ import annotations

import math

import numpy as np

from navrl.engine.sim import (
    BOUNCE,
    PATROL,
    SKIP_MARGIN,
    STATIC,
    STRIDE_PAD,
    STRIDE_WIDEN,
    WANDER,
    wander_goal1,
)
from navrl.kernels.geometry import arc_endpoint1, segment_distance1, wrap_angle1
from navrl.spaces import GOAL

_cos, _sin, _sqrt = math.cos, math.sin, math.sqrt
_arctan2, _hypot = np.arctan2, np.hypot  # NumPy's: math's differ in the last bit at times


class OneMotion:
    """Moves world 0's robot and obstacles (see the module docstring)."""

    # ------------------------------------------------------------------ robot
    def _move_robot(self, a: int) -> None:
        x, y, h = self.x, self.y, self.h
        dx, dy, dh = self.act[a]
        if a == GOAL:
            bearing = float(_arctan2(self.ty - y, self.tx - x))
            if self.goal_turn_max is None:
                h = bearing
            else:
                dx, dy, dh = arc_endpoint1(self.moves.goal_turn1(bearing, h), self.step_length)
        c, s = _cos(h), _sin(h)
        self.x = x + (c * dx - s * dy)
        self.y = y + (s * dx + c * dy)
        self.h = wrap_angle1(h + dh)

    # ------------------------------------------------------------------ obstacles
    def _move_obstacles(self) -> None:
        """ObstacleMotion.step for world 0: propose every move (refused at the arena's edge),
        run the tests due, then reflect, stay or take the next goal where a move was refused."""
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
        hits_w, hits_o = self._run_due_tests(nx, ny, blocked)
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
            if arrive[i]:
                self._next_goal(i, blocked[i])

    def _run_due_tests(self, nx: list, ny: list, blocked: list) -> tuple[dict | None,
                                                                          dict | None]:
        """The wall and pair tests due now, on the proposed centres (ObstacleMotion's
        _test_walls / _test_pairs, with the same agenda: after a test at a gap g, none can come
        true for the next g / (the strides) steps, as the centre kept after this step is within
        a stride of the one tested, and each later proposal within a stride of the last).
        Marks ``blocked``; returns the blocking walls {slot: [(wall, clearance)]} and obstacles
        {slot: [(slot, squared distance)]} (None: none)."""
        cx, cy, bound, motion = self.cx, self.cy, self.bound, self.motion
        hits_w = hits_o = None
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
                    was2 = ox * ox + oy * oy
                    if d2 < was2:
                        with_patrol = motion[i] == PATROL or motion[j] == PATROL
                        for a, o in ((i, j), (j, i)):
                            if motion[a] == STATIC:
                                continue
                            # with a patrol in the pair, held only when its own move closes
                            # in on o where o stands now, too
                            ux = nx[a] - cx[o]
                            uy = ny[a] - cy[o]
                            if not with_patrol or ux * ux + uy * uy < was2:
                                blocked[a] = True
                                if hits_o is None:
                                    hits_o = {}
                                hits_o.setdefault(a, []).append((o, d2))
            else:
                i, s = divmod(test - n_pairs, n_inner)
                b, seg = bound[i], inner[s]
                d = segment_distance1(nx[i], ny[i], *seg)
                run = stride[i]
                gap = d - b - SKIP_MARGIN - run
                if d < b and d < segment_distance1(cx[i], cy[i], *seg):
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
        return hits_w, hits_o

    def _next_goal(self, i: int, blocked: bool) -> None:
        """Slot i reached its goal (or, wandering, was blocked): the next one, in the Sim too."""
        sim = self.sim
        if self.motion[i] == WANDER:
            self.goal_count[i] += 1
            self.gx[i], self.gy[i] = wander_goal1(self.arena, self.key, self.goal_count[i], i,
                                                  self.bound[i])
            sim.goal[0, i] = (self.gx[i], self.gy[i])
            sim.goal_count[0, i] = self.goal_count[i]
        elif self.motion[i] == PATROL and not blocked:
            nxt = (self.patrol_index[i] + 1) % self.patrol_count[i]
            self.patrol_index[i] = nxt
            self.gx[i], self.gy[i] = self.patrol_points[i][nxt]
            sim.goal[0, i] = (self.gx[i], self.gy[i])
            sim.patrol_index[0, i] = nxt

    def _reflect(self, i: int, nx: list, ny: list, edge_x: bool, edge_y: bool,
                 walls, others) -> None:
        """ObstacleMotion._reflect for bouncing slot i, blocked at its proposed centre (nx[i],
        ny[i]): ``walls`` [(wall, clearance)] and ``others`` [(slot, squared distance)] that
        block it."""
        px, py, b = nx[i], ny[i], self.bound[i]
        vx, vy = self.vx[i], self.vy[i]
        gap, nrx, nry = math.inf, 0.0, 0.0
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
        self._restart_bound(i)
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
