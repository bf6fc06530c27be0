"""One world's motion in Python floats: the robot's arc and the obstacles' moves, with the
batched engine's bits (``Sim.move_robot``, ``behaviours.motion.ObstacleMotion.step``).

``OneMotion`` is the motion half of ``single.OneWorld`` and acts on its state (declared and
read in ``OneWorld``): the robot pose ``x, y, h``, the obstacle lists ``cx, cy, vx, vy, gx,
gy`` ... and the agenda of the wall and pair tests. The behaviours' one-world forms
(``propose1``, ``settle1``) propose and settle; the tests they share are here.
"""

from __future__ import annotations

import math

import numpy as np

from navrl.engine.behaviours.base import SKIP_MARGIN, STRIDE_PAD, STRIDE_WIDEN, held1
from navrl.kernels.geometry import arc_endpoint1, segment_distance1, wrap_angle1
from navrl.spaces import GOAL

_cos, _sin, _sqrt = math.cos, math.sin, math.sqrt
_arctan2 = np.arctan2  # NumPy's: math's differs in the last bit at times


class Step1:
    """One step's moves in world 0, for the behaviours' ``settle1``: the proposed centres
    ``nx, ny``, and per slot ``arrive``, ``blocked``, ``edge_x``, ``edge_y`` (lists); the walls
    [(wall, clearance)] and obstacles [(slot, squared distance)] that block slot i are
    ``walls_of(i)`` and ``others_of(i)``."""

    __slots__ = ("nx", "ny", "arrive", "blocked", "edge_x", "edge_y", "hits_w", "hits_o")

    def __init__(self, nx, ny, arrive, blocked, edge_x, edge_y, hits_w, hits_o):
        self.nx, self.ny, self.arrive, self.blocked = nx, ny, arrive, blocked
        self.edge_x, self.edge_y, self.hits_w, self.hits_o = edge_x, edge_y, hits_w, hits_o

    def walls_of(self, i: int) -> list:
        return self.hits_w.get(i, ()) if self.hits_w else ()

    def others_of(self, i: int) -> list:
        return self.hits_o.get(i, ()) if self.hits_o else ()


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
        """ObstacleMotion.step for world 0: every behaviour proposes its slots' moves, the
        arena's edge and the tests due refuse some, then each behaviour settles."""
        cx, cy, bound = self.cx, self.cy, self.bound
        w, h = self.arena
        m = self.m
        nx, ny = cx[:], cy[:]
        arrive = [False] * m
        for beh in self.movers:
            beh.propose1(self, nx, ny, arrive)
        blocked = [False] * m
        edge_x = [False] * m
        edge_y = [False] * m
        for i in self.moving:
            x, y, b, px, py = cx[i], cy[i], bound[i], nx[i], ny[i]
            ex = px < (b if b <= x else x) or px > (w - b if w - b >= x else x)
            ey = py < (b if b <= y else y) or py > (h - b if h - b >= y else y)
            if ex or ey:
                edge_x[i], edge_y[i], blocked[i] = ex, ey, True
        hits_w, hits_o = self._run_due_tests(nx, ny, blocked)
        stay = [i for i in self.moving if blocked[i]]
        if stay:
            fx, fy = nx[:], ny[:]
            for i in stay:
                fx[i], fy[i] = cx[i], cy[i]
            self.cx, self.cy = fx, fy
        else:
            self.cx, self.cy = nx, ny
        step = Step1(nx, ny, arrive, blocked, edge_x, edge_y, hits_w, hits_o)
        for beh in self.movers:
            beh.settle1(self, step)

    def _run_due_tests(self, nx: list, ny: list, blocked: list) -> tuple[dict | None,
                                                                          dict | None]:
        """The wall and pair tests due now, on the proposed centres (ObstacleMotion's
        _test_walls / _test_pairs, with the same agenda: after a test at a gap g, none can come
        true for the next g / (the strides) steps, as the centre kept after this step is within
        a stride of the one tested, and each later proposal within a stride of the last).
        Marks ``blocked``; returns the blocking walls {slot: [(wall, clearance)]} and obstacles
        {slot: [(slot, squared distance)]} (None: none)."""
        cx, cy, bound, keeps, moves = self.cx, self.cy, self.bound, self.keeps, self.is_moving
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
                        keeper = keeps[i] or keeps[j]
                        for a, o in ((i, j), (j, i)):
                            if not moves[a]:
                                continue
                            ux = nx[a] - cx[o]  # its own move to where o stands now
                            uy = ny[a] - cy[o]
                            if held1(True, ux * ux + uy * uy < was2, keeper):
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

    def velocity_changed(self, i: int) -> None:
        """Slot i's velocity was changed by its behaviour (the Sim's array too): a new
        stride, and its tests and contact bound restart at the next step."""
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
        if not self.is_moving[i]:
            return 0.0
        return (max(self.speed[i], math.hypot(self.vx[i], self.vy[i])) * self.dt * STRIDE_WIDEN
                + STRIDE_PAD)
