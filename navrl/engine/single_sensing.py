"""One world's sensing in Python floats: contact and the sensor rays, with the batched
engine's bits (``Sim.contact``, ``Scanner.scan`` and the geometry kernels' arithmetic); the
rays are cast by the ray caster's one-world form (``rays.RayCaster.cast1``).

``OneSensing`` is the sensing half of ``single.OneWorld`` and acts on its state (declared and
read in ``OneWorld``). It keeps, per shape, a lower bound on the shape's distance that lets it
skip shapes that cannot be within range or nearest (see ``_contact``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from navrl.engine.behaviours.base import SKIP_MARGIN
from navrl.engine.rays import fan_directions1, range_noise
from navrl.kernels.geometry import segment_distance1

_INF = math.inf
_PI = math.pi
_TWO_PI = 2 * math.pi
_sqrt = math.sqrt
_arctan2, _hypot = np.arctan2, np.hypot  # NumPy's: math's differ in the last bit at times


def _ray_ranges(wall_hit: list, obst_hit: list, k: int, rng_: float) -> list:
    """The first ``k`` rays' ranges: min(wall, obstacle, sensor range)."""
    out = []
    for w, o in zip(wall_hit[:k], obst_hit[:k]):
        v = w if w <= o else o
        out.append(v if v <= rng_ else rng_)
    return out


class OneSensing:
    """Contact and rays of world 0 (see the module docstring)."""

    def _restart_bound(self, i: int) -> None:
        """Obstacle slot i's stride changed: its contact bound restarts at the next step."""
        self.rate[self.n_walls + i] = self.robot_step + self.stride[i]
        self.base[self.n_walls + i] = -_INF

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
            d = segment_distance1(x, y, *seg)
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
                    d = segment_distance1(x, y, *walls[s])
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
        """Per ray direction, the nearest wall hit and the nearest obstacle hit (inf: none)
        among the shapes listed: ``RayCaster.cast1`` from the robot."""
        return self.caster.cast1(self.x, self.y, dxs, dys, walls, circles, boxes, self.cx,
                                 self.cy, self.radius, self.hcos, self.hsin, self.hx, self.hy)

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
            dxs, dys = fan_directions1(h, self.ray_cs)
            dxs.append(lx)
            dys.append(ly)
            wall_hit, obst_hit = self.caster.cast1(self.x, self.y, dxs, dys, near_w, near_c,
                                                   near_b, self.cx, self.cy, self.radius,
                                                   self.hcos, self.hsin, self.hx, self.hy)
        else:  # nothing within range: every ray misses (never written to)
            wall_hit = obst_hit = self.misses
        v = wall_hit[k] if wall_hit[k] <= obst_hit[k] else obst_hit[k]
        visible = (v if v <= rng_ else rng_) >= (t_dist if t_dist <= rng_ else rng_)

        # a partial of a module function, not a closure: an env holding it still pickles
        ray_ranges = functools.partial(_ray_ranges, wall_hit, obst_hit, k, rng_)
        sector, wall = [], []
        if self.noise_std > 0:
            noise = range_noise(np.array([self.key], np.uint64), np.array([self.steps]), k,
                                self.noise_std)[0].tolist()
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
